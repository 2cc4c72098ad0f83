//! The public API (`tumble::api`): scenes as `tumble check` sees them, stepping bitwise the
//! same as `tumble run`, validated state changes, trajectories over segments, the example.

mod common;

#[allow(dead_code)]
#[path = "../examples/api.rs"]
mod example;

use common::{out_dir, tumble};
use std::path::Path;
use tumble::api::{Error, Field, FieldValue, RunOptions, Scene, Simulation, Trajectory};
use tumble::scene::{BoxSpec, Particles, ShapeSpec, Span, Start};

/// 48 sheared spherocylinders, 1000 steps, a sample every 20 and a frame every 100.
const SCENE_2D: &str = r#"(
    name: "api2d",
    seed: 5,
    particles: Bidisperse(shape: Spherocylinder(alpha: 1.5), count: 48, phi: 0.8),
    box: LeesEdwards(strain_rate: 1e-2),
    run: (duration: Steps(1000), sample_every: Steps(20)),
    output: (trajectory: (every: Steps(100))),
)"#;

/// 64 ellipsoids, inertial.
const SCENE_3D: &str = r#"(
    name: "api3d",
    seed: 2,
    particles: Bidisperse(shape: Ellipsoid(alpha: 0.5), count: 64, phi: 0.4),
    box: LeesEdwards(strain_rate: 1e-2),
    run: (duration: Steps(200), sample_every: Steps(10)),
)"#;

