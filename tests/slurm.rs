//! Sweeps as Slurm job arrays.
//!
//! - The generated script against its golden file, `tests/golden/slurm-array.sbatch` (the
//!   paths that vary - binary, scene, working directory - replaced by placeholders).
//!   Regenerate it after a deliberate change with
//!   `TUMBLE_BLESS=1 cargo test --test slurm golden` and review the diff.
//! - The script's signal handling under a stand-in scheduler: the script run by bash with the
//!   variables Slurm sets, signals sent as Slurm sends them, `scontrol` and `sbatch` replaced
//!   by recorders. These run everywhere.
//! - The whole workflow on a real one-node Slurm that `tests/slurm/cluster.sh` starts (root,
//!   Debian's slurm-wlm and munge): submit, watch, time limits and requeues, scancel and
//!   resubmission, collect, against a local run of the same sweep bit for bit. Where the
//!   cluster cannot start, the test says so on stderr and is skipped; with
//!   `TUMBLE_REQUIRE_SLURM=1` (as `.ci/run` sets once slurm-wlm is installed) it fails.

mod common;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_tumble");

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn tumble(dir: &Path, args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(BIN);
    c.current_dir(dir).args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("the tumble binary runs")
}

#[track_caller]
fn assert_status(out: &Output, code: i32, what: &str) {
    assert_eq!(
        out.status.code(),
        Some(code),
        "{what}:\nstdout:\n{}\nstderr:\n{}",
        text(&out.stdout),
        text(&out.stderr)
    );
}

fn wait_for(what: &str, timeout: Duration, mut ready: impl FnMut() -> bool) {
    let start = Instant::now();
    while !ready() {
        assert!(start.elapsed() < timeout, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// A results table without the two timing columns, the only ones allowed to differ
/// between runs of the same sweep.
fn table_without_timing(path: &Path) -> Vec<Vec<String>> {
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
fn assert_same_results(a: &Path, b: &Path, keys: &[String]) {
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

fn keys(scene: &Path) -> Vec<String> {
    let sweep = tumble::sweep::load(scene, None).unwrap_or_else(|e| panic!("{e}"));
    sweep.points.iter().map(|p| p.key.clone()).collect()
}

/// The state word `--status` gives point `index`, and its line.
fn status_of(dir: &Path, scene: &str, output: &str, index: usize, env: &[(&str, &str)]) -> String {
    let out = tumble(dir, &["sweep", scene, "--output", output, "--status"], env);
    assert_status(&out, 0, "--status");
    let report = text(&out.stdout);
    report
        .lines()
        .find(|l| l.split_whitespace().next() == Some(&index.to_string()))
        .unwrap_or_else(|| panic!("no line for point {index}:\n{report}"))
        .to_string()
}

fn word(line: &str) -> &str {
    line.split_whitespace().nth(2).unwrap_or("")
}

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

/// A sweep whose points take a few seconds.
fn stand_in_scene(points: &str, steps: u64) -> String {
    stand_in_scene_n(points, steps, 32)
}

fn stand_in_scene_n(points: &str, steps: u64, n: usize) -> String {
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

fn signal(pid: i32, sig: i32) {
    // SAFETY: kill(2) on a process (or group) we started and have not waited for.
    assert_eq!(unsafe { libc::kill(pid, sig) }, 0, "kill {pid} {sig}");
}

fn wait_exit(child: &mut Child, what: &str) -> i32 {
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
struct Frozen(i32);

impl Frozen {
    fn new(pid: i32) -> Frozen {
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
            // A requeued task waits two minutes before Slurm starts it again: skip the wait.
            if state == "PENDING" && reason == "BeginTime" {
                let r = cluster.run(
                    "scontrol",
                    &["update", &format!("JobId={task}"), "StartTime=now"],
                );
                assert_status(&r, 0, "scontrol update StartTime=now");
                released += 1;
            }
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
