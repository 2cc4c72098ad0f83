//! Whole steps of every case of the speed targets, as `tumble run` runs them: the pre-step
//! broadphase, both Heun stages (or the velocity-Verlet step), observed at the cadence of a
//! sample every 1000 steps (an unobserved step lists no contacts and sums no energy or virial).
//! Throughput is in particle-steps per second:
//!
//! ```sh
//! cargo bench --bench targets              # every case
//! cargo bench --bench targets -- disks     # the cases whose name matches
//! ```
//!
//! Each case starts from the scene's random packing and is sheared for a while first, so that
//! the contact network is that of a dense sheared packing; one worker thread unless the case
//! says otherwise (the threads run in a pool of their own).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::path::Path;
use std::time::Duration;
use tumble::model::{build, AnySimulation};

/// Steps between observed steps, as for a scene's samples.
const OBSERVE_EVERY: u64 = 1000;

struct Case {
    name: &'static str,
    shape: &'static str,
    count: usize,
    phi: f64,
    rate: f64,
    threads: usize,
    warm_up: usize,
}

fn scene(case: &Case) -> String {
    let dynamics = if case.shape.starts_with("Ellipsoid") {
        "CellList(skin: 0.3), PerramWertheim, HarmonicRepulsion(k_e: 1.0), \
         ContactDamping(k_d: 0.5), VelocityVerlet(dt: 0.05)"
    } else {
        "CellList(skin: 0.3), SpineContacts, HarmonicRepulsion(k_e: 1.0), \
         MeanFieldDrag(k_d: 1.0), Heun(dt: 0.02)"
    };
    format!(
        "(particles: Bidisperse(shape: {}, count: {}, phi: {}),
          box: LeesEdwards(strain_rate: {}), dynamics: [{dynamics}],
          run: (duration: Steps(100000000)))",
        case.shape, case.count, case.phi, case.rate
    )
}

/// One step of either dimension, observed or not.
fn step(model: &mut Box<dyn AnySimulation>, observed: bool) {
    model.observe_next(observed);
    model.step().expect("step");
}

fn targets(c: &mut Criterion) {
    let alpha1 = "Spherocylinder(alpha: 1.0)";
    let cases = [
        Case {
            name: "disks",
            shape: "Spherocylinder(alpha: 0.0)",
            count: 1024,
            phi: 0.84,
            rate: 1e-4,
            threads: 1,
            warm_up: 3000,
        },
        Case {
            name: "alpha0.001",
            shape: "Spherocylinder(alpha: 0.001)",
            count: 1024,
            phi: 0.84,
            rate: 1e-4,
            threads: 1,
            warm_up: 3000,
        },
        Case {
            name: "alpha1",
            shape: alpha1,
            count: 1024,
            phi: 0.84,
            rate: 1e-4,
            threads: 1,
            warm_up: 3000,
        },
        Case {
            name: "ellipsoids",
            shape: "Ellipsoid(alpha: 0.2)",
            count: 512,
            phi: 0.65,
            rate: 2e-4,
            threads: 1,
            warm_up: 3000,
        },
        Case {
            name: "ellipsoids",
            shape: "Ellipsoid(alpha: 0.2)",
            count: 1024,
            phi: 0.65,
            rate: 2e-4,
            threads: 1,
            warm_up: 3000,
        },
        Case {
            name: "alpha1",
            shape: alpha1,
            count: 16384,
            phi: 0.84,
            rate: 1e-4,
            threads: 1,
            warm_up: 600,
        },
        Case {
            name: "alpha1",
            shape: alpha1,
            count: 65536,
            phi: 0.84,
            rate: 1e-4,
            threads: 1,
            warm_up: 300,
        },
        Case {
            name: "alpha1_2threads",
            shape: alpha1,
            count: 16384,
            phi: 0.84,
            rate: 1e-4,
            threads: 2,
            warm_up: 600,
        },
    ];
    for case in &cases {
        let id = format!("{}/{}", case.name, case.count);
        // Skip the set-up of a case criterion's filter leaves out.
        if let Some(filter) = std::env::args().skip(1).find(|a| !a.starts_with('-')) {
            if !id.contains(&filter) {
                continue;
            }
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(case.threads)
            .build()
            .expect("a thread pool");
        let resolved = tumble::scene::parse(&scene(case), Path::new("bench.ron")).expect("valid");
        let mut model = build(&resolved).expect("builds");
        pool.install(|| {
            for _ in 0..case.warm_up {
                step(&mut model, false);
            }
        });
        let mut group = c.benchmark_group(case.name);
        group.warm_up_time(Duration::from_secs(1));
        group.measurement_time(Duration::from_secs(if case.count > 4096 { 8 } else { 4 }));
        group.sample_size(10);
        group.throughput(Throughput::Elements(case.count as u64));
        let mut k = 0u64;
        group.bench_function(BenchmarkId::from_parameter(case.count), |b| {
            b.iter(|| {
                k += 1;
                pool.install(|| step(&mut model, k % OBSERVE_EVERY == 0));
            })
        });
        group.finish();
    }
}

criterion_group!(benches, targets);
criterion_main!(benches);
