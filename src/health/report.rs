//! What a run says about its health beyond the fault itself: what to change after a fault
//! that does not name its own remedy, and the deep-overlap warning of its summary.

use super::{DeepOverlap, Health, DEEP_OVERLAP, RELAX_TIME, SAFE_STEP_FRACTION};
use crate::scene::{Particles, Resolved};
use serde_json::{json, Value};
use tumble_systems::error::SimError;

/// Strain below which a crossing is blamed on the initial configuration rather than the
/// flow: the flow has moved neighbours by less than 1% of their distance.
const START_STRAIN: f64 = 0.01;

impl Health {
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
