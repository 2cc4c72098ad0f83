//! Whole 3D steps (broadphase upkeep, the Perram-Wertheim narrowphase, elastic and collisional
//! forces, one velocity-Verlet step) of sheared prolate ellipsoids: the paper's 3D model at
//! N = 1024, phi = 0.65, alpha = 0.2.
//!
//! Throughput is reported in particle-steps per second, on one thread:
//! `cargo bench --bench step3d`. The random start is first relaxed and sheared so that the
//! contact network is that of a dense sheared packing.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::path::Path;
use std::time::Duration;
use tumble::model::{build_3d, Simulation};
use tumble_systems::space::Space3;

fn sheared_packing(n: usize, phi: f64, alpha: f64, rate: f64) -> Simulation<Space3> {
    let text = format!(
        "(particles: Bidisperse(shape: Ellipsoid(alpha: {alpha}), count: {n}, phi: {phi}),
          box: LeesEdwards(strain_rate: {rate}), run: (duration: Steps(1000000)))"
    );
    let resolved = tumble::scene::parse(&text, Path::new("bench.ron")).expect("valid scene");
    let mut sim = build_3d(&resolved).expect("builds");
    for _ in 0..4000 {
        sim.step().expect("warm-up step");
    }
    sim
}

fn whole_step(c: &mut Criterion) {
    // Per-core figures: one worker thread (ignored if a pool already exists).
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global();
    let n = 1024;
    let mut sim = sheared_packing(n, 0.65, 0.2, 1e-4);
    let mut group = c.benchmark_group("step3d_alpha0.2_phi0.65");
    group.warm_up_time(Duration::from_secs(1));
    group.measurement_time(Duration::from_secs(5));
    group.sample_size(20);
    group.throughput(Throughput::Elements(n as u64));
    group.bench_function("1024", |b| b.iter(|| sim.step().expect("step")));
    group.finish();
    let contacts = sim.state.contacts.len() as f64 / n as f64;
    eprintln!(
        "after the bench: {:.2} contacts per particle, {} candidate pairs, {} list builds",
        2.0 * contacts,
        sim.state.neighbors.pairs.len(),
        sim.state.neighbors.builds
    );
}

criterion_group!(benches, whole_step);
criterion_main!(benches);
