//! A run killed outright (SIGKILL) and resumed, and one writer per output folder:
//! - a second run, a `--resume` or an `--overwrite` into a folder in use is refused, naming
//!   the run that holds it; the lock a killed run leaves is taken over;
//! - after SIGKILL and `--resume`, every trajectory segment is a complete MCAP file (the
//!   official Python reader reads each without recovery), the killed one says it was closed
//!   on resume, no frame or sample is missing, and frames recorded twice are identical;
//!   with a segment gone, `tumble inspect` names the missing steps.

mod common;

use common::{out_dir, python, read_with_python, tumble};
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Output, Stdio};
use std::time::{Duration, Instant};
use tumble::record::{self, inspect::inspect};

fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn scene(dir: &Path, name: &str) -> PathBuf {
    let p = dir.join("scene.ron");
    fs::write(
        &p,
        format!(
            r#"(
            name: "{name}",
            seed: 8,
            particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 64, phi: 0.8),
            box: LeesEdwards(strain_rate: 0.01),
            run: (duration: Steps(100000000), sample_every: Steps(50)),
            output: (checkpoint: (every: Steps(10000)),
                     trajectory: (every: Steps(100), flush_seconds: 0.2)),
        )"#
        ),
    )
    .unwrap();
    p
}

/// A run in the background, killed when dropped: a failed assertion does not leave it
/// running.
struct Background(Child);

impl std::ops::Deref for Background {
    type Target = Child;
    fn deref(&self) -> &Child {
        &self.0
    }
}

impl std::ops::DerefMut for Background {
    fn deref_mut(&mut self) -> &mut Child {
        &mut self.0
    }
}

