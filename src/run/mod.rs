//! Running a scene: the step loop, sampling, progress, and the files a run leaves.
//!
//! Output folder contents:
//! - `scene.resolved.ron`: the scene with every default filled in, written first;
//! - `timeseries.csv`: one row per sample (step, time, strain, then each observer's columns);
//! - `summary.json`: steady-state averages with block-average errors, written last and
//!   atomically, so a folder without it holds no finished run;
//! - on failure, `error.txt` (what went wrong) and `last_good_state.csv` (the particles
//!   before the failing step) instead of a summary;
//! - `trajectory.mcap` if the scene asks for one (see [`crate::record`]), continued in
//!   `trajectory-001.mcap`, ... by resumed runs;
//! - `checkpoint-<step>.tmbck`, the last two, while the run is not finished (see
//!   [`crate::checkpoint`] and [`resume`]);
//! - `run.lock` while a run writes to the folder (see [`crate::lock`]).

//!
//! The loop itself (`driver.rs`) only steps and samples; the time series, the trajectory,
//! the health checks and the progress display are hooks (the `Hook` trait of `hook.rs`),
//! each in its own file, checkpoints are taken at step boundaries (`checkpoints.rs`), and
//! `finish.rs` writes what a run leaves.

mod checkpoints;
mod driver;
mod error;
mod finish;
mod hook;
mod output;
mod report;
mod resume;
mod timeseries;
mod trajectory;
mod watch;

pub use driver::{is_sampled, sample_row};
pub use error::{OutputError, RunError, Stopped};
pub use output::{prepare_output, refuse_earlier_run, write_atomically};
pub use report::{ProgressHook, RunProgress};
pub use resume::Resumed;

use crate::checkpoint;
use crate::dimension::Dimension;
use crate::model::Simulation;
use crate::scene::Resolved;
use driver::{drive, Earlier, Start};
use output::{io_error, take_lock};
use serde_json::Value;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;
use timeseries::Timeseries;
use trajectory::Trajectory;

/// How to run.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Replace the results of an earlier run in the output folder.
    pub overwrite: bool,
    /// No progress output.
    pub quiet: bool,
    /// Output folder instead of the scene's.
    pub output: Option<PathBuf>,
    /// Set (by a SIGINT or SIGTERM handler) to stop at the next step boundary with a
    /// checkpoint.
    pub stop: Option<Arc<AtomicBool>>,
    /// Testing aid: behave as if stopped by a signal once this many steps have been run by
    /// this call (`--stop-after-steps`).
    pub stop_after_steps: Option<u64>,
    /// Wall time between plain progress lines when standard error is not a terminal
    /// (default [`crate::progress::PLAIN_EVERY`]).
    pub progress_every: Option<Duration>,
    /// Called at every progress report (a few times a second, and at the last step of a run
    /// that finishes), also with `quiet`.
    pub on_progress: Option<ProgressHook>,
    /// Also write a checkpoint whenever this much wall time (s) has passed since the last
    /// one, whatever the scene's cadence: what a batch job asks for so that a node failure
    /// loses little. It does not change the run's results.
    pub checkpoint_seconds: Option<f64>,
}

/// Runs a built simulation to the end of the scene; returns the summary it wrote.
pub fn run<S: Dimension>(
    resolved: &Resolved,
    mut sim: Simulation<S>,
    options: &RunOptions,
) -> Result<Value, RunError> {
    run_in_place(resolved, &mut sim, options)
}

/// [`run`] on a simulation the caller keeps: at the end it holds the last state reached (the
/// run's last step, the step it was stopped at, or the last good state of a failed run).
pub fn run_in_place<S: Dimension>(
    resolved: &Resolved,
    sim: &mut Simulation<S>,
    options: &RunOptions,
) -> Result<Value, RunError> {
    let dir = options
        .output
        .clone()
        .unwrap_or_else(|| resolved.output_dir());
    // Locked before anything in it is touched: an earlier run's files are replaced only when
    // no run is writing them.
    let lock = take_lock(&dir)?;
    prepare_output(&dir, options.overwrite)?;
    let scene_text = resolved.to_ron();
    let scene_path = dir.join("scene.resolved.ron");
    fs::write(&scene_path, &scene_text).map_err(|e| io_error("write", &scene_path, e))?;
    let timeseries = Timeseries::create(&dir, sim)?;
    let header = timeseries::header(sim);
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    let recorder =
        crate::record::start(&dir, resolved, &sim.state, &header).map_err(OutputError::Record)?;
    let start = Start {
        dir,
        lock,
        scene_text,
        timeseries,
        trajectory: Trajectory {
            recorder,
            segment: 0,
        },
        earlier: Earlier::default(),
    };
    drive(resolved, sim, options, start)
}

