//! Throughput of the spine closest-points kernel on pairs typical of a dense packing of
//! alpha = 1 spherocylinders (half length 0.5, centers within about 2 of each other).

use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::DVec2;
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use tumble_systems::narrowphase::spine::closest_points;

const PAIRS: usize = 4096;

struct Pair {
    ci: DVec2,
    ui: DVec2,
    cj: DVec2,
    uj: DVec2,
}

fn pairs() -> Vec<Pair> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0xbe7c);
    let mut uniform = move || (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    (0..PAIRS)
        .map(|_| {
            let ci = DVec2::new(10.0 * uniform(), 10.0 * uniform());
            let offset = DVec2::new(4.0 * uniform() - 2.0, 4.0 * uniform() - 2.0);
            let ai = std::f64::consts::TAU * uniform();
            let aj = std::f64::consts::TAU * uniform();
            Pair {
                ci,
                ui: DVec2::new(ai.cos(), ai.sin()),
                cj: ci + offset,
                uj: DVec2::new(aj.cos(), aj.sin()),
            }
        })
        .collect()
}

/// Sums every output so that no part of the kernel can be optimised away.
#[inline]
fn sweep(pairs: &[Pair], h: f64) -> f64 {
    pairs
        .iter()
        .map(|p| {
            let c = closest_points(p.ci, p.ui, h, p.cj, p.uj, h);
            c.dist2 + c.si + c.sj + c.d.x
        })
        .sum()
}

fn bench(c: &mut Criterion) {
    let pairs = pairs();
    let h = 0.5;

    // A plain timing beside criterion's, to print the per-pair figure directly.
    let reps = 2000;
    let start = Instant::now();
    let mut acc = 0.0;
    for _ in 0..reps {
        acc += sweep(black_box(&pairs), black_box(h));
    }
    let ns = start.elapsed().as_secs_f64() * 1e9 / (reps * PAIRS) as f64;
    println!(
        "spine closest_points: {ns:.2} ns/pair, {:.3e} pairs/s (checksum {acc:.3})",
        1e9 / ns
    );

    let mut group = c.benchmark_group("spine");
    group.throughput(Throughput::Elements(PAIRS as u64));
    group.bench_function("closest_points_4096", |b| {
        b.iter(|| sweep(black_box(&pairs), black_box(h)))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
