//! # tumble-systems
//!
//! The physics of `tumble`: components, the [`System`](system::System) abstraction, and every
//! system that makes up a model (broadphase, narrowphase, force laws, mobilities, integrators,
//! observers). This crate knows nothing of files, scenes or terminals; the `tumble` crate builds
//! schedules from scenes and drives them.
//!
//! Dimension enters through the [`Space`](space::Space) trait: a system written against it runs
//! in 2D and 3D alike, and a model is the set of systems a scene registers.

pub mod bodies;
pub mod broadphase;
pub mod components;
pub mod contact;
pub mod damping;
pub mod drag;
pub mod error;
pub mod forces;
pub mod integrate;
pub mod lanes;
pub mod narrowphase;
pub mod observe;
pub mod par;
mod particle_lanes;
pub mod persist;
pub mod relax;
pub mod shapes;
pub mod sim_box;
pub mod space;
pub mod system;

pub use error::SimError;
