//! The real client: the official Python `mcap` package reads a trajectory written by
//! `tumble run` (tests/python/read_mcap.py checks every channel against timeseries.csv and the
//! Foxglove messages against their JSON schemas).

mod common;

use common::{out_dir, python, read_with_python, tumble};

#[test]
fn python_reads_what_tumble_run_writes() {
    let Some(py) = python() else { return };
    let dir = out_dir("python");
    let scene = dir.join("scene.ron");
    std::fs::write(
        &scene,
        r#"(
            name: "python_reader",
            seed: 5,
            particles: Bidisperse(shape: Spherocylinder(alpha: 1.5), count: 48, phi: 0.8),
            box: LeesEdwards(strain_rate: 1e-2),
            run: (duration: Steps(1000), sample_every: Steps(20)),
            output: (trajectory: (every: Steps(100))),
        )"#,
    )
    .unwrap();
    let out = dir.join("out");
    let status = tumble()
        .args(["run", "-q", "-o"])
        .arg(&out)
        .arg(&scene)
        .status()
        .expect("tumble runs");
    assert!(status.success());
    let report = read_with_python(
        &py,
        &out.join("trajectory.mcap"),
        &out.join("timeseries.csv"),
        false,
    );
    assert_eq!(report["complete"], true);
    assert_eq!(report["frames"], 11);
    assert_eq!(report["messages"]["/scene"], 11);
    assert_eq!(report["messages"]["/observables"], 51);
    assert_eq!(report["observables_compared"], 51);
    assert_eq!(report["last_step"], 1000);
    assert_eq!(report["particles"], 48);
    assert_eq!(report["scene"], "python_reader");
    assert_eq!(report["outcome"], "finished");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn python_reads_a_3d_trajectory() {
    let Some(py) = python() else { return };
    let dir = out_dir("python3d");
    let (mcap, csv) = common::write_3d_trajectory(&dir, 27, 4);
    let report = read_with_python(&py, &mcap, &csv, false);
    assert_eq!(report["complete"], true);
    assert_eq!(report["frames"], 4);
    assert_eq!(report["particles"], 27);
    assert_eq!(report["observables_compared"], 4);
    let _ = std::fs::remove_dir_all(&dir);
}
