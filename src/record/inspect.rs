//! Reading a trajectory from its start, complete or not: `tumble inspect`.
//!
//! A file whose writer was killed ends in a chunk that was never closed (its header still
//! holds placeholder lengths) and has no summary or index. Reading it linearly recovers every
//! record before that chunk; reading stops at the first error and says where. Chunk CRCs are
//! checked before any message of a chunk is used, so what is recovered is what was written.

use super::{state, OBSERVABLES_TOPIC, OUTCOME_METADATA, SCENE_METADATA, STATE_TOPIC};
use mcap::records::{MessageHeader, Metadata, Record};
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::{Attachment, WriteOptions};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt;
use std::fs::File;
use std::io::{BufWriter, Read};
use std::path::Path;

/// The eight bytes every MCAP file starts (and ends) with.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Why a file could not be inspected.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum InspectError {
    /// The file is readable but is not an MCAP file (no MCAP magic at its start).
    NotMcap(String),
    /// The file cannot be opened or read (or, for `recover`, the copy cannot be written).
    Io(String),
}

impl fmt::Display for InspectError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            InspectError::NotMcap(m) | InspectError::Io(m) => write!(f, "{m}"),
        }
    }
}

impl std::error::Error for InspectError {}

/// Opens `path` and checks that it starts with the MCAP magic.
pub fn open_mcap(path: &Path) -> Result<File, InspectError> {
    let mut file = File::open(path)
        .map_err(|e| InspectError::Io(format!("cannot open {}: {e}", path.display())))?;
    if file.metadata().map(|m| m.is_dir()).unwrap_or(false) {
        return Err(InspectError::Io(format!(
            "{} is a folder, not a file",
            path.display()
        )));
    }
    let mut head = [0u8; 8];
    let mut got = 0;
    while got < head.len() {
        match file.read(&mut head[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) => {
                return Err(InspectError::Io(format!(
                    "cannot read {}: {e}",
                    path.display()
                )))
            }
        }
    }
    if &head[..got] != MAGIC {
        let what = if got == 0 {
            "it is empty".to_string()
        } else {
            "it does not start with the MCAP magic bytes \\x89MCAP0\\r\\n".to_string()
        };
        return Err(InspectError::NotMcap(format!(
            "{} is not an MCAP file ({what}): give a trajectory (trajectory.mcap) or a run's output folder",
            path.display()
        )));
    }
    std::io::Seek::rewind(&mut file)
        .map_err(|e| InspectError::Io(format!("cannot read {}: {e}", path.display())))?;
    Ok(file)
}

/// Largest read handed to the reader at once: a never-closed chunk claims a length of 2^64
/// bytes, which must not become one allocation.
const READ_BYTES: usize = 1 << 20;

/// How a linear read ended.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct ReadEnd {
    /// The footer and closing magic were read: the file is whole.
    pub complete: bool,
    /// The first error, where reading stopped (a truncated tail, a bad CRC).
    pub error: Option<String>,
}

/// Reads an MCAP stream record by record in file order (records inside chunks included,
/// chunks themselves not), stopping at the first error; the caller pulls, so a long file is
/// read only as far as it is needed.
pub struct RecordReader<R> {
    source: R,
    reader: LinearReader,
    end: ReadEnd,
    done: bool,
}

impl<R: Read> RecordReader<R> {
    /// A reader at the start of `source`.
    pub fn new(source: R) -> Self {
        let options = LinearReaderOptions::default().with_prevalidate_chunk_crcs(true);
        RecordReader {
            source,
            reader: LinearReader::new_with_options(options),
            end: ReadEnd {
                complete: false,
                error: None,
            },
            done: false,
        }
    }

    /// The next record; `None` at the end of the stream or at its first error (then
    /// [`end`](Self::end) says which).
    pub fn next_record(&mut self) -> Option<Record<'static>> {
        if self.done {
            return None;
        }
        let parsed = loop {
            match self.reader.next_event() {
                None => break None,
                Some(Ok(LinearReadEvent::ReadRequest(need))) => {
                    let buf = self.reader.insert(need.clamp(1, READ_BYTES));
                    match self.source.read(buf) {
                        Ok(n) => self.reader.notify_read(n),
                        Err(e) => break Some(Err(format!("read error: {e}"))),
                    }
                }
                Some(Ok(LinearReadEvent::Record { opcode, data })) => {
                    break Some(
                        mcap::parse_record(opcode, data)
                            .map(Record::into_owned)
                            .map_err(|e| e.to_string()),
                    )
                }
                Some(Err(e)) => break Some(Err(e.to_string())),
            }
        };
        match parsed {
            Some(Ok(record)) => {
                if matches!(record, Record::Footer(_)) {
                    self.end.complete = true;
                }
                Some(record)
            }
            Some(Err(e)) => {
                self.end = ReadEnd {
                    complete: false,
                    error: Some(e),
                };
                self.done = true;
                None
            }
            None => {
                self.done = true;
                None
            }
        }
    }

    /// How reading ended (so far).
    pub fn end(&self) -> &ReadEnd {
        &self.end
    }
}

