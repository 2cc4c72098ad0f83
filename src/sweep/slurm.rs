//! `tumble sweep SCENE --slurm`: a sweep as a Slurm job array.
//!
//! The array's script, `<out>/slurm/<name>.sbatch`, gives each array task one point (or a
//! group of `--points-per-task` points, run one after the other), which it runs as `tumble
//! sweep SCENE --point I` into the point's own folder: the same command a local sweep runs,
//! so the folders, and the tables `--collect` writes from them, are the same wherever the
//! points ran. The script names the binary, the scene and the working directory by absolute
//! paths, so that it runs the same from any node.
//!
//! Time limits: `#SBATCH --signal=B:USR1@S` makes Slurm send SIGUSR1 to the batch shell
//! alone `S` seconds before the limit; the shell passes one SIGTERM on to tumble, which
//! writes a checkpoint and exits with status 5, and the task requeues itself (`scontrol
//! requeue` of its own array task, `#SBATCH --requeue`; where that is refused, it submits
//! itself again and notes the job in `jobs.txt`). Its next job resumes from the checkpoint,
//! so a point longer than any time limit runs as many jobs, bit for bit as one run. The
//! shell does not pass on a SIGTERM of its own: Slurm sends those (`scancel`, the limit
//! itself) to tumble too, and a second SIGTERM would stop tumble without a checkpoint. A
//! cancelled task stops with a checkpoint and is not requeued. Between checkpoints taken
//! on signals, tasks also write one every `checkpoint_seconds` of wall time, so that a node
//! failure loses little.
//!
//! `<out>/slurm/jobs.txt` lists every submission (job id, array, points per task, time);
//! a new `--slurm` leaves out the points that are done, running (their folder's lock is
//! held), failed (unless `--retry-failed`) or still queued in one of those jobs (`squeue`).

use super::status::{self, State};
use super::Sweep;
use crate::exit;
use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The shell code every array task runs, after the variables the header sets.
const TASK: &str = include_str!("slurm_task.sh");

/// How often Slurm's controller looks at time limits (s): it may send the signal this much
/// before it is due.
const SLURM_CHECK_SECONDS: u64 = 30;

/// The `--slurm` options of `tumble sweep`.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct SlurmArgs {
    /// Slurm partition (`sbatch --partition`).
    #[arg(long, requires = "slurm", value_name = "P")]
    pub partition: Option<String>,
    /// Time limit of each job (`sbatch --time`: MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM or
    /// D-HH:MM:SS); a point that needs longer runs as several jobs.
    #[arg(long, requires = "slurm", value_name = "HH:MM:SS")]
    pub time: Option<String>,
    /// CPUs of each task (`sbatch --cpus-per-task`): the threads of its point (default 1).
    #[arg(long, requires = "slurm", value_name = "K")]
    pub cpus_per_task: Option<usize>,
    /// Memory of each task (`sbatch --mem`, e.g. 2G).
    #[arg(long, requires = "slurm", value_name = "M")]
    pub mem: Option<String>,
    /// Account to charge (`sbatch --account`).
    #[arg(long, requires = "slurm", value_name = "A")]
    pub account: Option<String>,
    /// Quality of service (`sbatch --qos`).
    #[arg(long, requires = "slurm", value_name = "Q")]
    pub qos: Option<String>,
    /// Array tasks running at once (the array's `%N`).
    #[arg(long, requires = "slurm", value_name = "N")]
    pub max_running: Option<usize>,
    /// Points each array task runs, one after the other (default 1).
    #[arg(long, requires = "slurm", value_name = "G")]
    pub points_per_task: Option<usize>,
    /// Seconds before the time limit at which a task stops with a checkpoint and requeues
    /// itself (default 300, or a quarter of --time if that is less).
    #[arg(long, requires = "slurm", value_name = "S")]
    pub stop_before: Option<u64>,
    /// Write the script and print the sbatch command, but submit nothing.
    #[arg(long, requires = "slurm")]
    pub dry_run: bool,
}

