//! `tumble run`: a scene (or the quickstart) from the start, or a stopped run resumed; then
//! the closing lines and the figures.

use super::args::RunArgs;
use super::EXIT_USAGE;
use super::{load, scene_failure};
use super::{EXIT_CANNOT_RESUME, EXIT_IN_USE, EXIT_OUTPUT, EXIT_RUN_FAILED, EXIT_STOPPED};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use tumble::model::build_with;
use tumble::run::{RunError, RunOptions};

/// Runs `tumble run` with its arguments and returns its exit status.
pub fn run(args: RunArgs) -> ExitCode {
    if let Err(m) = set_threads(args.threads) {
        eprintln!("error: {m}");
        return ExitCode::from(EXIT_USAGE);
    }
    if args.two_lanes {
        tumble_systems::lanes::use_two_lanes();
    }
    let stop = match tumble::run::stop_on_signals() {
        Ok(flag) => flag,
        Err(e) => {
            eprintln!("error: cannot install the signal handlers: {e}");
            return ExitCode::from(EXIT_OUTPUT);
        }
    };
    let result = tumble::run::on_the_pool(|| match &args.resume {
        Some(dir) => Ok(tumble::run::resume(dir, &options(&args, stop)).map(|s| (s, dir.clone()))),
        None => start(&args, stop),
    });
    let result = match result {
        Ok(result) => result,
        Err(code) => return code,
    };
    match result {
        Ok((summary, dir)) => finished(&summary, &dir),
        Err(e) => failed(e),
    }
}

/// The options a run or a resume shares; a fresh run adds its output folder and overwrite.
fn options(args: &RunArgs, stop: Arc<AtomicBool>) -> RunOptions {
    RunOptions {
        quiet: args.quiet,
        stop: Some(stop),
        stop_after_steps: args.stop_after_steps,
        progress_every: Some(std::time::Duration::from_secs_f64(args.progress_every)),
        ..Default::default()
    }
}

/// A run from the start: the scene is loaded and built first, so a bad scene ends here with
/// its own exit status, before any output folder is touched.
fn start(
    args: &RunArgs,
    stop: Arc<AtomicBool>,
) -> Result<Result<(serde_json::Value, PathBuf), RunError>, ExitCode> {
    let resolved = load(args.scene.as_deref()).map_err(scene_failure)?;
    // The quickstart is a demonstration: running it again replaces its own results.
    let options = RunOptions {
        overwrite: args.overwrite || args.scene.is_none(),
        output: args.output.clone(),
        ..options(args, stop)
    };
    let dir = options
        .output
        .clone()
        .unwrap_or_else(|| resolved.output_dir());
    // An earlier run's folder is refused before the start is built, not minutes later. A
    // folder a live run holds is left to the run's own lock, which says whose it is.
    if tumble::lock::held_by(&dir).is_none() {
        if let Err(e) = tumble::run::refuse_earlier_run(&dir, options.overwrite) {
            return Ok(Err(e.into()));
        }
    }
    let model = build_with(&resolved, args.quiet).map_err(scene_failure)?;
    Ok(model.run(&resolved, &options).map(|s| (s, dir)))
}

/// Why the worker pool cannot be set up.
#[derive(Debug, thiserror::Error)]
enum ThreadsError {
    /// `--threads 0`.
    #[error("--threads must be at least 1")]
    Zero,
    /// The pool cannot be started.
    #[error("cannot start {n} threads: {source}")]
    Start {
        /// The threads asked for.
        n: usize,
        /// rayon's error.
        #[source]
        source: rayon::ThreadPoolBuildError,
    },
}

/// Sets the size of the worker pool, if asked.
fn set_threads(threads: Option<usize>) -> Result<(), ThreadsError> {
    if let Some(n) = threads {
        if n == 0 {
            return Err(ThreadsError::Zero);
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|source| ThreadsError::Start { n, source })?;
    }
    Ok(())
}

/// The closing lines of a finished run (speed, steady state, where the results are) and its
/// figures.
fn finished(summary: &serde_json::Value, dir: &Path) -> ExitCode {
    let est = &summary["steady_state"]["estimates"];
    let show = |k: &str| match (est[k]["mean"].as_f64(), est[k]["error"].as_f64()) {
        (Some(m), Some(e)) => format!("{m:.4} ± {e:.4}"),
        (Some(m), None) => format!("{m:.4}"),
        _ => "n/a".into(),
    };
    outln!("{}", done_line(summary));
    outln!(
        "steady state: S2 {}  theta2 {}  rotation {}  pressure {}",
        show("S2"),
        show("theta2"),
        show("rotation"),
        show("pressure")
    );
    // Figures are a convenience: a failure to draw them does not fail the run.
    match tumble::plot::figures(dir) {
        Ok(_) => outln!(
            "results in {} (figures in {})",
            dir.display(),
            dir.join("figures").display()
        ),
        Err(e) => {
            eprintln!("warning: no figures: {e}");
            outln!("results in {}", dir.display());
        }
    }
    ExitCode::SUCCESS
}

/// Reports a run that did not finish, with the exit status that tells why.
fn failed(e: RunError) -> ExitCode {
    let code = match &e {
        RunError::Simulation(..) => EXIT_RUN_FAILED,
        RunError::Stopped { .. } => EXIT_STOPPED,
        RunError::Resume(..) => EXIT_CANNOT_RESUME,
        RunError::InUse(..) => EXIT_IN_USE,
        _ => EXIT_OUTPUT,
    };
    // A stop is not an error: its message says how to continue.
    if matches!(e, RunError::Stopped { .. }) {
        eprintln!("{e}");
    } else {
        eprintln!("error: {e}");
    }
    ExitCode::from(code)
}

/// The line a finished run ends with: steps, strain, wall time and speed of this segment,
/// and the whole run's wall time when it took several segments.
fn done_line(summary: &serde_json::Value) -> String {
    let perf = &summary["performance"];
    let f = |v: &serde_json::Value| v.as_f64().unwrap_or(0.0);
    let speed = tumble::progress::rate(f(&perf["particle_steps_per_second"]), "particle-steps");
    let mut line = format!(
        "done: {} steps to strain {:.4}",
        summary["steps"],
        f(&summary["strain"])
    );
    let segments = perf["segments"].as_u64().unwrap_or(1);
    if segments > 1 {
        line.push_str(&format!(
            "; this segment ran steps {} to {} in {:.1} s ({speed}), the whole run {:.1} s over {segments} segments",
            perf["segment_first_step"],
            summary["steps"],
            f(&perf["wall_seconds"]),
            f(&perf["total_wall_seconds"])
        ));
    } else {
        line.push_str(&format!(" in {:.1} s ({speed})", f(&perf["wall_seconds"])));
    }
    line
}
