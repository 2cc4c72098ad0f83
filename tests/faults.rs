//! Fault checks that fire on numerical failure only, and say what to change:
//! - the time-step limit `tumble check` enforces is the integrator's stability limit, checked
//!   here against the engine itself on chains of disks (Heun) and spheres (velocity Verlet);
//! - a deep overlap in a dense packing sheared fast is a warning, and the run goes on;
//! - a step that moves particles too far names its evidence, and the time step it suggests
//!   runs past the point of failure;
//! - crossing spines say whether the time step, the start or the flow is to blame, and those
//!   claims hold when tried.

mod common;

use common::{out_dir, tumble};
use serde_json::Value;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Output;
use tumble::model::{build_2d, build_3d};
use tumble::scene::parse;
use tumble_systems::space::Vector;

fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn run_scene(dir: &Path, name: &str, scene: &str) -> (Output, PathBuf) {
    let file = dir.join(format!("{name}.ron"));
    fs::write(&file, scene).unwrap();
    let out = dir.join(name);
    let o = tumble()
        .args(["run", "-q", "-j", "1", "--overwrite", "-o"])
        .arg(&out)
        .arg(&file)
        .output()
        .expect("tumble runs");
    (o, out)
}

/// Four unit particles in a row along x, each overlapping its neighbours (a ring through the
/// periodic box), displaced by `eps` in the alternating mode.
fn chain_positions(eps: f64) -> Vec<f64> {
    (0..4)
        .map(|k| -1.4625 + 0.975 * k as f64 + if k % 2 == 0 { eps } else { -eps })
        .collect()
}

/// Amplitude of the alternating mode.
fn alternating(x: &[f64]) -> f64 {
    let rest = chain_positions(0.0);
    x.iter()
        .zip(&rest)
        .enumerate()
        .map(|(k, (x, r))| if k % 2 == 0 { x - r } else { r - x })
        .sum::<f64>()
        / 4.0
}

fn disk_chain(dt: f64) -> String {
    let particles: Vec<String> = chain_positions(1e-9)
        .iter()
        .map(|x| format!("(size: Small, position: [{x:?}, 0.0])"))
        .collect();
    format!(
        "(particles: Explicit(shape: Spherocylinder(alpha: 0.0), box_size: [3.9, 10.0], particles: [{}]), \
         box: Still, dynamics: {}, run: (duration: Steps(1000)))",
        particles.join(", "),
        common::dynamics(1.0, 1.0, dt)
    )
}

fn sphere_chain(dt: f64, k_d: f64) -> String {
    let particles: Vec<String> = chain_positions(1e-9)
        .iter()
        .map(|x| format!("(size: Small, position: [{x:?}, 0.0, 0.0], axis: [1.0, 0.0, 0.0])"))
        .collect();
    format!(
        "(particles: Explicit(shape: Ellipsoid(alpha: 0.0), box_size: [3.9, 4.0, 4.0], particles: [{}]), \
         box: Still, dynamics: [CellList(skin: 0.3), PerramWertheim, HarmonicRepulsion(k_e: 1.0), \
         ContactDamping(k_d: {k_d:?}), VelocityVerlet(dt: {dt:?})], run: (duration: Steps(1000)))",
        particles.join(", ")
    )
}

/// The alternating mode's amplitude after `steps` steps of the 2D scene, over its start.
fn growth_2d(scene: &str, steps: usize) -> f64 {
    let r = parse(scene, Path::new("chain.ron")).unwrap_or_else(|e| panic!("{e}"));
    let mut sim = build_2d(&r).unwrap();
    let x = |sim: &tumble::model::Simulation<_>| -> Vec<f64> {
        sim.state
            .bodies
            .kin
            .pos
            .iter()
            .map(|p: &glam::DVec2| p.x)
            .collect()
    };
    let a0 = alternating(&x(&sim));
    for _ in 0..steps {
        sim.step().unwrap();
    }
    alternating(&x(&sim)).abs() / a0.abs()
}

