//! The state of a sweep's points, read from their folders alone (no database): what a
//! local sweep, an array task or a later `--status` all agree on.

use super::{Point, Sweep};
use crate::lock::Holder;
use std::fs;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

/// Where a point stands.
#[derive(Clone, Debug, PartialEq)]
pub enum State {
    /// Finished: `summary.json` is there.
    Done,
    /// Failed: `error.txt` holds the reason (first line here).
    Failed(String),
    /// Stopped with a checkpoint at this step: the next run resumes from it.
    Stopped {
        /// Step of the newest checkpoint.
        step: u64,
    },
    /// Started, not running (its lock is free) and without a checkpoint: killed before its
    /// first one (it starts over); `step` is the last step in its time series.
    Started {
        /// Last step written to `timeseries.csv`.
        step: u64,
    },
    /// Being run now: the folder's lock is held (see [`crate::lock::held_by`]).
    Running {
        /// Who holds the lock.
        holder: Holder,
        /// Last step written to `timeseries.csv`.
        step: u64,
    },
    /// Nothing written yet.
    NotStarted,
    /// The folder holds a run of another scene (the sweep was edited after it ran).
    Changed,
}

impl State {
    /// The word used in tables and `--status`: done, failed, stopped, started, running,
    /// not_started, changed.
    pub fn word(&self) -> &'static str {
        match self {
            State::Done => "done",
            State::Failed(_) => "failed",
            State::Stopped { .. } => "stopped",
            State::Started { .. } => "started",
            State::Running { .. } => "running",
            State::NotStarted => "not_started",
            State::Changed => "changed",
        }
    }
}

/// The state of `point`, whose folder is `dir`.
pub fn state(point: &Point, dir: &Path) -> State {
    if !dir.is_dir() {
        return State::NotStarted;
    }
    if let Ok(text) = fs::read_to_string(dir.join("scene.resolved.ron")) {
        if text != point.resolved.to_ron() {
            return State::Changed;
        }
    }
    if dir.join("summary.json").is_file() {
        return State::Done;
    }
    if let Some(holder) = crate::lock::held_by(dir) {
        let step = last_step(&dir.join("timeseries.csv")).unwrap_or(0);
        return State::Running { holder, step };
    }
    if let Ok(text) = fs::read_to_string(dir.join("error.txt")) {
        let first = text.lines().next().unwrap_or("").trim().to_string();
        return State::Failed(first);
    }
    if let Some((step, _)) = crate::checkpoint::list(dir).first() {
        return State::Stopped { step: *step };
    }
    match last_step(&dir.join("timeseries.csv")) {
        Some(step) => State::Started { step },
        None if dir.join("scene.resolved.ron").is_file() => State::Started { step: 0 },
        None => State::NotStarted,
    }
}

/// The step of the last complete row of a time series (its first column), reading only the
/// end of the file.
pub fn last_step(path: &Path) -> Option<u64> {
    let mut f = fs::File::open(path).ok()?;
    let len = f.metadata().ok()?.len();
    let from = len.saturating_sub(4096);
    f.seek(SeekFrom::Start(from)).ok()?;
    let mut tail = String::new();
    f.read_to_string(&mut tail).ok()?;
    // The last line may be partly written; the one before a final newline is whole.
    let complete = &tail[..tail.rfind('\n')?];
    let line = complete.rsplit('\n').next()?;
    line.split(',').next()?.trim().parse().ok()
}

/// Strain reached at `step` by a point.
pub fn strain_at(point: &Point, step: u64) -> f64 {
    let r = &point.resolved;
    r.scene.sim_box.strain_rate().abs() * r.dt() * step as f64
}

/// One line per point and a total, as `tumble sweep --status` prints.
pub fn report(sweep: &Sweep) -> String {
    let mut out = String::new();
    let mut counts: Vec<(&'static str, usize)> = Vec::new();
    let width = sweep.points.iter().map(|p| p.key.len()).max().unwrap_or(3);
    for p in &sweep.points {
        let st = state(p, &sweep.point_dir(p));
        let steps = p.resolved.steps;
        let detail = match &st {
            State::Done => format!("strain {:.4}", strain_at(p, steps)),
            State::Failed(m) => m.clone(),
            State::Stopped { step } => format!(
                "strain {:.4} of {:.4} (step {step} of {steps}), resumes from its checkpoint",
                strain_at(p, *step),
                strain_at(p, steps)
            ),
            State::Started { step } => format!(
                "strain {:.4} of {:.4}, no checkpoint: killed before its first one (it starts over)",
                strain_at(p, *step),
                strain_at(p, steps)
            ),
            State::Running { holder, step } => format!(
                "strain {:.4} of {:.4} (step {step} of {steps}), pid {} on {} since {}",
                strain_at(p, *step),
                strain_at(p, steps),
                holder.pid,
                holder.host,
                holder.started
            ),
            State::NotStarted => String::new(),
            State::Changed => {
                "holds a run of another scene (the sweep was edited after it ran)".into()
            }
        };
        out.push_str(&format!(
            "{:>4}  {:<width$}  {:<11}  {detail}\n",
            p.index,
            p.key,
            st.word()
        ));
        match counts.iter_mut().find(|(w, _)| *w == st.word()) {
            Some((_, n)) => *n += 1,
            None => counts.push((st.word(), 1)),
        }
    }
    let total: Vec<String> = counts.iter().map(|(w, n)| format!("{n} {w}")).collect();
    out.push_str(&format!(
        "{} points: {}\n",
        sweep.points.len(),
        total.join(", ")
    ));
    out
}
