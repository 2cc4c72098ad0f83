//! Trajectories in MCAP: what `tumble run` records when a scene's `output.trajectory` asks.
//!
//! `trajectory.mcap` in the output folder holds three channels (topics):
//! - `/scene`: `foxglove.SceneUpdate` (JSON, official JSON schema) drawing the particles and the
//!   box, one message per trajectory frame, for Foxglove's 3D panel ([`scene_update`]);
//! - `/observables`: every row of `timeseries.csv` (step, time, strain and each observer's
//!   columns) as a flat JSON object with a JSON schema, for Foxglove's Plot panel. The numbers
//!   are the row's own, so they parse to the same doubles as the CSV; a non-finite value (which
//!   JSON cannot hold) is left out of its message;
//! - `/state`: the full particle state of each frame in a compact binary layout
//!   ([`state`], documented field by field there and stored in the file as the schema data).
//!
//! The resolved scene is stored at the start as metadata `tumble.scene` (its RON text under
//! key `ron`, with name, dimension, particle count, dt and cadences) and as the attachment
//! `scene.resolved.ron`; metadata `tumble.outcome` at the end says how the run ended.
//!
//! Timestamps: a message's log time (and publish time) is the simulated time in nanoseconds
//! with one time unit of the model as one second, `round(step * dt * 1e9)`, so Foxglove's
//! timeline shows simulated time. The frame id of every entity is `sim`.
//!
//! Crash safety: messages go into zstd-compressed chunks, and the open chunk is closed and
//! written out once it has waited `flush_seconds` of wall time (checked every few steps), so a
//! run killed outright loses at most the last `flush_seconds` of recording. A run that ends,
//! normally or with a simulation error, closes the file with its summary and index. A file
//! whose writer was killed has no summary: `tumble inspect` reads it from the start, reports
//! what it recovered, and `--recover OUT.mcap` writes those messages to a complete file.

mod error;
pub mod gaps;
mod header;
pub mod inspect;
pub mod scene_update;
mod space;
pub mod state;

pub use error::{CloseFailure, RecordError, WriteFailure};
pub use gaps::close_segments;
pub use space::{RecordSpace, Shapes};

use header::{add_channels, scene_metadata};

use crate::scene::Resolved;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, WriteOptions, Writer};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use tumble_systems::system::State;

/// Name of the trajectory file in the output folder.
pub const FILE_NAME: &str = "trajectory.mcap";
/// Topic of the Foxglove scene.
pub const SCENE_TOPIC: &str = "/scene";
/// Topic of the observables.
pub const OBSERVABLES_TOPIC: &str = "/observables";
/// Topic of the full state.
pub const STATE_TOPIC: &str = "/state";
/// Schema name of the observables.
pub const OBSERVABLES_SCHEMA_NAME: &str = "tumble.Observables";
/// Name of the metadata record holding the resolved scene.
pub const SCENE_METADATA: &str = "tumble.scene";
/// Name of the metadata record written when the run ends.
pub const OUTCOME_METADATA: &str = "tumble.outcome";

/// Uncompressed size at which a chunk is closed regardless of time: a few frames of 1024
/// particles, large enough for zstd to find the repetition between them.
const CHUNK_BYTES: u64 = 4 << 20;
/// zstd level: 1 compresses a frame about twice as fast as the default 3 for a few percent
/// more bytes (measured by `cargo bench --bench record`).
const COMPRESSION_LEVEL: u32 = 1;
/// Steps between wall-clock checks of the flush interval.
const FLUSH_CHECK_STEPS: u64 = 64;

/// Log time in ns of simulated time `time` (one time unit shown as one second).
pub fn log_time(time: f64) -> u64 {
    // Float-to-int casts saturate; validation keeps runs far below 2^64 ns.
    (time * 1e9).round() as u64
}

/// The JSON schema of the observables channel for these column names.
pub fn observables_schema(header: &[&str]) -> String {
    let mut props = serde_json::Map::new();
    for name in header {
        let t = if *name == "step" { "integer" } else { "number" };
        props.insert(name.to_string(), serde_json::json!({ "type": t }));
    }
    serde_json::json!({
        "title": OBSERVABLES_SCHEMA_NAME,
        "description": "One row of timeseries.csv: step, time, strain and each observer's columns. A value that is not finite is left out.",
        "type": "object",
        "properties": props,
        "required": ["step", "time", "strain"],
    })
    .to_string()
}

