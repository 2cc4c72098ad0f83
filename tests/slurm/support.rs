//! Helpers of the Slurm tests (`tests/slurm.rs`, `tests/slurm_script.rs`).

#![allow(dead_code)]

use std::fs;
use std::path::Path;
use std::process::{Child, Command, Output};
use std::time::{Duration, Instant};

pub const BIN: &str = env!("CARGO_BIN_EXE_tumble");

pub fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

pub fn tumble(dir: &Path, args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(BIN);
    c.current_dir(dir).args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("the tumble binary runs")
}

#[track_caller]
pub fn assert_status(out: &Output, code: i32, what: &str) {
    assert_eq!(
        out.status.code(),
        Some(code),
        "{what}:\nstdout:\n{}\nstderr:\n{}",
        text(&out.stdout),
        text(&out.stderr)
    );
}

pub fn wait_for(what: &str, timeout: Duration, mut ready: impl FnMut() -> bool) {
    let start = Instant::now();
    while !ready() {
        assert!(start.elapsed() < timeout, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// A results table without the two timing columns, the only ones allowed to differ
/// between runs of the same sweep.
pub fn table_without_timing(path: &Path) -> Vec<Vec<String>> {
    let t = fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let rows: Vec<Vec<String>> = t
        .lines()
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    let keep: Vec<usize> = (0..rows[0].len())
        .filter(|&k| !["wall_seconds", "particle_steps_per_second"].contains(&rows[0][k].as_str()))
        .collect();
    rows.iter()
        .map(|r| keep.iter().map(|&k| r[k].clone()).collect())
        .collect()
}

/// Asserts that two sweep folders hold the same results: tables (but for timing) and every
/// point's time series, byte for byte.
#[track_caller]
pub fn assert_same_results(a: &Path, b: &Path, keys: &[String]) {
    assert_eq!(
        table_without_timing(&a.join("results.csv")),
        table_without_timing(&b.join("results.csv")),
        "results.csv of {} and {}",
        a.display(),
        b.display()
    );
    assert!(
        fs::read(a.join("results-combined.csv")).unwrap()
            == fs::read(b.join("results-combined.csv")).unwrap(),
        "results-combined.csv differ"
    );
    for key in keys {
        let series =
            |d: &Path| fs::read(d.join("points").join(key).join("timeseries.csv")).unwrap();
        assert!(series(a) == series(b), "point {key}: time series differ");
    }
}

pub fn keys(scene: &Path) -> Vec<String> {
    let sweep = tumble::sweep::load(scene, None).unwrap_or_else(|e| panic!("{e}"));
    sweep.points.iter().map(|p| p.key.clone()).collect()
}

/// The state word `--status` gives point `index`, and its line.
pub fn status_of(
    dir: &Path,
    scene: &str,
    output: &str,
    index: usize,
    env: &[(&str, &str)],
) -> String {
    let out = tumble(dir, &["sweep", scene, "--output", output, "--status"], env);
    assert_status(&out, 0, "--status");
    let report = text(&out.stdout);
    report
        .lines()
        .find(|l| l.split_whitespace().next() == Some(&index.to_string()))
        .unwrap_or_else(|| panic!("no line for point {index}:\n{report}"))
        .to_string()
}

pub fn word(line: &str) -> &str {
    line.split_whitespace().nth(2).unwrap_or("")
}

pub struct Frozen(pub i32);

impl Frozen {
    pub fn new(pid: i32) -> Frozen {
        signal(pid, libc::SIGSTOP);
        Frozen(pid)
    }
}

impl Drop for Frozen {
    fn drop(&mut self) {
        // SAFETY: kill(2) with SIGCONT on the process this guard stopped.
        unsafe {
            libc::kill(self.0, libc::SIGCONT);
        }
    }
}

pub fn signal(pid: i32, sig: i32) {
    // SAFETY: kill(2) on a process (or group) we started and have not waited for.
    assert_eq!(unsafe { libc::kill(pid, sig) }, 0, "kill {pid} {sig}");
}

pub fn wait_exit(child: &mut Child, what: &str) -> i32 {
    let start = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s.code().unwrap_or(-1);
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "{what} did not end"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

// The script under a stand-in scheduler

/// A sweep whose points take a few seconds.
pub fn stand_in_scene(points: &str, steps: u64) -> String {
    stand_in_scene_n(points, steps, 32)
}

pub fn stand_in_scene_n(points: &str, steps: u64, n: usize) -> String {
    format!(
        r#"(
    name: "task",
    particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: {n}, phi: 0.8),
    box: LeesEdwards(strain_rate: 1e-2),
    observers: [Nematic, Rotation, Stress, Energy, ContactAngles(bins: 36)],
    run: (duration: Steps({steps}), sample_every: Steps(500)),
    sweep: (over: (seed: {points})),
)"#
    )
}
