//! Why a run did not finish, and why its output could not be written.

use crate::checkpoint::{self, CheckpointError};
use crate::health::Fault;
use crate::io_error::IoError;
use crate::record::RecordError;
use std::fmt;
use std::path::{Path, PathBuf};

/// Why a run did not finish.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The output folder or a file in it cannot be used.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// Another run holds the output folder (its lock names it).
    #[error("{0}")]
    InUse(String),
    /// The simulation failed; the state before the failing step was saved.
    #[error("{}", Failed(.0, .1))]
    Simulation(Fault, PathBuf),
    /// The run was stopped (signal or `--stop-after-steps`) at `step` and can be resumed from
    /// the checkpoint it wrote.
    #[error("{}", Stopped { step: *step, checkpoint, dir })]
    Stopped {
        /// The output folder.
        dir: PathBuf,
        /// The step the checkpoint holds.
        step: u64,
        /// The checkpoint file.
        checkpoint: PathBuf,
    },
    /// A run could not be resumed (no usable checkpoint, a folder that holds no run).
    #[error("{0}")]
    Resume(String),
}

/// Why an output of a run could not be written: the file, what was being done, and what the
/// system said.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// A file operation failed.
    #[error(transparent)]
    Io(#[from] IoError),
    /// The folder holds results of an earlier run, and replacing them was not asked for.
    #[error(
        "{} already holds results of a run ({}); pass --overwrite to replace them, choose another folder with --output, or continue a stopped run with --resume",
        dir.display(),
        files.join(", ")
    )]
    EarlierRun {
        /// The folder.
        dir: PathBuf,
        /// The earlier run's files in it.
        files: Vec<String>,
    },
    /// The folder's lock file cannot be created, read or written.
    #[error("{0}")]
    Lock(String),
    /// A checkpoint cannot be written.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// The trajectory cannot be started or a segment a killed run left open closed.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// An output failed while the run was going: it stopped there.
    #[error("{source}\nthe run stopped at step {step}{}", Kept(.kept.as_ref()))]
    Interrupted {
        /// What failed.
        source: Box<OutputError>,
        /// The step the run stopped at.
        step: u64,
        /// The last checkpoint kept and the folder, if there is one to resume from.
        kept: Option<(PathBuf, PathBuf)>,
    },
    /// The trajectory failed while the other results were written completely.
    #[error("{0}\nthe other results are complete; `tumble inspect` reads what was recorded")]
    Trajectory(#[source] RecordError),
    /// A failed run's report (`error.txt`) cannot be written.
    #[error("the run stopped: {fault}\nand its report cannot be written: cannot write {}: {source}", path.display())]
    Report {
        /// The run's fault.
        fault: Box<Fault>,
        /// The report.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
}

impl OutputError {
    /// A failure to `action` `path`.
    pub fn io(action: &'static str, path: &Path, source: std::io::Error) -> Self {
        OutputError::Io(IoError::new(action, path, source))
    }
}

/// The message of a run stopped to be resumed: one text for the command line, a sweep and the
/// API (`tumble::api::Error::Stopped`).
pub struct Stopped<'a> {
    /// The step the checkpoint holds.
    pub step: u64,
    /// The checkpoint file.
    pub checkpoint: &'a Path,
    /// The output folder.
    pub dir: &'a Path,
}

impl fmt::Display for Stopped<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "stopped at step {}; checkpoint {} written: `tumble run --resume {}` continues the run",
            self.step,
            self.checkpoint.display(),
            self.dir.display()
        )
    }
}

/// The message of a failed run: the fault, the files it left and the checkpoint to go on from.
struct Failed<'a>(&'a Fault, &'a PathBuf);

impl fmt::Display for Failed<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let Failed(e, dir) = self;
        write!(
            f,
            "the run stopped: {e}\nthe last good state is in {}",
            dir.join("last_good_state.csv").display()
        )?;
        if let Some((_, cp)) = checkpoint::list(dir).first() {
            write!(
                f,
                "\nthe last checkpoint, {}, is kept: `tumble run --resume {}` continues from it (with the same scene)",
                cp.display(),
                dir.display()
            )?;
        }
        Ok(())
    }
}

/// The checkpoint an interrupted run keeps, as the end of its message.
struct Kept<'a>(Option<&'a (PathBuf, PathBuf)>);

impl fmt::Display for Kept<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some((cp, dir)) => write!(
                f,
                "; its last checkpoint, {}, is kept: `tumble run --resume {}` continues from it once the problem is fixed",
                cp.display(),
                dir.display()
            ),
            None => Ok(()),
        }
    }
}
