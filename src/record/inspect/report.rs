//! What a trajectory holds, read record by record: channels and message counts, the scene,
//! the steps and strains of its frames and samples, how the run ended; and that report as
//! text.

use super::super::{state, OBSERVABLES_TOPIC, OUTCOME_METADATA, SCENE_METADATA, STATE_TOPIC};
use super::{for_each_record, open_mcap, InspectError, ReadEnd};
use mcap::records::{MessageHeader, Metadata, Record};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

/// One channel and what was read of it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChannelReport {
    /// Topic.
    pub topic: String,
    /// Schema name ("" without one).
    pub schema: String,
    /// Message encoding.
    pub encoding: String,
    /// Messages read.
    pub messages: u64,
    /// Log time of the first and last message (ns).
    pub log_time: Option<(u64, u64)>,
}

/// What a trajectory file holds, as far as it could be read.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Inspection {
    /// File size.
    pub bytes: u64,
    /// How reading ended.
    pub end: ReadEnd,
    /// Channels by id.
    pub channels: BTreeMap<u16, ChannelReport>,
    /// Scene name (metadata `tumble.scene`).
    pub scene: Option<String>,
    /// Dimension and particle count (metadata `tumble.scene`).
    pub dimension: Option<String>,
    /// Number of particles.
    pub particles: Option<String>,
    /// First and last step of the frames and samples read.
    pub steps: Option<(u64, u64)>,
    /// Smallest and largest strain of the frames and samples read.
    pub strain: Option<(f64, f64)>,
    /// Names of the metadata records.
    pub metadata: Vec<String>,
    /// Names of the attachments.
    pub attachments: Vec<String>,
    /// How the run ended (metadata `tumble.outcome`), absent if the writer was killed.
    pub outcome: Option<BTreeMap<String, String>>,
    /// Total messages according to the summary's statistics (complete files only).
    pub summary_messages: Option<u64>,
    /// The recording's cadence (metadata `tumble.scene`).
    pub cadence: Option<RecordedCadence>,
    /// Whether the file was closed after its writer was killed (`tumble run --resume` does
    /// that): what came after the writer's last flush is not in it.
    pub recovered: bool,
    /// Steps of the frames (`/state` messages) read, in file order.
    #[serde(skip)]
    pub frame_steps: Vec<u64>,
    /// Steps of the samples (`/observables` messages) read, in file order.
    #[serde(skip)]
    pub sample_steps: Vec<u64>,
}

/// How often a run records, from its metadata.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct RecordedCadence {
    /// Steps between frames.
    pub frame_every: u64,
    /// Steps between samples.
    pub sample_every: u64,
    /// Steps of the whole run (its last step is always recorded).
    pub run_steps: u64,
}

impl Inspection {
    /// Messages read on a topic.
    pub fn messages(&self, topic: &str) -> u64 {
        self.channels
            .values()
            .filter(|c| c.topic == topic)
            .map(|c| c.messages)
            .sum()
    }
}

/// Widens `range` to hold `v`.
fn widen<T: PartialOrd + Copy>(range: &mut Option<(T, T)>, v: T) {
    *range = Some(match *range {
        None => (v, v),
        Some((a, b)) => (if v < a { v } else { a }, if v > b { v } else { b }),
    });
}

/// Reads a trajectory from its start and reports its channels, message counts, scene and
/// strain range; a truncated file is read up to its last whole chunk.
pub fn inspect(path: &Path) -> Result<Inspection, InspectError> {
    let file = open_mcap(path)?;
    let bytes = file.metadata().map(|m| m.len()).unwrap_or(0);
    let mut schemas: BTreeMap<u16, String> = BTreeMap::new();
    let mut out = Inspection::empty(bytes);
    let end = for_each_record(std::io::BufReader::new(file), |record| match record {
        Record::Schema { header, .. } => {
            schemas.insert(header.id, header.name);
        }
        Record::Channel(c) => {
            out.channels.entry(c.id).or_insert_with(|| ChannelReport {
                topic: c.topic.clone(),
                schema: schemas.get(&c.schema_id).cloned().unwrap_or_default(),
                encoding: c.message_encoding.clone(),
                messages: 0,
                log_time: None,
            });
        }
        Record::Message { header, data } => out.read_message(&header, &data),
        Record::Metadata(m) => out.read_metadata(m),
        Record::Attachment { header, .. } => out.attachments.push(header.name),
        Record::Statistics(s) => out.summary_messages = Some(s.message_count),
        _ => {}
    });
    out.end = end;
    Ok(out)
}

