//! Reading a trajectory from its start, complete or not: `tumble inspect`.
//!
//! A file whose writer was killed ends in a chunk that was never closed (its header still
//! holds placeholder lengths) and has no summary or index. Reading it linearly recovers every
//! record before that chunk; reading stops at the first error and says where. Chunk CRCs are
//! checked before any message of a chunk is used, so what is recovered is what was written.

mod recover;
mod report;

pub use recover::{copy_readable, recover};
pub use report::{inspect, ChannelReport, Inspection, RecordedCadence};

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde::Serialize;
use std::fmt;
use std::fs::File;
use std::io::Read;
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
