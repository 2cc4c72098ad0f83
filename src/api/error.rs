//! The errors of the public API: what the command line prints, as values.

use crate::run::RunError;
use crate::scene::SceneErrors;
use std::fmt;
use std::path::PathBuf;

/// Why an API call did not do what it was asked.
#[derive(Clone, Debug, PartialEq)]
pub enum Error {
    /// The scene cannot be accepted: every problem with its file, line and column, field and
    /// what would be accepted, as `tumble check` prints them.
    Scene(SceneErrors),
    /// A value handed to a simulation was refused (a wrong length, a number that is not
    /// finite, a position outside the box, an axis that is not a unit vector); nothing was
    /// changed.
    State(String),
    /// The simulation failed (NaN, crossing spines, a step that moved particles too far): the
    /// message is the one a run prints, with what to change. The simulation holds the state
    /// before the failing step.
    Fault {
        /// The step the failure was found at.
        step: u64,
        /// What happened and what to change.
        message: String,
    },
    /// A run failed the same way; its folder holds `error.txt` and `last_good_state.csv`.
    RunFailed {
        /// What happened and what to change, with the files it left.
        message: String,
        /// The run's output folder.
        dir: PathBuf,
    },
    /// An output folder or file cannot be used.
    Output(String),
    /// Another run holds the output folder.
    InUse(String),
    /// A run was stopped (its stop flag was set) and wrote a checkpoint to continue from.
    Stopped {
        /// The output folder.
        dir: PathBuf,
        /// The step the checkpoint holds.
        step: u64,
        /// The checkpoint file.
        checkpoint: PathBuf,
    },
    /// A stopped run could not be continued.
    Resume(String),
    /// A trajectory could not be read (not MCAP, unreadable, a malformed frame).
    Trajectory(String),
    /// A call that does not fit the simulation's state (a run of a simulation already
    /// stepped), with what to do instead.
    Usage(String),
}

impl Error {
    /// The exit status the `tumble` command gives for the same problem ([`crate::exit`]).
    pub fn exit_status(&self) -> u8 {
        use crate::exit;
        match self {
            Error::Scene(_) | Error::State(_) | Error::Trajectory(_) => exit::BAD_SCENE,
            Error::Fault { .. } | Error::RunFailed { .. } => exit::RUN_FAILED,
            Error::Output(_) => exit::OUTPUT,
            Error::InUse(_) => exit::IN_USE,
            Error::Stopped { .. } => exit::STOPPED,
            Error::Resume(_) => exit::CANNOT_RESUME,
            Error::Usage(_) => exit::USAGE,
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            // Already one `error: ...` line per problem, as `tumble check` prints it.
            Error::Scene(e) => write!(f, "{e}"),
            Error::Fault { message, .. } | Error::RunFailed { message, .. } => {
                write!(f, "error: {message}")
            }
            Error::Stopped {
                dir,
                step,
                checkpoint,
            } => write!(
                f,
                "{}",
                crate::run::Stopped {
                    step: *step,
                    checkpoint,
                    dir
                }
            ),
            Error::State(m)
            | Error::Output(m)
            | Error::InUse(m)
            | Error::Resume(m)
            | Error::Trajectory(m)
            | Error::Usage(m) => write!(f, "error: {m}"),
        }
    }
}

impl std::error::Error for Error {}

impl From<SceneErrors> for Error {
    fn from(e: SceneErrors) -> Self {
        Error::Scene(e)
    }
}

impl From<RunError> for Error {
    fn from(e: RunError) -> Self {
        match e {
            RunError::Output(e) => Error::Output(e.to_string()),
            RunError::InUse(m) => Error::InUse(m),
            RunError::Resume(m) => Error::Resume(m),
            ref failed @ RunError::Simulation(_, ref dir) => Error::RunFailed {
                message: failed.to_string(),
                dir: dir.clone(),
            },
            RunError::Stopped {
                dir,
                step,
                checkpoint,
            } => Error::Stopped {
                dir,
                step,
                checkpoint,
            },
        }
    }
}
