//! Recovering a trajectory: every record that can be read, copied into a new, complete and
//! indexed file.

use super::{for_each_record, open_mcap, InspectError, ReadEnd};
use mcap::records::{MessageHeader, Metadata, Record};
use mcap::{Attachment, WriteOptions};
use std::collections::BTreeMap;
use std::fmt;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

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
