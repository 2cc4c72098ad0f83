//! The one error of a failed file operation, shared by every error enum that touches files.

use std::path::{Path, PathBuf};

/// A file operation that failed: what was being done (`read`, `write`, `create`, `rename`,
/// `sync`, ...), on which file or folder, and the operating system's error. Displayed as
/// "cannot {action} {path}: {error}".
#[derive(Debug, thiserror::Error)]
#[error("cannot {action} {}: {source}", path.display())]
pub struct IoError {
    /// What was being done.
    pub action: &'static str,
    /// The file or folder.
    pub path: PathBuf,
    /// The operating system's error.
    #[source]
    pub source: std::io::Error,
}

impl IoError {
    /// A failure to `action` `path`.
    pub fn new(action: &'static str, path: &Path, source: std::io::Error) -> Self {
        IoError {
            action,
            path: path.to_path_buf(),
            source,
        }
    }
}
