//! # tumble
//!
//! Athermal shear of frictionless, soft-core, aspherical particles. This crate turns scenes
//! (RON files) into schedules of the physics systems in `tumble-systems`, runs them with
//! progress and writes their results; the `tumble` binary is its command line.
//!
//! ```no_run
//! use std::path::Path;
//! let resolved = tumble::scene::load(Path::new("scenes/quickstart.ron")).unwrap();
//! let summary = match tumble::model::build(&resolved).unwrap() {
//!     tumble::model::Model::Two(sim) => tumble::run::run(&resolved, sim, &Default::default()),
//!     tumble::model::Model::Three(sim) => tumble::run::run(&resolved, sim, &Default::default()),
//! }
//! .unwrap();
//! println!("{}", summary["steady_state"]["estimates"]["S2"]["mean"]);
//! ```

pub mod checkpoint;
pub mod contacts;
pub mod health;
pub mod init;
pub mod lock;
pub mod model;
pub mod plot;
pub mod progress;
pub mod record;
pub mod run;
pub mod scene;
pub mod stability;
pub mod summary;

/// The built-in quickstart scene, run by `tumble run` without a scene file.
pub const QUICKSTART: &str = include_str!("../scenes/quickstart.ron");
