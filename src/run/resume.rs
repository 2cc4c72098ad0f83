//! Continuing a stopped run from its checkpoints.

use super::driver::{drive, Earlier, Start};
use super::output::{cut_timeseries, io_error};
use super::trajectory::Trajectory;
use super::{OutputError, RunError, RunOptions};
use crate::checkpoint;
use crate::dimension::Dimension;
use crate::lock::FolderLock;
use crate::model::Simulation;
use crate::scene::Resolved;
use serde_json::Value;
use std::fs;
use std::path::{Path, PathBuf};

/// A run being resumed: its scene, folder and checkpoints.
pub struct Resumed<'a> {
    resolved: &'a Resolved,
    dir: &'a Path,
    scene_text: &'a str,
    candidates: &'a [(u64, PathBuf)],
    options: &'a RunOptions,
}

impl<'a> Resumed<'a> {
    /// The run in `dir` of the scene `resolved` (read from `scene_text`), to be continued
    /// from one of `candidates`, newest first.
    pub(super) fn new(
        resolved: &'a Resolved,
        dir: &'a Path,
        scene_text: &'a str,
        candidates: &'a [(u64, PathBuf)],
        options: &'a RunOptions,
    ) -> Self {
        Resumed {
            resolved,
            dir,
            scene_text,
            candidates,
            options,
        }
    }

    /// Tries the checkpoints newest first, each on a freshly built simulation (`first`, then
    /// one built again from the scene), so that a refused one leaves nothing behind.
    pub fn with<S: Dimension>(
        &self,
        first: Simulation<S>,
        lock: FolderLock,
    ) -> Result<Value, RunError> {
        let mut fresh = Some(first);
        let mut problems = Vec::new();
        for (_, path) in self.candidates {
            let mut sim = match fresh.take() {
                Some(s) => s,
                None => crate::model::build_as::<S>(self.resolved)
                    .map_err(|e| RunError::Resume(e.to_string()))?,
            };
            let attempt = checkpoint::read(path)
                .and_then(|bytes| checkpoint::decode(&bytes, self.resolved, self.scene_text, &sim))
                .and_then(|cp| {
                    let progress = checkpoint::Progress {
                        samples: cp.samples,
                        csv_bytes: cp.csv_bytes,
                        trajectory_segment: cp.trajectory_segment,
                        wall_seconds: cp.wall_seconds,
                        run_segments: cp.run_segments,
                        overlaps: cp.overlaps.clone(),
                    };
                    checkpoint::apply(cp, &mut sim).map(|_| progress)
                });
            match attempt {
                Ok(progress) => {
                    // Said even with --quiet: the run continues from further back than asked.
                    if !problems.is_empty() {
                        eprintln!(
                            "warning: resuming from the older checkpoint {}",
                            path.display()
                        );
                    }
                    return self.continue_from(sim, progress, lock);
                }
                Err(m) => {
                    eprintln!("warning: checkpoint {} refused: {m}", path.display());
                    problems.push(format!("{}: {m}", path.display()));
                }
            }
        }
        Err(RunError::Resume(format!(
            "no usable checkpoint in {}:\n  {}",
            self.dir.display(),
            problems.join("\n  ")
        )))
    }

    fn continue_from<S: Dimension>(
        &self,
        mut sim: Simulation<S>,
        progress: checkpoint::Progress,
        lock: FolderLock,
    ) -> Result<Value, RunError> {
        let dir = self.dir;
        let timeseries = cut_timeseries(dir, progress.csv_bytes, progress.samples as usize)?;
        for f in ["error.txt", "last_good_state.csv"] {
            // What a failed segment left would describe this run once it goes on.
            let path = dir.join(f);
            match fs::remove_file(&path) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(io_error("remove", &path, e).into());
                }
                _ => {}
            }
        }
        // Segments a killed writer left open are closed before the next one starts, so
        // that every segment is a complete file.
        // Said even with --quiet: a file of the run was rewritten.
        for note in crate::record::close_segments(dir).map_err(OutputError::Record)? {
            eprintln!("{note}");
        }
        let header = super::timeseries::header(&sim);
        let header: Vec<&str> = header.iter().map(String::as_str).collect();
        // A new segment after every one on disk, so that none is overwritten (falling back to an
        // older checkpoint leaves the later segment's overlapping frames in place).
        let segment = crate::record::segments(dir)
            .last()
            .map(|(k, _)| k + 1)
            .unwrap_or(0)
            .max(progress.trajectory_segment + 1);
        let recorder =
            crate::record::start_segment(dir, self.resolved, &sim.state, &header, segment)
                .map_err(OutputError::Record)?;
        let start = Start {
            dir: dir.to_path_buf(),
            lock,
            scene_text: self.scene_text.to_string(),
            timeseries,
            trajectory: Trajectory { recorder, segment },
            earlier: Earlier {
                wall_seconds: progress.wall_seconds,
                segments: progress.run_segments,
                overlaps: progress.overlaps,
            },
        };
        drive(self.resolved, &mut sim, self.options, start)
    }
}
