//! Why a sweep's files, processes or Slurm jobs could not be made, and why its Slurm options
//! are refused.

use crate::io_error::IoError;
use crate::run::OutputError;
use std::fmt;
use std::path::{Path, PathBuf};

/// Why a sweep could not write its files, start its points or talk to Slurm.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A file operation failed.
    #[error(transparent)]
    Io(#[from] IoError),
    /// A table or `sweep.json` cannot be written in place.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// Point folders hold runs of another scene (one message per point, at most ten).
    #[error("{}", Changed(.0))]
    Changed(Vec<String>),
    /// The running binary cannot be named.
    #[error("cannot find the tumble binary: {0}")]
    Binary(#[source] std::io::Error),
    /// The running binary's file is gone, so a Slurm task could not run it.
    #[error("the tumble binary {} was replaced or removed since this command started: run it again", .0.display())]
    BinaryGone(PathBuf),
    /// The sweep's scene file cannot be found.
    #[error("cannot find the scene {}: {source}", path.display())]
    Scene {
        /// The scene as given.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The working directory cannot be read.
    #[error("cannot read the working directory: {0}")]
    WorkDir(#[source] std::io::Error),
    /// A point's process cannot be started.
    #[error("cannot start point {point}: {source}")]
    Start {
        /// The point's index.
        point: usize,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// `squeue` cannot be run.
    #[error("cannot run squeue: {0}")]
    SqueueMissing(#[source] std::io::Error),
    /// `squeue` ran and failed; its message.
    #[error("squeue failed: {0}")]
    Squeue(String),
    /// The Slurm logs' folder cannot be written on an `#SBATCH` line.
    #[error("the sweep's folder {} has white space, quotes or # in its path, which an #SBATCH line cannot hold: give the sweep another folder with --output", .0.display())]
    SbatchPath(PathBuf),
}

impl SweepError {
    /// A failure to `action` `path`.
    pub fn io(action: &'static str, path: &Path, source: std::io::Error) -> Self {
        SweepError::Io(IoError::new(action, path, source))
    }
}

/// The points whose folders hold another scene's run: the first ten, then how many more.
struct Changed<'a>(&'a [String]);

impl fmt::Display for Changed<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut m: Vec<String> = self.0.iter().take(10).cloned().collect();
        if self.0.len() > 10 {
            m.push(format!("... and {} more points", self.0.len() - 10));
        }
        f.write_str(&m.join("\nerror: "))
    }
}

/// Why the options of `tumble sweep --slurm` are refused.
#[derive(Debug, PartialEq, Eq, thiserror::Error)]
pub enum SlurmError {
    /// `--time` is not in a form Slurm reads.
    #[error("--time {0:?} is not a Slurm time limit: give MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM or D-HH:MM:SS, e.g. 24:00:00")]
    Time(String),
    /// `--time` is zero.
    #[error("--time {0:?} is no time at all: give e.g. 24:00:00")]
    NoTime(String),
    /// A value that cannot stand on an `#SBATCH` line (white space, quotes, `#`).
    #[error("--{option} {value:?} cannot be written on an #SBATCH line: give one word without spaces, quotes or #")]
    Word {
        /// The option, without its dashes.
        option: String,
        /// The value given.
        value: String,
    },
    /// A count that must be at least 1.
    #[error("--{0} must be at least 1")]
    Zero(&'static str),
    /// `--mem` is not a Slurm memory size.
    #[error("--mem {0:?} is not a Slurm memory size: give a number of megabytes or one with K, M, G or T, e.g. 2G")]
    Mem(String),
    /// `--stop-before 0`.
    #[error("--stop-before must be at least 1 second")]
    StopBeforeZero,
    /// The signal would come before a task has run a while.
    #[error("--stop-before {stop_before} with --time {time} leaves a task no time to run: Slurm looks at time limits every {check} s and may signal that much early; give at most --stop-before {most}, or a longer --time")]
    NoTimeToRun {
        /// The seconds asked between the signal and the limit.
        stop_before: u64,
        /// `--time` as given.
        time: String,
        /// How often Slurm looks at time limits (s).
        check: u64,
        /// The largest `--stop-before` that would work.
        most: u64,
    },
    /// The limit leaves less than 10 s between the signal and the end.
    #[error(
        "--time {0} leaves less than 10 s between the signal and the limit: give a longer --time"
    )]
    ShortTime(String),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn changed_points_are_listed_ten_at_most_with_the_count_of_the_rest() {
        let points: Vec<String> = (0..12).map(|k| format!("point {k} changed")).collect();
        let text = SweepError::Changed(points).to_string();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 11, "{text}");
        assert_eq!(lines[0], "point 0 changed");
        assert_eq!(lines[9], "error: point 9 changed");
        assert_eq!(lines[10], "error: ... and 2 more points");
        let one = SweepError::Changed(vec!["point 3 changed".into()]).to_string();
        assert_eq!(one, "point 3 changed");
    }

    #[test]
    fn a_failed_file_operation_names_the_action_and_the_path() {
        let e = SweepError::io(
            "open",
            Path::new("/x/log.txt"),
            std::io::Error::from(std::io::ErrorKind::PermissionDenied),
        );
        assert!(e.to_string().starts_with("cannot open /x/log.txt: "), "{e}");
        assert!(std::error::Error::source(&e).is_some());
    }
}