/// The largest alternating amplitude over the last 20 of `steps` steps of the 3D scene,
/// over its start (the mode oscillates).
fn growth_3d(scene: &str, steps: usize) -> f64 {
    let r = parse(scene, Path::new("chain.ron")).unwrap_or_else(|e| panic!("{e}"));
    let mut sim = build_3d(&r).unwrap();
    let x = |sim: &tumble::model::Simulation<_>| -> Vec<f64> {
        sim.state
            .bodies
            .kin
            .pos
            .iter()
            .map(|p: &glam::DVec3| p.get(0))
            .collect()
    };
    let a0 = alternating(&x(&sim));
    let mut largest = 0.0f64;
    for k in 0..steps {
        sim.step().unwrap();
        if k + 20 >= steps {
            largest = largest.max(alternating(&x(&sim)).abs());
        }
    }
    largest / a0.abs()
}

#[test]
fn heun_limit_is_the_engines_on_a_chain_of_disks() {
    // The pair limit of two unit disks: lambda = (k_e/d^2)(2/(k_d pi/4)), dt < 2/lambda.
    let r = parse(&disk_chain(0.02), Path::new("chain.ron")).unwrap();
    let b = tumble::stability::bound(&r.scene).unwrap();
    let lambda = 8.0 / std::f64::consts::PI;
    assert!((b.rate - lambda).abs() < 1e-12, "{b:?}");
    // The ring's alternating mode relaxes at 4 k_e/(d^2 k_d v), twice the pair: its limit is
    // half the pair's. Just below it the mode decays, just above it grows.
    let limit = 0.5 * b.dt_max;
    let below = growth_2d(&disk_chain(0.97 * limit), 200);
    let above = growth_2d(&disk_chain(1.03 * limit), 200);
    assert!(below < 1e-2, "decays below the limit: {below}");
    assert!(above > 1e2, "grows above the limit: {above}");
}

#[test]
fn verlet_limit_is_the_engines_on_a_chain_of_spheres() {
    for k_d in [0.0, 0.5] {
        let r = parse(&sphere_chain(0.05, k_d), Path::new("chain.ron")).unwrap();
        let b = tumble::stability::bound(&r.scene).unwrap();
        // One contact of two unit spheres: omega^2 = k_e (1/m + 1/m) / d^2, gamma = 2 k_d / m.
        assert!((b.rate - 2f64.sqrt()).abs() < 1e-12, "{b:?}");
        assert!((b.damping - 2.0 * k_d).abs() < 1e-12, "{b:?}");
        // The ring's alternating mode: omega^2 = 4 k_e/m, gamma = 4 k_d/m.
        let limit = tumble::stability::verlet_limit(2.0, 4.0 * k_d);
        if k_d == 0.0 {
            assert!((limit - 1.0).abs() < 3e-3, "omega dt < 2: {limit}");
        }
        let below = growth_3d(&sphere_chain(0.97 * limit, k_d), 400);
        let above = growth_3d(&sphere_chain(1.03 * limit, k_d), 400);
        assert!(below < 10.0, "k_d {k_d}: bounded below the limit: {below}");
        assert!(above > 1e3, "k_d {k_d}: grows above the limit: {above}");
    }
}

#[test]
fn check_refuses_an_absurd_time_step_with_its_limit() {
    let dir = out_dir("faults-dt");
    let scenes = [
        (
            "2d",
            "(particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 64, phi: 0.8), \
             box: LeesEdwards(strain_rate: 1e-3), dynamics: [CellList(skin: 0.3), SpineContacts, \
             HarmonicRepulsion(k_e: 1.0), MeanFieldDrag(k_d: 1.0), Heun(dt: 1e9)], run: (duration: Steps(10)))",
            "the paper uses dt = 0.02",
        ),
        (
            "3d",
            "(particles: Bidisperse(shape: Ellipsoid(alpha: 0.5), count: 64, phi: 0.6), \
             box: LeesEdwards(strain_rate: 1e-3), dynamics: [CellList(skin: 0.3), PerramWertheim, \
             HarmonicRepulsion(k_e: 1.0), ContactDamping(Q: 2.0), VelocityVerlet(dt: 1e9)], run: (duration: Steps(10)))",
            "the paper uses dt = 0.05",
        ),
    ];
    for (name, scene, paper) in scenes {
        let file = dir.join(format!("{name}.ron"));
        fs::write(&file, scene).unwrap();
        let o = tumble().arg("check").arg(&file).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{name}: {}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        for needle in [
            "dt: 1e9",
            "stability limit",
            "stable only",
            "keep dt below",
            paper,
        ] {
            assert!(err.contains(needle), "{name}: {needle:?} missing: {err}");
        }
        assert_eq!(err.matches("error:").count(), 1, "{name}: one error: {err}");
        // Within the one-contact limit but above the packing margin: a warning, accepted.
        let mild = scene.replace("dt: 1e9", "dt: 0.3");
        fs::write(&file, mild).unwrap();
        let o = tumble().arg("check").arg(&file).output().unwrap();
        assert_eq!(o.status.code(), Some(0), "{name}: {}", text(&o));
        assert!(
            String::from_utf8_lossy(&o.stderr)
                .contains("warning: dt = 0.3 is within the stability limit"),
            "{name}: {}",
            text(&o)
        );
    }
    // The paper's own settings pass without a word about dt.
    let paper = dir.join("paper.ron");
    fs::write(
        &paper,
        "(particles: Bidisperse(shape: Spherocylinder(alpha: 4.0), count: 64, phi: 0.84), \
         box: LeesEdwards(strain_rate: 1e-5), run: (duration: Steps(10)))",
    )
    .unwrap();
    let o = tumble().arg("check").arg(&paper).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(
        !String::from_utf8_lossy(&o.stderr).contains("warning"),
        "{}",
        text(&o)
    );
    let _ = fs::remove_dir_all(&dir);
}