fn csv_rows(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect()
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn the_example_runs() {
    let dir = out_dir("api-example");
    example::example(&dir.join("out")).expect("the example runs");
    assert!(dir.join("out/summary.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn scene_errors_are_those_tumble_check_prints() {
    let dir = out_dir("api-check");
    let path = dir.join("bad.ron");
    let text = SCENE_2D
        .replace("phi: 0.8", "phi: 1.5")
        .replace("count: 48", "count: 47");
    std::fs::write(&path, &text).unwrap();
    let cli = tumble().arg("check").arg(&path).output().unwrap();
    assert_eq!(cli.status.code(), Some(2));
    let err = Scene::load(&path).unwrap().check().unwrap_err();
    assert_eq!(err.exit_status(), 2);
    assert_eq!(format!("{err}\n"), String::from_utf8_lossy(&cli.stderr));
    let Error::Scene(list) = &err else {
        panic!("{err:?}")
    };
    let fields: Vec<&str> = list.0.iter().map(|e| e.field.as_str()).collect();
    assert_eq!(fields, ["particles.count", "particles.phi"]);
    // Where `tumble check` points: the key in the file.
    let line = text.lines().nth(3).unwrap();
    assert_eq!(list.0[1].position, Some((4, line.find("phi").unwrap() + 1)));
    assert!(list.0[1].message.contains("strictly between 0 and 1"));

    // A parse error carries its position too.
    let err = Scene::from_ron(&SCENE_2D.replace("seed: 5", "sead: 5")).unwrap_err();
    assert!(err.to_string().contains("<scene>:3:5"), "{err}");
    assert!(err.to_string().contains("sead"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn built_scenes_are_their_ron_and_replace_sets_fields() {
    let from_ron = Scene::from_ron(SCENE_2D).unwrap();
    let built = Scene::builder()
        .name("api2d")
        .seed(5)
        .particles(Particles::Bidisperse {
            shape: ShapeSpec::Spherocylinder { alpha: 1.5 },
            count: 48,
            phi: 0.8,
            size_ratio: 1.4,
            start: Start::default(),
        })
        .sim_box(BoxSpec::LeesEdwards { strain_rate: 1e-2 })
        .run(from_ron.spec().run.clone())
        .output(from_ron.spec().output.clone())
        .build()
        .unwrap();
    assert_eq!(built.spec(), from_ron.spec());
    assert_eq!(
        Scene::from_ron(&built.to_ron()).unwrap().spec(),
        built.spec()
    );
    assert_eq!(
        Scene::from_json(&built.to_json()).unwrap().spec(),
        built.spec()
    );
    assert_eq!(
        built.check().unwrap().resolved_ron,
        from_ron.check().unwrap().resolved_ron
    );

    let missing = Scene::builder().seed(1).build().unwrap_err().to_string();
    for f in ["particles", "box", "run"] {
        assert!(
            missing.contains(&format!("missing field `{f}`")),
            "{missing}"
        );
    }
    let unknown = Scene::from_json(r#"{"sead": 2}"#).unwrap_err();
    assert!(unknown.to_string().contains("sead"), "{unknown}");

    let changed = from_ron
        .replace(Field::Phi, FieldValue::Real(0.7))
        .unwrap()
        .replace(Field::Seed, FieldValue::Integer(9))
        .unwrap()
        .replace(Field::Dt, FieldValue::Real(0.01))
        .unwrap()
        .replace(Field::Duration, FieldValue::Span(Span::Steps(10)))
        .unwrap();
    let spec = changed.spec();
    assert_eq!(spec.seed, 9);
    assert!(matches!(spec.particles, Particles::Bidisperse { phi, .. } if phi == 0.7));
    assert_eq!(changed.check().unwrap().steps, 10);
    assert!(changed
        .check()
        .unwrap()
        .resolved_ron
        .contains("Heun(\n            dt: 0.01"));
    // The original is untouched; a bad value is found by the check, at its field.
    assert_eq!(from_ron.spec().seed, 5);
    let bad = from_ron.replace(Field::Phi, FieldValue::Real(1.2)).unwrap();
    let e = bad.check().unwrap_err().to_string();
    assert!(
        e.starts_with("error: <scene>:") && e.contains(": particles.phi: 1.2 is not accepted"),
        "{e}"
    );
    // A field the scene does not have is refused at once.
    let explicit = Scene::load(Path::new("tests/scenes/two_particles.ron")).unwrap();
    let e = explicit
        .replace(Field::Phi, FieldValue::Real(0.5))
        .unwrap_err()
        .to_string();
    assert!(e.contains("particles.phi") && e.contains("Explicit"), "{e}");
}

#[test]
fn steps_in_pieces_are_bitwise_one_go_and_the_cli_run() {
    let dir = out_dir("api-bitwise");
    let path = dir.join("scene.ron");
    std::fs::write(&path, SCENE_2D).unwrap();
    let cli_out = dir.join("cli");
    let status = tumble()
        .args(["run", "-q", "-o"])
        .arg(&cli_out)
        .arg(&path)
        .status()
        .unwrap();
    assert!(status.success());

    let scene = Scene::load(&path).unwrap();
    let mut pieces = Simulation::new(&scene, 1).unwrap();
    for _ in 0..10 {
        pieces.step(100).unwrap();
    }
    let mut whole = Simulation::new(&scene, 2).unwrap();
    whole.step(1000).unwrap();
    assert_eq!(pieces.step_count(), 1000);
    for (a, b) in [
        (pieces.positions(), whole.positions()),
        (pieces.velocities(), whole.velocities()),
        (pieces.forces(), whole.forces()),
        (pieces.torques(), whole.torques()),
    ] {
        assert_eq!(bits(a), bits(b));
    }
    assert_eq!(bits(&pieces.orientations()), bits(&whole.orientations()));

    // The CLI's last frame is the same state, and its samples the same rows.
    let last = Trajectory::open(&cli_out)
        .unwrap()
        .frames()
        .last()
        .unwrap()
        .unwrap();
    assert_eq!(last.step(), 1000);
    assert_eq!(bits(last.positions()), bits(pieces.positions()));
    assert_eq!(bits(&last.orientations()), bits(&pieces.orientations()));
    assert_eq!(bits(last.velocities()), bits(pieces.velocities()));
    assert_eq!(
        bits(last.angular_velocities()),
        bits(pieces.angular_velocities())
    );
    assert_eq!(bits(&last.box_vectors()), bits(&pieces.box_vectors()));
    let rows = csv_rows(&cli_out.join("timeseries.csv"));
    let ts = pieces.timeseries();
    assert_eq!(ts.values.len(), rows.len() * ts.columns.len());
    assert_eq!(bits(&ts.values), bits(&rows.concat()));

    // A run from the API writes the CLI's files, and its estimates are the summary's.
    let api_out = dir.join("api");
    let mut sim = Simulation::new(&scene, 1).unwrap();
    let summary = sim
        .run(RunOptions {
            output: Some(api_out.clone()),
            ..Default::default()
        })
        .unwrap();
    for f in ["timeseries.csv", "scene.resolved.ron", "contact_angles.csv"] {
        assert_eq!(
            std::fs::read(cli_out.join(f)).unwrap(),
            std::fs::read(api_out.join(f)).unwrap(),
            "{f}"
        );
    }
    assert_eq!(bits(sim.positions()), bits(pieces.positions()));
    for e in sim.results() {
        let s = &summary["steady_state"]["estimates"][&e.name];
        assert_eq!(
            s["mean"].as_f64(),
            Some(e.mean).filter(|m| m.is_finite()),
            "{}",
            e.name
        );
        assert_eq!(s["samples"].as_u64(), Some(e.samples as u64));
    }
    // The in-memory estimates of the stepped simulation are the run's.
    let stepped: Vec<_> = pieces.results();
    assert_eq!(stepped, sim.results());
    let again = sim.run(RunOptions::default()).unwrap_err();
    assert!(matches!(again, Error::Usage(_)), "{again}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_reports_progress_and_stops_with_a_checkpoint_when_asked() {
    let dir = out_dir("api-stop");
    let scene = Scene::from_ron(
        &SCENE_2D
            .replace("count: 48", "count: 400")
            .replace("Steps(1000)", "Steps(100000)"),
    )
    .unwrap();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = std::sync::Arc::clone(&stop);
    let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let log = std::sync::Arc::clone(&seen);
    let mut sim = Simulation::new(&scene, 1).unwrap();
    let e = sim
        .run(RunOptions {
            output: Some(dir.join("out")),
            progress: Some(Box::new(move |p| {
                log.lock().unwrap().push(*p);
                flag.store(true, std::sync::atomic::Ordering::Relaxed);
            })),
            stop: Some(stop),
            ..Default::default()
        })
        .unwrap_err();
    let Error::Stopped {
        step, checkpoint, ..
    } = &e
    else {
        panic!("{e:?}")
    };
    assert!(checkpoint.exists());
    let seen = seen.lock().unwrap();
    assert_eq!(seen.len(), 1);
    assert_eq!((seen[0].steps, seen[0].step + 1), (100_000, *step));
    assert_eq!(sim.step_count(), *step);
    let rows = sim.timeseries().values.len() / sim.timeseries().columns.len();
    assert_eq!(rows as u64, (step - 1) / 20 + 1);
    assert!(matches!(
        sim.run(RunOptions::default()),
        Err(Error::Usage(_))
    ));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run shorter than the interval between two reports still reports its last step (the
/// end of a progress bar drawn from the reports).
#[test]
fn a_short_run_reports_its_last_step() {
    let dir = out_dir("api-short");
    let scene = Scene::from_ron(&SCENE_2D.replace("Steps(1000)", "Steps(40)")).unwrap();
    let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let log = std::sync::Arc::clone(&seen);
    let mut sim = Simulation::new(&scene, 1).unwrap();
    sim.run(RunOptions {
        output: Some(dir.join("out")),
        progress: Some(Box::new(move |p| log.lock().unwrap().push(*p))),
        ..Default::default()
    })
    .unwrap();
    let seen = seen.lock().unwrap();
    assert_eq!(seen.len(), 1, "{seen:?}");
    assert_eq!((seen[0].step, seen[0].steps), (40, 40));
    assert!(seen[0].strain > 0.0 && seen[0].s2.is_some_and(|s| s > 0.0 && s < 1.0));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn state_changes_are_validated_and_prepared() {
    let scene = Scene::load("tests/scenes/two_particles.ron").unwrap();
    let mut sim = Simulation::new(&scene, 1).unwrap();
    assert_eq!(sim.contacts().i.len(), 1);
    let before = sim.positions().to_vec();
    for (bad, what) in [
        (vec![f64::NAN, 0.0, 0.3, -1.7], "not finite"),
        (vec![0.0, 0.0, 10.0, -1.7], "outside the box"),
        (vec![0.0, 0.0, 0.3], "3 numbers given, 2 particles need 4"),
    ] {
        let e = sim.set_positions(&bad).unwrap_err();
        assert!(
            matches!(e, Error::State(_)) && e.to_string().contains(what),
            "{e}"
        );
        assert_eq!(sim.positions(), &before[..]);
    }
    // Apart: no contact and no force; back together: equal and opposite forces.
    sim.set_positions(&[0.0, 0.0, 5.0, 5.0]).unwrap();
    assert!(sim.contacts().i.is_empty());
    assert!(sim.forces().iter().all(|f| *f == 0.0));
    sim.set_positions(&[0.0, 0.0, 0.3, -1.6]).unwrap();
    let c = sim.contacts();
    assert_eq!((c.i.len(), c.dimension), (1, 2));
    assert!(c.overlap[0] > 0.0);
    let f = sim.forces();
    assert!(f[1] > 0.0 && f[0] == -f[2] && f[1] == -f[3], "{f:?}");
    assert_eq!(&c.force[..], &f[..2]);

    sim.set_orientations(&[0.25, -1.0]).unwrap();
    let axes = sim.axes();
    assert!((axes[0] - 0.25f64.cos()).abs() < 1e-15 && (axes[3] + 1.0f64.sin()).abs() < 1e-15);
    let e = sim.set_axes(&[1.0, 0.0, 0.0, 0.9]).unwrap_err().to_string();
    assert!(e.contains("particle 1") && e.contains("unit"), "{e}");
    sim.set_axes(&[0.0, 1.0, -1.0, 0.0]).unwrap();
    let o = sim.orientations();
    assert!(
        (o[0] - std::f64::consts::FRAC_PI_2).abs() < 1e-15
            && (o[1] - std::f64::consts::PI).abs() < 1e-15
    );
}

#[test]
fn faults_and_bad_calls_are_errors_not_panics() {
    // Two rods whose spines cross: the configuration has no contact normal.
    let crossing = r#"(particles: Explicit(shape: Spherocylinder(alpha: 2.0), box_size: [20.0, 20.0],
        particles: [(size: Small, position: [0.0, 0.0], angle: 0.5),
                    (size: Small, position: [0.0, 0.0], angle: -0.5)]),
        box: Still, run: (duration: Steps(10)))"#;
    let e = match Simulation::new(&Scene::from_ron(crossing).unwrap(), 1) {
        Err(e) => e,
        Ok(_) => panic!("crossing spines accepted"),
    };
    assert!(matches!(e, Error::Fault { step: 0, .. }), "{e:?}");
    assert!(e.to_string().contains("cross"), "{e}");
    assert_eq!(e.exit_status(), 3);
    let e = match Simulation::new(&Scene::from_ron(SCENE_2D).unwrap(), 0) {
        Err(e) => e,
        Ok(_) => panic!("0 threads accepted"),
    };
    assert!(e.to_string().contains("threads"), "{e}");
}

#[test]
fn a_trajectory_is_read_over_its_segments_each_frame_once() {
    let dir = out_dir("api-segments");
    let path = dir.join("scene.ron");
    std::fs::write(&path, SCENE_2D).unwrap();
    let out = dir.join("out");
    let stopped = tumble()
        .args(["run", "-q", "--stop-after-steps", "350", "-o"])
        .arg(&out)
        .arg(&path)
        .status()
        .unwrap();
    assert_eq!(stopped.code(), Some(5));
    let resumed = tumble()
        .args(["run", "-q", "--resume"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(resumed.success());
    let traj = Trajectory::open(&out).unwrap();
    assert_eq!(traj.files().len(), 2);
    let frames: Vec<_> = traj.frames().map(|f| f.unwrap()).collect();
    let steps: Vec<u64> = frames.iter().map(|f| f.step()).collect();
    assert_eq!(steps, (0..=10).map(|k| 100 * k).collect::<Vec<_>>());
    let mut sim = Simulation::new(&Scene::load(&path).unwrap(), 1).unwrap();
    sim.step(500).unwrap();
    assert_eq!(bits(frames[5].positions()), bits(sim.positions()));
    assert_eq!(frames[5].sizes().len(), 2 * 48);
    assert_eq!(frames[5].species().iter().filter(|s| **s == 1).count(), 24);

    let e = Trajectory::open(&path).unwrap_err().to_string();
    assert!(e.contains("not an MCAP file"), "{e}");
    let e = Trajectory::open(&dir).unwrap_err().to_string();
    assert!(e.contains("holds no trajectory"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn three_d_state_quaternions_axes_and_director() {
    let scene = Scene::from_ron(SCENE_3D).unwrap();
    let mut one = Simulation::new(&scene, 1).unwrap();
    let mut two = Simulation::new(&scene, 2).unwrap();
    one.step(50).unwrap();
    two.step(50).unwrap();
    assert_eq!(one.dimension(), 3);
    assert_eq!(bits(one.positions()), bits(two.positions()));
    assert_eq!(
        bits(one.angular_velocities()),
        bits(two.angular_velocities())
    );
    let (q, axes) = (one.orientations(), one.axes());
    assert_eq!(
        (q.len(), axes.len(), one.torques().len()),
        (4 * 64, 3 * 64, 3 * 64)
    );
    for (w, a) in q.chunks(4).zip(axes.chunks(3)) {
        // The axis is the body x axis turned by (w, x, y, z).
        let (qw, qx, qy, qz) = (w[0], w[1], w[2], w[3]);
        let x = [
            1.0 - 2.0 * (qy * qy + qz * qz),
            2.0 * (qx * qy + qw * qz),
            2.0 * (qx * qz - qw * qy),
        ];
        for d in 0..3 {
            assert!((x[d] - a[d]).abs() < 1e-14);
        }
    }
    let obs = one.observables();
    let dir = &obs.director;
    let norm: f64 = dir.iter().map(|v| v * v).sum();
    assert!((norm - 1.0).abs() < 1e-14);
    // S2 is the largest eigenvalue of the nematic tensor, along the director.
    let mut qd = [0.0; 3];
    for a in axes.chunks(3) {
        let dot: f64 = (0..3).map(|d| a[d] * dir[d]).sum();
        for d in 0..3 {
            qd[d] += 1.5 * a[d] * dot / 64.0 - 0.5 * dir[d] / 64.0;
        }
    }
    let s2 = obs.get("S2").unwrap();
    for d in 0..3 {
        assert!((qd[d] - s2 * dir[d]).abs() < 1e-12, "{qd:?} {s2} {dir:?}");
    }
    let mut bad = q.clone();
    bad[0] *= 1.01;
    let e = one.set_orientations(&bad).unwrap_err().to_string();
    assert!(
        e.contains("particle 0") && e.contains("unit quaternion"),
        "{e}"
    );
    one.set_orientations(&q).unwrap();
    assert_eq!(bits(&one.orientations()), bits(&q));
}
