//! Submitting a sweep's job array: which points to run, what earlier submissions still hold,
//! and `sbatch`.

use super::{array_spec, quote_path, script, script_path, slurm_dir, Plan, SlurmArgs};
use crate::exit;
use crate::sweep::status::{self, State};
use crate::sweep::Sweep;
use crate::sweep::SweepError;
use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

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
fn ask_squeue(jobs_file: &Path) -> Result<BTreeSet<usize>, SweepError> {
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
        .map_err(SweepError::SqueueMissing)?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        // Jobs that ended long ago are forgotten: then none is queued.
        if stderr.contains("Invalid job id") {
            return Ok(BTreeSet::new());
        }
        return Err(SweepError::Squeue(stderr.trim().to_string()));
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
fn say_left_out(sel: &Selection, plan: &Plan) {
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
            "failed, left out: points {} (`{}` says why; --retry-failed submits them again, from the start)",
            point_list(&sel.failed),
            plan.command("--status")
        );
    }
}

/// Absolute paths of the binary, the scene and the working directory.
fn locate(scene: &Path) -> Result<(PathBuf, PathBuf, PathBuf), SweepError> {
    let binary = std::env::current_exe().map_err(SweepError::Binary)?;
    if !binary.is_file() {
        return Err(SweepError::BinaryGone(binary));
    }
    let scene = fs::canonicalize(scene).map_err(|source| SweepError::Scene {
        path: scene.to_path_buf(),
        source,
    })?;
    let workdir = std::env::current_dir().map_err(SweepError::WorkDir)?;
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
    let written = crate::sweep::runner::refuse_changed(sweep)
        .and_then(|_| crate::sweep::table::write_sweep_json(sweep))
        .and_then(|_| script(sweep, &plan))
        .and_then(|text| {
            fs::create_dir_all(dir.join("logs"))
                .and_then(|_| fs::write(&path, text))
                .map_err(|e| SweepError::io("write", &path, e))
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
    say_left_out(&sel, &plan);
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
    // Writing to a String cannot fail.
    let _ = writeln!(
        line,
        "{job} {array} {} {}Z",
        plan.points_per_task,
        crate::lock::utc(now).replace(' ', "T")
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
        "submitted job {job}: array {array} ({tasks} tasks); logs in {}\nwatch: {}  (and squeue -j {job}); when done: {}",
        slurm_dir(sweep, plan).join("logs").display(),
        plan.command("--status"),
        plan.command("--collect"),
    );
    exit::OK
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jobs_txt_lists_the_submissions_and_skips_comments_and_bad_lines() {
        let text = "# job array points_per_task submitted(UTC)\n12 0-9%2 1 2026-01-01T00:00:00Z\n13 1,4 3 2026-01-02T00:00:00Z\ngarbage\n14 0 0 x\n";
        assert_eq!(
            submissions(text),
            vec![
                Submission {
                    job: 12,
                    points_per_task: 1
                },
                Submission {
                    job: 13,
                    points_per_task: 3
                },
            ]
        );
    }

    #[test]
    fn queued_tasks_name_the_points_of_their_own_submission() {
        let jobs = submissions("12 0-9 1 t\n13 0-3 3 t\n");
        // Task 5 of job 12 is point 5; task 1 of job 13 holds points 3, 4, 5; job 99 is not
        // this sweep's.
        let q = queued_points("12 5\n13 1\n99 0\nnonsense\n", &jobs);
        assert_eq!(q.into_iter().collect::<Vec<_>>(), vec![3, 4, 5]);
    }
}
