//! Trajectories read frame by frame: the `/state` messages of a run's MCAP segments.

use super::engine::lattice;
use super::Error;
use crate::record::inspect::{open_mcap, RecordReader};
use crate::record::{self, state, STATE_TOPIC};
use glam::{DQuat, DVec3};
use mcap::records::Record;
use std::collections::HashSet;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

/// A recorded trajectory: one MCAP file, or every segment of a run's folder in order.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    files: Vec<PathBuf>,
}

/// One frame: the whole particle state at one step.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    raw: state::Frame,
}

impl Trajectory {
    /// A trajectory file (`trajectory.mcap`), or a run's output folder: then every segment
    /// a resumed run wrote (`trajectory.mcap`, `trajectory-001.mcap`, ...) in order.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, Error> {
        let path = path.as_ref();
        let files: Vec<PathBuf> = if path.is_dir() {
            record::segments(path).into_iter().map(|(_, p)| p).collect()
        } else {
            vec![path.to_path_buf()]
        };
        if files.is_empty() {
            return Err(Error::Trajectory(format!(
                "{} holds no trajectory ({}): give the scene `output: (trajectory: (every: Strain(0.02)))`",
                path.display(),
                record::FILE_NAME
            )));
        }
        // Each is checked to be MCAP now, so that a wrong path fails here and not half-way.
        for f in &files {
            open_mcap(f).map_err(|e| Error::Trajectory(e.to_string()))?;
        }
        Ok(Trajectory { files })
    }

    /// The files read, in order.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// The frames in step order, each once: a frame a later segment writes again (after a
    /// resume from an earlier checkpoint) is the same bit for bit and is not repeated. A
    /// segment whose writer was killed is read up to its last whole chunk.
    pub fn frames(&self) -> TrajectoryFrames {
        TrajectoryFrames {
            files: self.files.clone(),
            next_file: 0,
            reader: None,
            state_channels: HashSet::new(),
            last_step: None,
        }
    }
}

/// Iterator over a trajectory's frames (see [`Trajectory::frames`]).
pub struct TrajectoryFrames {
    files: Vec<PathBuf>,
    next_file: usize,
    reader: Option<RecordReader<BufReader<File>>>,
    state_channels: HashSet<u16>,
    last_step: Option<u64>,
}

impl Iterator for TrajectoryFrames {
    type Item = Result<Frame, Error>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if self.reader.is_none() {
                let path = self.files.get(self.next_file)?;
                self.next_file += 1;
                let file = match open_mcap(path) {
                    Ok(f) => f,
                    Err(e) => return Some(Err(Error::Trajectory(e.to_string()))),
                };
                self.reader = Some(RecordReader::new(BufReader::new(file)));
                self.state_channels.clear();
            }
            let reader = self.reader.as_mut()?;
            let Some(record) = reader.next_record() else {
                self.reader = None;
                continue;
            };
            match record {
                Record::Channel(c) if c.topic == STATE_TOPIC => {
                    self.state_channels.insert(c.id);
                }
                Record::Message { header, data }
                    if self.state_channels.contains(&header.channel_id) =>
                {
                    let file = &self.files[self.next_file - 1];
                    let raw = match state::decode(&data) {
                        Ok(raw) => raw,
                        Err(m) => {
                            return Some(Err(Error::Trajectory(format!(
                                "{}: a frame cannot be read: {m}",
                                file.display()
                            ))))
                        }
                    };
                    if self.last_step.is_some_and(|s| raw.step <= s) {
                        continue;
                    }
                    self.last_step = Some(raw.step);
                    return Some(Ok(Frame { raw }));
                }
                _ => {}
            }
        }
    }
}

impl Frame {
    /// 2 or 3.
    pub fn dimension(&self) -> usize {
        self.raw.dim
    }
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.raw.n
    }
    /// Whether the frame holds no particles.
    pub fn is_empty(&self) -> bool {
        self.raw.n == 0
    }
    /// The step.
    pub fn step(&self) -> u64 {
        self.raw.step
    }
    /// Simulated time.
    pub fn time(&self) -> f64 {
        self.raw.time
    }
    /// Strain.
    pub fn strain(&self) -> f64 {
        self.raw.strain
    }
    /// Box sides (`dimension` numbers).
    pub fn sides(&self) -> &[f64] {
        &self.raw.sides[..self.raw.dim]
    }
    /// The box's lattice vectors, as [`super::Simulation::box_vectors`].
    pub fn box_vectors(&self) -> Vec<f64> {
        lattice(self.raw.dim, |k| self.raw.sides[k], self.raw.le_offset)
    }
    /// Centre positions, `n × dimension`.
    pub fn positions(&self) -> &[f64] {
        &self.raw.position
    }
    /// Centre velocities, `n × dimension`.
    pub fn velocities(&self) -> &[f64] {
        &self.raw.velocity
    }
    /// Angular velocities: `n` in 2D, `n × 3` in 3D.
    pub fn angular_velocities(&self) -> &[f64] {
        &self.raw.angular_velocity
    }
    /// Orientations as [`super::Simulation::orientations`] gives them: angles in 2D,
    /// quaternions `(w, x, y, z)` in 3D.
    pub fn orientations(&self) -> Vec<f64> {
        let q = self.raw.orientation_words;
        let words = self.raw.orientation.chunks(q.max(1));
        if self.raw.dim == 2 {
            words.map(|w| w[0]).collect()
        } else {
            // Stored as (x, y, z, w) (see `crate::record::state`).
            words.flat_map(|w| [w[3], w[0], w[1], w[2]]).collect()
        }
    }
    /// Unit symmetry axes, `n × dimension`.
    pub fn axes(&self) -> Vec<f64> {
        let q = self.raw.orientation_words;
        let words = self.raw.orientation.chunks(q.max(1));
        if self.raw.dim == 2 {
            // Stored as the engine carries them: (theta, cos theta, sin theta).
            words.flat_map(|w| [w[1], w[2]]).collect()
        } else {
            words
                .flat_map(|w| (DQuat::from_xyzw(w[0], w[1], w[2], w[3]) * DVec3::X).to_array())
                .collect()
        }
    }
    /// Sizes: cap diameter and spine length of each spherocylinder (`n × 2`), semi-axes of
    /// each ellipsoid along its body axes (`n × 3`).
    pub fn sizes(&self) -> &[f64] {
        &self.raw.size
    }
    /// Species: 0 small, 1 big.
    pub fn species(&self) -> &[u8] {
        &self.raw.species
    }
}
