//! Checkpoints and resume, end to end through the `tumble` binary: a run stopped and resumed
//! any number of times gives bitwise the results of one run straight through (2D and 3D);
//! SIGTERM stops a run with a checkpoint and a closed trajectory; a run that blows up keeps
//! its last checkpoint and says what happened; corrupt and truncated checkpoints are refused.

mod common;

use common::{out_dir, tumble};
use serde_json::Value;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};
use tumble::record::{self, inspect::inspect};

const SCENE_2D: &str = r#"(
    name: "resume2d",
    seed: 11,
    particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 64, phi: 0.8),
    box: LeesEdwards(strain_rate: 0.01),
    observers: [Nematic, Rotation, Stress, Energy, ContactAngles(bins: 36), DensityCorrelation(layer: 0.5)],
    run: (duration: Steps(300), sample_every: Steps(7), discard: Steps(50), blocks: 4),
    output: (checkpoint: (every: Steps(40)), trajectory: (every: Steps(25))),
)"#;

const SCENE_PURE: &str = r#"(
    name: "resumepure",
    seed: 12,
    particles: Bidisperse(shape: Spherocylinder(alpha: 2.0), count: 64, phi: 0.8),
    box: PureShear(strain_rate: 0.01, aspect: 2.0),
    run: (duration: Steps(200), sample_every: Steps(5), discard: Steps(20), blocks: 4),
    output: (checkpoint: (every: Strain(0.1)), trajectory: (every: Steps(25))),
)"#;

const SCENE_3D: &str = r#"(
    name: "resume3d",
    seed: 4,
    particles: Bidisperse(shape: Ellipsoid(alpha: 0.2), count: 64, phi: 0.6),
    box: LeesEdwards(strain_rate: 0.01),
    observers: [Nematic, Rotation, Stress, Energy, ContactAngles(bins: 36), DensityCorrelation(layer: 0.5)],
    run: (duration: Steps(200), sample_every: Steps(6), discard: Steps(30), blocks: 4),
    output: (checkpoint: (every: Steps(30)), trajectory: (every: Steps(20))),
)"#;

fn run(args: &[&str], dir_args: &[&Path]) -> Output {
    let mut cmd = tumble();
    cmd.args(["run", "-q", "-j", "1"]).args(args);
    for p in dir_args {
        cmd.arg(p);
    }
    cmd.output().expect("tumble runs")
}

fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Every `/state` message of a run's trajectory, over all its segments in order.
fn states(dir: &Path) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    for (_, path) in record::segments(dir) {
        let bytes = fs::read(&path).unwrap();
        for m in mcap::MessageStream::new(&bytes).expect("the segment opens") {
            let m = m.expect("every message reads");
            if m.channel.topic == record::STATE_TOPIC {
                out.push(m.data.into_owned());
            }
        }
    }
    out
}

/// The uninterrupted run of `scene` in `dir/straight`.
fn straight(scene: &Path, dir: &Path) -> PathBuf {
    let out = dir.join("straight");
    let o = run(&["-o"], &[&out, scene]);
    assert!(o.status.success(), "straight run: {}", text(&o));
    out
}

/// Compares a resumed run's results with the uninterrupted run's, bit for bit.
#[track_caller]
fn assert_same(a: &Path, b: &Path) {
    assert_same_frames(a, b, false)
}

/// The step of a `/state` message.
fn frame_step(m: &[u8]) -> u64 {
    record::state::peek_strain(m).expect("a state message").0
}