fn sheared_rods(dt: f64, steps: u64) -> String {
    format!(
        "(name: \"dense\", seed: 3, particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 64, phi: 0.9), \
         box: LeesEdwards(strain_rate: 0.05), dynamics: {}, run: (duration: Steps({steps}), sample_every: Steps({})))",
        common::dynamics(1.0, 1.0, dt),
        steps / 35
    )
}

#[test]
fn a_deep_overlap_is_a_warning_and_the_run_goes_on() {
    let dir = out_dir("faults-overlap");
    // phi = 0.9 sheared at 0.05 for 70 time units: past the 50 of the start's relaxation.
    let (o, out) = run_scene(&dir, "dense", &sheared_rods(0.02, 3500));
    assert!(o.status.success(), "{}", text(&o));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("warning: contacts overlapped by more than 0.5")
            && stderr.contains("not a numerical fault")
            && stderr.contains("a dense packing sheared fast"),
        "{stderr}"
    );
    let summary: Value =
        serde_json::from_slice(&fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["steps"], 3500, "the run went to its end");
    let w = &summary["warnings"][0];
    assert_eq!(w["kind"], "deep_overlap", "{summary}");
    let deepest = w["deepest"].as_f64().unwrap();
    assert!(deepest > 0.5 && deepest < 1.0, "{w}");
    let step = w["step"].as_u64().unwrap();
    assert!((2500..=3500).contains(&step), "{w}");
    let beyond = w["samples_beyond"].as_u64().unwrap();
    let checked = w["samples_checked"].as_u64().unwrap();
    assert!(beyond >= 1 && beyond <= checked && checked == 11, "{w}");
    assert_eq!(w["pair"].as_array().unwrap().len(), 2);
    // Physics, not numerics: half the time step gives about the same overlaps.
    let (o, out) = run_scene(&dir, "dense_half", &sheared_rods(0.01, 7000));
    assert!(o.status.success(), "{}", text(&o));
    let half: Value = serde_json::from_slice(&fs::read(out.join("summary.json")).unwrap()).unwrap();
    let deepest_half = half["warnings"][0]["deepest"].as_f64().unwrap();
    assert!(
        (deepest_half - deepest).abs() < 0.1,
        "dt 0.02: {deepest}, dt 0.01: {deepest_half}"
    );
    let _ = fs::remove_dir_all(&dir);
}

