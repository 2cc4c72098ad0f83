//! Why a trajectory cannot be recorded or closed.

use super::inspect::InspectError;
use crate::io_error::IoError;
use std::path::PathBuf;

/// A recording failed: the file, what was being done and what the system or the MCAP writer
/// said.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// Creating, writing, syncing or closing the trajectory failed.
    #[error("cannot {action} the trajectory {}: {source}", path.display())]
    Write {
        /// What was being done (`create`, `write`, `sync`, `finish`).
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// What failed.
        #[source]
        source: WriteFailure,
    },
    /// The particles are not ones a recording can describe (it draws worlds of one shape).
    #[error("{0}")]
    Particles(String),
    /// A segment a killed run left open could not be read or rewritten.
    #[error("cannot close the trajectory segment {} left open by a killed run: {reason}", path.display())]
    Close {
        /// The segment.
        path: PathBuf,
        /// What failed.
        #[source]
        reason: CloseFailure,
    },
    /// A segment a killed run left open could not be read at all.
    #[error("{0}")]
    Inspect(#[from] InspectError),
}

/// The error under a [`RecordError::Write`].
#[derive(Debug, thiserror::Error)]
pub enum WriteFailure {
    /// The operating system's.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// The MCAP writer's.
    #[error(transparent)]
    Mcap(#[from] mcap::McapError),
}

/// The error under a [`RecordError::Close`].
#[derive(Debug, thiserror::Error)]
pub enum CloseFailure {
    /// Copying its readable records failed.
    #[error("{0}")]
    Copy(#[source] InspectError),
    /// A file operation failed.
    #[error(transparent)]
    Io(#[from] IoError),
}

impl RecordError {
    /// A failure to `action` the trajectory `path`.
    pub fn write(action: &'static str, path: &std::path::Path, e: impl Into<WriteFailure>) -> Self {
        RecordError::Write {
            action,
            path: path.to_path_buf(),
            source: e.into(),
        }
    }
}