/// As [`assert_same`]; with `overlap`, frames a later segment writes again (after falling
/// back to an older checkpoint) are dropped from the earlier segment first.
#[track_caller]
fn assert_same_frames(a: &Path, b: &Path, overlap: bool) {
    let csv_a = fs::read(a.join("timeseries.csv")).unwrap();
    let csv_b = fs::read(b.join("timeseries.csv")).unwrap();
    assert!(
        csv_a == csv_b,
        "timeseries.csv differs between {} and {}",
        a.display(),
        b.display()
    );
    // The observers' tables, from their restored accumulators.
    for table in ["contact_angles.csv", "density_correlation.csv"] {
        if a.join(table).exists() {
            assert!(
                fs::read(a.join(table)).unwrap() == fs::read(b.join(table)).unwrap(),
                "{table} differs"
            );
        }
    }
    let sum = |d: &Path| -> Value {
        serde_json::from_slice(&fs::read(d.join("summary.json")).unwrap()).unwrap()
    };
    let (sa, sb) = (sum(a), sum(b));
    assert_eq!(sa["steady_state"], sb["steady_state"]);
    for k in [
        "samples",
        "steps",
        "strain",
        "particles",
        "phi",
        "phi_realised",
        "warnings",
    ] {
        assert_eq!(sa[k], sb[k], "{k}");
    }
    // Every frame, the last one (the final state) included: positions, orientations (2D: the
    // unwrapped angle and the axis), velocities, angular velocities, as raw doubles.
    let (fa, mut fb) = (states(a), states(b));
    if overlap {
        let mut kept: Vec<Vec<u8>> = Vec::new();
        for f in fb {
            while kept.last().is_some_and(|k| frame_step(k) >= frame_step(&f)) {
                kept.pop();
            }
            kept.push(f);
        }
        fb = kept;
    }
    assert!(!fa.is_empty());
    assert_eq!(fa.len(), fb.len(), "number of trajectory frames");
    for (k, (x, y)) in fa.iter().zip(&fb).enumerate() {
        assert!(x == y, "trajectory frame {k} differs");
    }
    // A finished run keeps no checkpoints.
    assert!(tumble::checkpoint::list(b).is_empty());
}

/// Runs `scene` stopped after each of `stops` steps (one invocation each) and resumed to the
/// end; returns the output folder.
fn split(scene: &Path, dir: &Path, name: &str, stops: &[u64]) -> PathBuf {
    let out = dir.join(name);
    for (k, n) in stops.iter().enumerate() {
        let n = n.to_string();
        let o = if k == 0 {
            run(&["--stop-after-steps", &n, "-o"], &[&out, scene])
        } else {
            run(&["--stop-after-steps", &n, "--resume"], &[&out])
        };
        assert_eq!(o.status.code(), Some(5), "stop {k}: {}", text(&o));
        assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));
        assert!(!tumble::checkpoint::list(&out).is_empty());
        assert!(!out.join("summary.json").exists());
    }
    let o = run(&["--resume"], &[&out]);
    assert!(o.status.success(), "final resume: {}", text(&o));
    out
}

fn scene_file(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("scene.ron");
    fs::write(&p, text).unwrap();
    p
}

#[test]
fn resumed_2d_runs_are_bitwise_the_uninterrupted_run() {
    let dir = out_dir("resume2d");
    let scene = scene_file(&dir, SCENE_2D);
    let a = straight(&scene, &dir);
    assert_same(&a, &split(&scene, &dir, "once", &[137]));
    // Off and on the checkpoint and sampling grids, a stop right after a resume, and one at
    // the last step.
    assert_same(&a, &split(&scene, &dir, "many", &[23, 57, 1, 40, 100, 79]));
}

#[test]
fn resumed_pure_shear_runs_are_bitwise_the_uninterrupted_run() {
    let dir = out_dir("resumepure");
    let scene = scene_file(&dir, SCENE_PURE);
    let a = straight(&scene, &dir);
    assert_same(&a, &split(&scene, &dir, "many", &[33, 50, 64]));
}

#[test]
fn resumed_3d_runs_are_bitwise_the_uninterrupted_run() {
    // Velocity Verlet keeps forces evaluated at predicted velocities between steps: the
    // checkpoint carries those velocities, or the dissipative forces would differ.
    let dir = out_dir("resume3d");
    let scene = scene_file(&dir, SCENE_3D);
    let a = straight(&scene, &dir);
    assert_same(&a, &split(&scene, &dir, "once", &[101]));
    assert_same(&a, &split(&scene, &dir, "many", &[17, 21, 30, 1, 90]));
}

