//! Sweeps as Slurm job arrays on a real one-node Slurm that `tests/slurm/cluster.sh` starts
//! (as root, with Debian's slurm-wlm and munge): submit, watch with `--status`, the time
//! limit and the requeue, scancel and resubmission, collect, against local runs of the same
//! sweeps bit for bit. Where the cluster cannot start, the test says so on stderr and is
//! skipped; with `TUMBLE_REQUIRE_SLURM=1` (which `.ci/run` sets once slurm-wlm is installed)
//! it fails instead. `tests/slurm_script.rs` tests the script itself, everywhere.

mod common;
#[path = "slurm/support.rs"]
mod support;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};
use support::*;

// ---------------------------------------------------------------------------------------
// A real one-node Slurm

/// The one-node cluster `tests/slurm/cluster.sh` runs in a scratch folder; dropping it
/// cancels its jobs and stops its daemons, also when the test fails.
struct Cluster {
    dir: PathBuf,
    conf: String,
}

impl Cluster {
    fn script() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/slurm/cluster.sh")
    }

    /// Starts the cluster, or says why it cannot.
    fn up(dir: &Path) -> Result<Cluster, String> {
        if unsafe { libc::geteuid() } != 0 {
            return Err(
                "the one-node cluster runs its daemons as root, and this is not root".into(),
            );
        }
        let ports = free_ports();
        let out = Command::new("bash")
            .arg(Cluster::script())
            .arg("up")
            .arg(dir)
            .env("SLURMCTLD_PORT", ports.0.to_string())
            .env("SLURMD_PORT", ports.1.to_string())
            .output()
            .map_err(|e| format!("cannot run cluster.sh: {e}"))?;
        let stdout = text(&out.stdout);
        match stdout.lines().find_map(|l| l.strip_prefix("SLURM_CONF=")) {
            Some(conf) if out.status.success() => Ok(Cluster {
                dir: dir.to_path_buf(),
                conf: conf.to_string(),
            }),
            _ => Err(format!(
                "cluster.sh up failed: {}{}",
                text(&out.stderr).trim(),
                stdout.trim()
            )),
        }
    }

    fn env(&self) -> [(&str, &str); 1] {
        [("SLURM_CONF", self.conf.as_str())]
    }

    /// A Slurm command against this cluster.
    fn run(&self, tool: &str, args: &[&str]) -> Output {
        Command::new(tool)
            .args(args)
            .env("SLURM_CONF", &self.conf)
            .output()
            .unwrap_or_else(|e| panic!("{tool}: {e}"))
    }

    /// The tasks `squeue` lists: `(job_task, state, reason)`.
    fn queue(&self) -> Vec<(String, String, String)> {
        let out = self.run("squeue", &["--noheader", "--array", "--format=%i %T %r"]);
        text(&out.stdout)
            .lines()
            .filter_map(|l| {
                let f: Vec<&str> = l.split_whitespace().collect();
                (f.len() >= 3).then(|| (f[0].to_string(), f[1].to_string(), f[2].to_string()))
            })
            .collect()
    }

    /// The end of the controller's log, for failure messages.
    fn log_tail(&self) -> String {
        let log = fs::read_to_string(self.dir.join("log/slurmctld.log")).unwrap_or_default();
        let lines: Vec<&str> = log.lines().collect();
        lines[lines.len().saturating_sub(20)..].join("\n")
    }

    /// The pids of the daemons, from their pid files.
    fn daemons(&self) -> Vec<i32> {
        ["run/slurmctld.pid", "run/slurmd.pid", "munge/munged.pid"]
            .iter()
            .filter_map(|f| fs::read_to_string(self.dir.join(f)).ok())
            .filter_map(|t| t.trim().parse().ok())
            .collect()
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new("bash")
            .arg(Cluster::script())
            .arg("down")
            .arg(&self.dir)
            .status();
    }
}

/// Two TCP ports nothing listens on now.
fn free_ports() -> (u16, u16) {
    let a = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let b = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    (
        a.local_addr().unwrap().port(),
        b.local_addr().unwrap().port(),
    )
}

fn alive(pid: i32) -> bool {
    // SAFETY: signal 0 only checks that the process exists.
    unsafe { libc::kill(pid, 0) == 0 }
}

/// Skips the test, saying why, or fails it where Slurm is required.
fn cannot_run(reason: &str) {
    if std::env::var("TUMBLE_REQUIRE_SLURM").as_deref() == Ok("1") {
        panic!("TUMBLE_REQUIRE_SLURM=1 but the Slurm test cannot run: {reason}");
    }
    eprintln!("skipped: the real-Slurm test cannot run here: {reason} (set TUMBLE_REQUIRE_SLURM=1 to make this a failure)");
}

