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
use crate::scene::{Particles, Resolved};
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use std::collections::VecDeque;
use tumble_systems::bodies::Kinematics;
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
/// Strain below which a crossing is blamed on the initial configuration rather than the
/// flow: the flow has moved neighbours by less than 1% of their distance.
const START_STRAIN: f64 = 0.01;
/// Steps of move history kept for the evidence of a fault.
const HISTORY: usize = 6;
/// Growth per step, sustained over [`GROWTH_STEPS`] steps, taken as an instability.
const GROWTH: f64 = 1.2;
/// Consecutive growing steps needed before growth counts as evidence.
const GROWTH_STEPS: usize = 3;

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

/// How the integrator amplifies an unstable mode, to read its stiffness off the growth.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Scheme {
    Heun,
    Verlet,
}

impl Scheme {
    /// `rate * dt` of a mode that grows by `g > 1` per step.
    fn stiffness_from_growth(self, g: f64) -> f64 {
        match self {
            // 1 - x + x^2/2 = g.
            Scheme::Heun => 1.0 + (2.0 * g - 1.0).max(0.0).sqrt(),
            // |mu| = g for x > 2, with mu + 1/mu = 2 - x^2: x = sqrt(g) + 1/sqrt(g).
            Scheme::Verlet => g.sqrt() + 1.0 / g.sqrt(),
        }
    }
}

