//! The progress display ([`crate::progress`]) as a [`Hook`]: strain, `S2` and pressure of
//! the last sample, a few times a second.

use super::driver::Ended;
use super::hook::Hook;
use crate::dimension::Dimension;
use crate::model::Simulation;
use crate::progress::Progress;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tumble_systems::bodies::Kinematics;

/// Where a run is, as handed to a [`ProgressHook`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunProgress {
    /// The step reached.
    pub step: u64,
    /// The last step of the run.
    pub steps: u64,
    /// The strain reached.
    pub strain: f64,
    /// `S2` of the last sample, if the run measures it.
    pub s2: Option<f64>,
    /// The pressure of the last sample, if the run measures it.
    pub pressure: Option<f64>,
}

/// A function a run calls with its progress: what drives a progress bar of a caller's own
/// or checks, between steps, whether the caller wants the run stopped (through
/// [`super::RunOptions::stop`]).
#[derive(Clone)]
pub struct ProgressHook(pub Arc<dyn Fn(&RunProgress) + Send + Sync>);

impl std::fmt::Debug for ProgressHook {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ProgressHook")
    }
}

/// The display and what it shows.
pub struct Report {
    /// The bar or plain lines.
    pub progress: Progress,
    s2_column: Option<usize>,
    p_column: Option<usize>,
    last_row: Vec<f64>,
    last_report: Instant,
    /// The run's last step.
    last_step: u64,
    /// The caller's function, told at every report.
    on_progress: Option<ProgressHook>,
    /// The step of the last report.
    reported: Option<u64>,
}

impl Report {
    /// The display of a run to `last_step` whose observers write `columns`, also told to
    /// `on_progress`.
    pub fn new(
        progress: Progress,
        columns: &[&str],
        last_step: u64,
        on_progress: Option<ProgressHook>,
    ) -> Self {
        Report {
            progress,
            s2_column: columns.iter().position(|c| *c == "S2"),
            p_column: columns.iter().position(|c| *c == "pressure"),
            last_row: Vec::new(),
            last_report: Instant::now(),
            last_step,
            on_progress,
            reported: None,
        }
    }
}

impl<S: Dimension> Hook<S> for Report {
    fn on_step(
        &mut self,
        _sim: &Simulation<S>,
        _step: u64,
        row: Option<&[f64]>,
    ) -> Result<(), Ended> {
        if let Some(row) = row {
            self.last_row.clear();
            self.last_row.extend_from_slice(row);
        }
        Ok(())
    }

    fn on_moved(
        &mut self,
        _before: &Kinematics<S>,
        sim: &Simulation<S>,
        step: u64,
    ) -> Result<(), Ended> {
        if step % 256 == 0 && self.last_report.elapsed() > Duration::from_millis(200) {
            self.report(sim, step);
        }
        Ok(())
    }
}

impl Report {
    /// Shows the run at `step` and tells the caller's function.
    fn report<S: Dimension>(&mut self, sim: &Simulation<S>, step: u64) {
        self.last_report = Instant::now();
        self.reported = Some(step);
        // The row starts with step, time and strain.
        let pick = |c: Option<usize>| c.and_then(|k| self.last_row.get(k + 3)).copied();
        let (strain, s2, pressure) = (
            sim.state.strain(),
            pick(self.s2_column),
            pick(self.p_column),
        );
        self.progress
            .update(step, &status_line(strain, s2, pressure));
        if let Some(hook) = &self.on_progress {
            (hook.0)(&RunProgress {
                step,
                steps: self.last_step,
                strain,
                s2,
                pressure,
            });
        }
    }

    /// Ends the display; a run that `finished` is reported at its last step first, so the
    /// caller's function hears of the end even when the run took less than one report's
    /// interval (a run that stopped early was last reported where it was).
    pub fn finish<S: Dimension>(&mut self, sim: &Simulation<S>, finished: bool) {
        let step = sim.state.clock.step;
        if finished && self.reported != Some(step) {
            self.report(sim, step);
        }
        self.progress.finish();
    }
}

fn status_line(strain: f64, s2: Option<f64>, p: Option<f64>) -> String {
    let mut s = format!("strain {strain:.4}");
    if let Some(v) = s2 {
        s.push_str(&format!("  S2 {v:.3}"));
    }
    if let Some(v) = p {
        s.push_str(&format!("  p {v:.3e}"));
    }
    s
}
