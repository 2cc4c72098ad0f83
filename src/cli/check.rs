//! `tumble check`: a scene with every default filled in, its warnings and an estimate of
//! its wall time.

use super::{load, scene_failure};
use std::path::Path;
use std::process::ExitCode;
use tumble::model::build;
use tumble::scene;

/// Checks the scene at `scene`, prints it resolved and returns the exit status.
pub fn check(scene: &Path) -> ExitCode {
    let (r, mut model) = match load(Some(scene)).and_then(|r| build(&r).map(|m| (r, m))) {
        Ok(x) => x,
        Err(e) => return scene_failure(e),
    };
    out!("{}", r.to_ron());
    outln!("");
    for w in &r.warnings {
        eprintln!("warning: {w}");
    }
    // A short trial run measures this machine's speed on this very scene.
    let budget = std::time::Duration::from_millis(300);
    let (rate, how) = model.estimate_rate(budget);
    let particles = match &r.scene.particles {
        scene::Particles::Bidisperse { count, .. } => *count,
        scene::Particles::Explicit { particles, .. } => particles.len(),
    };
    let seconds = r.steps as f64 * particles as f64 / rate;
    eprintln!(
        "ok: {} steps ({:.3e}), a sample every {} steps, steady state from step {}; estimated wall time {} at {} ({how})",
        r.steps,
        r.steps as f64,
        r.sample_steps,
        r.discard_steps,
        tumble::progress::duration(seconds),
        tumble::progress::rate(rate, "particle-steps")
    );
    ExitCode::SUCCESS
}