impl Inspection {
    /// The report of a file of `bytes` bytes before any record is read.
    fn empty(bytes: u64) -> Inspection {
        Inspection {
            bytes,
            end: ReadEnd {
                complete: false,
                error: None,
            },
            channels: BTreeMap::new(),
            scene: None,
            dimension: None,
            particles: None,
            steps: None,
            strain: None,
            metadata: Vec::new(),
            attachments: Vec::new(),
            outcome: None,
            summary_messages: None,
            cadence: None,
            recovered: false,
            frame_steps: Vec::new(),
            sample_steps: Vec::new(),
        }
    }

    /// Counts a message on its channel; frames and samples widen the step and strain ranges.
    fn read_message(&mut self, header: &MessageHeader, data: &[u8]) {
        let Some(c) = self.channels.get_mut(&header.channel_id) else {
            return;
        };
        c.messages += 1;
        widen(&mut c.log_time, header.log_time);
        if c.topic == STATE_TOPIC {
            if let Some((step, strain)) = state::peek_strain(data) {
                widen(&mut self.steps, step);
                widen(&mut self.strain, strain);
                self.frame_steps.push(step);
            }
        } else if c.topic == OBSERVABLES_TOPIC {
            if let Ok(v) = serde_json::from_slice::<serde_json::Value>(data) {
                if let Some(s) = v["step"].as_u64() {
                    widen(&mut self.steps, s);
                    self.sample_steps.push(s);
                }
                if let Some(g) = v["strain"].as_f64() {
                    widen(&mut self.strain, g);
                }
            }
        }
    }

    /// Reads the scene (name, size, recording cadence) and the outcome from their metadata.
    fn read_metadata(&mut self, m: Metadata) {
        if m.name == SCENE_METADATA {
            self.scene = m.metadata.get("name").cloned();
            self.dimension = m.metadata.get("dimension").cloned();
            self.particles = m.metadata.get("particles").cloned();
            let get = |k: &str| m.metadata.get(k).and_then(|v| v.parse::<u64>().ok());
            if let (Some(f), Some(s), Some(n)) = (
                get("frame_every_steps"),
                get("sample_every_steps"),
                get("steps"),
            ) {
                self.cadence = Some(RecordedCadence {
                    frame_every: f.max(1),
                    sample_every: s.max(1),
                    run_steps: n,
                });
            }
        }
        if m.name == OUTCOME_METADATA {
            self.recovered = m.metadata.get("recovered").is_some_and(|v| v == "true");
            self.outcome = Some(m.metadata.clone());
        }
        self.metadata.push(m.name);
    }
}

impl fmt::Display for Inspection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let total: u64 = self.channels.values().map(|c| c.messages).sum();
        match (&self.end.complete, &self.end.error) {
            (true, _) => writeln!(f, "complete: summary and index present, {total} messages")?,
            (false, Some(e)) => writeln!(
                f,
                "truncated: recovered {total} messages before the unreadable tail ({e}); \
                 `tumble inspect FILE --recover OUT.mcap` writes them to a complete file"
            )?,
            (false, None) => writeln!(f, "incomplete: no footer; recovered {total} messages")?,
        }
        writeln!(f, "size: {} bytes", self.bytes)?;
        if let Some(name) = &self.scene {
            writeln!(
                f,
                "scene: {name} ({}D, {} particles)",
                self.dimension.as_deref().unwrap_or("?"),
                self.particles.as_deref().unwrap_or("?")
            )?;
        }
        if let (Some((s0, s1)), Some((g0, g1))) = (self.steps, self.strain) {
            writeln!(f, "steps: {s0} to {s1}, strain {g0} to {g1}")?;
        }
        writeln!(f, "channels:")?;
        for c in self.channels.values() {
            let time = c
                .log_time
                .map(|(a, b)| {
                    format!(
                        ", log time {:.3} s to {:.3} s",
                        a as f64 * 1e-9,
                        b as f64 * 1e-9
                    )
                })
                .unwrap_or_default();
            writeln!(
                f,
                "  {:<13} {:<22} {:<16} {:>7} messages{time}",
                c.topic, c.schema, c.encoding, c.messages
            )?;
        }
        if !self.metadata.is_empty() {
            writeln!(f, "metadata: {}", self.metadata.join(", "))?;
        }
        if !self.attachments.is_empty() {
            writeln!(f, "attachments: {}", self.attachments.join(", "))?;
        }
        match &self.outcome {
            Some(o) => {
                let status = o.get("status").map(String::as_str).unwrap_or("?");
                write!(f, "run: {status}")?;
                if let Some(e) = o.get("error") {
                    write!(f, " ({e})")?;
                }
                writeln!(f)?;
                if self.recovered {
                    writeln!(
                        f,
                        "recovered: its writer was killed; `tumble run --resume` closed the file with what had been flushed (up to step {}), the rest of this segment was not written",
                        o.get("last_step").map(String::as_str).unwrap_or("?")
                    )?;
                }
            }
            None => writeln!(
                f,
                "run: no outcome recorded (the writer stopped before the end)"
            )?,
        }
        Ok(())
    }
}
