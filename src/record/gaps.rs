//! Which frames and samples a trajectory lacks, over all its segments, and closing the
//! segments a killed writer left open.
//!
//! A run records a frame at every multiple of its frame interval and at its last step, and
//! a sample (an `/observables` message) at every multiple of its sampling interval and at its
//! last step. Over the segments of one run (read as one trajectory, later segments after
//! earlier ones), a step of that grid that no segment holds is missing. The grid is checked
//! up to the run's last step if the last segment says the run finished, otherwise up to the
//! last step recorded: what a run still going (or killed without a resume) has not written
//! yet is not a gap.

use super::inspect::{copy_readable, inspect, InspectError, Inspection};
use super::{segments, CloseFailure, RecordError, OUTCOME_METADATA};
use crate::io_error::IoError;
use mcap::records::Metadata;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

/// A run of missing steps on a recording grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Missing {
    /// First missing step.
    pub first: u64,
    /// Last missing step.
    pub last: u64,
    /// How many grid steps are missing from `first` to `last`.
    pub count: u64,
}

/// The frames and samples a trajectory lacks.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Gaps {
    /// Steps between frames.
    pub frame_every: u64,
    /// Steps between samples.
    pub sample_every: u64,
    /// The grid is checked up to this step.
    pub through: u64,
    /// Missing frames.
    pub frames: Vec<Missing>,
    /// Missing samples.
    pub samples: Vec<Missing>,
}

impl Gaps {
    /// Whether nothing is missing.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty() && self.samples.is_empty()
    }
}

/// The steps of the grid `0, every, 2 every, ...` up to `through` (and `last_step` if the
/// grid reaches it) that `present` lacks, as runs of consecutive grid steps.
fn missing(present: &[u64], every: u64, through: u64, last_step: u64) -> Vec<Missing> {
    let mut grid: Vec<u64> = present
        .iter()
        .copied()
        .filter(|s| s % every == 0 && *s <= through)
        .collect();
    grid.sort_unstable();
    grid.dedup();
    let mut out = Vec::new();
    // Grid points are k * every; walk the indices between the ones present.
    let mut next = 0u64;
    let end = through / every;
    for k in grid
        .iter()
        .map(|s| s / every)
        .chain(std::iter::once(end + 1))
    {
        if k > next {
            out.push(Missing {
                first: next * every,
                last: (k - 1) * every,
                count: k - next,
            });
        }
        next = k + 1;
    }
    if through == last_step && last_step % every != 0 && !present.contains(&last_step) {
        out.push(Missing {
            first: last_step,
            last: last_step,
            count: 1,
        });
    }
    out
}

/// What the segments of one run (in order) lack; `None` if they do not say their cadence.
pub fn gaps(reports: &[&Inspection]) -> Option<Gaps> {
    let cadence = reports.iter().find_map(|r| r.cadence)?;
    let finished = reports
        .last()
        .and_then(|r| r.outcome.as_ref())
        .and_then(|o| o.get("status"))
        .is_some_and(|s| s == "finished");
    let frames: Vec<u64> = reports
        .iter()
        .flat_map(|r| r.frame_steps.iter().copied())
        .collect();
    let samples: Vec<u64> = reports
        .iter()
        .flat_map(|r| r.sample_steps.iter().copied())
        .collect();
    let recorded = frames.iter().chain(&samples).copied().max()?;
    let through = if finished {
        cadence.run_steps
    } else {
        recorded
    };
    Some(Gaps {
        frame_every: cadence.frame_every,
        sample_every: cadence.sample_every,
        through,
        frames: missing(&frames, cadence.frame_every, through, cadence.run_steps),
        samples: missing(&samples, cadence.sample_every, through, cadence.run_steps),
    })
}

fn ranges(list: &[Missing], every: u64) -> String {
    let parts: Vec<String> = list
        .iter()
        .map(|m| {
            if m.count == 1 {
                format!("step {}", m.first)
            } else {
                format!(
                    "steps {} to {} ({}, every {every})",
                    m.first, m.last, m.count
                )
            }
        })
        .collect();
    parts.join("; ")
}