/// One step's largest move beyond the host flow.
#[derive(Clone, Copy, Debug)]
struct Move {
    step: u64,
    /// As a fraction of the particle's size.
    fraction: f64,
}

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

    /// Checks the step just taken (`before` is the state before it): a move beyond the host
    /// flow the step cannot resolve stops the run, with the evidence and a time step that does.
    pub fn check_move<S: Space>(
        &mut self,
        before: &Kinematics<S>,
        sim: &Simulation<S>,
    ) -> Result<(), SimError> {
        let st = &sim.state;
        let step = st.clock.step - 1;
        let from = st.strain_at(step);
        let geom = st.geometry();
        let (frac, k) = S::largest_move(&geom, &st.bodies.kin.pos, &before.pos, from, &self.size);
        if frac > MAX_STEP_FRACTION || frac.is_nan() {
            let evidence = self.evidence(frac, step);
            let message = format!(
                "particle {k} moved {:.3} beyond the host flow ({:.0}% of its size) in step {step}{}: the time step dt = {} is too large for the forces present, the step does not resolve the motion{}; dt = {:.3e} keeps every move below {:.0}% of a particle's size",
                frac * self.size[k],
                100.0 * frac,
                evidence.text,
                self.dt,
                evidence.growth_text,
                evidence.dt,
                100.0 * SAFE_STEP_FRACTION
            );
            return Err(SimError::Unstable { step, message });
        }
        if self.moves.len() == HISTORY {
            self.moves.pop_front();
        }
        self.moves.push_back(Move {
            step,
            fraction: frac,
        });
        Ok(())
    }

    /// The moves before a failing step (of size `frac`), their growth, and the time step
    /// that evidence points to.
    fn evidence(&self, frac: f64, step: u64) -> Evidence {
        let recent: Vec<Move> = self.moves.iter().rev().take(4).rev().copied().collect();
        let mut text = String::new();
        if !recent.is_empty() {
            let list: Vec<String> = recent
                .iter()
                .map(|m| format!("{:.2}%", 100.0 * m.fraction))
                .collect();
            text = format!(
                ", after largest moves of {} of a size in the steps before",
                list.join(", ")
            );
        }
        let mut dt = if frac.is_finite() && frac > 0.0 {
            self.dt * SAFE_STEP_FRACTION / frac
        } else {
            self.dt * 0.1
        };
        let mut growth_text = String::new();
        if let Some(g) = self.growth(frac, step) {
            let x = self.scheme.stiffness_from_growth(g);
            let (name, rate) = match self.scheme {
                Scheme::Heun => ("Heun", "lambda"),
                Scheme::Verlet => ("velocity Verlet", "omega"),
            };
            growth_text = format!(
                " (the moves grew {g:.2} times per step: the signature of an integration beyond its stability limit, {rate} dt = {x:.2} > 2 for {name})"
            );
            dt = dt.min(self.dt / x);
        }
        if let Some(advised) = self.advised_dt {
            if self.dt > advised {
                dt = dt.min(advised);
            }
        }
        Evidence {
            text,
            growth_text,
            dt,
        }
    }

    /// The growth factor per step of the moves ending with `frac` at `step`, if they grew in
    /// each of the last [`GROWTH_STEPS`] consecutive steps by at least [`GROWTH`].
    fn growth(&self, frac: f64, step: u64) -> Option<f64> {
        if !frac.is_finite() || self.moves.len() < GROWTH_STEPS {
            return None;
        }
        let last: Vec<Move> = self
            .moves
            .iter()
            .rev()
            .take(GROWTH_STEPS)
            .rev()
            .copied()
            .collect();
        let consecutive = last
            .iter()
            .enumerate()
            .all(|(k, m)| m.step + (GROWTH_STEPS - k) as u64 == step);
        let mut series: Vec<f64> = last.iter().map(|m| m.fraction).collect();
        series.push(frac);
        let grows = series
            .windows(2)
            .all(|w| w[0] > 0.0 && w[1] > GROWTH * w[0]);
        (consecutive && grows).then(|| (frac / series[0]).powf(1.0 / GROWTH_STEPS as f64))
    }

    /// The largest move of the last step taken, as a fraction of a particle's size.
    fn last_move(&self) -> Option<f64> {
        self.moves.back().map(|m| m.fraction)
    }

    /// What to change after a fault that does not name its own remedy (crossing spines, NaN);
    /// `strain` is the strain reached, `in_step` whether the fault arose while taking a step
    /// (rather than in the configuration the step started from).
    pub fn advice(
        &self,
        error: &SimError,
        resolved: &Resolved,
        strain: f64,
        in_step: bool,
    ) -> Option<String> {
        match error {
            SimError::SpinesCrossed { step, .. } if *step == 0 && !in_step => {
                Some(match resolved.scene.particles {
                    Particles::Explicit { .. } => "the scene places them so: move or turn one of them so that their spines do not intersect".into(),
                    Particles::Bidisperse { .. } => "the initial configuration has them so: try another seed or a lower phi".into(),
                })
            }
            SimError::SpinesCrossed { .. } => Some(self.crossing_advice(resolved, strain)),
            SimError::NonFinite { .. } => Some(match self.last_move() {
                Some(f) if f > SAFE_STEP_FRACTION => format!(
                    "the last step moved a particle by {:.0}% of its size: the time step is too large; try dt = {:.3e}",
                    100.0 * f,
                    self.dt * SAFE_STEP_FRACTION / f
                ),
                Some(f) => format!(
                    "the moves of the last steps stayed below {}% of a particle's size, so the time step is not the cause; check the scene's parameters (k_e, k_d, sizes) for values that overflow",
                    crate::stability::num(100.0 * f.max(0.0))
                ),
                None => "it happened in the first step: check the initial configuration and the scene's parameters".into(),
            }),
            _ => None,
        }
    }

    fn crossing_advice(&self, resolved: &Resolved, strain: f64) -> String {
        let scene = &resolved.scene;
        let (alpha, phi) = match &scene.particles {
            Particles::Bidisperse { shape, phi, .. } => (shape.alpha(), Some(*phi)),
            Particles::Explicit { shape, .. } => (shape.alpha(), None),
        };
        if let Some(f) = self.last_move().filter(|f| *f > SAFE_STEP_FRACTION) {
            return format!(
                "the last step moved a particle by {:.0}% of its size, enough to carry one rod through another: try dt = {:.3e}",
                100.0 * f,
                self.dt * SAFE_STEP_FRACTION / f
            );
        }
        let Some(f) = self.last_move() else {
            return format!(
                "it happened in the first step, before any move could show whether the time step is the cause: try dt = {:.3e}; if that fails too, the initial configuration overlaps so deeply that the others pushed these two through each other: start from a packing without deep overlaps, lower phi or alpha, or try another seed",
                0.1 * self.dt
            );
        };
        let moves = format!(
            "the moves of the steps before stayed below {}% of a particle's size",
            crate::stability::num(100.0 * f)
        );
        let packing = phi.map(|p| format!(" at phi = {p}")).unwrap_or_default();
        if strain.abs() < START_STRAIN {
            format!(
                "{moves}, so a smaller time step would not keep them apart: the overlaps of the initial configuration (alpha = {alpha}{packing}) are so deep that the others pushed these two through each other as they relaxed; start from a packing without deep overlaps, lower phi or alpha, or try another seed"
            )
        } else {
            format!(
                "{moves}, so a smaller time step would not keep them apart: the flow pushed them through each other (at strain {strain:.3}; the soft contact's force is bounded, k_e/d at full overlap, so a flow too fast for the packing carries one rod across another); lower the strain rate (now {}) or phi",
                scene.sim_box.strain_rate()
            )
        }
    }

    /// The warnings of the run so far, as summary entries; `run_steps` is the run's length.
    pub fn warnings(&self, run_steps: u64) -> Vec<Value> {
        let w = &self.overlaps;
        let Some(d) = &w.deepest else {
            return Vec::new();
        };
        vec![json!({
            "kind": "deep_overlap",
            "message": self.overlap_message(d, run_steps),
            "threshold": DEEP_OVERLAP,
            "deepest": d.overlap,
            "step": d.step,
            "pair": [d.pair.0, d.pair.1],
            "samples_beyond": w.samples_beyond,
            "samples_checked": w.samples_checked,
            "sampled_steps_beyond": w.steps_beyond.map(|(a, b)| [a, b]),
            "from_step": self.relax_steps,
        })]
    }

    fn overlap_message(&self, d: &DeepOverlap, run_steps: u64) -> String {
        let w = &self.overlaps;
        let when = match w.steps_beyond {
            Some((a, b)) if a == b => format!(" (at step {a})"),
            Some((a, b)) => format!(" (from step {a} to step {b})"),
            None => String::new(),
        };
        // Overlaps gone within the first tenth of the watched run are what the start left.
        let watched = run_steps.saturating_sub(self.relax_steps);
        let left_over = match w.steps_beyond {
            Some((_, b)) => b <= self.relax_steps + watched / 10,
            None => d.step <= self.relax_steps + watched / 10,
        };
        let cause = if left_over {
            "they are left over from the initial configuration, whose deepest overlaps outlived its relaxation and then went away; a start without deep overlaps avoids them"
        } else {
            "a dense packing sheared fast overlaps this deeply, which is the physics of these soft particles; lower the strain rate or phi to come closer to the hard-particle limit"
        };
        format!(
            "contacts overlapped by more than {DEEP_OVERLAP} of their contact distance (1 - xi) in {} of {} samples after the first {RELAX_TIME} time units{when}; the deepest, {:.3}, between particles {} and {} at step {}. This is not a numerical fault (a smaller dt does not change it): {cause}",
            w.samples_beyond, w.samples_checked, d.overlap, d.pair.0, d.pair.1, d.step
        )
    }
}

