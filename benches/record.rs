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
    // Per-core figures, as in the targets bench.
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global();
    let dir = std::env::temp_dir().join(format!("tumble-bench-record-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let (resolved, mut sim) = sheared_packing();
    let row = row(&sim);

    // Distinct states 1000 steps apart: frames of one repeated state would compress to
    // nothing and flatter both size and time.
    let mut states = Vec::new();
    for _ in 0..16 {
        for _ in 0..EVERY {
            sim.step().expect("step");
        }
        sim.prepare().expect("prepare");
        states.push(sim.state.bodies.kin.clone());
    }

    let mut c = Criterion::default().configure_from_args();
    {
        let mut group = c.benchmark_group("record_n1024");
        group.warm_up_time(Duration::from_secs(1));
        group.measurement_time(Duration::from_secs(4));
        group.sample_size(20);
        let mut rec = recorder(&resolved, &sim, &dir.join("criterion.mcap"));
        let mut k = 0;
        group.throughput(Throughput::Elements(1));
        group.bench_function("frame", |b| {
            b.iter(|| {
                sim.state.bodies.kin.clone_from(&states[k % states.len()]);
                k += 1;
                rec.observables(&row).expect("observables");
                rec.frame(&sim.state).expect("frame")
            })
        });
        rec.finish(&sim.state, None).expect("finish");
        group.throughput(Throughput::Elements(N as u64));
        group.bench_function("step", |b| b.iter(|| sim.step().expect("step")));
        group.finish();
    }
    c.final_summary();

    // End to end, as `tumble run` does it: 20 frames over 20 000 steps, an observables row
    // every 100 steps; the time inside the recorder is measured too.
    let steps = 20 * EVERY;
    let time_run = |sim: &mut Simulation<Space2>, mut rec: Option<&mut Recorder>| {
        let t = Instant::now();
        let mut inside = Duration::ZERO;
        for _ in 0..steps {
            sim.prepare().expect("prepare");
            if let Some(r) = rec.as_deref_mut() {
                let step = sim.state.clock.step;
                let sampled = step % 100 == 0;
                let t = Instant::now();
                r.on_step(&sim.state, step, sampled.then_some(&row[..]));
                inside += t.elapsed();
            }
            sim.advance().expect("advance");
        }
        (t.elapsed().as_secs_f64(), inside.as_secs_f64())
    };
    let empty = recorder(&resolved, &sim, &dir.join("empty.mcap"))
        .finish(&sim.state, None)
        .expect("finish")
        .bytes;
    let (plain, _) = time_run(&mut sim, None);
    let mut rec = recorder(&resolved, &sim, &dir.join("run.mcap"));
    let (recorded, inside) = time_run(&mut sim, Some(&mut rec));
    let (plain_again, _) = time_run(&mut sim, None);
    let done = rec.finish(&sim.state, None).expect("finish");
    let plain = 0.5 * (plain + plain_again);

    println!("\nrecording at N = {N}, a frame every {EVERY} steps, one thread, {steps} steps:");
    println!(
        "  {} frames and {} observables rows, {} bytes over an empty recording: {:.0} bytes per frame \
         (raw state alone {} bytes)",
        done.frames,
        done.samples,
        done.bytes - empty,
        (done.bytes - empty) as f64 / done.frames as f64,
        72 + 8 * N * (2 * 2 + 3 + 1 + 2) + N
    );
    println!(
        "  time in the recorder {:.1} ms per frame: {:.2}% of the {:.2} s the steps took",
        1e3 * inside / done.frames as f64,
        100.0 * inside / (recorded - inside),
        recorded - inside
    );
    println!(
        "  wall time {:.2} s recording vs {:.2} s plain (mean of a run before and after): {:+.2}%",
        recorded,
        plain,
        100.0 * (recorded / plain - 1.0)
    );
    let _ = std::fs::remove_dir_all(&dir);
}
