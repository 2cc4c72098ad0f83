//! The hot working copy of the particle state: contiguous arrays indexed by [`ParticleIndex`].
//!
//! The `hecs` world is the state of record. The arrays are gathered from it when a simulation
//! is assembled, systems advance them step by step over plain slices, and the run brings the
//! world up to date ([`Bodies::scatter`]) at every sample and at the end; code that edits the
//! world between steps gathers it back with [`Bodies::gather`].

use crate::components::{
    AngularVelocity, Force, Orientation, ParticleIndex, Position, Species, Torque, Velocity,
};
use crate::space::Space;
use hecs::World;

/// The dynamic state of every particle: what an integrator advances.
#[derive(Clone, Debug, Default, PartialEq)]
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

    /// Copies the dynamic state (position, orientation, velocities) from the world.
    pub fn gather(&mut self, world: &World) {
        for (idx, pos, orient, vel, omega) in world
            .query::<(
                &ParticleIndex,
                &Position<S>,
                &Orientation<S>,
                &Velocity<S>,
                &AngularVelocity<S>,
            )>()
            .iter()
        {
            let k = idx.0 as usize;
            self.kin.pos[k] = pos.0;
            self.kin.orient[k] = orient.0;
            self.kin.vel[k] = vel.0;
            self.kin.omega[k] = omega.0;
        }
    }

    /// Writes the dynamic state, and the given forces and torques, back into the world.
    pub fn scatter(&self, world: &mut World, force: &[S::Vector], torque: &[S::Angular]) {
        for (idx, pos, orient, vel, omega, f, t) in world.query_mut::<(
            &ParticleIndex,
            &mut Position<S>,
            &mut Orientation<S>,
            &mut Velocity<S>,
            &mut AngularVelocity<S>,
            &mut Force<S>,
            &mut Torque<S>,
        )>() {
            let k = idx.0 as usize;
            pos.0 = self.kin.pos[k];
            orient.0 = self.kin.orient[k];
            vel.0 = self.kin.vel[k];
            omega.0 = self.kin.omega[k];
            if let Some(fk) = force.get(k) {
                f.0 = *fk;
            }
            if let Some(tk) = torque.get(k) {
                t.0 = *tk;
            }
        }
    }
}
