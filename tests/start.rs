//! The compressed start of a bidisperse fill: long rods and elongated ellipsoids at the
//! paper's densities start without crossed spines or deep overlaps and then shear without a
//! fault; the start is seeded and bitwise reproducible; `start: Overlapping` keeps the
//! configurations of the earlier fill bit for bit.
//!
//! The shear part runs at `gammadot = 1e-3` rather than the paper's 1e-5: strain 0.2 is then
//! 10000 steps in 2D (dt = 0.02) and 4000 in 3D (dt = 0.05), 200 time units, well past the
//! 50 after which the run's overlap check is active, yet short enough for CI.

mod common;

use glam::{DVec2, DVec3};
use std::path::Path;
use tumble::model::{build, Model, Simulation};
use tumble::run::{run, RunOptions};
use tumble::scene::{parse, Resolved};
use tumble_systems::space::{Space, Space2, Space3};

/// Largest overlap `1 - xi` a start may have.
const MAX_START_OVERLAP: f64 = 0.3;

fn scene(shape: &str, alpha: f64, count: usize, phi: f64, seed: u64, extra: &str) -> String {
    format!(
        "(name: \"start\", seed: {seed}, particles: Bidisperse(shape: {shape}(alpha: {alpha:?}), \
         count: {count}, phi: {phi:?}{extra}), box: LeesEdwards(strain_rate: 1e-3), \
         observers: [Energy], run: (duration: Strain(0.2), sample_every: Strain(0.01)))"
    )
}

fn resolve(text: &str) -> Resolved {
    parse(text, Path::new("start.ron")).unwrap_or_else(|e| panic!("scene rejected: {e}\n{text}"))
}