/// A checked submission: what the script says and where it goes.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// The tumble binary the tasks run (absolute).
    pub binary: PathBuf,
    /// The sweep scene (absolute).
    pub scene: PathBuf,
    /// The working directory the tasks run in (the scene's relative `output.dir` is read
    /// from it).
    pub workdir: PathBuf,
    /// The `--output` the sweep was given, as given (relative to `workdir`).
    pub output: Option<PathBuf>,
    /// Points whose run failed are run again from the start.
    pub retry_failed: bool,
    /// `sbatch --partition`.
    pub partition: Option<String>,
    /// `sbatch --time`, as given, and in seconds.
    pub time: Option<(String, u64)>,
    /// `sbatch --cpus-per-task`.
    pub cpus_per_task: usize,
    /// `sbatch --mem`.
    pub mem: Option<String>,
    /// `sbatch --account`.
    pub account: Option<String>,
    /// `sbatch --qos`.
    pub qos: Option<String>,
    /// The array's `%N`.
    pub max_running: Option<usize>,
    /// Points per array task.
    pub points_per_task: usize,
    /// Seconds before the time limit at which tasks are signalled.
    pub stop_before: u64,
    /// Wall time between the checkpoints of a task's point (s).
    pub checkpoint_seconds: u64,
}

/// A Slurm time limit in seconds: `MM`, `MM:SS`, `HH:MM:SS`, `D-HH`, `D-HH:MM`, `D-HH:MM:SS`.
pub fn time_limit_seconds(text: &str) -> Result<u64, String> {
    let bad = || {
        format!(
            "--time {text:?} is not a Slurm time limit: give MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM or D-HH:MM:SS, e.g. 24:00:00"
        )
    };
    let number = |s: &str| -> Result<u64, String> {
        if s.is_empty() || !s.bytes().all(|b| b.is_ascii_digit()) || s.len() > 9 {
            return Err(bad());
        }
        s.parse().map_err(|_| bad())
    };
    let (days, rest) = match text.split_once('-') {
        Some((d, r)) => (Some(number(d)?), r),
        None => (None, text),
    };
    let parts = rest
        .split(':')
        .map(number)
        .collect::<Result<Vec<u64>, String>>()?;
    let seconds = match (days, parts.as_slice()) {
        (None, [m]) => m * 60,
        (None, [m, s]) => m * 60 + s,
        (None, [h, m, s]) => h * 3600 + m * 60 + s,
        (Some(d), [h]) => d * 86_400 + h * 3600,
        (Some(d), [h, m]) => d * 86_400 + h * 3600 + m * 60,
        (Some(d), [h, m, s]) => d * 86_400 + h * 3600 + m * 60 + s,
        _ => return Err(bad()),
    };
    if seconds == 0 {
        return Err(format!(
            "--time {text:?} is no time at all: give e.g. 24:00:00"
        ));
    }
    Ok(seconds)
}

/// Refuses a value that cannot stand on an `#SBATCH` line (white space, quotes, `#`).
fn sbatch_word(option: &str, value: &str) -> Result<String, String> {
    let ok = !value.is_empty()
        && value
            .chars()
            .all(|c| !c.is_whitespace() && !c.is_control() && !"\"'#\\".contains(c));
    if ok {
        Ok(value.to_string())
    } else {
        Err(format!(
            "--{option} {value:?} cannot be written on an #SBATCH line: give one word without spaces, quotes or #"
        ))
    }
}

fn at_least_one(option: &str, value: Option<usize>) -> Result<Option<usize>, String> {
    match value {
        Some(0) => Err(format!("--{option} must be at least 1")),
        v => Ok(v),
    }
}

