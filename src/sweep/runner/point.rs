//! One point run in this process (`tumble sweep SCENE --point I`): run from the start,
//! resumed, or left as it is when it is done, failed or run by another process.

use super::super::status::{self, State};
use super::super::{Point, Sweep};
use crate::exit;
use crate::run::{RunError, RunOptions};
use crate::sweep::SweepError;
use std::fs;
use std::path::Path;

/// Writes `error.txt` for a point that could not run, so that its folder says it failed; a
/// failure to write it is a warning (the point's failure is reported anyway).
pub(super) fn record_failure(dir: &Path, message: &str) {
    let path = dir.join("error.txt");
    let written = fs::create_dir_all(dir)
        .map_err(|e| SweepError::io("create", dir, e))
        .and_then(|_| {
            fs::write(&path, format!("{message}\n")).map_err(|e| SweepError::io("write", &path, e))
        });
    if let Err(e) = written {
        eprintln!("warning: the point's failure is not noted in its folder: {e}");
    }
}

/// Runs (or resumes) one point in this process, in its folder; returns the exit status of
/// `tumble run` (0 done, 3 failed, 5 stopped, ...). A finished point is not run again; a
/// failed one only with `retry_failed` (from the start).
pub fn run_point(
    sweep: &Sweep,
    index: usize,
    retry_failed: bool,
    options: RunOptions,
) -> Result<serde_json::Value, (u8, String)> {
    let Some(point) = sweep.points.get(index) else {
        return Err((
            exit::BAD_SCENE,
            format!(
                "the sweep has {} points (0 to {}): there is no point {index}",
                sweep.points.len(),
                sweep.points.len().saturating_sub(1)
            ),
        ));
    };
    let dir = sweep.point_dir(point);
    let resume = match status::state(point, &dir) {
        State::Done => {
            let text = fs::read_to_string(dir.join("summary.json")).unwrap_or_default();
            return Ok(serde_json::from_str(&text).unwrap_or(serde_json::Value::Null));
        }
        State::Changed => {
            return Err((exit::OUTPUT, changed_message(&dir)));
        }
        State::Failed(m) if !retry_failed => {
            return Err((
                exit::RUN_FAILED,
                format!("point {index} ({}) failed earlier: {m}\n(`--retry-failed` runs it again from the start)", point.key),
            ));
        }
        State::Running { holder, .. } => {
            return Err((exit::IN_USE, running_message(index, point, &holder)));
        }
        State::Stopped { .. } => true,
        State::Failed(_) | State::Started { .. } | State::NotStarted => false,
    };
    if let Err(e) = fs::create_dir_all(&dir) {
        return Err((
            exit::OUTPUT,
            format!("cannot create {}: {e}", dir.display()),
        ));
    }
    let result = if resume {
        crate::run::resume(&dir, &options)
    } else {
        let options = RunOptions {
            overwrite: true,
            ..options
        };
        match crate::model::build(&point.resolved) {
            Ok(sim) => sim.run(&point.resolved, &options),
            Err(e) => {
                record_failure(&dir, &e.to_string());
                return Err((exit::BAD_SCENE, e.to_string()));
            }
        }
    };
    match result {
        Ok(summary) => {
            if let Err(e) = crate::plot::figures(&dir) {
                eprintln!("warning: no figures for point {index}: {e}");
            }
            Ok(summary)
        }
        Err(e @ RunError::Stopped { .. }) => Err((exit::STOPPED, e.to_string())),
        Err(e @ RunError::Simulation(..)) => Err((exit::RUN_FAILED, e.to_string())),
        // Another process is running this point: not a failure of the point.
        Err(e @ RunError::InUse(..)) => Err((exit::IN_USE, e.to_string())),
        Err(e @ RunError::Resume(..)) => {
            record_failure(&dir, &e.to_string());
            Err((exit::CANNOT_RESUME, e.to_string()))
        }
        Err(e @ RunError::Output(..)) => {
            record_failure(&dir, &e.to_string());
            Err((exit::OUTPUT, e.to_string()))
        }
    }
}

/// Why a point is left alone: another process holds its folder's lock.
pub(super) fn running_message(index: usize, point: &Point, holder: &crate::lock::Holder) -> String {
    format!(
        "point {index} ({}) is being run by another tumble (pid {} on {}, since {}): left to it",
        point.key, holder.pid, holder.host, holder.started
    )
}

/// Why a point's folder cannot be used: it holds a run of an edited scene.
pub(super) fn changed_message(dir: &Path) -> String {
    format!(
        "{} holds a run of another scene (the sweep scene was edited after it ran): move or remove that folder, or give the sweep another output folder with --output",
        dir.display()
    )
}