/// Whether two 2D segments (center, unit axis, half length) intersect, by orientation
/// tests: written independently of the engine's spine distance.
fn segments_cross(ci: DVec2, ui: DVec2, hi: f64, cj: DVec2, uj: DVec2, hj: f64) -> bool {
    let (a, b) = (ci - ui * hi, ci + ui * hi);
    let (c, d) = (cj - uj * hj, cj + uj * hj);
    let side = |p: DVec2, q: DVec2, r: DVec2| (q - p).perp_dot(r - p);
    let (d1, d2) = (side(c, d, a), side(c, d, b));
    let (d3, d4) = (side(a, b, c), side(a, b, d));
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

/// Checks a 2D start: no pair of spines crosses (all pairs, through the nearest image) and
/// no contact overlaps by more than `MAX_START_OVERLAP`; returns the largest overlap.
fn check_start_2d(sim: &mut Simulation<Space2>, what: &str) -> f64 {
    let geom = sim.state.geometry();
    let kin = &sim.state.bodies.kin;
    let halves: Vec<f64> = tumble_systems::shapes::shapes_in_order::<
        tumble_systems::components::Spherocylinder,
    >(&sim.state.world)
    .iter()
    .map(|s| 0.5 * s.spine_length)
    .collect();
    for i in 0..kin.pos.len() {
        for j in i + 1..kin.pos.len() {
            let (d, _) = geom.min_image(kin.pos[i] - kin.pos[j]);
            let crossed = segments_cross(
                d,
                kin.orient[i].axis,
                halves[i],
                DVec2::ZERO,
                kin.orient[j].axis,
                halves[j],
            );
            assert!(
                !crossed,
                "{what}: the spines of {i} and {j} cross at the start"
            );
        }
    }
    max_overlap(sim, what)
}

/// Largest overlap `1 - xi` of the scene's own contacts at the start, checked against the
/// limit.
fn max_overlap<S: Space>(sim: &mut Simulation<S>, what: &str) -> f64 {
    sim.prepare().expect("the start evaluates");
    let worst = sim
        .state
        .contacts
        .iter()
        .map(|c| 1.0 - c.xi)
        .fold(0.0, f64::max);
    assert!(
        worst <= MAX_START_OVERLAP,
        "{what}: a contact overlaps by {worst} at the start"
    );
    worst
}

/// Shears the scene through `tumble::run::run` (with its fault checks) to its end.
fn shear<S: tumble::record::RecordSpace>(resolved: &Resolved, sim: Simulation<S>, what: &str) {
    let dir = common::out_dir(&what.replace([' ', '=', ','], "_"));
    let options = RunOptions {
        quiet: true,
        output: Some(dir.clone()),
        ..Default::default()
    };
    let summary = run(resolved, sim, &options).unwrap_or_else(|e| panic!("{what}: {e}"));
    assert!(summary["strain"].as_f64().unwrap() > 0.199, "{what}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn start_and_shear_2d(alpha: f64, count: usize, phi: f64, seeds: &[u64]) {
    for &seed in seeds {
        let what = format!("alpha = {alpha}, N = {count}, phi = {phi}, seed {seed}");
        let resolved = resolve(&scene("Spherocylinder", alpha, count, phi, seed, ""));
        let Ok(Model::Two(mut sim)) = build(&resolved) else {
            panic!("{what}: not built as 2D")
        };
        let worst = check_start_2d(&mut sim, &what);
        println!("{what}: largest overlap at the start {worst:.3}");
        shear(&resolved, sim, &what);
    }
}

#[test]
fn rods_of_alpha_4_start_and_shear() {
    start_and_shear_2d(4.0, 256, 0.84, &[1, 2, 3]);
}

#[test]
fn rods_of_alpha_10_start_and_shear() {
    start_and_shear_2d(10.0, 256, 0.84, &[1, 2, 3]);
}

/// N = 1024 for one seed each: the three seeds of N = 256 cover the randomness, and these
/// take most of the file's time.
#[test]
fn a_thousand_rods_of_alpha_4_and_10_start_and_shear() {
    start_and_shear_2d(4.0, 1024, 0.84, &[1]);
    start_and_shear_2d(10.0, 1024, 0.84, &[1]);
}

#[test]
fn ellipsoids_of_alpha_2_start_and_shear() {
    for seed in [1, 2, 3] {
        let what = format!("ellipsoids alpha = 2, N = 256, phi = 0.7, seed {seed}");
        let resolved = resolve(&scene("Ellipsoid", 2.0, 256, 0.7, seed, ""));
        let Ok(Model::Three(mut sim)) = build(&resolved) else {
            panic!("{what}: not built as 3D")
        };
        let worst = max_overlap(&mut sim, &what);
        println!("{what}: largest overlap at the start {worst:.3}");
        shear(&resolved, sim, &what);
    }
}

// ---------------------------------------------------------------------------------------
// Reproducibility.

fn positions_2d(sim: &Simulation<Space2>) -> Vec<u64> {
    let kin = &sim.state.bodies.kin;
    kin.pos
        .iter()
        .zip(&kin.orient)
        .flat_map(|(p, q)| [p.x, p.y, q.theta, q.axis.x, q.axis.y])
        .map(f64::to_bits)
        .collect()
}

fn positions_3d(sim: &Simulation<Space3>) -> Vec<u64> {
    let kin = &sim.state.bodies.kin;
    kin.pos
        .iter()
        .zip(&kin.orient)
        .flat_map(|(p, q)| [p.x, p.y, p.z, q.x, q.y, q.z, q.w])
        .map(f64::to_bits)
        .collect()
}

fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool")
        .install(f)
}

/// The same seed gives the same start bit for bit, on one thread and on two (N = 1024 at
/// alpha = 4 has over 8192 candidate pairs, enough for the contacts to be split over
/// threads).
#[test]
fn the_start_is_bitwise_reproducible_on_any_thread_count() {
    let text = |seed| scene("Spherocylinder", 4.0, 1024, 0.84, seed, "");
    let build2 = |seed| match build(&resolve(&text(seed))) {
        Ok(Model::Two(sim)) => sim,
        _ => panic!("not built as 2D"),
    };
    let one = on_threads(1, || build2(5));
    let two = on_threads(2, || build2(5));
    assert_eq!(positions_2d(&one), positions_2d(&two));

    let text3 = scene("Ellipsoid", 1.0, 256, 0.65, 5, "");
    let build3 = || match build(&resolve(&text3)) {
        Ok(Model::Three(sim)) => sim,
        _ => panic!("not built as 3D"),
    };
    let one = on_threads(1, build3);
    let two = on_threads(2, build3);
    assert_eq!(positions_3d(&one), positions_3d(&two));
}

// ---------------------------------------------------------------------------------------
// The overlapping start, as it always was.

/// FNV-1a over the bits of every position and orientation, in index order.
fn fnv(bits: &[u64]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for b in bits {
        for byte in b.to_le_bytes() {
            h ^= byte as u64;
            h = h.wrapping_mul(0x100_0000_01b3);
        }
    }
    h
}

/// Configurations of the fill before the compressed start existed (taken from that code):
/// the box, the first particle and a hash of every position and orientation.
#[test]
fn the_overlapping_start_keeps_the_earlier_configurations() {
    let steps = "run: (duration: Steps(10)))";
    let lees = "box: LeesEdwards(strain_rate: 1e-3)";
    let text = format!(
        "(seed: 3, particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 64, phi: 0.8, \
         start: Overlapping), {lees}, {steps}"
    );
    let Ok(Model::Two(sim)) = build(&resolve(&text)) else {
        panic!("2D")
    };
    assert_eq!(sim.state.sim_box.sides, DVec2::splat(14.53929649420005));
    let kin = &sim.state.bodies.kin;
    assert_eq!(
        kin.pos[0],
        DVec2::new(-5.914932819282895, -4.682732772236722)
    );
    assert_eq!(kin.orient[0].theta, 0.7161380731096904);
    assert_eq!(fnv(&positions_2d(&sim)), 0x656f_e182_fae1_1437);

    let text = format!(
        "(seed: 9, particles: Bidisperse(shape: Spherocylinder(alpha: 4.0), count: 256, phi: 0.84, \
         start: Overlapping), box: PureShear(strain_rate: 1e-3), {steps}"
    );
    let Ok(Model::Two(sim)) = build(&resolve(&text)) else {
        panic!("2D")
    };
    assert_eq!(
        sim.state.sim_box.sides,
        DVec2::new(16.425751306238887, 131.4060104499111)
    );
    assert_eq!(
        sim.state.bodies.kin.pos[0],
        DVec2::new(-7.607826709384794, -65.30797973954067)
    );
    assert_eq!(fnv(&positions_2d(&sim)), 0x9e39_3617_b19c_188d);

    let text = format!(
        "(seed: 5, particles: Bidisperse(shape: Ellipsoid(alpha: 0.2), count: 64, phi: 0.6, \
         start: Overlapping), {lees}, {steps}"
    );
    let Ok(Model::Three(sim)) = build(&resolve(&text)) else {
        panic!("3D")
    };
    assert_eq!(sim.state.sim_box.sides, DVec3::splat(4.710977862511348));
    assert_eq!(
        sim.state.bodies.kin.pos[0],
        DVec3::new(-2.02740860375357, -1.628226721976482, -1.7031618248485454)
    );
    assert_eq!(fnv(&positions_3d(&sim)), 0x2be2_c285_618c_2e07);
}

// ---------------------------------------------------------------------------------------
// The scene option, other boxes, and particles too long for their box.

#[test]
fn the_start_option_is_validated_and_shown() {
    let resolved = resolve(&scene("Spherocylinder", 1.0, 64, 0.8, 1, ""));
    assert!(
        resolved.to_ron().contains("start: Compressed"),
        "the default is written out:\n{}",
        resolved.to_ron()
    );
    let overlapping = resolve(&scene(
        "Spherocylinder",
        1.0,
        64,
        0.8,
        1,
        ", start: Overlapping",
    ));
    assert!(overlapping.to_ron().contains("start: Overlapping"));
    let text = scene("Spherocylinder", 1.0, 64, 0.8, 1, ", start: Squeezed");
    let err = parse(&text, Path::new("bad.ron")).unwrap_err().to_string();
    assert!(
        err.contains("bad.ron:1:")
            && err.contains("Squeezed")
            && err.contains("Compressed")
            && err.contains("Overlapping"),
        "{err}"
    );
    // Explicit particles are placed as given: they take no start.
    let explicit =
        "(particles: Explicit(shape: Spherocylinder(alpha: 1.0), box_size: [10.0, 10.0], \
         particles: [(size: Small, position: [0.0, 0.0])], start: Compressed), box: Still, \
         run: (duration: Steps(10)))";
    let err = parse(explicit, Path::new("x.ron")).unwrap_err().to_string();
    assert!(err.contains("start"), "{err}");
}

#[test]
fn rods_longer_than_the_box_are_refused_with_both_lengths_and_the_fix() {
    for start in ["", ", start: Overlapping"] {
        let text = scene("Spherocylinder", 1e6, 1024, 0.84, 1, start);
        let err = match build(&resolve(&text)) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("a rod longer than its box was accepted"),
        };
        assert!(
            err.contains("particles.count")
                && err.contains("1.4000e6 long")
                && err.contains("longer than the box")
                && err.contains("4.2476e4 wide")
                && err.contains("particles or more")
                && err.contains("alpha of at most"),
            "{err}"
        );
    }
    // The advice holds: with the count it names the box is wide enough (the rods still
    // cannot be placed apart at this density), and the largest alpha it names builds.
    let text = scene("Spherocylinder", 100.0, 64, 0.5, 1, ", start: Overlapping");
    let err = match build(&resolve(&text)) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("a rod longer than its box was accepted"),
    };
    let number_after = |key: &str| -> f64 {
        let tail = err.rsplit(key).next().unwrap();
        let digits: String = tail
            .chars()
            .take_while(|c| c.is_ascii_digit() || *c == '.')
            .collect();
        digits
            .trim_end_matches('.')
            .parse()
            .unwrap_or_else(|_| panic!("{key} in: {err}"))
    };
    let count = number_after("use about ") as usize;
    let alpha = number_after("alpha of at most ");
    let text = scene(
        "Spherocylinder",
        100.0,
        count,
        0.5,
        1,
        ", start: Overlapping",
    );
    if let Err(e) = build(&resolve(&text)) {
        assert!(!e.to_string().contains("longer than"), "N = {count}: {e}");
    }
    let text = scene("Spherocylinder", alpha, 64, 0.5, 1, "");
    if let Err(e) = build(&resolve(&text)) {
        panic!("alpha = {alpha} does not build: {e}");
    }
}