#[test]
fn sigterm_stops_with_a_checkpoint_and_a_closed_trajectory() {
    let dir = out_dir("sigterm");
    let scene = scene_file(
        &dir,
        r#"(
            name: "sigterm",
            seed: 2,
            particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 256, phi: 0.8),
            box: LeesEdwards(strain_rate: 1e-3),
            run: (duration: Steps(20000), sample_every: Steps(50)),
            output: (trajectory: (every: Steps(1000), flush_seconds: 0.5)),
        )"#,
    );
    let out = dir.join("stopped");
    let mut child = tumble()
        .args(["run", "-q", "-j", "1", "-o"])
        .arg(&out)
        .arg(&scene)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("tumble starts");
    // Wait until it is well under way (20 rows, step 1000), then send what Slurm sends.
    let started = Instant::now();
    loop {
        let rows = fs::read_to_string(out.join("timeseries.csv"))
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if rows > 20 {
            break;
        }
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        assert!(started.elapsed() < Duration::from_secs(60), "no progress");
        std::thread::sleep(Duration::from_millis(20));
    }
    let kill = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("stopped at step"), "{stderr}");
    let checkpoints = tumble::checkpoint::list(&out);
    assert_eq!(checkpoints.len(), 1, "{checkpoints:?}");
    let step = checkpoints[0].0;
    assert!(step > 0 && step < 20000, "stopped at step {step}");

    // The trajectory was closed properly: complete, indexed, with its outcome.
    let report = inspect(&out.join(record::FILE_NAME)).expect("the trajectory reads");
    assert!(report.end.complete, "{:?}", report.end);
    let outcome = report.outcome.as_ref().expect("an outcome is recorded");
    assert_eq!(outcome.get("status").map(String::as_str), Some("stopped"));
    assert_eq!(outcome.get("last_step"), Some(&step.to_string()));

    // Resumed to the end, it is the run straight through.
    let o = run(&["--resume"], &[&out]);
    assert!(o.status.success(), "{}", text(&o));
    let a = straight(&scene, &dir);
    assert_same(&a, &out);
    // `tumble inspect` on the folder reads the segments as one trajectory.
    let o = tumble().arg("inspect").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let report = String::from_utf8_lossy(&o.stdout);
    assert!(report.contains("segments: 2"), "{report}");
    assert!(report.contains("run: finished"), "{report}");
}

#[test]
fn a_run_that_blows_up_names_the_step_particle_and_a_time_step_and_keeps_its_checkpoint() {
    // Spheres of a random overlapping start at phi = 0.7, inertial, with dt = 0.25: within the
    // limit of one contact (0.73, so `check` accepts it) but far above what a packing
    // tolerates: collisions throw particles by a fifth of their size per step, and a third by
    // step 9.
    let dir = out_dir("blowup");
    let text_of = |dt: f64, steps: u64| {
        format!(
            r#"(
            name: "blowup",
            seed: 3,
            particles: Bidisperse(shape: Ellipsoid(alpha: 0.0), count: 64, phi: 0.7,
                                  start: Overlapping),
            box: LeesEdwards(strain_rate: 0.001),
            dynamics: [CellList(skin: 0.3), PerramWertheim, HarmonicRepulsion(k_e: 1.0),
                       ContactDamping(Q: 2.0), VelocityVerlet(dt: {dt:?})],
            run: (duration: Steps({steps}), sample_every: Steps(1)),
            output: (checkpoint: (every: Steps(2))),
        )"#
        )
    };
    let scene = scene_file(&dir, &text_of(0.25, 400));
    let out = dir.join("out");
    let o = run(&["-o"], &[&out, &scene]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    let stderr = String::from_utf8_lossy(&o.stderr);
    for needle in [
        "step 9",
        "particle 34",
        "after largest moves of",
        "too large",
        "dt = ",
        "checkpoint",
        "is kept",
    ] {
        assert!(
            stderr.contains(needle),
            "{needle:?} missing from:\n{stderr}"
        );
    }
    let checkpoints = tumble::checkpoint::list(&out);
    assert_eq!(
        checkpoints.iter().map(|c| c.0).collect::<Vec<_>>(),
        vec![8, 6]
    );
    let error = fs::read_to_string(out.join("error.txt")).unwrap();
    assert!(error.contains("step 9"), "{error}");
    // The last good state is the state before the failing step: inside the box.
    let last = fs::read_to_string(out.join("last_good_state.csv")).unwrap();
    assert_eq!(last.lines().count(), 65, "{last}");
    assert!(!out.join("summary.json").exists());
    // The time step the message suggests runs the scene well past the failure.
    let at = error.find("; dt = ").unwrap() + "; dt = ".len();
    let dt: f64 = error[at..]
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(dt < 0.25, "{error}");
    let steps = (20.0 / dt).ceil() as u64;
    let fine = scene_file(&dir, &text_of(dt, steps));
    let o = run(&["--overwrite", "-o"], &[&out, &fine]);
    assert!(o.status.success(), "dt = {dt}: {}", text(&o));
}

