//! The neighbor lists change nothing in the results: a run with the default skin (whose near
//! list is refreshed often and whose Verlet list is rebuilt now and then) is bitwise the run
//! with a skin so wide that the lists never need rebuilding within it. Every configuration an
//! integrator evaluates counts, the predicted ones included, so the runs start from random
//! overlapping packings, where particles move fastest.

use std::path::Path;
use tumble::model::build;
use tumble_systems::space::{Space2, Space3};

fn scene(shape: &str, count: usize, phi: f64, dynamics: &str) -> String {
    format!(
        "(particles: Bidisperse(shape: {shape}, count: {count}, phi: {phi}, start: Overlapping),
          box: LeesEdwards(strain_rate: 1e-3), dynamics: [{dynamics}],
          run: (duration: Steps(400)))"
    )
}

fn run(text: &str, steps: usize) -> (Vec<u64>, u64) {
    let resolved = tumble::scene::parse(text, Path::new("lists.ron")).expect("valid scene");
    let bits = |x: f64| x.to_bits();
    let sim = build(&resolved).expect("builds");
    match sim.dimension() {
        2 => {
            let mut sim = sim.downcast::<Space2>().expect("2D");
            for _ in 0..steps {
                sim.step().expect("step");
            }
            let kin = &sim.state.bodies.kin;
            let out = kin
                .pos
                .iter()
                .flat_map(|p| [bits(p.x), bits(p.y)])
                .chain(kin.orient.iter().map(|q| bits(q.theta)))
                .chain(sim.state.force.iter().flat_map(|f| [bits(f.x), bits(f.y)]))
                .collect();
            (out, sim.state.neighbors.builds)
        }
        _ => {
            let mut sim = sim.downcast::<Space3>().expect("3D");
            for _ in 0..steps {
                sim.step().expect("step");
            }
            let kin = &sim.state.bodies.kin;
            let out = kin
                .pos
                .iter()
                .chain(&kin.vel)
                .flat_map(|p| [bits(p.x), bits(p.y), bits(p.z)])
                .collect();
            (out, sim.state.neighbors.builds)
        }
    }
}

fn same_with_any_skin(
    shape: &str,
    count: usize,
    phi: f64,
    wide_skin: f64,
    dynamics: impl Fn(f64) -> String,
) {
    let steps = 300;
    let (tight, builds) = run(&scene(shape, count, phi, &dynamics(0.3)), steps);
    let (wide, wide_builds) = run(&scene(shape, count, phi, &dynamics(wide_skin)), steps);
    assert!(
        builds > 3,
        "{shape}: the default skin was rebuilt only {builds} times"
    );
    assert!(
        wide_builds < builds,
        "{shape}: {wide_builds} builds with the wide skin"
    );
    assert!(tight == wide, "{shape}: the runs differ");
}

#[test]
fn heun_runs_do_not_depend_on_the_lists() {
    let heun = |skin: f64| {
        format!(
            "CellList(skin: {skin:?}), SpineContacts, HarmonicRepulsion(k_e: 1.0), \
             MeanFieldDrag(k_d: 1.0), Heun(dt: 0.02)"
        )
    };
    same_with_any_skin("Spherocylinder(alpha: 0.0)", 1024, 0.84, 2.5, heun);
    same_with_any_skin("Spherocylinder(alpha: 1.0)", 300, 0.84, 2.5, heun);
}

#[test]
fn verlet_runs_do_not_depend_on_the_lists() {
    let verlet = |skin: f64| {
        format!(
            "CellList(skin: {skin:?}), PerramWertheim, HarmonicRepulsion(k_e: 1.0), \
             ContactDamping(k_d: 0.5), VelocityVerlet(dt: 0.05)"
        )
    };
    same_with_any_skin("Ellipsoid(alpha: 0.2)", 500, 0.66, 1.2, verlet);
}

#[test]
fn runs_long_enough_to_share_out_are_the_same_on_any_number_of_threads() {
    // Past 8192 candidate pairs the fused pass shares its sums out over threads, past 8192
    // particles the per-particle loops do.
    let text = scene(
        "Spherocylinder(alpha: 1.0)",
        10000,
        0.84,
        "CellList(skin: 0.3), SpineContacts, HarmonicRepulsion(k_e: 1.0), \
         MeanFieldDrag(k_d: 1.0), Heun(dt: 0.02)",
    );
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a pool");
        pool.install(|| run(&text, 60))
    };
    let (one, _) = on(1);
    for threads in [2, 3] {
        assert!(on(threads).0 == one, "{threads} threads differ from one");
    }
}