impl Plan {
    /// Checks the options against each other; `binary`, `scene` and `workdir` must be
    /// absolute (the caller asks the system).
    pub fn new(
        args: &SlurmArgs,
        binary: PathBuf,
        scene: PathBuf,
        workdir: PathBuf,
        output: Option<PathBuf>,
        retry_failed: bool,
    ) -> Result<Plan, String> {
        let word = |option: &str, v: &Option<String>| {
            v.as_deref().map(|v| sbatch_word(option, v)).transpose()
        };
        let time = match &args.time {
            Some(t) => Some((sbatch_word("time", t)?, time_limit_seconds(t)?)),
            None => None,
        };
        if let Some(m) = &args.mem {
            let digits = m.trim_end_matches(['K', 'M', 'G', 'T']);
            if digits.is_empty()
                || !digits.bytes().all(|b| b.is_ascii_digit())
                || m.len() - digits.len() > 1
            {
                return Err(format!(
                    "--mem {m:?} is not a Slurm memory size: give a number of megabytes or one with K, M, G or T, e.g. 2G"
                ));
            }
        }
        let limit = time.as_ref().map(|t| t.1);
        let stop_before = match (args.stop_before, limit) {
            (Some(0), _) => return Err("--stop-before must be at least 1 second".into()),
            (Some(s), _) => s,
            (None, Some(l)) => (l / 4).min(300),
            (None, None) => 300,
        };
        if let Some(l) = limit {
            // Slurm sends the signal at its first look at the job within this much of the
            // limit; the task should have run a while by then.
            let runs = l.saturating_sub(stop_before + SLURM_CHECK_SECONDS);
            if runs < 10 {
                return Err(format!(
                    "--stop-before {stop_before} with --time {} leaves a task no time to run: Slurm looks at time limits every {SLURM_CHECK_SECONDS} s and may signal that much early; give at most --stop-before {}, or a longer --time",
                    args.time.as_deref().unwrap_or(""),
                    l.saturating_sub(SLURM_CHECK_SECONDS + 10).max(1)
                ));
            }
            if stop_before < 10 {
                return Err(format!(
                    "--time {} leaves less than 10 s between the signal and the limit: give a longer --time",
                    args.time.as_deref().unwrap_or("")
                ));
            }
        }
        Ok(Plan {
            binary,
            scene,
            workdir,
            output,
            retry_failed,
            partition: word("partition", &args.partition)?,
            time,
            cpus_per_task: at_least_one("cpus-per-task", args.cpus_per_task)?.unwrap_or(1),
            mem: args.mem.clone(),
            account: word("account", &args.account)?,
            qos: word("qos", &args.qos)?,
            max_running: at_least_one("max-running", args.max_running)?,
            points_per_task: at_least_one("points-per-task", args.points_per_task)?.unwrap_or(1),
            stop_before,
            // A tenth of a job between checkpoints, between one and ten minutes: a
            // checkpoint costs milliseconds, a node failure loses at most this.
            checkpoint_seconds: limit.map_or(600, |l| (l / 10).clamp(60, 600)),
        })
    }

    /// The number of array tasks for `points` points.
    pub fn tasks(&self, points: usize) -> usize {
        points.div_ceil(self.points_per_task)
    }
}

/// The sweep's Slurm folder, `<out>/slurm`, absolute.
pub fn slurm_dir(sweep: &Sweep, plan: &Plan) -> PathBuf {
    plan.workdir.join(&sweep.dir).join("slurm")
}

/// The script's path.
pub fn script_path(sweep: &Sweep, plan: &Plan) -> PathBuf {
    slurm_dir(sweep, plan).join(format!("{}.sbatch", job_name(&sweep.name)))
}