impl Drop for Background {
    fn drop(&mut self) {
        // Already ended (killed by the test): both calls fail harmlessly.
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts a long run of `scene` into `out` in the background.
fn start(scene: &Path, out: &Path) -> Background {
    Background(
        tumble()
            .args(["run", "-q", "-j", "1", "-o"])
            .arg(out)
            .arg(scene)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("tumble starts"),
    )
}

/// Waits until `ready` holds, the child still running.
fn wait_for(child: &mut Child, what: &str, ready: impl Fn() -> bool) {
    let started = Instant::now();
    while !ready() {
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn kill(child: &mut Child) {
    child.kill().expect("SIGKILL");
    child.wait().unwrap();
}

fn run(args: &[&str], out: &Path) -> Output {
    tumble()
        .args(["run", "-q", "-j", "1"])
        .args(args)
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn a_folder_in_use_is_refused_and_a_killed_runs_lock_taken_over() {
    let dir = out_dir("lock");
    let scene = scene(&dir, "lock");
    let out = dir.join("out");
    let mut first = start(&scene, &out);
    let lock = out.join(tumble::lock::LOCK_FILE);
    wait_for(&mut first, "the lock", || {
        fs::read_to_string(&lock).is_ok_and(|t| t.contains("host"))
    });
    let pid = format!("pid {}", first.id());
    // A second run, --overwrite, and --resume: all refused while the first runs.
    for args in [vec!["-o"], vec!["--overwrite", "-o"]] {
        let o = tumble()
            .args(["run", "-q"])
            .args(&args)
            .arg(&out)
            .arg(&scene)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(7), "{args:?}: {}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("is in use by another tumble run"), "{err}");
        assert!(err.contains(&pid) && err.contains("host "), "{err}");
    }
    let o = run(&["--resume"], &out);
    assert_eq!(o.status.code(), Some(7), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains(&pid));
    // The first run was not disturbed.
    assert!(first.try_wait().unwrap().is_none());
    // Killed, it leaves its lock file, unlocked: the next run takes it over and says whose
    // it was.
    kill(&mut first);
    assert!(lock.exists());
    let o = tumble()
        .args([
            "run",
            "-q",
            "--stop-after-steps",
            "100",
            "--overwrite",
            "-o",
        ])
        .arg(&out)
        .arg(&scene)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("took over the lock") && err.contains(&pid),
        "{err}"
    );
    // A run that ends, however, removes its lock.
    assert!(!lock.exists());
    let _ = fs::remove_dir_all(&dir);
}

/// Every `/state` message of a segment, by step (raw bytes).
fn frames(path: &Path) -> Vec<(u64, Vec<u8>)> {
    let bytes = fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .expect("the segment opens")
        .map(|m| m.expect("every message reads"))
        .filter(|m| m.channel.topic == record::STATE_TOPIC)
        .map(|m| {
            let data = m.data.into_owned();
            (record::state::peek_strain(&data).unwrap().0, data)
        })
        .collect()
}

fn inspect_json(out: &Path) -> Value {
    let o = tumble()
        .args(["inspect", "--json"])
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    serde_json::from_slice(&o.stdout).expect("JSON")
}

/// The steps a list of `{first, last, count}` ranges covers, on a grid of `every`.
fn expand(ranges: &Value, every: u64) -> BTreeSet<u64> {
    let mut out = BTreeSet::new();
    for r in ranges.as_array().unwrap() {
        let (a, b) = (r["first"].as_u64().unwrap(), r["last"].as_u64().unwrap());
        let mut s = a;
        while s <= b {
            out.insert(s);
            s += every;
        }
        assert_eq!(r["count"].as_u64().unwrap(), (b - a) / every + 1);
    }
    out
}

#[test]
fn a_killed_run_resumes_into_complete_segments_without_gaps() {
    let dir = out_dir("killed");
    let scene = scene(&dir, "killed");
    let out = dir.join("out");
    let trajectory = out.join(record::FILE_NAME);
    let mut child = start(&scene, &out);
    // Killed well after a checkpoint, with flushed frames after it.
    wait_for(&mut child, "a checkpoint", || {
        !tumble::checkpoint::list(&out).is_empty()
    });
    let checkpoint = tumble::checkpoint::list(&out)[0].0;
    wait_for(&mut child, "frames past the checkpoint", || {
        inspect(&trajectory)
            .map(|r| r.frame_steps.iter().any(|s| *s > checkpoint + 500))
            .unwrap_or(false)
    });
    kill(&mut child);
    let killed = inspect(&trajectory).unwrap();
    assert!(!killed.end.complete);
    let checkpoint = tumble::checkpoint::list(&out)[0].0;
    // Every frame before the checkpoint was on disk: checkpoints sync the trajectory (the
    // checkpoint's own step is recorded by the run that continues from it).
    for s in (0..checkpoint).step_by(100) {
        assert!(
            killed.frame_steps.contains(&s),
            "frame {s} lost before checkpoint {checkpoint}"
        );
    }

    // Resumed and stopped twice: three segments, each closed; the second runs 1000 steps
    // past what the killed one had flushed.
    let flushed = *killed.frame_steps.iter().max().unwrap();
    let first_stop = (flushed.saturating_sub(checkpoint) + 1000).to_string();
    let o = run(&["--stop-after-steps", &first_stop, "--resume"], &out);
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("took over the lock"), "{err}");
    let o = run(&["--stop-after-steps", "1500", "--resume"], &out);
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
    let segments = record::segments(&out);
    assert_eq!(segments.len(), 3, "{segments:?}");

    // The killed segment was closed on resume: complete, saying so.
    let first = inspect(&segments[0].1).unwrap();
    assert!(first.end.complete, "{:?}", first.end);
    assert!(first.recovered);
    assert_eq!(
        first.frame_steps, killed.frame_steps,
        "it kept every frame it had flushed"
    );
    let outcome = first.outcome.as_ref().unwrap();
    assert_eq!(outcome.get("status").map(String::as_str), Some("killed"));

    // The official reader reads every segment as a complete file, no recovery.
    if let Some(py) = python() {
        let csv = out.join("timeseries.csv");
        for (_, path) in &segments {
            let report = read_with_python(&py, path, &csv, false);
            assert_eq!(report["complete"], true, "{}", path.display());
            assert!(report["observables_compared"].as_u64().unwrap() > 0);
        }
    }

    // Nothing is missing; a frame recorded twice (after the checkpoint in the killed
    // segment, then again by the resumed run) is the same frame, bit for bit.
    let report = inspect_json(&out);
    assert_eq!(report["gaps"]["frames"], serde_json::json!([]), "{report}");
    assert_eq!(report["gaps"]["samples"], serde_json::json!([]), "{report}");
    assert_eq!(report["recovered"].as_array().unwrap().len(), 1, "{report}");
    let mut seen: BTreeMap<u64, Vec<u8>> = BTreeMap::new();
    let mut twice = 0;
    for (_, path) in &segments {
        for (step, data) in frames(path) {
            if let Some(earlier) = seen.get(&step) {
                assert!(*earlier == data, "frame {step} differs between segments");
                twice += 1;
            }
            seen.insert(step, data);
        }
    }
    // Duplicates exist when the killed segment had flushed frames at or past the checkpoint
    // the run resumed from (the usual case: it is killed between checkpoints).
    assert_eq!(twice > 0, flushed >= checkpoint, "{flushed} {checkpoint}");
    let o = tumble().arg("inspect").arg(&out).output().unwrap();
    let listing = String::from_utf8_lossy(&o.stdout);
    assert!(listing.contains("frames: none missing"), "{listing}");
    assert!(
        listing.contains("recovered: its writer was killed"),
        "{listing}"
    );

    // With the middle segment gone, inspect names the steps it held that no other holds.
    let middle = frames(&segments[1].1);
    fs::remove_file(&segments[1].1).unwrap();
    let others: BTreeSet<u64> = [&segments[0].1, &segments[2].1]
        .iter()
        .flat_map(|p| frames(p).into_iter().map(|(s, _)| s))
        .collect();
    let lost: BTreeSet<u64> = middle
        .iter()
        .map(|(s, _)| *s)
        .filter(|s| !others.contains(s))
        .collect();
    assert!(!lost.is_empty());
    let report = inspect_json(&out);
    assert_eq!(expand(&report["gaps"]["frames"], 100), lost, "{report}");
    let o = tumble().arg("inspect").arg(&out).output().unwrap();
    let listing = String::from_utf8_lossy(&o.stdout);
    let (a, b) = (lost.first().unwrap(), lost.last().unwrap());
    assert!(
        listing.contains(&format!("missing frames ({} up to step", lost.len()))
            && listing.contains(&format!("steps {a} to {b}")),
        "{listing}"
    );
    let _ = fs::remove_dir_all(&dir);
}