#[test]
fn corrupt_and_truncated_checkpoints_are_refused() {
    let dir = out_dir("corrupt");
    let scene = scene_file(&dir, SCENE_2D);
    let a = straight(&scene, &dir);

    // A flipped byte in the newest checkpoint: refused, and the older one is used.
    let out = dir.join("flipped");
    let o = run(&["--stop-after-steps", "130", "-o"], &[&out, &scene]);
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
    let cps = tumble::checkpoint::list(&out);
    assert_eq!(cps.iter().map(|c| c.0).collect::<Vec<_>>(), vec![130, 120]);
    let mut bytes = fs::read(&cps[0].1).unwrap();
    let at = bytes.len() / 2;
    bytes[at] ^= 0x10;
    fs::write(&cps[0].1, &bytes).unwrap();
    let o = tumble()
        .args(["run", "-j", "1", "--resume"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("corrupt"), "{stderr}");
    assert!(stderr.contains("older checkpoint"), "{stderr}");
    // The trajectory segment of the first part has frames past step 120, written again.
    assert_same_frames(&a, &out, true);

    // Both truncated: nothing to resume from, and the reason for each.
    let out = dir.join("truncated");
    let o = run(&["--stop-after-steps", "130", "-o"], &[&out, &scene]);
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
    for (_, path) in tumble::checkpoint::list(&out) {
        let bytes = fs::read(&path).unwrap();
        fs::write(&path, &bytes[..bytes.len() - 100]).unwrap();
    }
    let o = run(&["--resume"], &[&out]);
    assert_eq!(o.status.code(), Some(6), "{}", text(&o));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("no usable checkpoint"), "{stderr}");
    assert!(stderr.contains("truncated"), "{stderr}");
    assert!(!out.join("summary.json").exists());

    // A folder that holds no run, and one that holds a finished run.
    let o = run(&["--resume"], &[&dir.join("nothing-here")]);
    assert_eq!(o.status.code(), Some(6), "{}", text(&o));
    let o = run(&["--resume"], &[&a]);
    assert_eq!(o.status.code(), Some(6), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("finished"));
}

#[test]
fn a_write_error_stops_the_run_with_the_path_and_keeps_the_checkpoints() {
    // A file-size limit stands in for a full disk: the time series outgrows 96 kB.
    let dir = out_dir("fsize");
    let scene = scene_file(
        &dir,
        r#"(
            name: "fsize",
            particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 64, phi: 0.8),
            box: LeesEdwards(strain_rate: 0.01),
            run: (duration: Steps(3000), sample_every: Steps(1)),
            output: (checkpoint: (every: Steps(50))),
        )"#,
    );
    let out = dir.join("out");
    let o = std::process::Command::new("bash")
        .arg("-c")
        .arg(format!(
            "ulimit -f 96 && exec {} run -q -j 1 -o {} {}",
            env!("CARGO_BIN_EXE_tumble"),
            out.display(),
            scene.display()
        ))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(4), "{}", text(&o));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("timeseries.csv"), "{stderr}");
    let checkpoints = tumble::checkpoint::list(&out);
    assert_eq!(checkpoints.len(), 2, "{checkpoints:?}");
    assert!(!out.join("summary.json").exists());
    // Once there is room again, the run continues from its last checkpoint to the end.
    let o = run(&["--resume"], &[&out]);
    assert!(o.status.success(), "{}", text(&o));
    let a = straight(&scene, &dir);
    assert_eq!(
        fs::read(a.join("timeseries.csv")).unwrap(),
        fs::read(out.join("timeseries.csv")).unwrap()
    );
}

