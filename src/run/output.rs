//! The output folder: its lock, refusing to mix runs, atomic writes, and the time series a
//! resumed run continues.

use super::timeseries::Timeseries;
use super::{OutputError, RunError};
use crate::checkpoint;
use crate::lock::{FolderLock, LockError};
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The error of an I/O operation `what` on `path`.
pub(super) fn io_error(what: &'static str, path: &Path, e: std::io::Error) -> OutputError {
    OutputError::io(what, path, e)
}

/// Files a finished or failed run writes besides the observers' tables; an earlier run's
/// are replaced only when asked.
const RESULT_FILES: [&str; 6] = [
    crate::record::FILE_NAME,
    "summary.json",
    "timeseries.csv",
    "scene.resolved.ron",
    "error.txt",
    "last_good_state.csv",
];

/// Every file a finished or failed run may write: [`RESULT_FILES`] and the table of every
/// registered observer.
fn result_files() -> Vec<String> {
    RESULT_FILES
        .iter()
        .map(|f| f.to_string())
        .chain(crate::registry::ObserverSpec::all_tables().map(|t| format!("{t}.csv")))
        .collect()
}

/// Every file of an earlier run in `dir`: results, checkpoints and trajectory segments.
fn earlier_results(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = result_files()
        .iter()
        .map(|f| dir.join(f))
        .filter(|p| p.exists())
        .collect();
    out.extend(checkpoint::list(dir).into_iter().map(|(_, p)| p));
    out.extend(
        crate::record::segments(dir)
            .into_iter()
            .filter(|(k, _)| *k > 0)
            .map(|(_, p)| p),
    );
    out
}

/// Refuses a folder holding an earlier run's results unless `overwrite`; returns those
/// results (for the caller to replace). A run checks before it builds its start, which can
/// take minutes at large N, and again when it writes.
pub fn refuse_earlier_run(dir: &Path, overwrite: bool) -> Result<Vec<PathBuf>, OutputError> {
    let existing = earlier_results(dir);
    if !existing.is_empty() && !overwrite {
        let files: Vec<String> = existing
            .iter()
            .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
            .collect();
        return Err(OutputError::EarlierRun {
            dir: dir.to_path_buf(),
            files,
        });
    }
    Ok(existing)
}

/// Makes the output folder ready, refusing to mix results with an earlier run's.
pub fn prepare_output(dir: &Path, overwrite: bool) -> Result<(), OutputError> {
    for f in refuse_earlier_run(dir, overwrite)? {
        fs::remove_file(&f).map_err(|e| io_error("remove", &f, e))?;
    }
    fs::create_dir_all(dir).map_err(|e| io_error("create", dir, e))
}

/// Writes `contents` to `path` through a temporary file and a rename.
pub fn write_atomically(path: &Path, contents: &[u8]) -> Result<(), OutputError> {
    let tmp = path.with_extension("tmp");
    let mut f = fs::File::create(&tmp).map_err(|e| io_error("create", &tmp, e))?;
    f.write_all(contents)
        .and_then(|_| f.sync_all())
        .map_err(|e| io_error("write", &tmp, e))?;
    fs::rename(&tmp, path).map_err(|e| io_error("rename", path, e))
}

/// Takes the lock on `dir` (creating the folder), saying so when it was left by a killed run.
pub(super) fn take_lock(dir: &Path) -> Result<FolderLock, RunError> {
    fs::create_dir_all(dir).map_err(|e| io_error("create", dir, e))?;
    let lock = crate::lock::acquire(dir).map_err(|e| match e {
        LockError::InUse(m) => RunError::InUse(m),
        LockError::Io(m) => OutputError::Lock(m).into(),
    })?;
    if let Some(old) = &lock.taken_over {
        // Said even with --quiet: the folder may hold a killed run's partial files.
        eprintln!(
            "warning: took over the lock {} left by a run that ended without releasing it ({old}): that run was killed or its machine went down",
            dir.join(crate::lock::LOCK_FILE).display()
        );
    }
    Ok(lock)
}

/// Opens `timeseries.csv` in `dir` cut back to its first `bytes` bytes, which hold `samples`
/// samples (the rows written before the checkpoint; the resumed run writes the later ones
/// again).
pub(super) fn cut_timeseries(
    dir: &Path,
    bytes: u64,
    samples: usize,
) -> Result<Timeseries, RunError> {
    let csv_path = dir.join("timeseries.csv");
    let mut file = fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&csv_path)
        .map_err(|e| RunError::Resume(format!("cannot open {}: {e}", csv_path.display())))?;
    let len = file.metadata().map(|m| m.len()).unwrap_or(0);
    if len < bytes {
        return Err(RunError::Resume(format!(
            "{} has {len} bytes, fewer than the {bytes} the checkpoint was taken after: the time series was cut; the run cannot be continued bit for bit",
            csv_path.display(),
        )));
    }
    file.set_len(bytes)
        .map_err(|e| io_error("truncate", &csv_path, e))?;
    std::io::Seek::seek(&mut file, std::io::SeekFrom::End(0))
        .map_err(|e| io_error("seek", &csv_path, e))?;
    Ok(Timeseries::continued(file, csv_path, bytes, samples))
}
