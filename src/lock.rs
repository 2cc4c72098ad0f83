//! One writer per output folder: a run holds an advisory lock on `run.lock` in its folder for
//! as long as it runs.
//!
//! The lock is an operating-system file lock (`flock`, through [`std::fs::File::try_lock`]):
//! the kernel releases it when the process ends, however it ends, so a lock that can be taken
//! is never in use and a lock that cannot be taken always is. The file itself only tells
//! people who holds it: `pid`, `host` and start time, written once the lock is held. A run that
//! ends (finished, failed or stopped) removes the file; one that was killed leaves it behind
//! unlocked, and the next run in the folder takes it over and says whose it was.
//!
//! On a network file system the lock is as reliable as that file system's locking (NFS
//! emulates `flock` with its byte-range locks, which lockd shares between hosts).

use std::fs::{self, File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// Name of the lock file in an output folder.
pub const LOCK_FILE: &str = "run.lock";

/// How many times a lock whose file was replaced under us is tried again.
const ATTEMPTS: usize = 8;

/// Why a folder could not be locked.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LockError {
    /// Another process holds the lock; the message names it (pid, host, start time).
    InUse(String),
    /// The lock file cannot be created, read or written.
    Io(String),
}

impl std::fmt::Display for LockError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LockError::InUse(m) | LockError::Io(m) => write!(f, "{m}"),
        }
    }
}

impl std::error::Error for LockError {}

/// The lock on an output folder, held until dropped (which removes the lock file).
#[derive(Debug)]
pub struct FolderLock {
    file: File,
    path: PathBuf,
    /// Who held the lock before, if a run was killed holding it (the old file's text).
    pub taken_over: Option<String>,
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        // Removed while still locked: a process that opened the old file meanwhile finds,
        // once it gets the lock, that the path no longer names it, and starts over.
        let _ = fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

/// The holder's description: what the lock file says, on one line.
fn describe(text: &str) -> String {
    let mut fields = Vec::new();
    for line in text.lines() {
        if let Some((k, v)) = line.split_once('=') {
            fields.push(format!("{} {}", k.trim(), v.trim()));
        }
    }
    if fields.is_empty() {
        "a process that left no details".into()
    } else {
        fields.join(", ")
    }
}

/// Takes the lock on `dir` (which must exist), or says who holds it.
pub fn acquire(dir: &Path) -> Result<FolderLock, LockError> {
    let path = dir.join(LOCK_FILE);
    let io = |what: &str, e: std::io::Error| {
        LockError::Io(format!(
            "cannot {what} the lock file {}: {e}",
            path.display()
        ))
    };
    for _ in 0..ATTEMPTS {
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(|e| io("open", e))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut text = String::new();
                let _ = file.read_to_string(&mut text);
                return Err(LockError::InUse(format!(
                    "{} is in use by another tumble run ({}; lock file {}): one run writes to a folder at a time; wait for it to end, stop it (SIGTERM writes a checkpoint), or choose another folder with --output",
                    dir.display(),
                    describe(&text),
                    path.display()
                )));
            }
            Err(TryLockError::Error(e)) => return Err(io("lock", e)),
        }
        // The file may have been removed (and maybe recreated) by the holder that just let go:
        // the lock counts only if the path still names the file we locked.
        if !same_file(&file, &path) {
            continue;
        }
        let mut old = String::new();
        file.read_to_string(&mut old).map_err(|e| io("read", e))?;
        file.set_len(0).map_err(|e| io("write", e))?;
        file.rewind().map_err(|e| io("write", e))?;
        file.write_all(holder().as_bytes())
            .and_then(|_| file.sync_all())
            .map_err(|e| io("write", e))?;
        let taken_over = (!old.trim().is_empty()).then(|| describe(&old));
        return Ok(FolderLock {
            file,
            path,
            taken_over,
        });
    }
    Err(LockError::Io(format!(
        "cannot take the lock file {}: it was replaced {ATTEMPTS} times while being locked",
        path.display()
    )))
}

#[cfg(unix)]
fn same_file(file: &File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(_file: &File, path: &Path) -> bool {
    path.exists()
}

/// The text of a lock file for this process.
fn holder() -> String {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    format!(
        "pid = {}\nhost = {}\nstarted = {} UTC\n",
        std::process::id(),
        host_name(),
        utc(now)
    )
}

/// This machine's name, as the kernel knows it.
pub fn host_name() -> String {
    fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| fs::read_to_string("/etc/hostname"))
        .map(|s| s.trim().to_string())
        .ok()
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "unknown".into())
}

/// `YYYY-MM-DD hh:mm:ss` of a Unix time, in UTC (days to civil date: H. Hinnant's algorithm).
pub fn utc(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02}",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// Who holds the lock on a folder: what its lock file says.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Holder {
    /// Process id (on `host`).
    pub pid: u32,
    /// Host the run runs on.
    pub host: String,
    /// When it took the lock (`YYYY-MM-DD hh:mm:ss UTC`).
    pub started: String,
}

impl Holder {
    fn parse(text: &str) -> Option<Holder> {
        let field = |name: &str| {
            text.lines()
                .filter_map(|l| l.split_once('='))
                .find(|(k, _)| k.trim() == name)
                .map(|(_, v)| v.trim().to_string())
        };
        Some(Holder {
            pid: field("pid")?.parse().ok()?,
            host: field("host")?,
            started: field("started").unwrap_or_default(),
        })
    }
}

