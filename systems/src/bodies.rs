//! The hot working copy of the particle state: contiguous arrays indexed by
//! [`ParticleIndex`](crate::components::ParticleIndex).
//!
//! The arrays are the state of record of the dynamics: they are gathered once from the `hecs`
//! world, which describes the initial configuration, when a simulation is assembled
//! ([`Bodies::from_world`]); the dynamic components are then taken out of the world, which
//! keeps what each particle is (index, species, shape, mass, inertia), and systems advance
//! the arrays over plain slices.

use crate::components::{AngularVelocity, Orientation, Position, Species, Velocity};
use crate::space::Space;
use hecs::World;
use serde::{Deserialize, Serialize};

/// The dynamic state of every particle: what an integrator advances.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, bound(serialize = "", deserialize = ""))]
pub struct Kinematics<S: Space> {
    /// Center positions, wrapped into the box.
    pub pos: Vec<S::Vector>,
    /// Orientations.
    pub orient: Vec<S::Orientation>,
    /// Velocities.
    pub vel: Vec<S::Vector>,
    /// Angular velocities.
    pub omega: Vec<S::Angular>,
}

/// Mutable views of the arrays of (part of) a [`Kinematics`].
pub struct KinematicsMut<'a, S: Space> {
    /// Center positions.
    pub pos: &'a mut [S::Vector],
    /// Orientations.
    pub orient: &'a mut [S::Orientation],
    /// Velocities.
    pub vel: &'a mut [S::Vector],
    /// Angular velocities.
    pub omega: &'a mut [S::Angular],
}

impl<S: Space> Kinematics<S> {
    /// The four arrays of some particles as one view.
    pub fn slices<'a>(
        pos: &'a mut [S::Vector],
        orient: &'a mut [S::Orientation],
        vel: &'a mut [S::Vector],
        omega: &'a mut [S::Angular],
    ) -> KinematicsMut<'a, S> {
        KinematicsMut {
            pos,
            orient,
            vel,
            omega,
        }
    }
}

/// Per-particle arrays, all of the same length: the dynamic state and the static properties.
#[derive(Clone, Debug, Default)]
pub struct Bodies<S: Space> {
    /// Positions, orientations, velocities.
    pub kin: Kinematics<S>,
    /// Species.
    pub species: Vec<Species>,
    /// Bounding radius: no part of the particle is farther than this from its center.
    pub reach: Vec<f64>,
    /// Area (2D) or volume (3D).
    pub measure: Vec<f64>,
    /// Each particle as the points within a radius of a segment (spherocylinders), if every
    /// particle is one; empty otherwise. The neighbor list then keeps the pairs whose spines
    /// are near, not only those whose bounding circles are.
    pub spines: Vec<Spine>,
}

/// A particle made of the points within `radius` of a segment of half length `half_length`
/// through its center, along its axis ([`Space::axis`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Spine {
    /// Distance of the surface from the segment (half the cap diameter).
    pub radius: f64,
    /// Half the segment's length.
    pub half_length: f64,
}

impl<S: Space> Bodies<S> {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.kin.pos.len()
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.kin.pos.is_empty()
    }
}

/// Takes the dynamic components (position, orientation, velocity, angular velocity) out of
/// every entity of `world`, once [`Bodies::from_world`] has gathered them: from then on the
/// arrays are their only copy, and the world holds what each particle is.
pub fn take_dynamics<S: Space>(world: &mut World) {
    let entities: Vec<hecs::Entity> = world.iter().map(|e| e.entity()).collect();
    for e in entities {
        // An entity that lacks one of them (none the engine spawns) is left as it is.
        let _missing =
            world.remove::<(Position<S>, Orientation<S>, Velocity<S>, AngularVelocity<S>)>(e);
    }
}
