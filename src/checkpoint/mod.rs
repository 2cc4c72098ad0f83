//! Checkpoints: everything a stopped run needs to continue bit for bit, in one file.
//!
//! File layout (little-endian):
//!
//! | offset | bytes | field                                                  |
//! |-------:|------:|--------------------------------------------------------|
//! |      0 |     8 | magic `TUMBLECK`                                        |
//! |      8 |     4 | format version, 2 (version 1 is read too)               |
//! |     12 |     4 | reserved, 0                                             |
//! |     16 |     8 | payload length in bytes                                 |
//! |     24 |     8 | FNV-1a 64 of the payload                                |
//! |     32 |     … | payload: JSON ([`Checkpoint`])                          |
//!
//! JSON keeps the file readable and versionable; doubles are written in their shortest
//! round-trip form and parsed back exactly (serde_json's `float_roundtrip`), so kinematics
//! come back bit for bit. Observer series are stored as the bit patterns of their doubles,
//! which holds any value (a NaN sample included).
//!
//! A checkpoint is taken at a step boundary: after the move to step `step`, before that
//! step is prepared and sampled. The step counter gives the time, the strain and the box.
//! The neighbor list is not saved: contacts come from actual distances and candidate pairs
//! are kept sorted, so any valid list gives the same contacts in the same order.
//!
//! Each stateful part of the simulation (the integrator with its narrowphase's warm starts,
//! every observer) saves and restores its own state through
//! [`Persist`](tumble_systems::persist::Persist); [`capture`] and [`apply`] assemble those
//! states, the one place that knows what a checkpoint holds.
//!
//! [`decode`] checks the magic, version, length and checksum, then every field against the
//! simulation it is meant for (particle count, dimension, lengths, finite numbers, unit axes,
//! the step within the run, the scene text), before anything is applied: a corrupt or
//! truncated file is refused with a message, never half loaded.
//!
//! Version 2 adds what the driver carries across segments: the wall time spent so far
//! (`wall_seconds`), the number of segments (`run_segments`) and the deep overlaps seen
//! (`overlaps`). A version-1 file lacks them and is read with zero wall time, one segment and
//! no overlaps; the summary of a run resumed from one then counts wall time from there on.

mod files;
mod format;
mod parts;
#[cfg(test)]
mod tests;

pub use files::{file_name, list, read, step_of, write};
pub use format::{decode, encode, fnv1a64};
pub use parts::{apply, capture};

use crate::health::OverlapWatch;
use crate::io_error::IoError;
use crate::scene::Resolved;
use serde::{Deserialize, Serialize};
use tumble_systems::bodies::Kinematics;
use tumble_systems::forces::WarmStarts;
use tumble_systems::persist::RestoreError;
use tumble_systems::space::Space;
#[cfg(doc)]
use tumble_systems::system::IntegratorState;

/// Why a checkpoint cannot be written, read or used. Every refusal says what was found and,
/// where a user can act on it, what to do.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// Reading or writing the file failed.
    #[error(transparent)]
    Io(#[from] IoError),
    /// The file is not one this build can load: not a regular file, too large, a wrong
    /// magic or version, a length or checksum that does not match, an unreadable payload.
    #[error("{0}")]
    Unreadable(String),
    /// The checkpoint is sound but not of this run: another scene, dimension, particle count
    /// or set of observers, or values no run writes.
    #[error("{0}")]
    Mismatch(String),
    /// A part of the simulation refused the state saved for it.
    #[error("{part}: {source}")]
    Restore {
        /// The part (`integrator Heun`, `observer Stress`).
        part: String,
        /// Why it refused.
        #[source]
        source: RestoreError,
    },
}

/// First bytes of every checkpoint file.
pub const MAGIC: &[u8; 8] = b"TUMBLECK";
/// Format version written.
pub const VERSION: u32 = 2;
/// Oldest format version read.
pub const OLDEST_VERSION: u32 = 1;
/// Length of the fixed header.
pub const HEADER_BYTES: usize = 32;
/// Checkpoints kept in an output folder; older ones are removed after a new one is written.
pub const KEEP: usize = 2;
/// Largest checkpoint file read (a sanity bound against a hostile path, far above any run
/// this engine can hold in memory).
pub const MAX_BYTES: u64 = 64 << 30;

