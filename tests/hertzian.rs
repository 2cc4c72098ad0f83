//! The README's worked example of adding a force law: `HertzianRepulsion(k_e: ...)`, one file
//! (src/registry/system/hertzian.rs) and one registry line, built from a scene.

mod common;

use common::*;
use glam::DVec2;
use tumble::run::{run, RunOptions};
use tumble_systems::space::Space2;

/// Dynamics with the Hertzian law in place of the harmonic one.
fn hertzian(k_e: f64) -> String {
    format!(
        "[CellList(skin: 0.3), SpineContacts, HertzianRepulsion(k_e: {k_e:?}), \
         MeanFieldDrag(k_d: 1.0), Heun(dt: 0.02)]"
    )
}

/// Two disks at center distance `r`: the energy and force are the closed forms
/// `U = (2/5) k_e (1 - r/d)^(5/2)`, `|F| = (k_e/d) (1 - r/d)^(3/2)` along the center line.
#[test]
fn two_disks_follow_the_hertzian_closed_form() {
    let k_e = 3.0;
    for r in [0.95, 0.8, 0.55] {
        let text = explicit_scene(
            0.0,
            [20.0, 20.0],
            "Still",
            &[small(DVec2::new(r, 0.0), 0.0), small(DVec2::ZERO, 0.0)],
            &hertzian(k_e),
            10,
        );
        let mut sim = build(&text);
        let u = energy_of(&mut sim);
        let overlap: f64 = 1.0 - r; // d = 1 for two small disks
        close(u, 0.4 * k_e * overlap.powf(2.5), 1e-14, "U");
        let f = sim.state.force[0];
        close(f.x, k_e * overlap.powf(1.5), 1e-13, "F_x on the right disk");
        close(f.y, 0.0, 1e-15, "F_y");
        close(sim.state.force[1].x, -f.x, 1e-15, "equal and opposite");
        // The harmonic law at the same overlap gives a different force: the law is the one
        // the scene named.
        let harmonic = build(&text.replace("HertzianRepulsion", "HarmonicRepulsion"));
        let mut harmonic = harmonic;
        harmonic.prepare().unwrap();
        assert!((harmonic.state.force[0].x - f.x).abs() > 1e-3 * f.x);
    }
}

/// Force and torque are minus the gradient of the Hertzian energy (central differences in x,
/// y and theta of every particle of a small cluster of spherocylinders).
#[test]
fn hertzian_forces_are_minus_the_energy_gradient() {
    let parts = [
        small(DVec2::new(0.0, 0.0), 0.3),
        big(DVec2::new(1.1, 0.5), -0.8),
        small(DVec2::new(-0.3, 0.9), 1.7),
    ];
    let text = explicit_scene(1.0, [20.0, 20.0], "Still", &parts, &hertzian(2.0), 10);
    let mut sim = build(&text);
    sim.prepare().unwrap();
    assert!(sim.state.contacts.len() >= 2, "a cluster with contacts");
    assert_forces_are_minus_energy_gradient(&mut sim, "Hertzian");
}

/// A short shear of a dense packing with the Hertzian law runs to its end and measures a
/// positive pressure.
#[test]
fn a_short_shear_with_the_hertzian_law_runs() {
    let text = format!(
        "(name: \"hertz\", seed: 2, particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), \
         count: 64, phi: 0.88), box: LeesEdwards(strain_rate: 1e-3), dynamics: {}, \
         observers: [Nematic, Stress, Energy], run: (duration: Steps(400), sample_every: Steps(50)))",
        hertzian(1.0)
    );
    let resolved = tumble::scene::parse(&text, std::path::Path::new("hertz.ron")).unwrap();
    let sim = tumble::model::build_as::<Space2>(&resolved).unwrap();
    let dir = out_dir("hertzian_shear");
    let options = RunOptions {
        quiet: true,
        output: Some(dir.clone()),
        ..Default::default()
    };
    let summary = run(&resolved, sim, &options).unwrap();
    let pressure = summary["steady_state"]["estimates"]["pressure"]["mean"]
        .as_f64()
        .unwrap();
    assert!(pressure > 0.0, "{summary}");
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 9, "header and 9 samples");
}

/// The README's "Adding a system" quotes the real code: every Rust block of that section
/// appears verbatim in the registry's files.
#[test]
fn the_readme_worked_example_is_the_code() {
    let root = env!("CARGO_MANIFEST_DIR");
    let readme = std::fs::read_to_string(format!("{root}/README.md")).unwrap();
    let section = readme
        .split("\n## Adding a system\n")
        .nth(1)
        .and_then(|s| s.split("\n## ").next())
        .expect("README has an \"Adding a system\" section");
    let code = ["src/registry/system/hertzian.rs", "src/registry/mod.rs"]
        .map(|f| std::fs::read_to_string(format!("{root}/{f}")).unwrap())
        .join("\n");
    let blocks: Vec<&str> = section
        .split("```rust\n")
        .skip(1)
        .map(|b| b.split("```").next().unwrap())
        .collect();
    assert_eq!(blocks.len(), 3, "three code blocks");
    for b in blocks {
        assert!(code.contains(b), "not in the code:\n{b}");
    }
}
