//! ECS components: what a particle entity carries in the `hecs` world. Index, species, shape,
//! mass and inertia describe the particle for as long as the simulation exists; position,
//! orientation and velocities give the initial configuration, which assembly gathers into
//! the arrays of [`crate::bodies`] (the state of record of the dynamics) and then takes out.

use crate::space::Space;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Dense index of a particle: its slot in every per-particle array of the engine.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ParticleIndex(pub u32);

/// Size class of a bidisperse mixture.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Species {
    /// The small particles (unit length scale).
    Small,
    /// The big particles (1.4 times larger in every length).
    Big,
}

/// Center-of-mass position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Position<S: Space>(pub S::Vector);

/// Orientation of the body axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orientation<S: Space>(pub S::Orientation);

/// Center-of-mass velocity (in overdamped dynamics: the velocity of the last step).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Velocity<S: Space>(pub S::Vector);

/// Angular velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AngularVelocity<S: Space>(pub S::Angular);

/// A spherocylinder (2D): a rectangle of length `spine_length` capped by half disks of
/// diameter `diameter`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Spherocylinder {
    /// Diameter `D` of the caps (the width).
    pub diameter: f64,
    /// Length `L = alpha D` of the spine.
    pub spine_length: f64,
}

/// A prolate ellipsoid of revolution (3D), symmetry axis along body x.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ellipsoid {
    /// Semi-axes along body x (major), y and z.
    pub semi_axes: DVec3,
}

/// Mass of an inertial body (proportional to its area or volume; the small species has mass 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mass(pub f64);

/// Rigid-body inertia of an inertial body, in its body frame (see
/// [`Space::Inertia`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyInertia<S: Space>(pub S::Inertia);