/// A pure-shear box starts eight times taller than wide: the compression keeps that shape.
#[test]
fn a_pure_shear_box_starts_compressed_too() {
    let text = "(seed: 2, particles: Bidisperse(shape: Spherocylinder(alpha: 4.0), count: 256, phi: 0.84), \
         box: PureShear(strain_rate: 1e-3), observers: [Energy], \
         run: (duration: Strain(0.2), sample_every: Strain(0.01)))";
    let resolved = resolve(text);
    let Ok(Model::Two(mut sim)) = build(&resolved) else {
        panic!("2D")
    };
    let sides = sim.state.sim_box.sides;
    assert!((sides.y / sides.x - 8.0).abs() < 1e-12, "{sides}");
    let area: f64 = sim.state.bodies.measure.iter().sum();
    assert!((area / (sides.x * sides.y) - 0.84).abs() < 1e-12);
    check_start_2d(&mut sim, "pure shear");
    shear(&resolved, sim, "pure shear");
}

/// The compression moves particles by less than their size per step and has no preferred
/// direction: the start stays isotropic (no nematic order beyond the finite-N bias) and fills
/// the box evenly.
#[test]
fn the_compressed_start_is_isotropic() {
    let resolved = resolve(&scene("Spherocylinder", 4.0, 1024, 0.84, 3, ""));
    let Ok(Model::Two(sim)) = build(&resolved) else {
        panic!("2D")
    };
    let kin = &sim.state.bodies.kin;
    let n = kin.pos.len() as f64;
    let (c, s) = kin.orient.iter().fold((0.0, 0.0), |(c, s), q| {
        let u = q.axis;
        (c + u.x * u.x - u.y * u.y, s + 2.0 * u.x * u.y)
    });
    // S2 of a 2D sample: |<(cos 2 theta, sin 2 theta)>|; isotropic gives about sqrt(pi/(4N)).
    let s2 = (c * c + s * s).sqrt() / n;
    assert!(s2 < 0.08, "S2 = {s2} at the start");
    for k in 0..2 {
        let upper = kin.pos.iter().filter(|r| r[k] > 0.0).count() as f64;
        assert!((upper / n - 0.5).abs() < 0.05, "axis {k}: {upper}");
    }
}
