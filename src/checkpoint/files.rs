//! Checkpoint files in an output folder: their names, listing, atomic writing and bounded
//! reading.

use super::{CheckpointError, KEEP, MAX_BYTES};
use crate::io_error::IoError;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

/// File name of the checkpoint at `step`.
pub fn file_name(step: u64) -> String {
    format!("checkpoint-{step:020}.tmbck")
}

/// The step in a checkpoint file name, if it is one.
pub fn step_of(name: &str) -> Option<u64> {
    let digits = name.strip_prefix("checkpoint-")?.strip_suffix(".tmbck")?;
    if digits.len() != 20 || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// The checkpoints in `dir`, newest (highest step) first.
pub fn list(dir: &Path) -> Vec<(u64, PathBuf)> {
    let mut found: Vec<(u64, PathBuf)> = fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name();
            step_of(name.to_str()?).map(|s| (s, e.path()))
        })
        .collect();
    found.sort_by_key(|c| std::cmp::Reverse(c.0));
    found
}

/// Writes a checkpoint file atomically (temporary file, fsync, rename, fsync of the folder)
/// and removes all but the newest [`KEEP`]; returns its path. On error the earlier
/// checkpoints are untouched.
pub fn write(dir: &Path, step: u64, bytes: &[u8]) -> Result<PathBuf, CheckpointError> {
    let path = dir.join(file_name(step));
    let tmp = dir.join(format!(".{}.tmp", file_name(step)));
    let result = (|| -> std::io::Result<()> {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        fs::rename(&tmp, &path)?;
        // The rename is durable only once the folder itself is synced.
        fs::File::open(dir)?.sync_all()
    })();
    if let Err(source) = result {
        // The write's error is the one to report; a temporary file left behind is harmless
        // (it is not named like a checkpoint).
        let _partial = fs::remove_file(&tmp);
        return Err(CheckpointError::Io(IoError {
            action: "write the checkpoint",
            path,
            source,
        }));
    }
    for (_, old) in list(dir).into_iter().skip(KEEP) {
        // Only the newest are ever read: an older one left behind is said, not fatal.
        if let Err(e) = fs::remove_file(&old) {
            eprintln!(
                "warning: cannot remove the old checkpoint {}: {e}",
                old.display()
            );
        }
    }
    Ok(path)
}

/// Reads a checkpoint file, refusing what is not a regular file and one larger than
/// [`MAX_BYTES`] or than the memory available; never reads past the size it had when opened
/// (plus one byte, so that a file still growing fails its length check).
pub fn read(path: &Path) -> Result<Vec<u8>, CheckpointError> {
    let io = |source| CheckpointError::Io(IoError::new("read", path, source));
    let meta = fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        // A device or a pipe (a symlink to /dev/zero) would never end.
        return Err(CheckpointError::Unreadable(format!(
            "{} is not a regular file",
            path.display()
        )));
    }
    if meta.len() > MAX_BYTES {
        return Err(CheckpointError::Unreadable(format!(
            "{} is {} bytes, larger than any checkpoint",
            path.display(),
            meta.len()
        )));
    }
    // Reading it and parsing it takes about twice its size: refuse what the machine cannot hold.
    if let Some(have) = crate::model::available_memory() {
        if meta.len().saturating_mul(2) > have {
            return Err(CheckpointError::Unreadable(format!(
                "{} is {} MB, more than this machine can load ({} MB available)",
                path.display(),
                meta.len() >> 20,
                have >> 20
            )));
        }
    }
    let mut bytes = Vec::new();
    fs::File::open(path)
        .and_then(|f| {
            std::io::Read::read_to_end(&mut std::io::Read::take(f, meta.len() + 1), &mut bytes)
        })
        .map_err(io)?;
    Ok(bytes)
}