fn long_scene(rate: f64) -> String {
    // Points of about 10 s each (the rate of short points underestimates that of long ones).
    let steps = ((rate * 10.0 / 1000.0).ceil() as u64).max(10) * 1000;
    format!(
        r#"(
    name: "long",
    particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 32, phi: 0.8),
    box: LeesEdwards(strain_rate: 1e-2),
    observers: [Nematic, Rotation, Stress, Energy, ContactAngles(bins: 36)],
    run: (duration: Steps({steps}), sample_every: Steps(1000)),
    sweep: (over: (seed: [1, 2])),
)"#
    )
}

/// A process held stopped (SIGSTOP) until dropped, so that a test failure never leaves it
/// frozen.
#[test]
fn a_sweep_runs_as_a_job_array_on_a_real_one_node_slurm() {
    let tools = [
        "munged",
        "slurmctld",
        "slurmd",
        "sbatch",
        "squeue",
        "scontrol",
        "scancel",
    ];
    if let Some(t) = tools.iter().find(|t| {
        Command::new("sh")
            .args(["-c", &format!("command -v {t}")])
            .output()
            .map_or(true, |o| !o.status.success())
    }) {
        return cannot_run(&format!(
            "{t} is not installed (apt-get install -y slurm-wlm munge)"
        ));
    }
    let dir = fs::canonicalize(common::out_dir("slurm-real")).unwrap();
    let cluster = match Cluster::up(&dir.join("cluster")) {
        Ok(c) => c,
        Err(reason) => return cannot_run(&reason),
    };
    let env = cluster.env();
    let daemons = cluster.daemons();
    assert_eq!(daemons.len(), 3, "pid files of munged, slurmctld, slurmd");

    // A small sweep: locally, then as an array of two tasks of two points each.
    fs::write(
        dir.join("small.ron"),
        stand_in_scene("[1, 2, 3, 4]", 20_000),
    )
    .unwrap();
    let started = Instant::now();
    assert_status(
        &tumble(
            &dir,
            &["sweep", "small.ron", "-o", "local", "-j", "1", "-q"],
            &[],
        ),
        0,
        "local sweep",
    );
    // Steps per second of one point here and now, overheads included (so an underestimate).
    let rate = 4.0 * 20_000.0 / started.elapsed().as_secs_f64();
    let sub = tumble(
        &dir,
        &[
            "sweep",
            "small.ron",
            "-o",
            "array",
            "--slurm",
            "--points-per-task",
            "2",
            "--time",
            "10:00",
        ],
        &env,
    );
    assert_status(&sub, 0, "--slurm");
    assert!(
        text(&sub.stdout).contains(": array 0-1 (2 tasks)"),
        "{}",
        text(&sub.stdout)
    );
    wait_for("the small array", Duration::from_secs(120), || {
        cluster.queue().is_empty()
    });
    let status = text(
        &tumble(
            &dir,
            &["sweep", "small.ron", "-o", "array", "--status"],
            &[],
        )
        .stdout,
    );
    assert!(status.contains("4 points: 4 done"), "{status}");
    assert_status(
        &tumble(
            &dir,
            &["sweep", "small.ron", "-o", "array", "--collect", "-q"],
            &[],
        ),
        0,
        "--collect",
    );
    assert_same_results(
        &dir.join("local"),
        &dir.join("array"),
        &keys(&dir.join("small.ron")),
    );
    // Done points are not submitted again.
    let again = tumble(
        &dir,
        &["sweep", "small.ron", "-o", "array", "--slurm"],
        &env,
    );
    assert!(
        text(&again.stdout).contains("nothing to submit"),
        "{}",
        text(&again.stdout)
    );

    long_sweep(&dir, &cluster, rate);

    drop(cluster);
    for pid in daemons {
        assert!(
            !alive(pid),
            "daemon {pid} still runs after the cluster was stopped"
        );
    }
}

