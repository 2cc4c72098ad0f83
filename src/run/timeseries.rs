//! `timeseries.csv`: one line per sample, as a [`Hook`].

use super::driver::Ended;
use super::hook::Hook;
use super::output::io_error;
use super::OutputError;
use crate::checkpoint::Progress;
use crate::dimension::Dimension;
use crate::model::Simulation;
use crate::summary::format_value;
use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use tumble_systems::space::Space;

/// The time series being written, counting its bytes and samples so that a checkpoint can
/// say where it was.
pub struct Timeseries {
    out: BufWriter<fs::File>,
    path: PathBuf,
    /// Bytes written so far (the header included).
    pub bytes: u64,
    /// Samples written so far, earlier segments of the run included.
    pub samples: usize,
}

impl Timeseries {
    /// A new `timeseries.csv` in `dir`, its header written.
    pub fn create<S: Space>(dir: &Path, sim: &Simulation<S>) -> Result<Self, OutputError> {
        let path = dir.join("timeseries.csv");
        let file = fs::File::create(&path).map_err(|e| io_error("create", &path, e))?;
        let mut t = Timeseries::continued(file, path, 0, 0);
        t.line(&header(sim).join(","))?;
        Ok(t)
    }

    /// The time series of a resumed run, `file` positioned after its first `bytes` bytes,
    /// which hold `samples` samples.
    pub fn continued(file: fs::File, path: PathBuf, bytes: u64, samples: usize) -> Self {
        Timeseries {
            out: BufWriter::new(file),
            path,
            bytes,
            samples,
        }
    }

    fn line(&mut self, text: &str) -> Result<(), OutputError> {
        self.out
            .write_all(text.as_bytes())
            .and_then(|_| self.out.write_all(b"\n"))
            .map_err(|e| io_error("write", &self.path, e))?;
        self.bytes += text.len() as u64 + 1;
        Ok(())
    }

    /// Writes out and syncs what was written.
    pub fn flush(&mut self) -> Result<(), OutputError> {
        self.out
            .flush()
            .and_then(|_| self.out.get_ref().sync_data())
            .map_err(|e| io_error("write", &self.path, e))
    }
}

/// The column names: step, time, strain, then every observer's.
pub fn header<S: Space>(sim: &Simulation<S>) -> Vec<String> {
    ["step", "time", "strain"]
        .into_iter()
        .chain(sim.columns())
        .map(String::from)
        .collect()
}

impl<S: Dimension> Hook<S> for Timeseries {
    fn on_step(
        &mut self,
        _sim: &Simulation<S>,
        step: u64,
        row: Option<&[f64]>,
    ) -> Result<(), Ended> {
        let Some(row) = row else { return Ok(()) };
        let line: Vec<String> = std::iter::once(step.to_string())
            .chain(row[1..].iter().map(|v| format_value(*v)))
            .collect();
        self.line(&line.join(",")).map_err(Ended::Output)?;
        self.samples += 1;
        Ok(())
    }

    fn on_checkpoint(&mut self, progress: &mut Progress) -> Result<(), OutputError> {
        self.flush()?;
        progress.samples = self.samples as u64;
        progress.csv_bytes = self.bytes;
        Ok(())
    }
}
