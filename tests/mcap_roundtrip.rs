//! Round trip of the MCAP trajectory: a short run is recorded, every channel is read back
//! (through the file's index, as Foxglove reads it) and compared with the engine: the state
//! channel with a second, identical simulation stepped to each frame (runs are bitwise
//! reproducible), the observables with timeseries.csv, the scene with the state.
//!
//! The checks are generic over the dimension: a 3D variant is one more `#[test]` calling
//! [`round_trip`] with an ellipsoid scene and its builder. Until the 3D model has one,
//! `ellipsoid_frames_read_back` records hand-built 3D states with the recorder itself.

mod common;

use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;
use tumble::model::{build_2d, Simulation};
use tumble::record::{self, state, RecordSpace, Shapes};
use tumble::run::{run, RunOptions};
use tumble::scene::{parse, Resolved};
use tumble_systems::components::Species;
use tumble_systems::space::Vector;

/// Everything read back from a trajectory file.
struct Read {
    /// Messages per topic: (log time, sequence, data).
    topics: BTreeMap<String, Vec<(u64, u32, Vec<u8>)>>,
    summary: mcap::Summary,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
    attachments: BTreeMap<String, Vec<u8>>,
}

fn read_back(path: &Path) -> Read {
    let bytes = std::fs::read(path).expect("the trajectory exists");
    let summary = mcap::Summary::read(&bytes)
        .expect("the summary reads")
        .expect("a finished run writes a summary");
    let mut topics: BTreeMap<String, Vec<(u64, u32, Vec<u8>)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("the file opens") {
        let m = m.expect("every message reads");
        topics.entry(m.channel.topic.clone()).or_default().push((
            m.log_time,
            m.sequence,
            m.data.into_owned(),
        ));
    }
    let metadata = summary
        .metadata_indexes
        .iter()
        .map(|i| {
            let m = mcap::read::metadata(&bytes, i).expect("indexed metadata reads");
            (m.name, m.metadata)
        })
        .collect();
    let attachments = summary
        .attachment_indexes
        .iter()
        .map(|i| {
            let a = mcap::read::attachment(&bytes, i).expect("indexed attachment reads");
            (a.name, a.data.into_owned())
        })
        .collect();
    Read {
        topics,
        summary,
        metadata,
        attachments,
    }
}

fn csv_rows(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).expect("timeseries.csv exists");
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("a header")
        .split(',')
        .map(String::from)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().expect("a number")).collect())
        .collect();
    (header, rows)
}

/// Runs `scene` (which must ask for a trajectory), reads the file back and checks every
/// channel against the engine; returns the number of frames.
fn round_trip<S: RecordSpace>(
    name: &str,
    scene: &str,
    build: fn(&Resolved) -> Simulation<S>,
) -> usize {
    let dir = common::out_dir(name);
    let resolved = parse(scene, Path::new("roundtrip.ron")).expect("the scene is valid");
    let every = resolved
        .trajectory_steps
        .expect("the scene records a trajectory");
    let options = RunOptions {
        overwrite: false,
        quiet: true,
        output: Some(dir.clone()),
        ..Default::default()
    };
    run(&resolved, build(&resolved), &options).expect("the run finishes");
    let read = read_back(&dir.join(record::FILE_NAME));

    // The resolved scene is stored twice, as metadata and as an attachment.
    let meta = &read.metadata[record::SCENE_METADATA];
    assert_eq!(meta["ron"], resolved.to_ron());
    assert_eq!(meta["dimension"], S::DIM.to_string());
    assert_eq!(
        read.attachments["scene.resolved.ron"],
        resolved.to_ron().as_bytes()
    );
    assert_eq!(
        read.metadata[record::OUTCOME_METADATA]["status"],
        "finished"
    );

    // Frames at the cadence and at the last step; each decodes to the engine's state there.
    let frame_steps: Vec<u64> = (0..=resolved.steps)
        .filter(|s| s % every == 0 || *s == resolved.steps)
        .collect();
    let states = &read.topics[record::STATE_TOPIC];
    let scenes = &read.topics[record::SCENE_TOPIC];
    assert_eq!(states.len(), frame_steps.len());
    assert_eq!(scenes.len(), frame_steps.len());
    let mut sim = build(&resolved);
    let shapes = Shapes::from_world(&sim.state.world, sim.state.len()).expect("one shape");
    let mut next = 0;
    for step in 0..=resolved.steps {
        sim.prepare().expect("step");
        if frame_steps.get(next) == Some(&step) {
            let (log_time, sequence, data) = &states[next];
            assert_eq!(*sequence as usize, next);
            assert_eq!(*log_time, record::log_time(sim.state.clock.time()));
            check_frame(&state::decode(data).expect("decodes"), &sim, &shapes);
            // Encoding is a pure function of the state: the recorded bytes are exactly these.
            let mut again = Vec::new();
            state::encode(&sim.state, &shapes, &mut again);
            assert_eq!(&again, data, "state message at step {step}");
            check_scene(&scenes[next].2, &sim, &shapes, *log_time);
            next += 1;
        }
        if step == resolved.steps {
            break;
        }
        sim.advance().expect("step");
    }
    assert_eq!(next, frame_steps.len());

    // Observables: one message per CSV row, number for number.
    let (header, rows) = csv_rows(&dir.join("timeseries.csv"));
    let obs = &read.topics[record::OBSERVABLES_TOPIC];
    assert_eq!(obs.len(), rows.len());
    for ((log_time, _, data), row) in obs.iter().zip(&rows) {
        let v: Value = serde_json::from_slice(data).expect("observables are JSON");
        assert_eq!(*log_time, record::log_time(row[1]));
        for (name, x) in header.iter().zip(row) {
            match v.get(name) {
                Some(j) => assert_eq!(j.as_f64().unwrap().to_bits(), x.to_bits(), "{name}"),
                None => assert!(!x.is_finite(), "{name} missing though finite"),
            }
        }
    }

    // The summary's statistics count what was read.
    let stats = read.summary.stats.as_ref().expect("statistics");
    assert_eq!(
        stats.message_count as usize,
        2 * frame_steps.len() + rows.len()
    );
    let inspected = record::inspect::inspect(&dir.join(record::FILE_NAME)).expect("inspects");
    assert!(inspected.end.complete, "{:?}", inspected.end);
    assert_eq!(
        inspected.messages(record::STATE_TOPIC) as usize,
        frame_steps.len()
    );
    assert_eq!(inspected.steps, Some((0, resolved.steps)));
    let _ = std::fs::remove_dir_all(&dir);
    frame_steps.len()
}

