//! The end of a run segment: closing its files, and writing what it leaves (the summary and
//! observer tables of a finished run, the error report and last good state of a failed one).

use super::driver::{Ended, Hooks, Segment};
use super::output::{io_error, write_atomically};
use super::{OutputError, RunError};
use crate::checkpoint;
use crate::dimension::Dimension;
use crate::health::Fault;
use crate::model::Simulation;
use crate::summary::{last_good_state, summarise, table_csv, Timing};
use serde_json::Value;
use std::fs;

/// Closes the files of a segment that ended as `ended` and writes what it leaves; the
/// summary of a finished run.
pub(super) fn finish<S: Dimension>(
    seg: Segment<'_>,
    mut hooks: Hooks,
    sim: &Simulation<S>,
    ended: Ended,
) -> Result<Value, RunError> {
    let resolved = seg.resolved;
    let flushed = hooks.timeseries.flush();
    let segment_seconds = seg.started.elapsed().as_secs_f64();
    let fault = match &ended {
        Ended::Failed(e, in_step) => Some(Fault {
            advice: hooks
                .health
                .advice(e, resolved, sim.state.strain(), *in_step),
            error: e.clone(),
        }),
        _ => None,
    };
    let recorded = close_trajectory(&mut hooks, sim, &ended, fault.as_ref());
    let dir = seg.dir.clone();
    let warnings = hooks.health.warnings(resolved.steps);
    if !matches!(ended, Ended::Stopped(..)) {
        for w in &warnings {
            eprintln!("warning: {}", w["message"].as_str().unwrap_or_default());
        }
    }
    match ended {
        Ended::Failed(..) => {
            let fault = fault.expect("a failed run has its fault");
            return Err(failed(fault, dir, sim));
        }
        Ended::Output(e) => {
            let kept = checkpoint::list(&dir)
                .into_iter()
                .next()
                .map(|(_, cp)| (cp, dir.clone()));
            return Err(OutputError::Interrupted {
                source: Box::new(e),
                step: sim.state.clock.step,
                kept,
            }
            .into());
        }
        Ended::Stopped(step, checkpoint) => {
            flushed?;
            return Err(RunError::Stopped {
                dir,
                step,
                checkpoint,
            });
        }
        Ended::Finished => {}
    }
    flushed?;
    let samples = hooks.timeseries.samples;
    let summary = write_results(&seg, sim, samples, warnings, segment_seconds)?;
    if let Some(Err(e)) = recorded {
        return Err(OutputError::Trajectory(e).into());
    }
    Ok(summary)
}

/// Ends the trajectory's segment, as stopped if the run goes on in another, with the fault of
/// a failed run; a failure is warned of at once unless the run otherwise finished (then it is
/// the run's error).
fn close_trajectory<S: Dimension>(
    hooks: &mut Hooks,
    sim: &Simulation<S>,
    ended: &Ended,
    fault: Option<&Fault>,
) -> Option<Result<crate::record::Recorded, crate::record::RecordError>> {
    let recorded = hooks.trajectory.recorder.take().map(|mut r| {
        if matches!(ended, Ended::Stopped(..) | Ended::Output(_)) {
            r.set_stopped();
        }
        r.finish(&sim.state, fault.map(|f| f as &dyn std::fmt::Display))
    });
    if let Some(Err(m)) = &recorded {
        if !matches!(ended, Ended::Finished) {
            eprintln!("warning: {m}");
        }
    }
    recorded
}

/// Writes the results of a finished run (the observers' tables, `summary.json`) and removes
/// its checkpoints; returns the summary.
fn write_results<S: Dimension>(
    seg: &Segment<'_>,
    sim: &Simulation<S>,
    samples: usize,
    warnings: Vec<Value>,
    segment_seconds: f64,
) -> Result<Value, RunError> {
    let (resolved, dir) = (seg.resolved, &seg.dir);
    for table in sim.observers.iter().flat_map(|o| o.tables()) {
        write_atomically(
            &dir.join(format!("{}.csv", table.name)),
            table_csv(&table).as_bytes(),
        )?;
    }
    let timing = Timing {
        first_step: seg.first_step,
        segment_seconds,
        total_seconds: seg.earlier.wall_seconds + segment_seconds,
        segments: seg.earlier.segments + 1,
    };
    let mut summary = summarise(resolved, sim, timing, samples, warnings);
    summary["steady_state"]["stationarity"] = crate::stationarity::assess(
        &dir.join("timeseries.csv"),
        resolved.discard_steps,
        resolved.scene.run.blocks,
    );
    let text = serde_json::to_string_pretty(&summary).expect("summary serialises");
    write_atomically(&dir.join("summary.json"), format!("{text}\n").as_bytes())?;
    // A finished run needs no checkpoints: its results are complete. One that cannot be
    // removed is said, not fatal (a resume refuses a folder with a summary).
    for (_, cp) in checkpoint::list(dir) {
        if let Err(e) = fs::remove_file(&cp) {
            eprintln!("warning: cannot remove {}: {e}", cp.display());
        }
    }
    Ok(summary)
}

/// Writes what a failed run leaves (`error.txt`, `last_good_state.csv`); returns the error
/// the run ends with.
fn failed<S: Dimension>(fault: Fault, dir: std::path::PathBuf, sim: &Simulation<S>) -> RunError {
    let report = dir.join("error.txt");
    if let Err(source) = fs::write(&report, format!("{fault}\n")) {
        return OutputError::Report {
            fault: Box::new(fault),
            path: report,
            source,
        }
        .into();
    }
    let path = dir.join("last_good_state.csv");
    if let Err(e) = fs::write(&path, last_good_state(sim)) {
        return io_error("write", &path, e).into();
    }
    RunError::Simulation(fault, dir)
}
