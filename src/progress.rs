//! Progress of a run: a bar on a terminal, plain lines at a fixed wall-time cadence
//! otherwise (a batch job's log), nothing with `--quiet`.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Default wall time between plain progress lines when standard error is not a terminal.
pub const PLAIN_EVERY: Duration = Duration::from_secs(60);

/// A rate with three significant digits and a unit: `153 steps/s`, `15.3k steps/s`,
/// `1.53M steps/s`.
pub fn rate(per_second: f64, unit: &str) -> String {
    let (v, prefix) = if per_second >= 1e9 {
        (per_second / 1e9, "G")
    } else if per_second >= 1e6 {
        (per_second / 1e6, "M")
    } else if per_second >= 1e3 {
        (per_second / 1e3, "k")
    } else {
        (per_second, "")
    };
    let digits = if v >= 100.0 {
        0
    } else if v >= 10.0 {
        1
    } else {
        2
    };
    format!("{v:.digits$}{prefix} {unit}/s")
}

/// A wall time for people: `45 s`, `12 min 05 s`, `3 h 20 min`, `4.2 days`, `3.1e9 years`.
pub fn duration(seconds: f64) -> String {
    if !seconds.is_finite() {
        return "forever".into();
    }
    let s = seconds.max(0.0);
    if s < 1.0 {
        "under 1 s".into()
    } else if s < 60.0 {
        format!("{s:.0} s")
    } else if s < 3600.0 {
        format!("{} min {:02} s", (s / 60.0) as u64, (s % 60.0) as u64)
    } else if s < 86_400.0 {
        format!(
            "{} h {:02} min",
            (s / 3600.0) as u64,
            ((s % 3600.0) / 60.0) as u64
        )
    } else if s < 365.25 * 86_400.0 {
        format!("{:.1} days", s / 86_400.0)
    } else {
        let years = s / (365.25 * 86_400.0);
        if years < 1e4 {
            format!("{years:.1} years")
        } else {
            format!("{years:.1e} years")
        }
    }
}

/// Particle-steps per second and core of the 2D model (spherocylinders, Heun) measured by
/// `cargo bench --bench step2d` at N = 1024, phi = 0.84: what an estimate falls back to.
pub const KNOWN_RATE_2D: f64 = 6e6;
/// The same for the 3D model (ellipsoids, velocity Verlet), `cargo bench --bench step3d`.
pub const KNOWN_RATE_3D: f64 = 1.7e6;

/// How long a run of `steps` steps of `sim` will take: a short timing of a few of its steps
/// (after one to build the neighbor list), at most about `budget` of wall time. Returns the
/// particle-steps per second and how they were found.
pub fn estimate_rate<S: tumble_systems::space::Space>(
    sim: &mut crate::model::Simulation<S>,
    budget: Duration,
) -> (f64, String) {
    let n = sim.state.len() as f64;
    let known = if S::DIM == 2 {
        KNOWN_RATE_2D
    } else {
        KNOWN_RATE_3D
    };
    let threads = rayon::current_num_threads();
    let fallback = |why: String| {
        (
            known * threads as f64,
            format!("from the measured {known:.1e} particle-steps/s per core of this model on {threads} threads ({why})"),
        )
    };
    if let Err(e) = sim.step() {
        return fallback(format!("a short timing failed: {e}"));
    }
    let started = Instant::now();
    let mut timed = 0u64;
    while timed < 2 || (started.elapsed() < budget && timed < 1000) {
        if let Err(e) = sim.step() {
            return fallback(format!("a short timing failed: {e}"));
        }
        timed += 1;
    }
    let rate = timed as f64 * n / started.elapsed().as_secs_f64().max(1e-9);
    (
        rate,
        format!("timed over {timed} steps of the initial configuration on this machine, {threads} threads"),
    )
}

/// The progress display of one run segment.
pub struct Progress {
    bar: ProgressBar,
    /// Cadence of plain lines, when they are printed instead of a bar.
    plain: Option<Duration>,
    last_plain: Instant,
    started: Instant,
    first_step: u64,
    steps: u64,
    particles: usize,
}

impl Progress {
    /// Progress of a run of `steps` steps of `particles` particles starting at `first_step`:
    /// a bar on a terminal, otherwise a plain line every `plain_every` (none if `quiet`).
    pub fn new(
        steps: u64,
        first_step: u64,
        particles: usize,
        quiet: bool,
        plain_every: Duration,
    ) -> Self {
        let terminal = std::io::stderr().is_terminal();
        let bar = if quiet || !terminal {
            ProgressBar::hidden()
        } else {
            let bar =
                ProgressBar::with_draw_target(Some(steps), ProgressDrawTarget::stderr_with_hz(5));
            bar.set_style(
                ProgressStyle::with_template("{bar:28.cyan/blue} {percent:>3}%  {msg}  ETA {eta}")
                    .expect("valid template"),
            );
            bar.set_position(first_step);
            bar
        };
        Progress {
            bar,
            plain: (!quiet && !terminal).then_some(plain_every),
            last_plain: Instant::now(),
            started: Instant::now(),
            first_step,
            steps,
            particles,
        }
    }

    /// Steps per second of this segment so far.
    fn steps_per_second(&self, step: u64) -> f64 {
        (step - self.first_step) as f64 / self.started.elapsed().as_secs_f64().max(1e-9)
    }

    /// Shows that the run is at `step`, with the state summed up in `status`.
    pub fn update(&mut self, step: u64, status: &str) {
        let per_second = self.steps_per_second(step);
        let speed = rate(per_second, "steps");
        self.bar.set_position(step);
        self.bar.set_message(format!("{status}  {speed}"));
        let Some(every) = self.plain else { return };
        if self.last_plain.elapsed() < every {
            return;
        }
        self.last_plain = Instant::now();
        let left = self.steps.saturating_sub(step) as f64 / per_second.max(1e-300);
        eprintln!(
            "step {step}/{} ({:.1}%)  {status}  {speed} ({})  ETA {}",
            self.steps,
            100.0 * step as f64 / self.steps.max(1) as f64,
            rate(per_second * self.particles as f64, "particle-steps"),
            duration(left)
        );
    }

    /// Removes the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_have_three_digits_and_a_unit() {
        assert_eq!(rate(15_304.58, "steps"), "15.3k steps/s");
        assert_eq!(rate(153.2, "steps"), "153 steps/s");
        assert_eq!(rate(1.534e7, "particle-steps"), "15.3M particle-steps/s");
        assert_eq!(rate(2.0, "steps"), "2.00 steps/s");
    }

    #[test]
    fn durations_read_as_people_say_them() {
        assert_eq!(duration(45.2), "45 s");
        assert_eq!(duration(725.0), "12 min 05 s");
        assert_eq!(duration(12_000.0), "3 h 20 min");
        assert_eq!(duration(3.0 * 86_400.0), "3.0 days");
        assert_eq!(duration(1e17), "3.2e9 years");
    }
}
