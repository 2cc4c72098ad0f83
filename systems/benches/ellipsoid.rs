//! Throughput of the Perram-Wertheim kernel on the pairs the engine actually sees: bidisperse
//! prolate ellipsoids at alpha = 0.2 (the model's shapes), random orientations, separations
//! set so that delta is uniform in [0.9, 1.1] (the broadphase has already rejected far pairs).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::{DMat3, DQuat, DVec3};
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use std::hint::black_box;
use tumble_systems::narrowphase::ellipsoid::{inverse_shape_matrix, perram_wertheim};

const PAIRS: usize = 1024;

fn unif(rng: &mut Xoshiro256PlusPlus) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

fn rand_quat(rng: &mut Xoshiro256PlusPlus) -> DQuat {
    let (u1, u2, u3) = (unif(rng), unif(rng), unif(rng));
    let tau = std::f64::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    DQuat::from_xyzw(
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
        b * (tau * u3).cos(),
    )
}

fn rand_unit(rng: &mut Xoshiro256PlusPlus) -> DVec3 {
    loop {
        let v = DVec3::new(unif(rng), unif(rng), unif(rng)) * 2.0 - 1.0;
        let l2 = v.length_squared();
        if l2 > 1e-4 && l2 <= 1.0 {
            return v / l2.sqrt();
        }
    }
}

type Pair = (DVec3, DMat3, DVec3, DMat3);

fn pairs(alpha: f64) -> Vec<Pair> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0xbe4c_0001);
    let small = 0.5
        * DVec3::new(
            (1.0 + alpha).powf(2.0 / 3.0),
            (1.0 + alpha).powf(-1.0 / 3.0),
            (1.0 + alpha).powf(-1.0 / 3.0),
        );
    let shape = |rng: &mut Xoshiro256PlusPlus| {
        let b = if unif(rng) < 0.5 { small } else { 1.4 * small };
        inverse_shape_matrix(rand_quat(rng), b)
    };
    (0..PAIRS)
        .map(|_| {
            let (ai, aj) = (shape(&mut rng), shape(&mut rng));
            let ri = DVec3::new(unif(&mut rng), unif(&mut rng), unif(&mut rng)) * 20.0;
            let n = rand_unit(&mut rng);
            // delta is homogeneous of degree one in r_j - r_i, so one call at unit distance
            // fixes the separation that gives the target delta exactly.
            let unit = perram_wertheim(ri, ai, ri + n, aj).delta;
            let target = 0.9 + 0.2 * unif(&mut rng);
            (ri, ai, ri + (target / unit) * n, aj)
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let set = pairs(0.2);
    let mut group = c.benchmark_group("perram_wertheim");
    group.throughput(Throughput::Elements(PAIRS as u64));
    group.bench_function("prolate_alpha0.2_near_contact", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for &(ri, ai, rj, aj) in black_box(&set) {
                let c = perram_wertheim(ri, ai, rj, aj);
                acc += c.delta + c.grad_i.x + c.point.y + c.normal.z;
            }
            acc
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