impl fmt::Display for Gaps {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = |l: &[Missing]| l.iter().map(|m| m.count).sum::<u64>();
        if self.frames.is_empty() {
            writeln!(f, "frames: none missing up to step {}", self.through)?;
        } else {
            writeln!(
                f,
                "missing frames ({} up to step {}): {}",
                n(&self.frames),
                self.through,
                ranges(&self.frames, self.frame_every)
            )?;
        }
        if self.samples.is_empty() {
            writeln!(f, "samples: none missing up to step {}", self.through)
        } else {
            writeln!(
                f,
                "missing samples ({} up to step {}; timeseries.csv has them all): {}",
                n(&self.samples),
                self.through,
                ranges(&self.samples, self.sample_every)
            )
        }
    }
}

/// Closes every trajectory segment in `dir` that its writer left without summary and index
/// (it was killed): the segment is rewritten with every record that can be read, metadata
/// `tumble.outcome` saying so (status `killed`, `recovered = true`), its summary and index,
/// through a temporary file and a rename, so that a crash meanwhile leaves it as it was.
/// Returns a note for each segment closed.
pub fn close_segments(dir: &Path) -> Result<Vec<String>, RecordError> {
    let mut notes = Vec::new();
    for (_, path) in segments(dir) {
        let report = match inspect(&path) {
            Ok(r) => r,
            Err(InspectError::NotMcap(m)) => {
                notes.push(format!("warning: {m}; left as it is"));
                continue;
            }
            Err(e @ InspectError::Io(_)) => return Err(RecordError::Inspect(e)),
        };
        if report.end.complete {
            continue;
        }
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let tmp = dir.join(format!(".{name}.closing"));
        let last = report.steps.map(|(_, b)| b);
        let mut outcome = BTreeMap::new();
        outcome.insert("status".to_string(), "killed".to_string());
        outcome.insert("recovered".to_string(), "true".to_string());
        outcome.insert(
            "note".to_string(),
            "the writer was killed; closed by `tumble run --resume` with the records it had flushed".to_string(),
        );
        outcome.insert("frames".to_string(), report.frame_steps.len().to_string());
        outcome.insert("samples".to_string(), report.sample_steps.len().to_string());
        if let Some(s) = last {
            outcome.insert("last_step".to_string(), s.to_string());
        }
        let extra = Metadata {
            name: OUTCOME_METADATA.into(),
            metadata: outcome,
        };
        fn io(action: &'static str, at: &Path) -> impl FnOnce(std::io::Error) -> CloseFailure {
            let path = at.to_path_buf();
            move |source| {
                CloseFailure::Io(IoError {
                    action,
                    path,
                    source,
                })
            }
        }
        let result = copy_readable(&path, &tmp, Some(extra))
            .map_err(CloseFailure::Copy)
            .and_then(|(_, file)| file.sync_all().map_err(io("write", &tmp)))
            .and_then(|_| std::fs::rename(&tmp, &path).map_err(io("replace", &path)))
            .and_then(|_| {
                std::fs::File::open(dir)
                    .and_then(|d| d.sync_all())
                    .map_err(io("sync", dir))
            });
        if let Err(reason) = result {
            // The failure to close is the error to report; a temporary file left behind is
            // harmless (it is not named like a segment).
            let _partial = std::fs::remove_file(&tmp);
            return Err(RecordError::Close { path, reason });
        }
        notes.push(format!(
            "closed {}: its writer was killed; it keeps the {} frames and {} samples it had flushed{}, and is now a complete file",
            path.display(),
            report.frame_steps.len(),
            report.sample_steps.len(),
            last.map(|s| format!(" (up to step {s})")).unwrap_or_default()
        ));
    }
    Ok(notes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_steps_are_runs_of_the_grid() {
        let m = |first, last, count| Missing { first, last, count };
        assert_eq!(missing(&[0, 10, 20, 30], 10, 30, 30), vec![]);
        assert_eq!(missing(&[0, 10, 40], 10, 40, 100), vec![m(20, 30, 2)]);
        assert_eq!(missing(&[20, 30], 10, 30, 100), vec![m(0, 10, 2)]);
        // The last step off the grid is expected once the grid reaches it.
        assert_eq!(missing(&[0, 10, 20], 10, 25, 25), vec![m(25, 25, 1)]);
        assert_eq!(missing(&[0, 10, 20, 25], 10, 25, 25), vec![]);
        // Duplicates (a later segment writing frames again) count once.
        assert_eq!(missing(&[0, 10, 10, 20], 10, 20, 20), vec![]);
        assert_eq!(missing(&[0, 30], 10, 30, 100), vec![m(10, 20, 2)]);
    }
}
