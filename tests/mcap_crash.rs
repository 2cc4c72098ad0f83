//! Crash safety: `tumble run` is SIGKILLed mid-run; the trajectory it leaves is read by
//! `tumble inspect` and by the Python reader up to its last closed chunk, and that chunk is
//! at most one flush interval (plus scheduling slack) older than the kill.

mod common;

use common::{out_dir, python, read_with_python, tumble};
use serde_json::Value;
use std::process::Stdio;
use std::time::{Duration, Instant};
use tumble::record::{self, inspect::inspect};

/// Flush interval of the scene, seconds.
const FLUSH: f64 = 0.5;
/// Allowance for a shared, loaded machine (two cores, other builds running).
const SLACK: f64 = 2.0;

fn frames_on_disk(path: &std::path::Path) -> u64 {
    inspect(path)
        .map(|r| r.messages(record::STATE_TOPIC))
        .unwrap_or(0)
}

#[test]
fn a_killed_run_loses_at_most_its_last_flush_interval() {
    let dir = out_dir("crash");
    let scene = dir.join("scene.ron");
    std::fs::write(
        &scene,
        format!(
            r#"(
            name: "crash",
            particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 256, phi: 0.8),
            box: LeesEdwards(strain_rate: 1e-4),
            run: (duration: Steps(100000000), sample_every: Steps(50)),
            output: (trajectory: (every: Steps(500), flush_seconds: {FLUSH})),
        )"#
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let file = out.join(record::FILE_NAME);
    let mut child = tumble()
        .args(["run", "-q", "-j", "1", "-o"])
        .arg(&out)
        .arg(&scene)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("tumble starts");

    // Watch the file grow: each growth is a flushed chunk. Stop after a few.
    let started = Instant::now();
    let mut seen = 0u64;
    let mut growths: Vec<(f64, u64)> = Vec::new();
    while growths.len() < 5 {
        assert!(
            started.elapsed() < Duration::from_secs(90),
            "the trajectory did not grow: {growths:?}"
        );
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        std::thread::sleep(Duration::from_millis(100));
        let now = frames_on_disk(&file);
        if now > seen {
            seen = now;
            growths.push((started.elapsed().as_secs_f64(), now));
        }
    }
    // Kill mid-interval, well after the last growth we saw.
    std::thread::sleep(Duration::from_secs_f64(FLUSH * 1.5));
    child.kill().expect("SIGKILL");
    child.wait().unwrap();
    let killed_at = started.elapsed().as_secs_f64();

    // Between flushes, data waited at most the interval (the first growth also includes
    // start-up; skip it).
    for w in growths.windows(2).skip(1) {
        assert!(
            w[1].0 - w[0].0 <= FLUSH + SLACK,
            "flushes {:.2} s apart: {growths:?}",
            w[1].0 - w[0].0
        );
    }

    let report = inspect(&file).expect("the killed file opens");
    assert!(!report.end.complete);
    assert!(report.outcome.is_none(), "a killed run records no outcome");
    assert_eq!(report.scene.as_deref(), Some("crash"));
    let frames = report.messages(record::STATE_TOPIC);
    assert!(
        frames >= seen,
        "recovered {frames} frames, {seen} were on disk"
    );
    assert_eq!(report.messages(record::SCENE_TOPIC), frames);
    // What was lost is the open interval: the file holds data flushed at most FLUSH + SLACK
    // before the kill (the growth we last saw, or a later one).
    let last_growth = growths.last().unwrap().0;
    assert!(killed_at - last_growth <= FLUSH * 1.5 + SLACK + 0.5);

    // The command line says the same, as JSON.
    let cli = tumble()
        .args(["inspect", "--json"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(cli.status.success());
    let cli: Value = serde_json::from_slice(&cli.stdout).expect("JSON report");
    assert_eq!(cli["end"]["complete"], false);
    let cli_frames: u64 = cli["channels"]
        .as_object()
        .unwrap()
        .values()
        .filter(|c| c["topic"] == record::STATE_TOPIC)
        .map(|c| c["messages"].as_u64().unwrap())
        .sum();
    assert_eq!(cli_frames, frames);

    // --recover writes a complete, indexed copy of everything that was read.
    let fixed = dir.join("recovered.mcap");
    let rec = tumble()
        .arg("inspect")
        .arg(&file)
        .arg("--recover")
        .arg(&fixed)
        .output()
        .unwrap();
    assert!(
        rec.status.success(),
        "{}",
        String::from_utf8_lossy(&rec.stderr)
    );
    let again = inspect(&fixed).expect("the recovered file opens");
    assert!(again.end.complete, "{:?}", again.end);
    assert_eq!(again.messages(record::STATE_TOPIC), frames);
    assert_eq!(
        again.messages(record::OBSERVABLES_TOPIC),
        report.messages(record::OBSERVABLES_TOPIC)
    );
    assert_eq!(again.scene.as_deref(), Some("crash"));

    // The official Python reader recovers the same messages, and they match the CSV.
    if let Some(py) = python() {
        let csv = out.join("timeseries.csv");
        let py_report = read_with_python(&py, &file, &csv, true);
        assert_eq!(py_report["complete"], false);
        assert_eq!(py_report["frames"].as_u64(), Some(frames));
        assert_eq!(
            py_report["messages"]["/observables"].as_u64(),
            Some(report.messages(record::OBSERVABLES_TOPIC))
        );
        let py_fixed = read_with_python(&py, &fixed, &csv, false);
        assert_eq!(py_fixed["complete"], true);
        assert_eq!(py_fixed["frames"].as_u64(), Some(frames));
    }
    let _ = std::fs::remove_dir_all(&dir);
}
