//! Whole 2D steps (both Heun stages, broadphase upkeep included) of sheared spherocylinders.
//!
//! Throughput is reported in particle-steps per second, on one thread:
//! `cargo bench --bench step2d`. The configuration is first relaxed and sheared for a while
//! so that the contact network is that of a dense sheared packing, not of the random start.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::path::Path;
use std::time::Duration;
use tumble::model::{build_2d, Simulation};
use tumble_systems::space::Space2;

fn sheared_packing(n: usize, phi: f64, alpha: f64, rate: f64) -> Simulation<Space2> {
    let text = format!(
        "(particles: Bidisperse(shape: Spherocylinder(alpha: {alpha}), count: {n}, phi: {phi}),
          box: LeesEdwards(strain_rate: {rate}), run: (duration: Steps(1000000)))"
    );
    let resolved = tumble::scene::parse(&text, Path::new("bench.ron")).expect("valid scene");
    let mut sim = build_2d(&resolved).expect("builds");
    for _ in 0..3000 {
        sim.step().expect("warm-up step");
    }
    sim
}

fn whole_step(c: &mut Criterion) {
    // Per-core figures: one worker thread (ignored if a pool already exists).
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global();
    {
        let mut group = c.benchmark_group("step2d_alpha1_phi0.84");
        group.warm_up_time(Duration::from_secs(1));
        group.measurement_time(Duration::from_secs(4));
        group.sample_size(20);
        for n in [256usize, 1024, 4096, 16384] {
            let mut sim = sheared_packing(n, 0.84, 1.0, 1e-5);
            group.throughput(Throughput::Elements(n as u64));
            group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
                b.iter(|| sim.step().expect("step"))
            });
        }
        group.finish();
        let mut group = c.benchmark_group("step2d_disks_phi0.84");
        group.warm_up_time(Duration::from_secs(1));
        group.measurement_time(Duration::from_secs(3));
        group.sample_size(20);
        let mut sim = sheared_packing(1024, 0.84, 0.0, 1e-5);
        group.throughput(Throughput::Elements(1024));
        group.bench_function("1024", |b| b.iter(|| sim.step().expect("step")));
        group.finish();
    }
}

criterion_group!(benches, whole_step);
criterion_main!(benches);
