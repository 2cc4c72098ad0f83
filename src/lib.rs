//! # tumble
//!
//! Athermal shear of frictionless, soft-core, aspherical particles. This crate turns scenes
//! (RON files) into schedules of the physics systems in `tumble-systems`, runs them with
//! progress and writes their results; the `tumble` binary is its command line.
//!
//! ```no_run
//! use std::path::Path;
//! let resolved = tumble::scene::load(Path::new("scenes/quickstart.ron")).unwrap();
//! let sim = tumble::model::build(&resolved).unwrap();
//! let summary = sim.run(&resolved, &Default::default()).unwrap();
//! println!("{}", summary["steady_state"]["estimates"]["S2"]["mean"]);
//! ```

pub mod api;
pub mod assemble;
pub mod checkpoint;
pub mod contacts;
pub mod dimension;
pub mod figure;
pub mod fit;
pub mod health;
pub mod init;
pub mod io_error;
pub mod lock;
pub mod model;
pub mod plot;
pub mod plot_sweep;
pub mod progress;
pub mod record;
pub mod registry;
pub mod run;
pub mod scene;
pub mod simulation;
pub mod stability;
pub mod stationarity;
pub mod summary;
pub mod sweep;

/// Exit statuses of the `tumble` commands.
pub mod exit {
    /// Everything asked for was done.
    pub const OK: u8 = 0;
    /// A scene (or a sweep's point) could not be accepted.
    pub const BAD_SCENE: u8 = 2;
    /// A run failed part way (its last good state was kept); for a sweep: some points failed.
    pub const RUN_FAILED: u8 = 3;
    /// An output folder or file could not be used.
    pub const OUTPUT: u8 = 4;
    /// Stopped by a signal with checkpoints written: the same command (or `--resume`)
    /// continues.
    pub const STOPPED: u8 = 5;
    /// A `--resume` found nothing it could continue from.
    pub const CANNOT_RESUME: u8 = 6;
    /// Another run is writing to the output folder (it holds the folder's lock).
    pub const IN_USE: u8 = 7;
    /// A command line that could not be understood (sysexits `EX_USAGE`).
    pub const USAGE: u8 = 64;
}

/// The built-in quickstart scene, run by `tumble run` without a scene file.
pub const QUICKSTART: &str = include_str!("../scenes/quickstart.ron");
