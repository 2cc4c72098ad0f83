//! Why a figure, or the tables it is drawn from, could not be made.

use crate::io_error::IoError;
use std::path::{Path, PathBuf};

/// Why a run's or a sweep's figures could not be drawn: the file, what was being done, and what
/// failed.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// A file operation failed (reading a table, creating the figures' folder, writing a file).
    #[error(transparent)]
    Io(#[from] IoError),
    /// The folder holds no `timeseries.csv`, so there is no run to plot.
    #[error("{} has no timeseries.csv to plot", dir.display())]
    NoTimeseries {
        /// The folder.
        dir: PathBuf,
    },
    /// The drawing library failed on a panel or a picture.
    #[error("cannot draw {what}: {message}")]
    Draw {
        /// The panel's title, or the picture.
        what: String,
        /// The drawing library's message (its error type depends on the backend).
        message: String,
    },
    /// A drawn SVG picture cannot be written out.
    #[error("cannot write {}: {message}", path.display())]
    Svg {
        /// The SVG file.
        path: PathBuf,
        /// The drawing library's message.
        message: String,
    },
    /// A drawn picture cannot be encoded or written as PNG.
    #[error("cannot write {}: {source}", path.display())]
    Png {
        /// The PNG file.
        path: PathBuf,
        /// The encoder's error.
        #[source]
        source: png::EncodingError,
    },
}

impl PlotError {
    /// A failure to `action` `path`.
    pub fn io(action: &'static str, path: &Path, source: std::io::Error) -> Self {
        PlotError::Io(IoError::new(action, path, source))
    }

    /// A drawing failure on `what` (a panel's title or a picture).
    pub fn draw(what: impl std::fmt::Display, message: impl std::fmt::Display) -> Self {
        PlotError::Draw {
            what: what.to_string(),
            message: message.to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_table_that_cannot_be_read_names_its_path() {
        // A folder where the table should be: it exists, and reading it fails.
        let dir = std::env::temp_dir().join(format!("tumble-plot-error-{}", std::process::id()));
        let table = dir.join("timeseries.csv");
        std::fs::create_dir_all(&table).unwrap();
        let e = crate::plot::figures(&dir).unwrap_err();
        std::fs::remove_dir_all(&dir).unwrap();
        match &e {
            PlotError::Io(IoError { action, path, .. }) => {
                assert_eq!((*action, path.as_path()), ("read", table.as_path()))
            }
            other => panic!("not an Io error: {other:?}"),
        }
        assert!(
            e.to_string()
                .starts_with(&format!("cannot read {}: ", table.display())),
            "{e}"
        );
    }

    #[test]
    fn a_folder_without_a_run_says_so() {
        let dir = std::env::temp_dir().join(format!("tumble-plot-empty-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let e = crate::plot::figures(&dir).unwrap_err();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(
            e.to_string(),
            format!("{} has no timeseries.csv to plot", dir.display())
        );
    }
}
