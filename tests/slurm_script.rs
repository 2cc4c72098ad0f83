//! The job-array script of `tumble sweep --slurm`.
//!
//! - Against its golden file, `tests/golden/slurm-array.sbatch` (the paths that vary -
//!   binary, scene, working directory - replaced by placeholders). Regenerate it after a
//!   deliberate change with `TUMBLE_BLESS=1 cargo test --test slurm_script golden`, and
//!   review the diff.
//! - Its signal handling under a stand-in scheduler: the script run by bash with the
//!   variables Slurm sets, signals sent as Slurm sends them, `scontrol` and `sbatch`
//!   replaced by recorders. These need no Slurm; `tests/slurm.rs` runs a real one.

mod common;
#[path = "slurm/support.rs"]
mod support;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::Duration;
use support::*;

// ---------------------------------------------------------------------------------------
// The script against its golden file

const GOLDEN: &str = r#"(
    name: "golden",
    particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 16, phi: 0.5),
    box: LeesEdwards(strain_rate: 0.01),
    run: (duration: Steps(100)),
    sweep: (over: (phi: [0.5, 0.6], seed: [1, 2])),
)"#;

#[test]
fn the_job_array_script_matches_its_golden_file() {
    let dir = fs::canonicalize(common::out_dir("slurm-golden")).unwrap();
    fs::write(dir.join("golden.ron"), GOLDEN).unwrap();
    let out = tumble(
        &dir,
        &[
            "sweep",
            "golden.ron",
            "--slurm",
            "--dry-run",
            "--output",
            "results/golden",
            "--retry-failed",
            "--partition",
            "short",
            "--time",
            "2-00:00:00",
            "--cpus-per-task",
            "2",
            "--mem",
            "2G",
            "--account",
            "physics",
            "--qos",
            "normal",
            "--max-running",
            "8",
            "--points-per-task",
            "3",
        ],
        &[],
    );
    assert_status(&out, 0, "--slurm --dry-run");
    let script = dir.join("results/golden/slurm/golden.sbatch");
    // Four points in groups of three: two tasks; nothing was submitted.
    assert!(
        text(&out.stdout).contains(&format!(
            "sbatch --parsable --array=0-1%8 {}",
            script.display()
        )),
        "{}",
        text(&out.stdout)
    );
    assert!(!dir.join("results/golden/slurm/jobs.txt").exists());
    assert!(dir.join("results/golden/sweep.json").is_file());
    let syntax = Command::new("bash")
        .arg("-n")
        .arg(&script)
        .output()
        .unwrap();
    assert_status(&syntax, 0, "bash -n on the script");

    let binary = fs::canonicalize(BIN).unwrap();
    let generated = fs::read_to_string(&script)
        .unwrap()
        .replace(binary.to_str().unwrap(), "@TUMBLE@")
        .replace(dir.join("golden.ron").to_str().unwrap(), "@SCENE@")
        .replace(dir.to_str().unwrap(), "@WORKDIR@");
    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/slurm-array.sbatch");
    if std::env::var_os("TUMBLE_BLESS").is_some() {
        fs::write(&golden, &generated).unwrap();
    }
    let expected = fs::read_to_string(&golden).unwrap_or_default();
    assert!(
        generated == expected,
        "the script differs from {} (TUMBLE_BLESS=1 rewrites it):\n{generated}",
        golden.display()
    );
}

// ---------------------------------------------------------------------------------------
// The script under a stand-in scheduler

/// A folder with the scene, the local run of it, the array's script (`--dry-run`), and
/// `scontrol` and `sbatch` stand-ins that write their arguments to `calls.txt`.
struct StandIn {
    dir: PathBuf,
    scene: PathBuf,
    script: PathBuf,
}

