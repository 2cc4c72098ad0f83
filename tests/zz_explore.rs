use std::path::Path;
use tumble::model::{build, Model};

#[test]
fn explore() {
    let alpha: f64 = std::env::var("ALPHA")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10.0);
    let n: usize = std::env::var("N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(256);
    let rate: f64 = std::env::var("RATE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1e-3);
    let steps: usize = std::env::var("STEPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10000);
    let start = std::env::var("START").unwrap_or("Compressed".into());
    for seed in [1u64, 2, 3] {
        let text = format!("(seed: {seed}, particles: Bidisperse(shape: Spherocylinder(alpha: {alpha:?}), count: {n}, phi: 0.84, start: {start}), box: LeesEdwards(strain_rate: {rate:e}), run: (duration: Steps(1000000)))");
        let r = tumble::scene::parse(&text, Path::new("x.ron")).unwrap();
        let t = std::time::Instant::now();
        let Ok(Model::Two(mut sim)) = build(&r) else {
            panic!()
        };
        let tb = t.elapsed().as_secs_f64();
        let mut line = format!("seed {seed} build {tb:.2}s:");
        for s in 0..=steps {
            if s % (steps / 10) == 0 {
                sim.prepare().unwrap();
                let w = sim
                    .state
                    .contacts
                    .iter()
                    .map(|c| 1.0 - c.xi)
                    .fold(0.0, f64::max);
                let e = sim.state.totals.energy / n as f64;
                line += &format!(" {w:.3}/{e:.1e}");
                if s == steps {
                    break;
                }
                sim.advance().unwrap();
            } else {
                sim.step().unwrap();
            }
        }
        println!("{line}");
    }
}
