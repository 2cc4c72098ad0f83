//! The public API in one go: a scene built in code and checked, a simulation stepped and read
//! between steps, a run that writes its folder with a progress callback, and its trajectory
//! read back frame by frame.
//!
//! `cargo run --release --example api [OUTDIR]` (default `out/api-example`).

use std::path::Path;
use tumble::api::{Error, Field, FieldValue, RunOptions, Scene, Simulation, Trajectory};
use tumble::scene::{BoxSpec, Particles, ShapeSpec, Span, Start};

fn main() -> Result<(), Error> {
    let out = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "out/api-example".into());
    example(Path::new(&out))
}

/// Everything the example shows, writing its run to `out`.
pub fn example(out: &Path) -> Result<(), Error> {
    // A scene, field by field as in a RON file; then a changed copy.
    let scene = Scene::builder()
        .name("api-example")
        .seed(3)
        .particles(Particles::Bidisperse {
            shape: ShapeSpec::Spherocylinder { alpha: 1.0 },
            count: 64,
            phi: 0.8,
            size_ratio: 1.4,
            start: Start::default(),
        })
        .sim_box(BoxSpec::LeesEdwards { strain_rate: 1e-2 })
        .duration(Span::Steps(2000))
        .build()?
        .replace(Field::Phi, FieldValue::Real(0.78))?;
    let checked = scene.check()?;
    println!(
        "{} steps, a sample every {}",
        checked.steps, checked.sample_steps
    );

    // A bad value is reported as `tumble check` reports it.
    let bad = scene.replace(Field::Phi, FieldValue::Real(1.2))?;
    if let Err(e) = bad.check() {
        println!("refused as expected:\n{e}");
    }

    // Step and read the state between steps.
    let mut sim = Simulation::new(&scene, 1)?;
    sim.step(500)?;
    let obs = sim.observables();
    println!(
        "step {} strain {:.3}: S2 {:.3}, pressure {:.3e}, {} contacts",
        sim.step_count(),
        sim.strain(),
        obs.get("S2").unwrap_or(f64::NAN),
        obs.get("pressure").unwrap_or(f64::NAN),
        sim.contacts().i.len()
    );
    let d = sim.dimension();
    println!("particle 0 at {:?}", &sim.positions()[..d]);

    // A whole run with its files, and its trajectory read back.
    let mut scene = scene;
    scene.set_trajectory(Some(Span::Steps(500)));
    let mut run = Simulation::new(&scene, 1)?;
    let options = RunOptions {
        output: Some(out.to_path_buf()),
        overwrite: true,
        progress: Some(Box::new(|p| eprintln!("step {} of {}", p.step, p.steps))),
        ..Default::default()
    };
    let summary = run.run(options)?;
    println!(
        "S2 over the steady state: {}",
        summary["steady_state"]["estimates"]["S2"]["mean"]
    );
    for frame in Trajectory::open(out)?.frames() {
        let frame = frame?;
        println!("frame at step {}: {} particles", frame.step(), frame.len());
    }
    Ok(())
}
