//! Time integrators.

pub mod heun;