/// When and how often the recorder writes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cadence {
    /// Steps between frames (scene and state).
    pub every: u64,
    /// The last step of the run, always recorded.
    pub last_step: u64,
    /// Longest wall time recorded data waits before it is written out.
    pub flush_interval: Duration,
}

/// What a finished recording holds.
#[derive(Clone, Debug, PartialEq)]
pub struct Recorded {
    /// The file.
    pub path: PathBuf,
    /// Frames written (scene and state messages each).
    pub frames: u64,
    /// Observables messages written.
    pub samples: u64,
    /// File size in bytes.
    pub bytes: u64,
}

struct Channel {
    id: u16,
    sequence: u32,
}

impl Channel {
    /// Channel `id`, nothing written to it yet.
    fn new(id: u16) -> Self {
        Channel { id, sequence: 0 }
    }
}

/// Writes a run's trajectory: call [`on_step`](Self::on_step) at every step after the state
/// is prepared, and [`finish`](Self::finish) at the end, whether the run succeeded or not.
pub struct Recorder {
    writer: Writer<BufWriter<File>>,
    /// A second handle on the file, to sync it (the writer does not lend its own).
    sync_handle: File,
    path: PathBuf,
    cadence: Cadence,
    shapes: Shapes,
    scene: Channel,
    observables: Channel,
    state: Channel,
    /// `"name":` for each observables column, in row order.
    keys: Vec<String>,
    buf: Vec<u8>,
    unflushed_since: Option<Instant>,
    frames: u64,
    samples: u64,
    last_frame_step: Option<u64>,
    failed: Option<RecordError>,
    stopped: bool,
}

/// File name of trajectory segment `segment`: `trajectory.mcap` for the first, then
/// `trajectory-001.mcap`, ... for the parts a resumed run writes.
pub fn segment_name(segment: u32) -> String {
    if segment == 0 {
        FILE_NAME.to_string()
    } else {
        format!("trajectory-{segment:03}.mcap")
    }
}

/// The segment number of a trajectory file name, if it is one.
pub fn segment_of(name: &str) -> Option<u32> {
    if name == FILE_NAME {
        return Some(0);
    }
    let digits = name.strip_prefix("trajectory-")?.strip_suffix(".mcap")?;
    if digits.len() < 3 || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok().filter(|n| *n > 0)
}

/// The trajectory segments in `dir`, in order.
pub fn segments(dir: &Path) -> Vec<(u32, PathBuf)> {
    let mut found: Vec<(u32, PathBuf)> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name();
            segment_of(name.to_str()?).map(|s| (s, e.path()))
        })
        .collect();
    found.sort();
    found
}

/// Starts the recording a resolved scene asks for, if any, in `dir`.
pub fn start<S: RecordSpace>(
    dir: &Path,
    resolved: &Resolved,
    state: &State<S>,
    header: &[&str],
) -> Result<Option<Recorder>, RecordError> {
    start_segment(dir, resolved, state, header, 0)
}

/// Starts segment `segment` of the recording a resolved scene asks for, if any, in `dir`.
pub fn start_segment<S: RecordSpace>(
    dir: &Path,
    resolved: &Resolved,
    state: &State<S>,
    header: &[&str],
    segment: u32,
) -> Result<Option<Recorder>, RecordError> {
    let (Some(spec), Some(every)) = (&resolved.scene.output.trajectory, resolved.trajectory_steps)
    else {
        return Ok(None);
    };
    let cadence = Cadence {
        every,
        last_step: resolved.steps,
        flush_interval: Duration::from_secs_f64(spec.flush_seconds),
    };
    Recorder::create(
        &dir.join(segment_name(segment)),
        resolved,
        state,
        header,
        cadence,
    )
    .map(Some)
}