/// The job name: the sweep's name in the characters job names take everywhere.
fn job_name(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._-+".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// A word for the shell: as it is if it holds nothing special, else in single quotes.
pub fn shell_quote(s: &str) -> String {
    if !s.is_empty()
        && s.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"/._-+=:,@%".contains(&b))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

fn quote_path(p: &Path) -> String {
    shell_quote(&p.to_string_lossy())
}

/// Task indices as a Slurm array: `0-3,5,7-9`, then `%N`.
pub fn array_spec(tasks: &[usize], max_running: Option<usize>) -> String {
    let mut out = String::new();
    let mut k = 0;
    while k < tasks.len() {
        let mut j = k;
        while j + 1 < tasks.len() && tasks[j + 1] == tasks[j] + 1 {
            j += 1;
        }
        if !out.is_empty() {
            out.push(',');
        }
        if j > k {
            let _ = write!(out, "{}-{}", tasks[k], tasks[j]);
        } else {
            let _ = write!(out, "{}", tasks[k]);
        }
        k = j + 1;
    }
    if let Some(n) = max_running {
        let _ = write!(out, "%{n}");
    }
    out
}

/// The job-array script for the whole sweep.
pub fn script(sweep: &Sweep, plan: &Plan) -> Result<String, String> {
    let dir = slurm_dir(sweep, plan);
    let logs = dir.join("logs");
    let logs_text = logs.to_string_lossy();
    sbatch_word("output", &logs_text).map_err(|_| {
        format!(
            "the sweep's folder {} has white space, quotes or # in its path, which an #SBATCH line cannot hold: give the sweep another folder with --output",
            logs.display()
        )
    })?;
    let points = sweep.points.len();
    let tasks: Vec<usize> = (0..plan.tasks(points)).collect();
    let mut s = String::new();
    let per = if plan.points_per_task == 1 {
        "one point per array task".to_string()
    } else {
        format!(
            "{} points per array task, one after the other",
            plan.points_per_task
        )
    };
    let _ = writeln!(s, "#!/bin/bash");
    let _ = writeln!(
        s,
        "# The sweep {:?} ({points} points, {per}) as a Slurm job array, written by\n\
         # `tumble sweep --slurm`; submit it with that command (which leaves out the points that\n\
         # are done or queued) or with `sbatch --array=I,J,... THIS_FILE`.\n\
         # {} s before the time limit a task stops with a checkpoint and requeues itself.",
        sweep.name, plan.stop_before
    );
    let mut lines = vec![
        format!("job-name={}", job_name(&sweep.name)),
        format!("array={}", array_spec(&tasks, plan.max_running)),
        format!("output={logs_text}/%A_%a.out"),
        "open-mode=append".into(),
        "requeue".into(),
        format!("signal=B:USR1@{}", plan.stop_before),
        format!("cpus-per-task={}", plan.cpus_per_task),
    ];
    if let Some((t, _)) = &plan.time {
        lines.push(format!("time={t}"));
    }
    for (option, value) in [
        ("partition", &plan.partition),
        ("mem", &plan.mem),
        ("account", &plan.account),
        ("qos", &plan.qos),
    ] {
        if let Some(v) = value {
            lines.push(format!("{option}={v}"));
        }
    }
    for l in lines {
        let _ = writeln!(s, "#SBATCH --{l}");
    }
    let output = match &plan.output {
        Some(o) => format!("(--output {})", quote_path(o)),
        None => "()".into(),
    };
    let retry = if plan.retry_failed {
        "(--retry-failed)"
    } else {
        "()"
    };
    let _ = write!(
        s,
        "\ntumble={}\nscene={}\nworkdir={}\nscript={}\njobs={}\npoints={points}\nper_task={}\ncpus={}\ncheckpoint_seconds={}\noutput={output}\nretry={retry}\n",
        quote_path(&plan.binary),
        quote_path(&plan.scene),
        quote_path(&plan.workdir),
        quote_path(&script_path(sweep, plan)),
        quote_path(&dir.join("jobs.txt")),
        plan.points_per_task,
        plan.cpus_per_task,
        plan.checkpoint_seconds,
    );
    s.push_str(TASK);
    Ok(s)
}

/// Which points a submission runs, and what it leaves out.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Selection {
    /// Array tasks to submit.
    pub tasks: Vec<usize>,
    /// Points done.
    pub done: usize,
    /// Points being run now (their folder's lock is held).
    pub running: Vec<usize>,
    /// Points that failed (left out without `--retry-failed`).
    pub failed: Vec<usize>,
    /// Points still queued or running in a job of `jobs.txt`.
    pub queued: Vec<usize>,
}

/// The tasks holding a point that is to run: not done, not running, not failed (unless
/// retried), not queued.
pub fn select(sweep: &Sweep, plan: &Plan, queued: &BTreeSet<usize>) -> Selection {
    let mut sel = Selection::default();
    let mut tasks = BTreeSet::new();
    for p in &sweep.points {
        let run = match status::state(p, &sweep.point_dir(p)) {
            State::Done => {
                sel.done += 1;
                false
            }
            State::Running { .. } => {
                sel.running.push(p.index);
                false
            }
            State::Failed(_) if !plan.retry_failed => {
                sel.failed.push(p.index);
                false
            }
            _ if queued.contains(&p.index) => {
                sel.queued.push(p.index);
                false
            }
            _ => true,
        };
        if run {
            tasks.insert(p.index / plan.points_per_task);
        }
    }
    sel.tasks = tasks.into_iter().collect();
    sel
}

/// One submission, as `jobs.txt` lists it.
#[derive(Clone, Debug, PartialEq)]
pub struct Submission {
    /// The array's job id.
    pub job: u64,
    /// Points per task of that submission.
    pub points_per_task: usize,
}