impl StandIn {
    fn new(name: &str, scene: &str, slurm: &[&str]) -> StandIn {
        let dir = fs::canonicalize(common::out_dir(name)).unwrap();
        let path = dir.join("task.ron");
        fs::write(&path, scene).unwrap();
        let s = path.to_str().unwrap();
        assert_status(
            &tumble(&dir, &["sweep", s, "-o", "straight", "-j", "2", "-q"], &[]),
            0,
            "local sweep",
        );
        let mut args = vec!["sweep", s, "-o", "array", "--slurm", "--dry-run"];
        args.extend_from_slice(slurm);
        assert_status(&tumble(&dir, &args, &[]), 0, "--slurm --dry-run");
        let bin = dir.join("bin");
        fs::create_dir_all(&bin).unwrap();
        for (tool, body) in [
            ("scontrol", "exit \"${FAKE_SCONTROL_STATUS:-0}\""),
            ("sbatch", "echo 555"),
        ] {
            let p = bin.join(tool);
            fs::write(
                &p,
                format!(
                    "#!/bin/sh\necho \"{tool} $*\" >> {}/calls.txt\n{body}\n",
                    dir.display()
                ),
            )
            .unwrap();
            Command::new("chmod").arg("+x").arg(&p).status().unwrap();
        }
        StandIn {
            script: dir.join("array/slurm/task.sbatch"),
            dir,
            scene: path,
        }
    }

    /// Starts array task `task` of job 77 as Slurm would (the batch shell in its own process
    /// group), its output appended to `log.txt`.
    fn start(&self, task: usize, restart: u32, env: &[(&str, &str)]) -> Child {
        use std::os::unix::process::CommandExt;
        let log = fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(self.dir.join("log.txt"))
            .unwrap();
        let mut c = Command::new("bash");
        c.arg(&self.script)
            .env("SLURM_ARRAY_JOB_ID", "77")
            .env("SLURM_ARRAY_TASK_ID", task.to_string())
            .env("SLURM_RESTART_COUNT", restart.to_string())
            .env(
                "PATH",
                format!(
                    "{}:{}",
                    self.dir.join("bin").display(),
                    std::env::var("PATH").unwrap_or_default()
                ),
            )
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .process_group(0);
        for (k, v) in env {
            c.env(k, v);
        }
        c.spawn().expect("bash runs")
    }

    fn status(&self, index: usize) -> String {
        status_of(&self.dir, self.scene.to_str().unwrap(), "array", index, &[])
    }

    fn calls(&self) -> String {
        fs::read_to_string(self.dir.join("calls.txt")).unwrap_or_default()
    }

    fn log(&self) -> String {
        fs::read_to_string(self.dir.join("log.txt")).unwrap_or_default()
    }

    /// Waits for point `index` to be running (its folder locked), then holds its tumble
    /// stopped, so that it is still running whenever the signals of the test come.
    fn hold(&self, index: usize) -> Frozen {
        wait_for("the point to run", Duration::from_secs(60), || {
            word(&self.status(index)) == "running"
        });
        let sweep = tumble::sweep::load(&self.scene, Some(&self.dir.join("array"))).unwrap();
        let dir = self.dir.join(sweep.point_dir(&sweep.points[index]));
        let holder = tumble::lock::held_by(&dir).expect("the lock of a running point");
        Frozen::new(holder.pid as i32)
    }
}