impl Recorder {
    /// Creates the file and writes its schemas, channels and the resolved scene.
    pub fn create<S: RecordSpace>(
        path: &Path,
        resolved: &Resolved,
        state: &State<S>,
        header: &[&str],
        cadence: Cadence,
    ) -> Result<Self, RecordError> {
        let shapes = Shapes::from_world(&state.world, state.len())?;
        let file = File::create(path).map_err(|e| RecordError::write("create", path, e))?;
        let sync_handle = file
            .try_clone()
            .map_err(|e| RecordError::write("create", path, e))?;
        let options = WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            // Compress in the calling thread: worker threads would compete with rayon's.
            .compression_threads(0)
            .compression_level(COMPRESSION_LEVEL)
            .chunk_size(Some(CHUNK_BYTES))
            .library(format!("tumble {}", env!("CARGO_PKG_VERSION")));
        let mut writer = options
            .create(BufWriter::with_capacity(1 << 18, file))
            .map_err(|e| RecordError::write("create", path, e))?;
        let err = |e: mcap::McapError| RecordError::write("write", path, e);
        let (scene, observables, state_channel) = add_channels(&mut writer, header).map_err(err)?;
        let ron = resolved.to_ron();
        let meta = scene_metadata(resolved, state, &shapes, cadence.every);
        writer
            .write_metadata(&Metadata {
                name: SCENE_METADATA.into(),
                metadata: meta,
            })
            .map_err(err)?;
        writer
            .attach(&Attachment {
                log_time: 0,
                create_time: 0,
                name: "scene.resolved.ron".into(),
                media_type: "text/plain".into(),
                data: ron.into_bytes().into(),
            })
            .map_err(err)?;
        // The header is on disk before the first step: even a run killed at once leaves a
        // file that names its scene.
        writer.flush().map_err(err)?;

        let keys = header
            .iter()
            .map(|h| {
                format!(
                    "{}:",
                    serde_json::to_string(h).expect("a string serialises")
                )
            })
            .collect();
        Ok(Recorder {
            writer,
            sync_handle,
            path: path.to_path_buf(),
            cadence,
            shapes,
            scene: Channel::new(scene),
            observables: Channel::new(observables),
            state: Channel::new(state_channel),
            keys,
            buf: Vec::new(),
            unflushed_since: None,
            frames: 0,
            samples: 0,
            last_frame_step: None,
            failed: None,
            stopped: false,
        })
    }

    /// Marks the recording as stopped to be resumed: [`finish`](Self::finish) then records
    /// status `stopped` (the run continues in the next segment).
    pub fn set_stopped(&mut self) {
        self.stopped = true;
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Records what is due at `step` (the state prepared for sampling): the observables
    /// `row` if one was sampled, a frame at the trajectory cadence, and a flush when recorded
    /// data has waited long enough. A write error is reported once and stops the recording;
    /// the run goes on and [`finish`](Self::finish) returns the error.
    pub fn on_step<S: RecordSpace>(&mut self, state: &State<S>, step: u64, row: Option<&[f64]>) {
        if self.failed.is_some() {
            return;
        }
        let mut wrote = false;
        let mut result = Ok(());
        if let Some(row) = row {
            result = self.observables(row);
            wrote = true;
        }
        if result.is_ok() && (step % self.cadence.every == 0 || step == self.cadence.last_step) {
            result = self.frame(state);
            wrote = true;
        }
        if result.is_ok() && (wrote || step % FLUSH_CHECK_STEPS == 0) {
            result = self.flush_if_due();
        }
        if let Err(e) = result {
            eprintln!("warning: {e}; the run goes on without recording");
            self.failed = Some(e);
        }
    }

    fn write(&mut self, which: Which, time: u64) -> Result<(), RecordError> {
        let channel = match which {
            Which::Scene => &mut self.scene,
            Which::Observables => &mut self.observables,
            Which::State => &mut self.state,
        };
        let header = MessageHeader {
            channel_id: channel.id,
            sequence: channel.sequence,
            log_time: time,
            publish_time: time,
        };
        channel.sequence = channel.sequence.wrapping_add(1);
        self.writer
            .write_to_known_channel(&header, &self.buf)
            .map_err(|e| RecordError::write("write", &self.path, e))?;
        self.unflushed_since.get_or_insert_with(Instant::now);
        Ok(())
    }

    /// Writes one observables message from a time-series row (step, time, strain, columns).
    pub fn observables(&mut self, row: &[f64]) -> Result<(), RecordError> {
        self.buf.clear();
        self.buf.push(b'{');
        let mut first = true;
        for (k, (key, v)) in self.keys.iter().zip(row).enumerate() {
            if !v.is_finite() {
                continue;
            }
            if !first {
                self.buf.push(b',');
            }
            first = false;
            self.buf.extend_from_slice(key.as_bytes());
            // The CSV's own formatting (shortest round trip), so both parse to the same double.
            let _ = if k == 0 {
                write!(self.buf, "{}", *v as u64)
            } else {
                write!(self.buf, "{v:?}")
            };
        }
        self.buf.push(b'}');
        let time = row.get(1).map(|t| log_time(*t)).unwrap_or(0);
        self.write(Which::Observables, time)?;
        self.samples += 1;
        Ok(())
    }

    /// Writes one frame (scene and state) of the current state.
    pub fn frame<S: RecordSpace>(&mut self, state: &State<S>) -> Result<(), RecordError> {
        let time = log_time(state.clock.time());
        scene_update::encode(state, &self.shapes, time, &mut self.buf);
        self.write(Which::Scene, time)?;
        state::encode(state, &self.shapes, &mut self.buf);
        self.write(Which::State, time)?;
        self.frames += 1;
        self.last_frame_step = Some(state.clock.step);
        Ok(())
    }

    fn flush_if_due(&mut self) -> Result<(), RecordError> {
        match self.unflushed_since {
            Some(t) if t.elapsed() >= self.cadence.flush_interval => self.flush(),
            _ => Ok(()),
        }
    }

    /// Closes the open chunk and writes everything recorded so far to the file.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.writer
            .flush()
            .map_err(|e| RecordError::write("write", &self.path, e))?;
        self.unflushed_since = None;
        Ok(())
    }

