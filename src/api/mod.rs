//! The public API: scenes built and checked in code, simulations stepped and read between
//! steps, runs with progress, and trajectories read frame by frame.
//!
//! It is a thin layer over the engine's modules ([`crate::scene`], [`crate::model`],
//! [`crate::run`], [`crate::record`]) with signatures that do not depend on them: a
//! [`Simulation`] chooses its dimension once, when it is built, and everything else is the
//! same in 2D and 3D (state as flat arrays of numbers, particle-major).
//!
//! ```no_run
//! use tumble::api::{Field, FieldValue, Scene, Simulation};
//!
//! let scene = Scene::load("scenes/quickstart.ron")?
//!     .replace(Field::Phi, FieldValue::Real(0.80))?
//!     .replace(Field::Seed, FieldValue::Integer(2))?;
//! scene.check()?; // the errors `tumble check` prints, as values
//! let mut sim = Simulation::new(&scene, 1)?;
//! sim.step(1000)?;
//! println!("strain {} S2 {}", sim.strain(), sim.observables().get("S2").unwrap_or(f64::NAN));
//! let first = &sim.positions()[..sim.dimension()]; // particle 0's centre
//! println!("{first:?}");
//! # Ok::<(), tumble::api::Error>(())
//! ```
//!
//! Errors are [`Error`] values carrying what the command line prints; nothing here panics on
//! bad input.

mod engine;
mod error;
mod scene;
mod simulation;
mod trajectory;

pub use crate::run::RunProgress as Progress;
pub use crate::scene::{SceneError, SceneErrors};
pub use crate::sweep::spec::{BoxKind, Field, Value as FieldValue};
pub use error::Error;
pub use scene::Checked;
pub use scene::{Scene, SceneBuilder};
pub use simulation::{
    resume, Contacts, Estimate, Observables, ProgressFn, RunOptions, Simulation, Timeseries,
};
pub use trajectory::{Frame, Trajectory, TrajectoryFrames};