fn check_frame<S: RecordSpace>(f: &state::Frame, sim: &Simulation<S>, shapes: &Shapes) {
    let st = &sim.state;
    let kin = &st.bodies.kin;
    let n = st.len();
    let geom = st.geometry();
    assert_eq!((f.dim, f.n, f.step), (S::DIM, n, st.clock.step));
    assert_eq!(f.time.to_bits(), st.clock.time().to_bits());
    assert_eq!(f.strain.to_bits(), st.strain().to_bits());
    assert_eq!(f.le_offset.to_bits(), geom.le_offset.to_bits());
    for k in 0..S::DIM {
        assert_eq!(f.sides[k], geom.sides.get(k));
    }
    let mut words = [0.0; 4];
    for i in 0..n {
        for k in 0..S::DIM {
            assert_eq!(f.position[i * S::DIM + k], kin.pos[i].get(k));
            assert_eq!(f.velocity[i * S::DIM + k], kin.vel[i].get(k));
        }
        S::orientation_words(&kin.orient[i], &mut words);
        let q = f.orientation_words;
        assert_eq!(&f.orientation[i * q..(i + 1) * q], &words[..q]);
        S::angular_words(kin.omega[i], &mut words);
        let w = f.angular_words;
        assert_eq!(&f.angular_velocity[i * w..(i + 1) * w], &words[..w]);
        let species = match st.bodies.species[i] {
            Species::Small => 0,
            Species::Big => 1,
        };
        assert_eq!(f.species[i], species);
    }
    match shapes {
        Shapes::Spherocylinders(v) => {
            assert_eq!(f.shape, state::SHAPE_SPHEROCYLINDER);
            for (i, s) in v.iter().enumerate() {
                assert_eq!(f.size[2 * i..2 * i + 2], [s.diameter, s.spine_length]);
            }
        }
        Shapes::Ellipsoids(v) => {
            assert_eq!(f.shape, state::SHAPE_ELLIPSOID);
            for (i, e) in v.iter().enumerate() {
                assert_eq!(f.size[3 * i..3 * i + 3], e.semi_axes.to_array());
            }
        }
    }
}

fn close(json: &Value, x: f64) -> bool {
    // Drawn rounded to 1e-4.
    (json.as_f64().expect("a number") - x).abs() <= 0.5e-4 + 1e-12 * x.abs()
}