#[test]
fn a_task_told_of_its_time_limit_checkpoints_requeues_itself_and_resumes_bit_for_bit() {
    let t = StandIn::new(
        "slurm-limit",
        &stand_in_scene("[1, 2]", 60_000),
        &["--points-per-task", "2"],
    );
    let mut task = t.start(0, 0, &[]);
    let held = t.hold(0);
    let line = t.status(0);
    assert!(
        line.contains(&format!("on {}", tumble::lock::host_name())),
        "{line}"
    );
    // What `#SBATCH --signal=B:USR1@S` does: USR1 to the batch shell alone.
    signal(task.id() as i32, libc::SIGUSR1);
    wait_for(
        "the shell to take the signal",
        Duration::from_secs(30),
        || t.log().contains("Slurm says the time limit is near"),
    );
    drop(held);
    assert_eq!(wait_exit(&mut task, "the signalled task"), 0, "{}", t.log());
    assert_eq!(t.calls(), "scontrol requeue 77_0\n", "{}", t.log());
    assert!(
        t.log().contains("the time limit is near: requeueing 77_0"),
        "{}",
        t.log()
    );
    let line = t.status(0);
    assert_eq!(word(&line), "stopped", "{line}");
    // The group's second point waits for the next run of the task.
    assert_eq!(word(&t.status(1)), "not_started");

    // The requeued task: the same script, Slurm's restart count up by one.
    let mut again = t.start(0, 1, &[]);
    assert_eq!(wait_exit(&mut again, "the requeued task"), 0, "{}", t.log());
    assert!(t.log().contains("point 1, job 77_0 (run 1)"), "{}", t.log());
    let s = t.scene.to_str().unwrap();
    assert_status(
        &tumble(&t.dir, &["sweep", s, "-o", "array", "--collect", "-q"], &[]),
        0,
        "--collect",
    );
    assert_same_results(
        &t.dir.join("straight"),
        &t.dir.join("array"),
        &keys(&t.scene),
    );
}

#[test]
fn a_cancelled_task_stops_once_with_a_checkpoint_is_not_requeued_and_resumes_when_resubmitted() {
    let t = StandIn::new("slurm-cancel", &stand_in_scene_n("[3]", 6_000, 2048), &[]);
    let mut task = t.start(0, 0, &[]);
    let held = t.hold(0);
    // What scancel does: SIGTERM to every process of the job, the shell and tumble alike.
    // tumble must see one SIGTERM: a second, while it writes its checkpoint, would stop it
    // at once without one. (Sent to a running tumble: two SIGTERMs pending on a stopped
    // process count as one.)
    drop(held);
    signal(-(task.id() as i32), libc::SIGTERM);
    assert_eq!(wait_exit(&mut task, "the cancelled task"), 5, "{}", t.log());
    assert_eq!(t.calls(), "", "a cancelled task is not requeued");
    assert!(t.log().contains("stopped with checkpoints"), "{}", t.log());
    let line = t.status(0);
    assert!(
        word(&line) == "stopped" && line.contains("resumes from its checkpoint"),
        "{line}"
    );
    let checkpoints: Vec<_> = fs::read_dir(t.dir.join("array/points/seed=3"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmbck"))
        .collect();
    assert_eq!(checkpoints.len(), 1, "the checkpoint the stop wrote");

    // Resubmitted: a new job, from the checkpoint.
    let mut again = t.start(0, 0, &[]);
    assert_eq!(
        wait_exit(&mut again, "the resubmitted task"),
        0,
        "{}",
        t.log()
    );
    let s = t.scene.to_str().unwrap();
    assert_status(
        &tumble(&t.dir, &["sweep", s, "-o", "array", "--collect", "-q"], &[]),
        0,
        "--collect",
    );
    assert_same_results(
        &t.dir.join("straight"),
        &t.dir.join("array"),
        &keys(&t.scene),
    );
}

#[test]
fn a_task_whose_requeue_is_refused_submits_itself_again() {
    let t = StandIn::new("slurm-refused", &stand_in_scene("[4]", 80_000), &[]);
    let mut task = t.start(0, 0, &[("FAKE_SCONTROL_STATUS", "1")]);
    let held = t.hold(0);
    signal(task.id() as i32, libc::SIGUSR1);
    wait_for(
        "the shell to take the signal",
        Duration::from_secs(30),
        || t.log().contains("Slurm says the time limit is near"),
    );
    drop(held);
    assert_eq!(wait_exit(&mut task, "the signalled task"), 0, "{}", t.log());
    assert_eq!(
        t.calls(),
        format!(
            "scontrol requeue 77_0\nsbatch --parsable --array=0 --export=ALL,TUMBLE_SLURM_CONTINUED=1 {}\n",
            t.script.display()
        )
    );
    let jobs = fs::read_to_string(t.dir.join("array/slurm/jobs.txt")).unwrap();
    assert!(jobs.starts_with("555 0 1 "), "{jobs}");
    assert_eq!(word(&t.status(0)), "stopped");
}