    /// Writes out everything recorded so far and syncs it to disk: called when a checkpoint
    /// is written, so that a run killed later and resumed from that checkpoint has every frame
    /// before it on disk (its trajectory has no gap). Reports a write error as
    /// [`on_step`](Self::on_step) does.
    pub fn sync(&mut self) {
        if self.failed.is_some() {
            return;
        }
        let result = self.flush().and_then(|_| {
            self.sync_handle
                .sync_data()
                .map_err(|e| RecordError::write("sync", &self.path, e))
        });
        if let Err(e) = result {
            eprintln!("warning: {e}; the run goes on without recording");
            self.failed = Some(e);
        }
    }

    /// Ends the recording: after a simulation error, a last frame of the last good state
    /// (unless just recorded), then metadata `tumble.outcome`, the summary and the index.
    pub fn finish<S: RecordSpace>(
        mut self,
        state: &State<S>,
        error: Option<&dyn std::fmt::Display>,
    ) -> Result<Recorded, RecordError> {
        if let Some(e) = self.failed.take() {
            return Err(e);
        }
        let mut outcome = BTreeMap::new();
        if let Some(e) = error {
            if self.last_frame_step != Some(state.clock.step) {
                self.frame(state)?;
                outcome.insert("last_frame".into(), "the last good state".into());
            }
            outcome.insert("status".into(), "failed".into());
            outcome.insert("error".into(), e.to_string());
        } else if self.stopped {
            outcome.insert("status".into(), "stopped".into());
        } else {
            outcome.insert("status".into(), "finished".into());
        }
        outcome.insert("frames".into(), self.frames.to_string());
        outcome.insert("samples".into(), self.samples.to_string());
        outcome.insert("last_step".into(), state.clock.step.to_string());
        outcome.insert("last_strain".into(), format!("{:?}", state.strain()));
        let path = self.path.clone();
        let err = |e: mcap::McapError| RecordError::write("finish", &path, e);
        self.writer
            .write_metadata(&Metadata {
                name: OUTCOME_METADATA.into(),
                metadata: outcome,
            })
            .map_err(err)?;
        self.writer.finish().map_err(err)?;
        let file = self
            .writer
            .into_inner()
            .into_inner()
            .map_err(|e| RecordError::write("finish", &path, e.into_error()))?;
        file.sync_all()
            .map_err(|e| RecordError::write("sync", &path, e))?;
        let bytes = file.metadata().map(|m| m.len()).unwrap_or(0);
        Ok(Recorded {
            path,
            frames: self.frames,
            samples: self.samples,
            bytes,
        })
    }
}

#[derive(Clone, Copy)]
enum Which {
    Scene,
    Observables,
    State,
}
