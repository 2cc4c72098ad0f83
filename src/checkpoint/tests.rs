use super::*;
use std::path::Path;

#[test]
fn fnv1a64_matches_the_reference_values() {
    assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
    assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
    assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
}

#[test]
fn file_names_carry_their_step() {
    for step in [0, 7, 123_456_789, u64::MAX] {
        assert_eq!(step_of(&file_name(step)), Some(step));
    }
    assert_eq!(step_of("checkpoint-12.tmbck"), None);
    assert_eq!(step_of("checkpoint-0000000000000000000x.tmbck"), None);
}

#[test]
fn rows_before_counts_what_the_run_loop_writes() {
    for (steps, every, discard) in [(50, 7, 10), (300, 7, 50), (40, 1, 0), (12, 5, 3), (7, 9, 1)] {
        let text = format!(
            "(particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 16, phi: 0.5), \
             box: LeesEdwards(strain_rate: 0.01), run: (duration: Steps({steps}), \
             sample_every: Steps({every}), discard: Steps({discard})))"
        );
        let r = crate::scene::parse(&text, Path::new("t.ron")).unwrap();
        for step in 0..=steps {
            let sampled = |s: u64| s % every == 0 || s == steps;
            let rows = (0..step).filter(|s| sampled(*s)).count() as u64;
            let steady = (discard..step).filter(|s| sampled(*s)).count() as u64;
            assert_eq!(
                rows_before(&r, step),
                (rows, steady),
                "{steps} {every} {discard} {step}"
            );
        }
    }
}

/// A file with `payload` under a header of `version`.
fn with_header(version: u32, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&fnv1a64(payload).to_le_bytes());
    out.extend_from_slice(payload);
    out
}

#[test]
fn version_1_checkpoints_are_read_and_newer_ones_refused() {
    let text = "(particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 16, phi: 0.5), \
                box: LeesEdwards(strain_rate: 0.01), run: (duration: Steps(50)))";
    let r = crate::scene::parse(text, Path::new("t.ron")).unwrap();
    let scene_text = r.to_ron();
    let sim = crate::model::build_2d(&r).unwrap();
    let progress = Progress {
        wall_seconds: 12.5,
        run_segments: 2,
        ..Default::default()
    };
    let bytes = encode(&capture(&r, &scene_text, &sim, progress));
    let cp = decode(&bytes, &r, &scene_text, &sim).unwrap();
    assert_eq!((cp.wall_seconds, cp.run_segments), (12.5, 2));
    // Version 1 had no wall time, segments or overlaps.
    let mut payload: serde_json::Value = serde_json::from_slice(&bytes[HEADER_BYTES..]).unwrap();
    for k in ["wall_seconds", "run_segments", "overlaps"] {
        payload.as_object_mut().unwrap().remove(k);
    }
    let old = with_header(1, &serde_json::to_vec(&payload).unwrap());
    let cp = decode(&old, &r, &scene_text, &sim).expect("a version-1 checkpoint reads");
    assert_eq!((cp.wall_seconds, cp.run_segments), (0.0, 1));
    assert_eq!(cp.overlaps, OverlapWatch::default());
    let newer = with_header(VERSION + 1, &bytes[HEADER_BYTES..]);
    let err = decode(&newer, &r, &scene_text, &sim).unwrap_err();
    assert!(matches!(err, CheckpointError::Unreadable(_)), "{err:?}");
    let err = err.to_string();
    assert!(err.contains("version 3") && err.contains("newer"), "{err}");
}

#[test]
fn a_write_that_fails_names_the_file() {
    let dir = Path::new("/nonexistent-tumble-folder/run");
    let err = write(dir, 10, b"x").unwrap_err();
    assert!(
        matches!(
            err,
            CheckpointError::Io(crate::io_error::IoError {
                action: "write the checkpoint",
                ..
            })
        ),
        "{err:?}"
    );
    let err = err.to_string();
    assert!(
        err.contains("/nonexistent-tumble-folder/run/checkpoint-"),
        "{err}"
    );
}

#[test]
fn a_part_that_refuses_its_state_is_named() {
    let text = "(particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 16, phi: 0.5), \
                box: LeesEdwards(strain_rate: 0.01), observers: [Energy, Stress], \
                run: (duration: Steps(50)))";
    let r = crate::scene::parse(text, Path::new("t.ron")).unwrap();
    let scene_text = r.to_ron();
    let sim = crate::model::build_2d(&r).unwrap();
    let cp = capture(&r, &scene_text, &sim, Progress::default());
    let names: Vec<&str> = cp.observers.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(names, ["Energy", "Stress"]);
    // The genuine one applies.
    apply(cp.clone(), &mut crate::model::build_2d(&r).unwrap()).unwrap();
    // Energy keeps two series.
    let mut bad = cp.clone();
    bad.observers[0].state = serde_json::json!([[1]]);
    let err = apply(bad, &mut crate::model::build_2d(&r).unwrap()).unwrap_err();
    assert!(
        matches!(&err, CheckpointError::Restore { part, source: RestoreError::Layout(_) } if part == "observer Energy"),
        "{err:?}"
    );
    // Stress's series must be equally long.
    let mut bad = cp.clone();
    bad.observers[1].state = serde_json::json!([[1], [], [], []]);
    let err = apply(bad, &mut crate::model::build_2d(&r).unwrap()).unwrap_err();
    assert_eq!(
        err.to_string(),
        "observer Stress: the saved series differ in length"
    );
    // Heun carries nothing between steps.
    let mut bad = cp;
    bad.integrator = Some(bad.kinematics.clone());
    let err = apply(bad, &mut crate::model::build_2d(&r).unwrap()).unwrap_err();
    assert_eq!(
        err.to_string(),
        "integrator Heun: Heun keeps no state between steps, yet the checkpoint holds some"
    );
}
