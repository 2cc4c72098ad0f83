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

mod script;
mod submit;

use crate::sweep::SlurmError;
use script::job_name;
pub(crate) use script::quote_path;
pub use script::{array_spec, script, shell_quote};

pub use submit::{main, queued_points, select, submissions, Selection, Submission};

use super::Sweep;
use std::fmt::Write as _;
use std::path::PathBuf;

/// The shell code every array task runs, after the variables the header sets.
const TASK: &str = include_str!("slurm/task.sh");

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
pub fn time_limit_seconds(text: &str) -> Result<u64, SlurmError> {
    let bad = || SlurmError::Time(text.to_string());
    let number = |s: &str| -> Result<u64, SlurmError> {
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
        .collect::<Result<Vec<u64>, SlurmError>>()?;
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
        return Err(SlurmError::NoTime(text.to_string()));
    }
    Ok(seconds)
}

/// Refuses a value that cannot stand on an `#SBATCH` line (white space, quotes, `#`).
fn sbatch_word(option: &str, value: &str) -> Result<String, SlurmError> {
    let ok = !value.is_empty()
        && value
            .chars()
            .all(|c| !c.is_whitespace() && !c.is_control() && !"\"'#\\".contains(c));
    if ok {
        Ok(value.to_string())
    } else {
        Err(SlurmError::Word {
            option: option.to_string(),
            value: value.to_string(),
        })
    }
}

fn at_least_one(option: &'static str, value: Option<usize>) -> Result<Option<usize>, SlurmError> {
    match value {
        Some(0) => Err(SlurmError::Zero(option)),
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
    ) -> Result<Plan, SlurmError> {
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
                return Err(SlurmError::Mem(m.clone()));
            }
        }
        let limit = time.as_ref().map(|t| t.1);
        let stop_before = match (args.stop_before, limit) {
            (Some(0), _) => return Err(SlurmError::StopBeforeZero),
            (Some(s), _) => s,
            (None, Some(l)) => (l / 4).min(300),
            (None, None) => 300,
        };
        if let Some(l) = limit {
            // Slurm sends the signal at its first look at the job within this much of the
            // limit; the task should have run a while by then.
            let runs = l.saturating_sub(stop_before + SLURM_CHECK_SECONDS);
            if runs < 10 {
                return Err(SlurmError::NoTimeToRun {
                    stop_before,
                    time: args.time.clone().unwrap_or_default(),
                    check: SLURM_CHECK_SECONDS,
                    most: l.saturating_sub(SLURM_CHECK_SECONDS + 10).max(1),
                });
            }
            if stop_before < 10 {
                return Err(SlurmError::ShortTime(args.time.clone().unwrap_or_default()));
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

    /// The `tumble sweep` command line of this sweep with `mode` (`--status`, ...), for
    /// messages.
    pub fn command(&self, mode: &str) -> String {
        let mut c = format!("tumble sweep {}", quote_path(&self.scene));
        if let Some(o) = &self.output {
            let _ = write!(c, " --output {}", quote_path(o));
        }
        let _ = write!(c, " {mode}");
        c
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

#[cfg(test)]
mod tests;