/// Time limits, scancel and resubmission on the cluster, against a local run.
///
/// Point 0 meets its time limit: its tumble is held stopped (as a slow machine would be)
/// until Slurm has sent the batch shell the time-limit signal (`--time 1:00 --stop-before
/// 20`: at the controller's first look at the job from 10 s after its start, within 40 s);
/// let go, it stops with a checkpoint and the task requeues itself. Point 1 is cancelled
/// with scancel and submitted again with `--slurm`.
fn long_sweep(dir: &Path, cluster: &Cluster, rate: f64) {
    let env = cluster.env();
    fs::write(dir.join("long.ron"), long_scene(rate)).unwrap();
    let scene = dir.join("long.ron");
    let s = scene.to_str().unwrap();
    let limits = ["--time", "1:00", "--stop-before", "20"];
    let mut args = vec!["sweep", s, "-o", "long", "--slurm"];
    args.extend_from_slice(&limits);
    assert_status(&tumble(dir, &args, &env), 0, "--slurm");
    let jobs = fs::read_to_string(dir.join("long/slurm/jobs.txt")).unwrap();
    let job: String = jobs
        .lines()
        .last()
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .into();
    // The local run of the same sweep, meanwhile.
    let mut local = Command::new(BIN)
        .current_dir(dir)
        .args(["sweep", s, "-o", "long-local", "-j", "2", "-q"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let status = |k: usize| status_of(dir, s, "long", k, &[]);
    let log = |k: usize| {
        fs::read_to_string(dir.join(format!("long/slurm/logs/{job}_{k}.out"))).unwrap_or_default()
    };
    let point_dir = |k: usize| {
        let sweep = tumble::sweep::load(&scene, Some(&dir.join("long"))).unwrap();
        sweep.point_dir(&sweep.points[k])
    };
    let start = Instant::now();
    let mut frozen: Option<Frozen> = None;
    let mut pending = std::collections::HashMap::new();
    let mut unqueued: Option<Instant> = None;
    let (mut held, mut cancelled, mut resubmitted, mut released) = (false, false, false, 0);
    while !(word(&status(0)) == "done" && word(&status(1)) == "done") {
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "the long sweep did not finish:\n{}\n{}\n{}\n{}",
            status(0),
            status(1),
            log(0),
            log(1)
        );
        for (task, state, reason) in cluster.queue() {
            // A requeued task waits two minutes before Slurm starts it again: skip the wait,
            // but not in the second of the requeue (the slurmd refuses a job whose
            // credential is as old as its revocation).
            if state != "PENDING" || reason != "BeginTime" {
                continue;
            }
            let since = *pending.entry(task.clone()).or_insert_with(Instant::now);
            if since.elapsed() > Duration::from_secs(3) {
                pending.remove(&task);
                let r = cluster.run(
                    "scontrol",
                    &["update", &format!("JobId={task}"), "StartTime=now"],
                );
                assert_status(&r, 0, "scontrol update StartTime=now");
                released += 1;
            }
        }
        // A stopped point 0 must be queued again (its task requeues itself).
        let queued_0 = cluster.queue().iter().any(|q| q.0 == format!("{job}_0"));
        if word(&status(0)) == "stopped" && !queued_0 {
            let since = *unqueued.get_or_insert_with(Instant::now);
            assert!(
                since.elapsed() < Duration::from_secs(15),
                "point 0 stopped and its task is not queued:\n{}\n{}",
                log(0),
                cluster.log_tail()
            );
        } else {
            unqueued = None;
        }
        if !held && word(&status(0)) == "running" {
            let holder = tumble::lock::held_by(&point_dir(0)).expect("a running point's lock");
            assert_eq!(holder.host, tumble::lock::host_name());
            frozen = Some(Frozen::new(holder.pid as i32));
            held = true;
        }
        if frozen.is_some() && log(0).contains("Slurm says the time limit is near") {
            frozen = None;
        }
        let line = status(1);
        if !cancelled && word(&line) == "running" {
            // --status names the run from its folder's lock.
            assert!(
                line.contains(&format!("on {}", tumble::lock::host_name())),
                "{line}"
            );
            std::thread::sleep(Duration::from_secs(1));
            assert_status(
                &cluster.run("scancel", &[&format!("{job}_1")]),
                0,
                "scancel",
            );
            cancelled = true;
        }
        let queued_1 = cluster.queue().iter().any(|q| q.0 == format!("{job}_1"));
        if cancelled && !resubmitted && word(&line) == "stopped" && !queued_1 {
            assert!(log(1).contains("stopped with checkpoints"), "{}", log(1));
            let out = tumble(dir, &args, &env);
            assert_status(&out, 0, "resubmission");
            // Point 0 is running, or queued again: only point 1 goes.
            let said = text(&out.stdout);
            assert!(said.contains(": array 1 (1 tasks)"), "{said}");
            assert!(
                said.contains("being run now, left to their runs: points 0")
                    || said.contains("still queued or running in Slurm (jobs.txt): points 0"),
                "{said}"
            );
            resubmitted = true;
        }
        std::thread::sleep(Duration::from_millis(300));
    }
    drop(frozen);
    assert!(held && cancelled && resubmitted);
    let log0 = log(0);
    assert!(
        log0.contains(&format!("the time limit is near: requeueing {job}_0")),
        "{log0}"
    );
    assert!(
        released >= 1 && log0.contains(&format!("point 0, job {job}_0 (run 1)")),
        "{log0}"
    );
    let jobs = fs::read_to_string(dir.join("long/slurm/jobs.txt")).unwrap();
    assert_eq!(
        jobs.lines().filter(|l| !l.starts_with('#')).count(),
        2,
        "{jobs}"
    );
    assert_eq!(wait_exit(&mut local, "the local sweep"), 0, "local sweep");
    assert_status(
        &tumble(dir, &["sweep", s, "-o", "long", "--collect", "-q"], &[]),
        0,
        "--collect",
    );
    assert_same_results(&dir.join("long-local"), &dir.join("long"), &keys(&scene));
}