/// Continues the stopped run in `dir` from its newest good checkpoint (the older one if the
/// newest is unreadable, saying so): the simulation is rebuilt from `dir/scene.resolved.ron`,
/// the checkpoint applied, `timeseries.csv` cut back to the rows written before it, every
/// earlier trajectory segment that its writer left open closed (see
/// [`crate::record::close_segments`]), and the trajectory continued in a new segment.
/// Returns the summary, as [`run`] does.
pub fn resume(dir: &Path, options: &RunOptions) -> Result<Value, RunError> {
    let scene_path = dir.join("scene.resolved.ron");
    if !dir.is_dir() {
        return Err(RunError::Resume(format!(
            "{} is not a folder: give the output folder of a stopped run",
            dir.display()
        )));
    }
    let lock = take_lock(dir)?;
    if dir.join("summary.json").exists() {
        return Err(RunError::Resume(format!(
            "{} holds a finished run (summary.json): there is nothing to resume",
            dir.display()
        )));
    }
    let scene_text = fs::read_to_string(&scene_path).map_err(|e| {
        RunError::Resume(format!(
            "cannot read {}: {e}; --resume needs the output folder of a run that wrote checkpoints",
            scene_path.display()
        ))
    })?;
    let resolved = crate::scene::parse(&scene_text, &scene_path)
        .map_err(|e| RunError::Resume(format!("{e}\n(the run's resolved scene is unusable)")))?;
    // An edited scene is caught by the checkpoint, which holds the text it was taken with.
    let candidates = checkpoint::list(dir);
    if candidates.is_empty() {
        return Err(RunError::Resume(format!(
            "{} holds no checkpoint (checkpoint-<step>.tmbck): the run cannot be resumed; start it again with --overwrite",
            dir.display()
        )));
    }
    let resumed = Resumed::new(&resolved, dir, &scene_text, &candidates, options);
    crate::model::build_with(&resolved, options.quiet)
        .map_err(|e| RunError::Resume(format!("{e}")))?
        .resume(&resumed, lock)
}

/// A flag that SIGINT and SIGTERM set, so that the run stops at the next step boundary with
/// a checkpoint. The conditional shutdown is registered first: a signal arriving while the
/// flag is already set (a second Ctrl-C) ends the process at once, with status 1.
pub fn stop_on_signals() -> std::io::Result<Arc<AtomicBool>> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 1, Arc::clone(&flag))?;
        signal_hook::flag::register(sig, Arc::clone(&flag))?;
    }
    // A write past the file-size limit (`ulimit -f`, a quota) would kill the process with
    // SIGXFSZ; with a handler installed the write fails instead (EFBIG), and the run stops
    // with the path like for a full disk, keeping its checkpoints.
    signal_hook::flag::register(
        signal_hook::consts::SIGXFSZ,
        Arc::new(AtomicBool::new(false)),
    )?;
    Ok(flag)
}

/// Runs `work` (a run, a resume, a sweep point) on a worker of the global thread pool and
/// waits for it. The steps' parallel loops then start from inside the pool: a loop begun from
/// a thread outside it hands its work over and sleeps until the workers are done, two
/// wake-ups per loop, where a worker only wakes the others. With a dozen loops per step that
/// adds up (N = 16384 on two threads: 62 context switches per step from outside the pool,
/// 2.4 from inside, and 11% less CPU time).
pub fn on_the_pool<R: Send>(work: impl FnOnce() -> R + Send) -> R {
    rayon::scope(|_| work())
}

#[cfg(test)]
mod tests {
    #[test]
    fn work_on_the_pool_runs_on_a_worker() {
        assert_eq!(
            rayon::current_thread_index(),
            None,
            "tests run outside the pool"
        );
        let worker = super::on_the_pool(rayon::current_thread_index);
        assert!(worker.is_some(), "the work ran outside the pool");
    }
}
