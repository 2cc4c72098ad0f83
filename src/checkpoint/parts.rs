//! The one place that assembles a checkpoint from the simulation's parts and hands each part
//! its state back: the particles' kinematics and clock, the integrator's
//! [`Persist`](tumble_systems::persist::Persist) state (its narrowphase's warm starts within it) and every observer's.

use super::{Checkpoint, CheckpointError, Progress, SavedObserver};
use crate::model::Simulation;
use crate::scene::Resolved;
use tumble_systems::bodies::Kinematics;
use tumble_systems::space::{Angular, Space, Vector};
use tumble_systems::system::IntegratorState;

/// The checkpoint of a simulation at its current step.
pub fn capture<S: Space>(
    resolved: &Resolved,
    scene_text: &str,
    sim: &Simulation<S>,
    progress: Progress,
) -> Checkpoint<S> {
    let IntegratorState {
        carried,
        warm_starts,
    } = sim.integrator.save();
    Checkpoint {
        dim: S::DIM,
        particles: sim.state.len(),
        step: sim.state.clock.step,
        steps: resolved.steps,
        scene: scene_text.to_string(),
        samples: progress.samples,
        csv_bytes: progress.csv_bytes,
        trajectory_segment: progress.trajectory_segment,
        wall_seconds: progress.wall_seconds,
        run_segments: progress.run_segments,
        overlaps: progress.overlaps,
        neighbor_builds: sim.state.neighbors.builds,
        kinematics: sim.state.bodies.kin.clone(),
        integrator: carried,
        warm_starts,
        observers: sim
            .observers
            .iter()
            .map(|o| SavedObserver {
                name: o.name().to_string(),
                state: o.save_value(),
            })
            .collect(),
    }
}

/// Applies a decoded checkpoint to a freshly built simulation. An error leaves `sim`
/// unusable; callers build a new one to try another checkpoint.
pub fn apply<S: Space>(cp: Checkpoint<S>, sim: &mut Simulation<S>) -> Result<(), CheckpointError> {
    for (saved, o) in cp.observers.into_iter().zip(sim.observers.iter_mut()) {
        o.restore_value(saved.state)
            .map_err(|source| CheckpointError::Restore {
                part: format!("observer {}", o.name()),
                source,
            })?;
    }
    let integrator = IntegratorState {
        carried: cp.integrator,
        warm_starts: cp.warm_starts,
    };
    sim.integrator
        .restore(integrator)
        .map_err(|source| CheckpointError::Restore {
            part: format!("integrator {}", sim.integrator.name()),
            source,
        })?;
    sim.state.bodies.kin = cp.kinematics;
    sim.state.clock.step = cp.step;
    sim.state.neighbors.invalidate();
    sim.state.neighbors.builds = cp.neighbor_builds;
    Ok(())
}

/// Checks saved kinematics (`what`) against a scene of `n` particles: every array `n` long,
/// every number finite, every orientation a unit rotation.
pub(super) fn check_kinematics<S: Space>(
    k: &Kinematics<S>,
    what: &str,
    n: usize,
) -> Result<(), CheckpointError> {
    let lens = [k.pos.len(), k.orient.len(), k.vel.len(), k.omega.len()];
    if lens.iter().any(|l| *l != n) {
        return Err(CheckpointError::Mismatch(format!(
            "{what}: positions, orientations, velocities and angular velocities number {lens:?}, the scene has {n} particles"
        )));
    }
    for p in 0..n {
        if !k.pos[p].is_finite()
            || !k.vel[p].is_finite()
            || !Angular::is_finite(k.omega[p])
            || !S::orientation_is_finite(&k.orient[p])
        {
            return Err(CheckpointError::Mismatch(format!(
                "{what}: particle {p} has a number that is not finite"
            )));
        }
        let axis = S::axis(&k.orient[p]).length_squared();
        if (axis - 1.0).abs() > 1e-6 {
            return Err(CheckpointError::Mismatch(format!(
                "{what}: particle {p} has an orientation that is not a unit rotation (|axis|^2 = {axis})"
            )));
        }
    }
    Ok(())
}
