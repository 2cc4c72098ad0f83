//! The cost of recording a trajectory: one frame (Foxglove scene, full state and an
//! observables row, zstd-compressed into the file) against the 1000 steps it stands for, at
//! N = 1024 sheared spherocylinders on one thread; `cargo bench --bench record`.
//!
//! Criterion times a frame and a step; a closing report prints bytes per frame (file size
//! over frames, summary included) and the overhead of a frame every 1000 steps, both from
//! those per-item times and end to end (20 000 steps with and without recording).

use criterion::{Criterion, Throughput};
use std::path::Path;
use std::time::{Duration, Instant};
use tumble::model::{build_2d, Simulation};
use tumble::record::{Cadence, Recorder};
use tumble::scene::Resolved;
use tumble_systems::space::Space2;

const N: usize = 1024;
const EVERY: u64 = 1000;

fn sheared_packing() -> (Resolved, Simulation<Space2>) {
    let text = format!(
        "(particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: {N}, phi: 0.84),
          box: LeesEdwards(strain_rate: 1e-5), run: (duration: Steps(1000000)),
          output: (trajectory: (every: Steps({EVERY}))))"
    );
    let resolved = tumble::scene::parse(&text, Path::new("bench.ron")).expect("valid scene");
    let mut sim = build_2d(&resolved).expect("builds");
    for _ in 0..3000 {
        sim.step().expect("warm-up step");
    }
    sim.prepare().expect("prepare");
    (resolved, sim)
}

fn recorder(resolved: &Resolved, sim: &Simulation<Space2>, path: &Path) -> Recorder {
    let mut header = vec!["step", "time", "strain"];
    header.extend(sim.columns());
    let cadence = Cadence {
        every: EVERY,
        last_step: u64::MAX,
        flush_interval: Duration::from_secs(2),
    };
    Recorder::create(path, resolved, &sim.state, &header, cadence).expect("recorder")
}

fn row(sim: &Simulation<Space2>) -> Vec<f64> {
    let mut row = vec![
        sim.state.clock.step as f64,
        sim.state.clock.time(),
        sim.state.strain(),
    ];
    row.extend(std::iter::repeat_n(0.123456789, sim.columns().len()));
    row
}

fn main() {
    // Per-core figures, as in the step2d bench.
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global();
    let dir = std::env::temp_dir().join(format!("tumble-bench-record-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let (resolved, mut sim) = sheared_packing();
    let row = row(&sim);

    let mut c = Criterion::default().configure_from_args();
    {
        let mut group = c.benchmark_group("record_n1024");
        group.warm_up_time(Duration::from_secs(1));
        group.measurement_time(Duration::from_secs(4));
        group.sample_size(20);
        let mut rec = recorder(&resolved, &sim, &dir.join("criterion.mcap"));
        group.throughput(Throughput::Elements(1));
        group.bench_function("frame", |b| {
            b.iter(|| {
                rec.observables(&row).expect("observables");
                rec.frame(&sim.state).expect("frame")
            })
        });
        group.throughput(Throughput::Elements(N as u64));
        group.bench_function("step", |b| b.iter(|| sim.step().expect("step")));
        group.finish();
        rec.finish(&sim.state, None).expect("finish");
    }
    c.final_summary();

    // The report: times measured here, directly, so it can be read without criterion.
    sim.prepare().expect("prepare");
    let mut rec = recorder(&resolved, &sim, &dir.join("frames.mcap"));
    let frames = 40;
    let t = Instant::now();
    for _ in 0..frames {
        rec.observables(&row).expect("observables");
        rec.frame(&sim.state).expect("frame");
    }
    let per_frame = t.elapsed().as_secs_f64() / frames as f64;
    let empty = {
        let r = recorder(&resolved, &sim, &dir.join("empty.mcap"));
        r.finish(&sim.state, None).expect("finish").bytes
    };
    let done = rec.finish(&sim.state, None).expect("finish");
    let bytes_per_frame = (done.bytes - empty) as f64 / frames as f64;

    let steps = 20 * EVERY;
    let time_run = |sim: &mut Simulation<Space2>, rec: Option<&mut Recorder>| {
        let t = Instant::now();
        let mut rec = rec;
        for s in 0..steps {
            sim.prepare().expect("prepare");
            if let Some(r) = rec.as_deref_mut() {
                let sampled = s % 100 == 0;
                r.on_step(&sim.state, sim.state.clock.step, sampled.then_some(&row[..]));
            }
            sim.advance().expect("advance");
        }
        t.elapsed().as_secs_f64()
    };
    let plain = time_run(&mut sim, None);
    let mut rec = recorder(&resolved, &sim, &dir.join("run.mcap"));
    let recorded = time_run(&mut sim, Some(&mut rec));
    let plain_again = time_run(&mut sim, None);
    rec.finish(&sim.state, None).expect("finish");
    let per_step = 0.5 * (plain + plain_again) / steps as f64;

    println!("\nrecording at N = {N}, a frame every {EVERY} steps, one thread:");
    println!(
        "  bytes per frame: {:.0} (scene + state + one observables row, zstd; raw state {} bytes)",
        bytes_per_frame,
        72 + 8 * N * (2 * 2 + 3 + 1 + 2) + N
    );
    println!(
        "  frame {:.2} ms, step {:.3} ms: overhead {:.2}% of run time",
        per_frame * 1e3,
        per_step * 1e3,
        100.0 * per_frame / (EVERY as f64 * per_step)
    );
    println!(
        "  end to end, {steps} steps: {:.2} s plain (mean of two), {:.2} s recording: {:+.2}%",
        0.5 * (plain + plain_again),
        recorded,
        100.0 * (recorded / (0.5 * (plain + plain_again)) - 1.0)
    );
    let _ = std::fs::remove_dir_all(&dir);
}