/// Calls `visit` on every record of an MCAP stream in file order (records inside chunks
/// included, chunks themselves not), stopping at the first error.
pub fn for_each_record(source: impl Read, mut visit: impl FnMut(Record<'_>)) -> ReadEnd {
    let mut reader = RecordReader::new(source);
    while let Some(record) = reader.next_record() {
        visit(record);
    }
    reader.end
}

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
    let mut out = Inspection {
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
    };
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
        Record::Message { header, data } => {
            let Some(c) = out.channels.get_mut(&header.channel_id) else {
                return;
            };
            c.messages += 1;
            widen(&mut c.log_time, header.log_time);
            if c.topic == STATE_TOPIC {
                if let Some((step, strain)) = state::peek_strain(&data) {
                    widen(&mut out.steps, step);
                    widen(&mut out.strain, strain);
                    out.frame_steps.push(step);
                }
            } else if c.topic == OBSERVABLES_TOPIC {
                if let Ok(v) = serde_json::from_slice::<serde_json::Value>(&data) {
                    if let Some(s) = v["step"].as_u64() {
                        widen(&mut out.steps, s);
                        out.sample_steps.push(s);
                    }
                    if let Some(g) = v["strain"].as_f64() {
                        widen(&mut out.strain, g);
                    }
                }
            }
        }
        Record::Metadata(m) => {
            if m.name == SCENE_METADATA {
                out.scene = m.metadata.get("name").cloned();
                out.dimension = m.metadata.get("dimension").cloned();
                out.particles = m.metadata.get("particles").cloned();
                let get = |k: &str| m.metadata.get(k).and_then(|v| v.parse::<u64>().ok());
                if let (Some(f), Some(s), Some(n)) = (
                    get("frame_every_steps"),
                    get("sample_every_steps"),
                    get("steps"),
                ) {
                    out.cadence = Some(RecordedCadence {
                        frame_every: f.max(1),
                        sample_every: s.max(1),
                        run_steps: n,
                    });
                }
            }
            if m.name == OUTCOME_METADATA {
                out.recovered = m.metadata.get("recovered").is_some_and(|v| v == "true");
                out.outcome = Some(m.metadata.clone());
            }
            out.metadata.push(m.name);
        }
        Record::Attachment { header, .. } => out.attachments.push(header.name),
        Record::Statistics(s) => out.summary_messages = Some(s.message_count),
        _ => {}
    });
    out.end = end;
    Ok(out)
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

/// Copies every record that can be read from `input` (schemas, channels, messages, metadata,
/// attachments) into a new, complete and indexed file `output`; returns what was read.
pub fn recover(input: &Path, output: &Path) -> Result<ReadEnd, InspectError> {
    copy_readable(input, output, None).map(|(end, _)| end)
}

/// As [`recover`], with `extra` metadata written after the copied records; returns what was
/// read and the new file, written out (not yet synced).
pub fn copy_readable(
    input: &Path,
    output: &Path,
    extra: Option<Metadata>,
) -> Result<(ReadEnd, File), InspectError> {
    let src = open_mcap(input)?;
    let dst = File::create(output)
        .map_err(|e| InspectError::Io(format!("cannot create {}: {e}", output.display())))?;
    let fail =
        |e: &dyn fmt::Display| InspectError::Io(format!("cannot write {}: {e}", output.display()));
    let mut writer = WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .library(format!("tumble {}", env!("CARGO_PKG_VERSION")))
        .create(BufWriter::new(dst))
        .map_err(|e| fail(&e))?;
    let mut schema_ids: BTreeMap<u16, u16> = BTreeMap::new();
    let mut channel_ids: BTreeMap<u16, u16> = BTreeMap::new();
    let mut failure: Option<mcap::McapError> = None;
    let end = for_each_record(std::io::BufReader::new(src), |record| {
        if failure.is_some() {
            return;
        }
        let result = (|| -> Result<(), mcap::McapError> {
            match record {
                Record::Schema { header, data } => {
                    let id = writer.add_schema(&header.name, &header.encoding, &data)?;
                    schema_ids.insert(header.id, id);
                }
                Record::Channel(c) => {
                    let schema = schema_ids.get(&c.schema_id).copied().unwrap_or(0);
                    let id =
                        writer.add_channel(schema, &c.topic, &c.message_encoding, &c.metadata)?;
                    channel_ids.insert(c.id, id);
                }
                Record::Message { header, data } => {
                    if let Some(&id) = channel_ids.get(&header.channel_id) {
                        let header = MessageHeader {
                            channel_id: id,
                            ..header
                        };
                        writer.write_to_known_channel(&header, &data)?;
                    }
                }
                Record::Metadata(m) => writer.write_metadata(&Metadata { ..m })?,
                Record::Attachment { header, data, .. } => writer.attach(&Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data,
                })?,
                _ => {}
            }
            Ok(())
        })();
        if let Err(e) = result {
            failure = Some(e);
        }
    });
    if let Some(e) = failure {
        return Err(fail(&e));
    }
    if let Some(m) = extra {
        writer.write_metadata(&m).map_err(|e| fail(&e))?;
    }
    writer.finish().map_err(|e| fail(&e))?;
    let file = writer
        .into_inner()
        .into_inner()
        .map_err(|e| fail(&e.error().to_string()))?;
    Ok((end, file))
}