/// The run holding the lock on `dir`, if one does; nothing is written and, where it can be
/// helped, nothing locked.
///
/// A lock file that names this host is checked against the kernel's table of locks
/// (`/proc/locks`), which only reads; one written on another host (a folder on a network file
/// system shared by a cluster's nodes) is probed by taking a shared lock and letting it go at
/// once, which a run starting in that instant would find held (it then says the folder is in
/// use).
pub fn held_by(dir: &Path) -> Option<Holder> {
    let path = dir.join(LOCK_FILE);
    let file = File::open(&path).ok()?;
    let mut text = String::new();
    (&file).read_to_string(&mut text).ok()?;
    let named = Holder::parse(&text);
    if let Some(h) = named.as_ref().filter(|h| h.host == host_name()) {
        if let Some(held) = held_here(&file, h.pid) {
            return held.then(|| h.clone());
        }
    }
    let held = match file.try_lock_shared() {
        Ok(()) => {
            let _ = file.unlock();
            false
        }
        Err(TryLockError::WouldBlock) => true,
        Err(TryLockError::Error(_)) => false,
    };
    // The holder writes its details once it holds the lock: read them again if they were
    // not there yet.
    if held && named.is_none() {
        let mut again = String::new();
        let _ = File::open(&path).and_then(|mut f| f.read_to_string(&mut again));
        return Holder::parse(&again).or(Some(Holder {
            pid: 0,
            host: "unknown".into(),
            started: String::new(),
        }));
    }
    held.then_some(named).flatten()
}

/// Whether this host's kernel lists a `flock` on `file` (by its inode, and by its device or
/// the holder's pid, as overlay file systems report another device); `None` where
/// `/proc/locks` cannot be read.
#[cfg(target_os = "linux")]
fn held_here(file: &File, pid: u32) -> Option<bool> {
    use std::os::unix::fs::MetadataExt;
    let meta = file.metadata().ok()?;
    let table = fs::read_to_string("/proc/locks").ok()?;
    let dev = format!(
        "{:02x}:{:02x}",
        libc::major(meta.dev()),
        libc::minor(meta.dev())
    );
    let held = table.lines().any(|line| {
        // `1: FLOCK  ADVISORY  WRITE 7699 fe:00:5324810 0 EOF`; waiting locks have `->`.
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() < 6 || f[1] != "FLOCK" {
            return false;
        }
        let Some((d, ino)) = f[5].rsplit_once(':') else {
            return false;
        };
        ino.parse() == Ok(meta.ino()) && (d == dev || f[4].parse() == Ok(pid))
    });
    Some(held)
}

#[cfg(not(target_os = "linux"))]
fn held_here(_file: &File, _pid: u32) -> Option<bool> {
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_dates_match_known_values() {
        assert_eq!(utc(0), "1970-01-01 00:00:00");
        assert_eq!(utc(951_782_400), "2000-02-29 00:00:00");
        assert_eq!(utc(1_700_000_000), "2023-11-14 22:13:20");
    }

    #[test]
    fn a_held_lock_is_refused_and_released_on_drop() {
        let dir = std::env::temp_dir().join(format!("tumble-lock-unit-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        let held = acquire(&dir).expect("a free folder locks");
        assert!(held.taken_over.is_none());
        let text = fs::read_to_string(dir.join(LOCK_FILE)).unwrap();
        assert!(
            text.contains(&format!("pid = {}", std::process::id())),
            "{text}"
        );
        // A second lock (a second open file description, as another process would have).
        match acquire(&dir) {
            Err(LockError::InUse(m)) => {
                assert!(m.contains(&format!("pid {}", std::process::id())), "{m}");
                assert!(m.contains("host "), "{m}");
            }
            other => panic!("a held lock was taken: {other:?}"),
        }
        drop(held);
        assert!(!dir.join(LOCK_FILE).exists());
        // A lock file left by a killed run (text, no lock): taken over, its holder named.
        fs::write(dir.join(LOCK_FILE), "pid = 4242\nhost = elsewhere\n").unwrap();
        let again = acquire(&dir).expect("a stale lock is taken over");
        assert_eq!(
            again.taken_over.as_deref(),
            Some("pid 4242, host elsewhere")
        );
        drop(again);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_holder_of_a_lock_is_read_without_taking_it() {
        let dir = std::env::temp_dir().join(format!("tumble-lock-held-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        assert_eq!(held_by(&dir), None, "no lock file");
        let held = acquire(&dir).unwrap();
        let h = held_by(&dir).expect("a held lock has a holder");
        assert_eq!(
            (h.pid, h.host.as_str()),
            (std::process::id(), host_name().as_str())
        );
        assert!(h.started.ends_with("UTC"), "{h:?}");
        // Reading did not take it: it is still refused to others, and held by us.
        assert!(matches!(acquire(&dir), Err(LockError::InUse(_))));
        // A lock file written on another host is probed by a shared lock, which the held
        // lock refuses.
        fs::write(
            dir.join(LOCK_FILE),
            "pid = 77\nhost = node-elsewhere\nstarted = 2026-01-01 00:00:00 UTC\n",
        )
        .unwrap();
        let other = held_by(&dir).expect("held, by its file's account on another host");
        assert_eq!((other.pid, other.host.as_str()), (77, "node-elsewhere"));
        drop(held);
        assert_eq!(held_by(&dir), None, "released");
        // A killed run's lock file, naming this host or another: not held.
        for host in [host_name(), "node-elsewhere".to_string()] {
            fs::write(dir.join(LOCK_FILE), format!("pid = 4242\nhost = {host}\n")).unwrap();
            assert_eq!(held_by(&dir), None, "stale lock of {host}");
        }
        let _ = fs::remove_dir_all(&dir);
    }
}