fn check_scene<S: RecordSpace>(data: &[u8], sim: &Simulation<S>, shapes: &Shapes, log_time: u64) {
    let v: Value = serde_json::from_slice(data).expect("the scene is JSON");
    let entities = v["entities"].as_array().expect("entities");
    let particles = entities
        .iter()
        .find(|e| e["id"] == "particles")
        .expect("a particles entity");
    assert_eq!(particles["frame_id"], "sim");
    let ts = &particles["timestamp"];
    assert_eq!(
        ts["sec"].as_u64().unwrap() * 1_000_000_000 + ts["nsec"].as_u64().unwrap(),
        log_time
    );
    let kin = &sim.state.bodies.kin;
    let n = sim.state.len();
    let drawn = match shapes {
        Shapes::Spherocylinders(v) => {
            let long: Vec<usize> = (0..n).filter(|&i| v[i].spine_length > 0.0).collect();
            let spheres = particles["spheres"].as_array().unwrap();
            assert_eq!(spheres.len(), n + long.len(), "two caps per capsule");
            long.iter()
                .copied()
                .zip(particles["cylinders"].as_array().unwrap())
                .map(|(i, c)| (i, c.clone()))
                .collect::<Vec<_>>()
        }
        Shapes::Ellipsoids(_) => particles["spheres"]
            .as_array()
            .unwrap()
            .iter()
            .cloned()
            .enumerate()
            .collect(),
    };
    for (i, prim) in drawn {
        let p = &prim["pose"]["position"];
        for (k, axis) in ["x", "y", "z"].iter().enumerate().take(S::DIM) {
            assert!(
                close(&p[axis], kin.pos[i].get(k)),
                "particle {i} drawn at {p}"
            );
        }
    }
    let b = entities.iter().find(|e| e["id"] == "box").expect("a box");
    let h = sim.state.geometry().sides.get(0) * 0.5;
    let xs: Vec<f64> = b["lines"][0]["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["x"].as_f64().unwrap().abs())
        .collect();
    assert!(xs.iter().all(|x| close(&Value::from(*x), h)));
}

#[test]
fn a_2d_trajectory_reads_back_as_the_engine_state() {
    let scene = r#"(
        name: "roundtrip2d",
        seed: 11,
        particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 64, phi: 0.8),
        box: LeesEdwards(strain_rate: 1e-2),
        run: (duration: Steps(600), sample_every: Steps(25)),
        output: (trajectory: (every: Steps(100))),
    )"#;
    // 600 steps, a frame every 100: steps 0, 100, ..., 600.
    assert_eq!(round_trip("roundtrip2d", scene, build_2d_sim), 7);
}

#[test]
fn disks_and_an_uneven_last_frame_round_trip() {
    // alpha = 0 draws one sphere per disk and no cylinder; 250 steps at a frame every 100 end
    // on an off-cadence last frame; pure shear moves the box sides.
    let scene = r#"(
        name: "roundtrip_disks",
        particles: Bidisperse(shape: Spherocylinder(alpha: 0.0), count: 32, phi: 0.8),
        box: PureShear(strain_rate: 1e-2, aspect: 2.0),
        run: (duration: Steps(250), sample_every: Steps(50)),
        output: (trajectory: (every: Steps(100))),
    )"#;
    assert_eq!(round_trip("roundtrip_disks", scene, build_2d_sim), 4);
}

fn build_2d_sim(resolved: &Resolved) -> Simulation<tumble_systems::space::Space2> {
    build_2d(resolved).expect("the scene builds")
}