/// The submissions `jobs.txt` lists (`<job> <array> <points per task> <time>` a line; `#`
/// starts a comment).
pub fn submissions(text: &str) -> Vec<Submission> {
    text.lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .filter_map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            Some(Submission {
                job: f.first()?.parse().ok()?,
                points_per_task: f.get(2)?.parse().ok().filter(|&g| g > 0)?,
            })
        })
        .collect()
}

/// The points of the tasks `squeue` lists (`<array job> <task>` a line), given the
/// submissions they belong to.
pub fn queued_points(squeue: &str, jobs: &[Submission]) -> BTreeSet<usize> {
    let mut out = BTreeSet::new();
    for line in squeue.lines() {
        let mut f = line.split_whitespace();
        let (Some(job), Some(task)) = (f.next(), f.next()) else {
            continue;
        };
        let (Ok(job), Ok(task)) = (job.parse::<u64>(), task.parse::<usize>()) else {
            continue;
        };
        if let Some(s) = jobs.iter().find(|s| s.job == job) {
            out.extend(task * s.points_per_task..(task + 1) * s.points_per_task);
        }
    }
    out
}

/// The points still queued (or running) in the jobs of `jobs.txt`, asking `squeue`.
fn ask_squeue(jobs_file: &Path) -> Result<BTreeSet<usize>, String> {
    let Ok(text) = fs::read_to_string(jobs_file) else {
        return Ok(BTreeSet::new());
    };
    let jobs = submissions(&text);
    if jobs.is_empty() {
        return Ok(BTreeSet::new());
    }
    let ids: Vec<String> = jobs.iter().map(|s| s.job.to_string()).collect();
    let out = Command::new("squeue")
        .args(["--noheader", "--array", "--format=%A %a", "--jobs"])
        .arg(ids.join(","))
        .output()
        .map_err(|e| format!("cannot run squeue: {e}"))?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        // Jobs that ended long ago are forgotten: then none is queued.
        if stderr.contains("Invalid job id") {
            return Ok(BTreeSet::new());
        }
        return Err(format!("squeue failed: {}", stderr.trim()));
    }
    Ok(queued_points(&String::from_utf8_lossy(&out.stdout), &jobs))
}

/// Lists points as `0, 3, 7` (the first ten, then how many more).
fn point_list(points: &[usize]) -> String {
    let mut s: Vec<String> = points.iter().take(10).map(|p| p.to_string()).collect();
    if points.len() > 10 {
        s.push(format!("and {} more", points.len() - 10));
    }
    s.join(", ")
}

/// Tells what a submission leaves out and why.
fn say_left_out(sel: &Selection, scene: &Path) {
    if sel.done > 0 {
        println!("{} points done", sel.done);
    }
    if !sel.running.is_empty() {
        println!(
            "being run now, left to their runs: points {}",
            point_list(&sel.running)
        );
    }
    if !sel.queued.is_empty() {
        println!(
            "still queued or running in Slurm (jobs.txt): points {}",
            point_list(&sel.queued)
        );
    }
    if !sel.failed.is_empty() {
        println!(
            "failed, left out: points {} (`tumble sweep {} --status` says why; --retry-failed submits them again, from the start)",
            point_list(&sel.failed),
            scene.display()
        );
    }
}

/// Absolute paths of the binary, the scene and the working directory.
fn locate(scene: &Path) -> Result<(PathBuf, PathBuf, PathBuf), String> {
    let binary =
        std::env::current_exe().map_err(|e| format!("cannot find the tumble binary: {e}"))?;
    if !binary.is_file() {
        return Err(format!(
            "the tumble binary {} was replaced or removed since this command started: run it again",
            binary.display()
        ));
    }
    let scene = fs::canonicalize(scene)
        .map_err(|e| format!("cannot find the scene {}: {e}", scene.display()))?;
    let workdir =
        std::env::current_dir().map_err(|e| format!("cannot read the working directory: {e}"))?;
    Ok((binary, scene, workdir))
}