/// What the moves before a failing step say.
struct Evidence {
    text: String,
    growth_text: String,
    dt: f64,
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

#[cfg(test)]
mod tests {
    use super::*;

    fn health() -> Health {
        let text =
            "(particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 16, phi: 0.5), \
                    box: LeesEdwards(strain_rate: 0.01), run: (duration: Steps(50)))";
        let r = crate::scene::parse(text, std::path::Path::new("t.ron")).unwrap();
        let sim = crate::model::build_2d(&r).unwrap();
        Health::new(&r, &sim)
    }

    #[test]
    fn growth_gives_back_the_stiffness_of_the_unstable_mode() {
        for x in [2.1, 2.5, 4.0] {
            // Heun: 1 - x + x^2/2 per step.
            let g = 1.0 - x + 0.5 * x * x;
            assert!((Scheme::Heun.stiffness_from_growth(g) - x).abs() < 1e-12);
            // Velocity Verlet: the larger root of mu^2 - (2 - x^2) mu + 1.
            let b = x * x - 2.0;
            let mu = 0.5 * (b + (b * b - 4.0).sqrt());
            assert!((Scheme::Verlet.stiffness_from_growth(mu) - x).abs() < 1e-9);
        }
    }

    #[test]
    fn sustained_growth_over_consecutive_steps_is_evidence_of_instability() {
        let mut h = health();
        let g: f64 = 1.625; // lambda dt = 2.5 for Heun
        for k in 0..3u64 {
            h.moves.push_back(Move {
                step: 10 + k,
                fraction: 0.05 * g.powi(k as i32),
            });
        }
        let frac = 0.05 * g.powi(3);
        let e = h.evidence(frac, 13);
        assert!(
            e.growth_text.contains("1.62 times per step"),
            "{}",
            e.growth_text
        );
        assert!(
            e.growth_text.contains("lambda dt = 2.50 > 2"),
            "{}",
            e.growth_text
        );
        // The suggestion brings lambda dt to 1 at most, and moves below 5%.
        assert!(e.dt <= h.dt / 2.5 + 1e-15 && e.dt <= h.dt * SAFE_STEP_FRACTION / frac + 1e-15);
        // A step missing from the history: no evidence of growth.
        let e = h.evidence(frac, 14);
        assert!(e.growth_text.is_empty());
        // Nor from moves that did not grow each step.
        h.moves[1].fraction = 0.04;
        assert!(h.evidence(frac, 13).growth_text.is_empty());
    }
}
