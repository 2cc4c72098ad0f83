//! The moves a step makes beyond the host flow: a move the step cannot resolve stops the run,
//! with the evidence of the steps before it (their growth, the signature of an integrator
//! beyond its stability limit) and a time step that resolves it.

use super::{Health, HISTORY, MAX_STEP_FRACTION, SAFE_STEP_FRACTION};
use crate::model::Simulation;
use tumble_systems::bodies::Kinematics;
use tumble_systems::error::SimError;
use tumble_systems::space::Space;

/// Growth per step, sustained over [`GROWTH_STEPS`] steps, taken as an instability.
const GROWTH: f64 = 1.2;
/// Consecutive growing steps needed before growth counts as evidence.
const GROWTH_STEPS: usize = 3;

/// How the integrator amplifies an unstable mode, to read its stiffness off the growth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Scheme {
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
pub(super) struct Move {
    /// The step.
    pub(super) step: u64,
    /// As a fraction of the particle's size.
    pub(super) fraction: f64,
}

impl Health {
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
        // The integrator's own measure when it took one in the pass that moved the particles
        // (the same rule, bitwise), else a pass of its own.
        let (frac, k) = sim.integrator.largest_move().unwrap_or_else(|| {
            S::largest_move(&geom, &st.bodies.kin.pos, &before.pos, from, &self.size)
        });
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
    pub(super) fn last_move(&self) -> Option<f64> {
        self.moves.back().map(|m| m.fraction)
    }
}

/// What the moves before a failing step say.
struct Evidence {
    text: String,
    growth_text: String,
    dt: f64,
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