/// The `dt = X keeps` of a fault message.
fn suggested_dt(message: &str) -> f64 {
    let at = message.find("; dt = ").expect("a suggested dt") + "; dt = ".len();
    message[at..]
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

#[test]
fn a_step_too_large_names_its_evidence_and_the_suggested_dt_works() {
    let dir = out_dir("faults-step");
    let scene = |dt: f64, steps: u64| {
        format!(
            "(name: \"coarse\", seed: 3, particles: Bidisperse(shape: Spherocylinder(alpha: 0.0), count: 64, phi: 0.9, start: Overlapping), \
             box: LeesEdwards(strain_rate: 0.01), dynamics: {}, run: (duration: Steps({steps}), sample_every: Steps(10)))",
            common::dynamics(1.0, 1.0, dt)
        )
    };
    let (o, out) = run_scene(&dir, "coarse", &scene(0.5, 2000));
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    let err = fs::read_to_string(out.join("error.txt")).unwrap();
    for needle in [
        "beyond the host flow",
        "% of its size",
        "does not resolve the motion",
        "dt = 0.5",
    ] {
        assert!(err.contains(needle), "{needle:?} missing: {err}");
    }
    let dt = suggested_dt(&err);
    assert!(dt > 0.0 && dt < 0.5, "{err}");
    // The same scene with that dt runs past the time of the failure, to 200 time units.
    let steps = (200.0 / dt).ceil() as u64;
    let (o, _) = run_scene(&dir, "fine", &scene(dt, steps));
    assert!(
        o.status.success(),
        "with the suggested dt = {dt}: {}",
        text(&o)
    );
    let _ = fs::remove_dir_all(&dir);
}

/// Rods of alpha = 4: a horizontal one held from below, a vertical one standing on it and
/// pushed down by two more from above: the two in the middle are pushed through each other.
const CROSS_START: &str = "(name: \"cross_start\",
 particles: Explicit(shape: Spherocylinder(alpha: 4.0), box_size: [14.0, 14.0], particles: [
   (size: Small, position: [0.0, -2.0], angle: 0.0),
   (size: Small, position: [0.0, 0.02], angle: 1.5707963267948966),
   (size: Small, position: [0.0, 2.03], angle: 0.0),
   (size: Small, position: [0.0, 2.04], angle: 0.0),
   (size: Small, position: [0.0, -2.01], angle: 0.0),
   (size: Small, position: [0.0, -2.02], angle: 0.0),
 ]),
 box: Still, dynamics: DYNAMICS, run: (duration: Steps(STEPS)))";

/// Two rods of alpha = 4 that a fast shear drives into each other.
const CROSS_FLOW: &str = "(name: \"cross_flow\",
 particles: Explicit(shape: Spherocylinder(alpha: 4.0), box_size: [14.0, 14.0], particles: [
   (size: Small, position: [-1.0, 0.5], angle: 0.0),
   (size: Small, position: [3.0, -0.5], angle: 1.5707963267948966),
 ]),
 box: LeesEdwards(strain_rate: RATE), dynamics: DYNAMICS, run: (duration: Steps(STEPS)))";

fn crossing(dir: &Path, name: &str, template: &str, dt: f64, steps: u64, rate: f64) -> Output {
    let scene = template
        .replace("DYNAMICS", &common::dynamics(1.0, 1.0, dt))
        .replace("STEPS", &steps.to_string())
        .replace("RATE", &format!("{rate:?}"));
    run_scene(dir, name, &scene).0
}

#[test]
fn crossing_spines_say_what_to_change_and_it_holds() {
    let dir = out_dir("faults-cross");
    // Pushed through each other by the others: small moves, so not the time step.
    let o = crossing(&dir, "start", CROSS_START, 0.02, 100, 0.0);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    for needle in [
        "particles 1 and 2 cross",
        "a smaller time step would not keep them apart",
        "start from a packing without deep overlaps",
    ] {
        assert!(err.contains(needle), "{needle:?} missing: {err}");
    }
    // ... and indeed a tenth of the time step crosses them all the same.
    let o = crossing(&dir, "start_fine", CROSS_START, 0.002, 1000, 0.0);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("particles 1 and 2 cross"));

    // Carried through each other by the flow: the strain rate is to blame.
    let o = crossing(&dir, "flow", CROSS_FLOW, 0.02, 400, 2.0);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    for needle in [
        "particles 0 and 1 cross",
        "a smaller time step would not keep them apart",
        "the flow pushed them through each other",
        "lower the strain rate (now 2)",
    ] {
        assert!(err.contains(needle), "{needle:?} missing: {err}");
    }
    let o = crossing(&dir, "flow_fine", CROSS_FLOW, 0.002, 4000, 2.0);
    assert_eq!(
        o.status.code(),
        Some(3),
        "a tenth of dt crosses too: {}",
        text(&o)
    );
    let o = crossing(&dir, "flow_slow", CROSS_FLOW, 0.02, 4000, 0.2);
    assert!(
        o.status.success(),
        "a tenth of the strain rate does not: {}",
        text(&o)
    );
    let _ = fs::remove_dir_all(&dir);
}
