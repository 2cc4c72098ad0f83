//! What a running simulation is watched for: faults, which stop it, and warnings, which it
//! reports in its summary and goes on.
//!
//! Faults are numerical failures, each stopped with what points to its cause:
//! - a step that moved a particle by more than [`MAX_STEP_FRACTION`] of its size beyond the
//!   host flow: the step does not resolve the motion. The message gives the evidence (that
//!   move, the moves of the steps before it and, when they grew step after step, the growth
//!   factor, which is the signature of an integrator beyond its stability limit: Heun
//!   multiplies a mode of rate `lambda` by `1 - lambda dt + (lambda dt)^2/2` per step, more
//!   than 1 only for `lambda dt > 2`) and a time step derived from it;
//! - NaN or infinite numbers, and spines crossing exactly (their contact has no normal): the
//!   message says, from the same move history, whether the time step is to blame and what to
//!   change otherwise;
//! - a pure-shear box deformed past what its particles need.
//!
//! A contact overlapping by more than half its contact distance (`1 - xi > 0.5`) after the
//! start has relaxed is not a fault: a dense packing sheared fast overlaps that deeply, and a
//! smaller time step does not change it. The deepest such overlap, its step and pair, and
//! the number of samples that had one are kept ([`OverlapWatch`], saved in checkpoints) and
//! reported as a warning.

use crate::dimension::Dimension;
use crate::model::Simulation;
use crate::scene::Resolved;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use tumble_systems::error::SimError;
use tumble_systems::space::Space;

/// Largest non-affine move in one step, as a fraction of the particle's size, before the run
/// is stopped: a step that resolves the dynamics moves particles by a few percent of their size.
pub const MAX_STEP_FRACTION: f64 = 0.25;
/// Move per step, as a fraction of a particle's size, that a suggested time step aims at.
pub const SAFE_STEP_FRACTION: f64 = 0.05;
/// Overlap `1 - xi` beyond which a contact is reported (the contact distance halved).
pub const DEEP_OVERLAP: f64 = 0.5;
/// Simulated time given to the initial configuration to relax its overlaps before they are
/// watched.
pub const RELAX_TIME: f64 = 50.0;
/// Steps of move history kept for the evidence of a fault.
const HISTORY: usize = 6;

/// The deepest overlap seen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeepOverlap {
    /// `1 - xi`.
    pub overlap: f64,
    /// The step.
    pub step: u64,
    /// The pair.
    pub pair: (u32, u32),
}

/// Deep overlaps after the start has relaxed: the deepest one and how many samples had one.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OverlapWatch {
    /// The deepest overlap beyond [`DEEP_OVERLAP`] (checked at every step).
    pub deepest: Option<DeepOverlap>,
    /// Samples (time-series rows) with a contact beyond [`DEEP_OVERLAP`].
    pub samples_beyond: u64,
    /// Samples checked (those after the relaxation).
    pub samples_checked: u64,
    /// The first and last sampled step with a contact beyond [`DEEP_OVERLAP`].
    #[serde(default)]
    pub steps_beyond: Option<(u64, u64)>,
}

mod moves;
mod report;

use moves::{Move, Scheme};

/// The watch kept over a running simulation.
pub struct Health {
    size: Vec<f64>,
    relax_steps: u64,
    needed_width: f64,
    dt: f64,
    scheme: Scheme,
    /// The time step a packing is expected to tolerate ([`crate::stability`]), if known.
    advised_dt: Option<f64>,
    moves: VecDeque<Move>,
    /// Deep overlaps so far.
    pub overlaps: OverlapWatch,
}

/// Size of each particle: the diameter of the disk (sphere) of the same area (volume).
fn sizes<S: Dimension>(sim: &Simulation<S>) -> Vec<f64> {
    sim.state
        .bodies
        .measure
        .iter()
        .map(|m| S::equal_measure_diameter(*m))
        .collect()
}

impl Health {
    /// The size of each particle that moves are measured by (for
    /// [`Integrator::measure_moves`](tumble_systems::system::Integrator::measure_moves)).
    pub fn sizes(&self) -> &[f64] {
        &self.size
    }

    /// The watch for `sim`, built from `resolved`.
    pub fn new<S: Dimension>(resolved: &Resolved, sim: &Simulation<S>) -> Self {
        let dt = sim.state.clock.dt;
        let max_reach = sim.state.bodies.reach.iter().cloned().fold(0.0, f64::max);
        let verlet = resolved
            .scene
            .dynamics
            .iter()
            .flatten()
            .any(|s| s.params().info().dynamics == Some(crate::registry::Dynamics::Inertial));
        Health {
            size: sizes(sim),
            relax_steps: (RELAX_TIME / dt).ceil().min(u64::MAX as f64) as u64,
            needed_width: 2.0 * (2.0 * max_reach + sim.state.neighbors.skin),
            dt,
            scheme: if verlet { Scheme::Verlet } else { Scheme::Heun },
            advised_dt: crate::stability::bound(&resolved.scene).map(|b| b.advised()),
            moves: VecDeque::with_capacity(HISTORY),
            overlaps: OverlapWatch::default(),
        }
    }

    /// Checks a prepared state (contacts of this step evaluated): the box's deformation, and
    /// deep overlaps once the start has relaxed; `sampled` says whether this step is a sample.
    pub fn watch<S: Space>(&mut self, sim: &Simulation<S>, sampled: bool) -> Result<(), SimError> {
        let st = &sim.state;
        let step = st.clock.step;
        let width = st.geometry().min_width();
        if width <= self.needed_width {
            return Err(SimError::Unstable {
                step,
                message: format!(
                    "the box is deformed past its limit at step {step} (strain {:.4}): its narrowest side {width:.3} is below the {:.3} the particles and the skin need; shorten the pure-shear run or start from a less elongated box",
                    st.strain(),
                    self.needed_width
                ),
            });
        }
        if step < self.relax_steps {
            return Ok(());
        }
        // Found at every evaluation, also when the contact list is not kept (steps not sampled).
        let Some(c) = st.totals.deepest else {
            if sampled {
                self.overlaps.samples_checked += 1;
            }
            return Ok(());
        };
        let overlap = c.overlap;
        if sampled {
            self.overlaps.samples_checked += 1;
            if overlap > DEEP_OVERLAP {
                self.overlaps.samples_beyond += 1;
                let first = self.overlaps.steps_beyond.map_or(step, |(a, _)| a);
                self.overlaps.steps_beyond = Some((first, step));
            }
        }
        if overlap > DEEP_OVERLAP
            && self
                .overlaps
                .deepest
                .as_ref()
                .is_none_or(|d| overlap > d.overlap)
        {
            self.overlaps.deepest = Some(DeepOverlap {
                overlap,
                step,
                pair: (c.i, c.j),
            });
        }
        Ok(())
    }
}

/// A fault and what to change, as a run reports it.
#[derive(Clone, Debug, PartialEq)]
pub struct Fault {
    /// The error.
    pub error: SimError,
    /// What to change, when the error does not say it itself.
    pub advice: Option<String>,
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.error)?;
        if let Some(a) = &self.advice {
            write!(f, "; {a}")?;
        }
        Ok(())
    }
}
