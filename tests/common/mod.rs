//! Helpers shared by the MCAP integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// A fresh folder under the system temp dir for one test.
pub fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tumble-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// The Python of the project's venv (`.venv/bin/python`, with `mcap`, `jsonschema` and
/// `numpy`), or `None` with a printed reason; set TUMBLE_REQUIRE_PYTHON=1 to fail instead.
pub fn python() -> Option<PathBuf> {
    let py = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
    if py.exists() {
        return Some(py);
    }
    let msg = format!(
        "skipping the Python reader check: {} does not exist; create it with \
         `python3 -m venv .venv && .venv/bin/pip install -q mcap jsonschema numpy`",
        py.display()
    );
    if std::env::var_os("TUMBLE_REQUIRE_PYTHON").is_some() {
        panic!("{msg}");
    }
    println!("{msg}");
    eprintln!("{msg}");
    None
}

/// Runs tests/python/read_mcap.py on a trajectory and its CSV; returns its JSON report.
pub fn read_with_python(py: &Path, mcap: &Path, csv: &Path, truncated: bool) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/read_mcap.py");
    let mut cmd = Command::new(py);
    cmd.arg(script).arg(mcap).arg(csv);
    if truncated {
        cmd.arg("--truncated");
    }
    let out = cmd.output().expect("python runs");
    assert!(
        out.status.success(),
        "read_mcap.py failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("read_mcap.py prints a JSON report")
}

/// The `tumble` binary under test.
pub fn tumble() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tumble"))
}