/// Writes the script (and `sweep.json`), then submits the tasks that have points to run;
/// returns the exit status.
pub fn main(sweep: &Sweep, args: &SlurmArgs, output: Option<&Path>, retry_failed: bool) -> u8 {
    let (binary, scene, workdir) = match locate(&sweep.source) {
        Ok(t) => t,
        Err(m) => {
            eprintln!("error: {m}");
            return exit::OUTPUT;
        }
    };
    let plan = match Plan::new(
        args,
        binary,
        scene,
        workdir,
        output.map(Path::to_path_buf),
        retry_failed,
    ) {
        Ok(p) => p,
        Err(m) => {
            eprintln!("error: {m}");
            return exit::USAGE;
        }
    };
    let dir = slurm_dir(sweep, &plan);
    let path = script_path(sweep, &plan);
    let written = super::runner::refuse_changed(sweep)
        .and_then(|_| super::table::write_sweep_json(sweep))
        .and_then(|_| script(sweep, &plan))
        .and_then(|text| {
            fs::create_dir_all(dir.join("logs"))
                .and_then(|_| fs::write(&path, text))
                .map_err(|e| format!("cannot write {}: {e}", path.display()))
        });
    if let Err(m) = written {
        eprintln!("error: {m}");
        return exit::OUTPUT;
    }
    println!("job-array script: {}", path.display());
    let jobs_file = dir.join("jobs.txt");
    let queued = ask_squeue(&jobs_file).unwrap_or_else(|m| {
        eprintln!("warning: {m}: points queued in earlier jobs may be submitted again (a point runs once at a time anyway: its folder's lock)");
        BTreeSet::new()
    });
    let sel = select(sweep, &plan, &queued);
    say_left_out(&sel, &sweep.source);
    if sel.tasks.is_empty() {
        println!("nothing to submit");
        return exit::OK;
    }
    if sel.tasks.last().is_some_and(|&t| t > 1000) {
        eprintln!("warning: array indices above 1000 pass Slurm's default MaxArraySize; if sbatch refuses them, give --points-per-task");
    }
    let array = array_spec(&sel.tasks, plan.max_running);
    let command = [
        "sbatch".to_string(),
        "--parsable".into(),
        format!("--array={array}"),
        quote_path(&path),
    ];
    if args.dry_run {
        println!("{}", command.join(" "));
        return exit::OK;
    }
    submit(sweep, &plan, &path, &array, sel.tasks.len())
}

fn submit(sweep: &Sweep, plan: &Plan, path: &Path, array: &str, tasks: usize) -> u8 {
    let out = match Command::new("sbatch")
        .arg("--parsable")
        .arg(format!("--array={array}"))
        .arg(path)
        .output()
    {
        Ok(o) => o,
        Err(e) => {
            eprintln!("error: cannot run sbatch: {e}; submit from a machine with Slurm's commands (a login node), or write the script only with --dry-run");
            return exit::OUTPUT;
        }
    };
    let stdout = String::from_utf8_lossy(&out.stdout);
    let job = stdout.trim().split(';').next().unwrap_or("").to_string();
    if !out.status.success() || job.parse::<u64>().is_err() {
        eprintln!(
            "error: sbatch refused the job array: {}{}",
            String::from_utf8_lossy(&out.stderr).trim(),
            stdout.trim()
        );
        return exit::OUTPUT;
    }
    let jobs_file = slurm_dir(sweep, plan).join("jobs.txt");
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let mut line = String::new();
    if !jobs_file.exists() {
        line.push_str("# job array points_per_task submitted(UTC)\n");
    }
    let _ = writeln!(
        line,
        "{job} {array} {} {}",
        plan.points_per_task,
        format!("{}Z", crate::lock::utc(now).replace(' ', "T"))
    );
    let appended = fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&jobs_file)
        .and_then(|mut f| std::io::Write::write_all(&mut f, line.as_bytes()));
    if let Err(e) = appended {
        eprintln!(
            "warning: job {job} was submitted but cannot be noted in {}: {e}",
            jobs_file.display()
        );
    }
    println!(
        "submitted job {job}: array {array} ({tasks} tasks); logs in {}\nwatch: tumble sweep {} --status  (and squeue -j {job}); when done: tumble sweep {} --collect",
        slurm_dir(sweep, plan).join("logs").display(),
        sweep.source.display(),
        sweep.source.display()
    );
    exit::OK
}
