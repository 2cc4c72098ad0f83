//! The progress display ([`crate::progress`]) as a [`Hook`]: strain, `S2` and pressure of
//! the last sample, a few times a second.

use super::driver::Ended;
use super::hook::Hook;
use crate::dimension::Dimension;
use crate::model::Simulation;
use crate::progress::Progress;
use std::time::{Duration, Instant};
use tumble_systems::bodies::Kinematics;

/// The display and what it shows.
pub struct Report {
    /// The bar or plain lines.
    pub progress: Progress,
    s2_column: Option<usize>,
    p_column: Option<usize>,
    last_row: Vec<f64>,
    last_report: Instant,
}

impl Report {
    /// The display of a run whose observers write `columns`.
    pub fn new(progress: Progress, columns: &[&str]) -> Self {
        Report {
            progress,
            s2_column: columns.iter().position(|c| *c == "S2"),
            p_column: columns.iter().position(|c| *c == "pressure"),
            last_row: Vec::new(),
            last_report: Instant::now(),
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
            self.last_report = Instant::now();
            // The row starts with step, time and strain.
            let pick = |c: Option<usize>| c.and_then(|k| self.last_row.get(k + 3)).copied();
            let status = status_line(
                sim.state.strain(),
                pick(self.s2_column),
                pick(self.p_column),
            );
            self.progress.update(step, &status);
        }
        Ok(())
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
