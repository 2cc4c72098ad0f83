//! The job-array script: its `#SBATCH` header, the variables of this sweep, and the task's
//! shell code (`task.sh`).

use super::{sbatch_word, script_path, slurm_dir, Plan, Sweep, TASK};
use crate::sweep::SweepError;
use std::fmt::Write as _;
use std::path::Path;

/// The job name: the sweep's name in the characters job names take everywhere.
pub(super) fn job_name(name: &str) -> String {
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

/// A path as a word for the shell.
pub(crate) fn quote_path(p: &Path) -> String {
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
pub fn script(sweep: &Sweep, plan: &Plan) -> Result<String, SweepError> {
    let dir = slurm_dir(sweep, plan);
    let logs = dir.join("logs");
    let logs_text = logs.to_string_lossy();
    sbatch_word("output", &logs_text).map_err(|_| SweepError::SbatchPath(logs.clone()))?;
    let mut s = header(sweep, plan, &logs_text);
    s.push_str(&variables(sweep, plan, &dir));
    s.push_str(TASK);
    Ok(s)
}

/// The script's first lines: what it is, and the `#SBATCH` options (logs in `logs`).
fn header(sweep: &Sweep, plan: &Plan, logs: &str) -> String {
    let points = sweep.points.len();
    let tasks: Vec<usize> = (0..plan.tasks(points)).collect();
    let mut s = String::new();
    let per = if plan.points_per_task == 1 {
        "one per array task".to_string()
    } else {
        format!(
            "{} per array task, run one after the other",
            plan.points_per_task
        )
    };
    let _ = writeln!(s, "#!/bin/bash");
    let _ = writeln!(
        s,
        "# Slurm job array of the sweep {:?}: {points} points, {per}, each as\n\
         # `tumble sweep SCENE --point I` into its own folder. Written by `tumble sweep --slurm`,\n\
         # which submits it leaving out the points that are done or queued (by hand:\n\
         # `sbatch --array=I,J,... THIS_FILE`). {} s before its time limit a task stops with a\n\
         # checkpoint and requeues itself; its next job resumes from the checkpoint.",
        sweep.name, plan.stop_before
    );
    let mut lines = vec![
        format!("job-name={}", job_name(&sweep.name)),
        format!("array={}", array_spec(&tasks, plan.max_running)),
        format!("output={logs}/%A_%a.out"),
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
    s
}

/// The shell variables `task.sh` reads: this sweep's binary, scene, folders and options
/// (`dir` is the sweep's Slurm folder).
fn variables(sweep: &Sweep, plan: &Plan, dir: &Path) -> String {
    let output = match &plan.output {
        Some(o) => format!("(--output {})", quote_path(o)),
        None => "()".into(),
    };
    let retry = if plan.retry_failed {
        "(--retry-failed)"
    } else {
        "()"
    };
    format!(
        "\ntumble={}\nscene={}\nworkdir={}\nscript={}\njobs={}\npoints={}\nper_task={}\ncpus={}\ncheckpoint_seconds={}\noutput={output}\nretry={retry}\nagain={}\n",
        quote_path(&plan.binary),
        quote_path(&plan.scene),
        quote_path(&plan.workdir),
        quote_path(&script_path(sweep, plan)),
        quote_path(&dir.join("jobs.txt")),
        sweep.points.len(),
        plan.points_per_task,
        plan.cpus_per_task,
        plan.checkpoint_seconds,
        shell_quote(&plan.command("--slurm")),
    )
}