/// One observer's state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SavedObserver {
    /// The observer's scene name.
    pub name: String,
    /// Its [`Persist`](tumble_systems::persist::Persist) state (series of doubles, each as its
    /// IEEE-754 bit pattern).
    #[serde(rename = "series")]
    pub state: serde_json::Value,
}

/// The payload of a checkpoint file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, bound(serialize = "", deserialize = ""))]
pub struct Checkpoint<S: Space> {
    /// 2 or 3.
    pub dim: usize,
    /// Number of particles.
    pub particles: usize,
    /// The step the state belongs to (moved to, not yet sampled).
    pub step: u64,
    /// Steps of the whole run.
    pub steps: u64,
    /// The resolved scene (the text of `scene.resolved.ron`).
    pub scene: String,
    /// Time-series rows written before `step`.
    pub samples: u64,
    /// Length of `timeseries.csv` holding exactly those rows.
    pub csv_bytes: u64,
    /// Number of the trajectory segment being written (0 = `trajectory.mcap`).
    pub trajectory_segment: u32,
    /// Neighbor-list builds so far (reported in the summary).
    pub neighbor_builds: u64,
    /// The particles.
    pub kinematics: Kinematics<S>,
    /// What the integrator carries between steps, if anything (its
    /// [`IntegratorState::carried`]).
    pub integrator: Option<Kinematics<S>>,
    /// Narrowphase warm starts the next evaluation begins from (Perram-Wertheim `lambda*`
    /// per pair), if the narrowphase keeps any (the integrator's
    /// [`IntegratorState::warm_starts`]).
    pub warm_starts: Option<WarmStarts>,
    /// The observers' states, in schedule order.
    pub observers: Vec<SavedObserver>,
    /// Wall time of the run up to this checkpoint, over all its segments (s).
    #[serde(default)]
    pub wall_seconds: f64,
    /// Segments (invocations of `tumble run`) up to this checkpoint, this one included.
    #[serde(default = "one_segment")]
    pub run_segments: u32,
    /// Deep overlaps seen so far.
    #[serde(default)]
    pub overlaps: OverlapWatch,
}

fn one_segment() -> u32 {
    1
}

/// Where the run stands besides the simulation: what a checkpoint records of the driver.
#[derive(Clone, Debug, PartialEq)]
pub struct Progress {
    /// Time-series rows written.
    pub samples: u64,
    /// Bytes of `timeseries.csv` written.
    pub csv_bytes: u64,
    /// Trajectory segment being written.
    pub trajectory_segment: u32,
    /// Wall time of the run so far, over all segments (s).
    pub wall_seconds: f64,
    /// Segments so far, the current one included.
    pub run_segments: u32,
    /// Deep overlaps seen so far.
    pub overlaps: OverlapWatch,
}

impl Default for Progress {
    /// The start of a fresh run: nothing written, one segment.
    fn default() -> Self {
        Progress {
            samples: 0,
            csv_bytes: 0,
            trajectory_segment: 0,
            wall_seconds: 0.0,
            run_segments: 1,
            overlaps: OverlapWatch::default(),
        }
    }
}

/// Number of time-series rows a run writes before `step` (rows at multiples of the sampling
/// interval and at the last step), and how many of them are in the steady state.
pub fn rows_before(resolved: &Resolved, step: u64) -> (u64, u64) {
    let every = resolved.sample_steps.max(1);
    let count = |from: u64| -> u64 {
        // Multiples of `every` in [from, step).
        if step <= from {
            return 0;
        }
        let first = from.div_ceil(every);
        let last = (step - 1) / every;
        // The last step, sampled even off the grid, is never before `step <= steps`.
        if last >= first {
            last - first + 1
        } else {
            0
        }
    };
    (count(0), count(resolved.discard_steps))
}
