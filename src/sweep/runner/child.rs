//! The child processes that run the points: how they are started (their own process group,
//! stopped with a checkpoint if the sweep dies), signalled, and how their end is read.

use super::super::status::{self, State};
use super::super::{Point, Sweep};
use super::point::record_failure;
use super::SweepOptions;
use crate::sweep::SweepError;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

/// Counts SIGINT and SIGTERM; the first asks the points to stop with checkpoints, a second
/// stops them at once.
pub(super) fn count_signals() -> std::io::Result<Arc<AtomicUsize>> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let count = Arc::new(AtomicUsize::new(0));
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])?;
    let c = Arc::clone(&count);
    std::thread::spawn(move || {
        for _ in signals.forever() {
            c.fetch_add(1, Ordering::SeqCst);
        }
    });
    Ok(count)
}

/// Asks a point's process to stop with a checkpoint (one SIGTERM).
pub(super) fn terminate(child: &Child) {
    // SAFETY: kill(2) on the id of a child we have not yet waited for (so not reused).
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
}

/// The binary to run points with: this very one. On Linux `/proc/self/exe` names it even
/// after the file was replaced (a rebuild while the sweep runs), so every point runs the
/// same code; elsewhere, its path.
fn own_binary() -> Result<PathBuf, SweepError> {
    let proc_exe = Path::new("/proc/self/exe");
    if cfg!(target_os = "linux") && proc_exe.exists() {
        return Ok(proc_exe.to_path_buf());
    }
    std::env::current_exe().map_err(SweepError::Binary)
}

/// Starts the process of one point, its output appended to the point's `log.txt`.
pub(super) fn spawn(
    sweep: &Sweep,
    point: &Point,
    options: &SweepOptions,
) -> Result<Child, SweepError> {
    let dir = sweep.point_dir(point);
    fs::create_dir_all(&dir).map_err(|e| SweepError::io("create", &dir, e))?;
    let log_path = dir.join("log.txt");
    let mut log = fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .map_err(|e| SweepError::io("open", &log_path, e))?;
    writeln!(log, "== tumble sweep --point {}", point.index)
        .map_err(|e| SweepError::io("write", &log_path, e))?;
    let mut cmd = Command::new(own_binary()?);
    cmd.arg("sweep")
        .arg(&sweep.source)
        .arg("--point")
        .arg(point.index.to_string())
        .args(["--threads", "1", "--quiet"]);
    if let Some(o) = &options.output {
        cmd.arg("--output").arg(o);
    }
    if options.retry_failed {
        cmd.arg("--retry-failed");
    }
    let err = log
        .try_clone()
        .map_err(|e| SweepError::io("open", &log_path, e))?;
    cmd.stdin(Stdio::null()).stdout(log).stderr(err);
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        // Its own process group: a Ctrl-C at the terminal reaches the sweep only, which
        // passes one SIGTERM on (two signals would stop the point without a checkpoint).
        cmd.process_group(0);
        #[cfg(target_os = "linux")]
        // SAFETY: prctl is async-signal-safe; it only sets the signal the child gets when
        // the sweep dies, so that an orphaned point stops with a checkpoint.
        unsafe {
            cmd.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                Ok(())
            });
        }
    }
    cmd.spawn().map_err(|source| SweepError::Start {
        point: point.index,
        source,
    })
}

/// How a point's process ended, from its exit status and its folder.
pub(super) fn outcome(sweep: &Sweep, point: &Point, code: Option<i32>, signalled: bool) -> State {
    let dir = sweep.point_dir(point);
    let st = status::state(point, &dir);
    match (&st, code) {
        (State::Done | State::Failed(_) | State::Stopped { .. } | State::Running { .. }, _) => st,
        (_, Some(c)) if !signalled => {
            let m = format!(
                "the point's process exited with status {c} without a result; see {}",
                dir.join("log.txt").display()
            );
            record_failure(&dir, &m);
            State::Failed(m)
        }
        (_, None) if !signalled => {
            let m = format!(
                "the point's process was killed by a signal; see {}",
                dir.join("log.txt").display()
            );
            record_failure(&dir, &m);
            State::Failed(m)
        }
        _ => st,
    }
}