#[test]
fn wall_time_cadence_checkpoints_on_its_step_grid() {
    // Wall-time checkpoints are taken at the first multiple of 64 steps after the interval:
    // with a microsecond interval, at every one.
    let dir = out_dir("walltime");
    let scene = scene_file(
        &dir,
        &SCENE_2D.replace("every: Steps(40)", "every: Seconds(0.000001)"),
    );
    let out = dir.join("out");
    let o = run(&["--stop-after-steps", "200", "-o"], &[&out, &scene]);
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
    let steps: Vec<u64> = tumble::checkpoint::list(&out).iter().map(|c| c.0).collect();
    assert_eq!(steps, vec![200, 192]);
}

#[test]
fn checkpoint_cadences_are_checked_with_their_place_in_the_file() {
    let cases = [
        (
            "every: Steps(40)",
            "every: Steps(0)",
            "Steps(0) is not accepted",
        ),
        (
            "every: Steps(40)",
            "every: Seconds(-1.0)",
            "Seconds(-1) is not accepted",
        ),
        (
            "every: Steps(40)",
            "every: Strain(-0.5)",
            "Strain(-0.5) is not accepted",
        ),
        (
            "every: Steps(40)",
            "every: Strain(1e-9)",
            "shorter than one step",
        ),
        ("every: Steps(40)", "every: Steps(40), keep: 3", "keep"),
    ];
    for (from, to, needle) in cases {
        let text = SCENE_2D.replace(from, to);
        let err = tumble::scene::parse(&text, Path::new("cp.ron"))
            .expect_err(to)
            .to_string();
        assert!(err.contains(needle), "{to}: {err}");
        assert!(err.starts_with("error: cp.ron:8:"), "{to}: {err}");
    }
    // A span in strain needs a strain rate.
    let still = SCENE_2D
        .replace("LeesEdwards(strain_rate: 0.01)", "Still")
        .replace("every: Steps(40)", "every: Strain(0.1)");
    let err = tumble::scene::parse(&still, Path::new("cp.ron"))
        .expect_err("strain in a still box")
        .to_string();
    assert!(err.contains("output.checkpoint.every"), "{err}");
}

#[test]
fn a_resumed_run_reports_its_segments_speed_and_the_whole_runs_wall_time() {
    let dir = out_dir("speed");
    let scene = scene_file(&dir, &SCENE_2D.replace("phi: 0.8", "phi: 0.82"));
    let out = split(&scene, &dir, "split", &[100, 120]);
    let summary: Value =
        serde_json::from_slice(&fs::read(out.join("summary.json")).unwrap()).unwrap();
    let perf = &summary["performance"];
    // Three segments; the last ran steps 220 to 300.
    assert_eq!(perf["segments"], 3, "{perf}");
    assert_eq!(perf["segment_first_step"], 220, "{perf}");
    assert_eq!(perf["segment_steps"], 80, "{perf}");
    let wall = perf["wall_seconds"].as_f64().unwrap();
    let total = perf["total_wall_seconds"].as_f64().unwrap();
    // The segment's speed is its own steps over its own time.
    let rate = perf["particle_steps_per_second"].as_f64().unwrap();
    let expected = 80.0 * 64.0 / wall;
    assert!((rate - expected).abs() <= 1e-9 * expected, "{perf}");
    assert!(total > wall, "the earlier segments count: {perf}");
    // The packing fraction as the scene gave it, and as realised.
    assert_eq!(summary["phi"], 0.82, "{summary}");
    let realised = summary["phi_realised"].as_f64().unwrap();
    assert!((realised - 0.82).abs() < 1e-12, "{summary}");
    // A run straight through is one segment, whose speed is the run's.
    let a = straight(&scene, &dir);
    let summary: Value =
        serde_json::from_slice(&fs::read(a.join("summary.json")).unwrap()).unwrap();
    let perf = &summary["performance"];
    assert_eq!(perf["segments"], 1);
    assert_eq!(perf["segment_steps"], 300);
    assert_eq!(perf["wall_seconds"], perf["total_wall_seconds"]);
}