#[test]
fn a_failed_run_closes_its_file_with_the_last_good_state() {
    // A time step far too large for the overlaps of a random overlapping start: the run
    // fails within a few steps (at step 1 with this engine and seed).
    let scene = r#"(
        name: "fails",
        particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 64, phi: 0.9,
                              start: Overlapping),
        box: LeesEdwards(strain_rate: 1e-2),
        dynamics: [CellList(skin: 0.3), SpineContacts, HarmonicRepulsion(k_e: 1.0),
                   MeanFieldDrag(k_d: 1.0), Heun(dt: 0.8)],
        run: (duration: Steps(2000), sample_every: Steps(1)),
        output: (trajectory: (every: Steps(1000))),
    )"#;
    let dir = common::out_dir("fails");
    let resolved = parse(scene, Path::new("fails.ron")).expect("valid");
    let options = RunOptions {
        overwrite: false,
        quiet: true,
        output: Some(dir.clone()),
        ..Default::default()
    };
    let err = run(&resolved, build_2d_sim(&resolved), &options).expect_err("the run fails");
    assert!(
        matches!(err, tumble::run::RunError::Simulation(..)),
        "{err}"
    );
    let read = read_back(&dir.join(record::FILE_NAME));
    let outcome = &read.metadata[record::OUTCOME_METADATA];
    assert_eq!(outcome["status"], "failed");
    assert!(!outcome["error"].is_empty());
    // Step 0 is a frame; a failure later adds the last good state as a last frame.
    let states = &read.topics[record::STATE_TOPIC];
    let last = state::decode(&states.last().unwrap().2).expect("decodes");
    assert_eq!(last.step.to_string(), outcome["last_step"]);
    assert!(last.position.iter().all(|x| x.is_finite()));
    if last.step > 0 {
        assert_eq!(states.len(), 2, "step 0 and the last good state");
        assert_eq!(outcome["last_frame"], "the last good state");
    } else {
        assert_eq!(states.len(), 1);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ellipsoid_frames_read_back() {
    let dir = common::out_dir("ellipsoids");
    let (path, _) = common::write_3d_trajectory(&dir, 12, 3);
    let read = read_back(&path);
    let states = &read.topics[record::STATE_TOPIC];
    let scenes = &read.topics[record::SCENE_TOPIC];
    assert_eq!((states.len(), scenes.len()), (3, 3));
    for (f, ((_, _, data), (log_time, _, scene))) in states.iter().zip(scenes).enumerate() {
        let state = common::ellipsoid_state(12, 10 * f as u64);
        let shapes = Shapes::from_world(&state.world, state.len()).unwrap();
        assert!(matches!(shapes, Shapes::Ellipsoids(_)));
        let frame = state::decode(data).expect("decodes");
        assert_eq!(
            (frame.dim, frame.orientation_words, frame.angular_words),
            (3, 4, 3)
        );
        let mut again = Vec::new();
        state::encode(&state, &shapes, &mut again);
        assert_eq!(&again, data);
        assert_eq!(
            frame.orientation[..4],
            state.bodies.kin.orient[0].to_array()
        );
        // Drawn as spheres scaled to the semi-axes and turned by the body's quaternion.
        let v: Value = serde_json::from_slice(scene).unwrap();
        assert_eq!(*log_time, record::log_time(state.clock.time()));
        let particles = &v["entities"][0];
        let spheres = particles["spheres"].as_array().unwrap();
        assert_eq!(spheres.len(), 12);
        assert!(particles["cylinders"].as_array().unwrap().is_empty());
        let Shapes::Ellipsoids(e) = &shapes else {
            unreachable!()
        };
        for (k, s) in spheres.iter().enumerate() {
            let size = e[k].semi_axes * 2.0;
            assert!(close(&s["size"]["x"], size.x) && close(&s["size"]["z"], size.z));
            let q = state.bodies.kin.orient[k];
            let o = &s["pose"]["orientation"];
            assert!(close(&o["x"], q.x) && close(&o["w"], q.w));
            let p = &s["pose"]["position"];
            assert!(close(&p["z"], state.bodies.kin.pos[k].z));
        }
        let lines = &v["entities"][1]["lines"][0];
        assert_eq!(lines["type"], 2, "a cuboid as a line list");
        assert_eq!(lines["points"].as_array().unwrap().len(), 24);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn trajectory_settings_are_checked_with_their_place_in_the_file() {
    let bad = |output: &str| {
        let text = format!(
            "(particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 64, phi: 0.8),\n\
             box: Still, run: (duration: Steps(100)),\n\
             output: {output})"
        );
        parse(&text, Path::new("t.ron"))
            .expect_err("rejected")
            .to_string()
    };
    let e = bad("(trajectory: (every: Strain(0.01)))");
    assert!(
        e.contains("t.ron:3:") && e.contains("output.trajectory.every"),
        "{e}"
    );
    assert!(e.contains("Steps(n)"), "{e}");
    let e = bad("(trajectory: (every: Steps(0)))");
    assert!(
        e.contains("output.trajectory.every") && e.contains("at least Steps(1)"),
        "{e}"
    );
    let e = bad("(trajectory: (every: Steps(10), flush_seconds: 0))");
    assert!(e.contains("output.trajectory.flush_seconds"), "{e}");
    let e = bad("(trajectory: (evry: Steps(10)))");
    assert!(e.contains("evry"), "{e}");
    let ok = parse(
        "(particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 64, phi: 0.8),
          box: LeesEdwards(strain_rate: 1e-3), run: (duration: Strain(1.0)),
          output: (trajectory: (every: Strain(0.1))))",
        Path::new("t.ron"),
    )
    .expect("valid");
    assert_eq!(ok.trajectory_steps, Some(5000));
    assert!(
        ok.to_ron().contains("flush_seconds: 2.0"),
        "{}",
        ok.to_ron()
    );
}

fn build_3d_sim(resolved: &Resolved) -> Simulation<tumble_systems::space::Space3> {
    tumble::model::build_3d(resolved).expect("the scene builds")
}

#[test]
fn a_3d_trajectory_reads_back_as_the_engine_state() {
    let scene = r#"(
        name: "roundtrip3d",
        seed: 5,
        particles: Bidisperse(shape: Ellipsoid(alpha: 0.2), count: 128, phi: 0.6),
        box: LeesEdwards(strain_rate: 1e-2),
        run: (duration: Steps(300), sample_every: Steps(25)),
        output: (trajectory: (every: Steps(100))),
    )"#;
    // 300 steps, a frame every 100: steps 0, 100, 200, 300.
    assert_eq!(round_trip("roundtrip3d", scene, build_3d_sim), 4);
}
