//! Time integrators.

pub mod heun;
pub mod verlet;
