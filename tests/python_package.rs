//! The Python package: `pip install ./python` into the project's `.venv` (maturin from PyPI
//! builds it), then its pytest suite (python/tests), which compares it with this build's
//! `tumble` binary bit for bit.
//!
//! The wheel is compiled (profile `wheel`: release without debug info) into `target/python`,
//! so a second run only rebuilds what changed. Without a usable Python or network the test
//! says why and skips, unless TUMBLE_REQUIRE_PYTHON is set (as CI sets it); a failing pytest,
//! or under TUMBLE_REQUIRE_PYTHON a skipped test, always fails it.

mod common;

use std::path::Path;
use std::process::{Command, Output};

/// What the suite needs beside the package (the package itself needs only numpy).
const TEST_DEPS: [&str; 3] = ["pytest", "pandas", "freud-analysis"];

fn text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Skips (or fails, with TUMBLE_REQUIRE_PYTHON) when the environment cannot be set up.
fn unavailable(why: String) {
    if std::env::var_os("TUMBLE_REQUIRE_PYTHON").is_some() {
        panic!("{why}");
    }
    println!("skipping the Python package: {why}");
    eprintln!("skipping the Python package: {why}");
}

#[test]
fn the_python_package_installs_and_passes_its_tests() {
    let Some(py) = common::python() else { return };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let has_deps = Command::new(&py)
        .args(["-c", "import pytest, pandas, freud"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_deps {
        let out = Command::new(&py)
            .args(["-m", "pip", "install", "-q"])
            .args(TEST_DEPS)
            .output()
            .expect("pip runs");
        if !out.status.success() {
            return unavailable(format!(
                "cannot install {}: {}",
                TEST_DEPS.join(", "),
                text(&out)
            ));
        }
    }
    // The README's command, with the wheel's Rust build kept in target/python.
    let started = std::time::Instant::now();
    let install = Command::new(&py)
        .args([
            "-m",
            "pip",
            "install",
            "-q",
            "--force-reinstall",
            "--no-deps",
        ])
        .arg(root.join("python"))
        .env("CARGO_TARGET_DIR", root.join("target/python"))
        .output()
        .expect("pip runs");
    if !install.status.success() {
        let log = text(&install);
        // A build that fails is a failure; only a missing network or toolchain is a skip.
        if log.contains("error[E") || log.contains("error: could not compile") {
            panic!("the Python package does not build:\n{log}");
        }
        return unavailable(format!("`pip install ./python` failed:\n{log}"));
    }
    println!(
        "pip install ./python: {:.0} s",
        started.elapsed().as_secs_f64()
    );
    let started = std::time::Instant::now();
    // `-rs` lists skipped tests with their reasons: in CI none may skip.
    let tests = Command::new(&py)
        .args(["-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider"])
        .arg(root.join("python/tests"))
        .env("TUMBLE_BIN", env!("CARGO_BIN_EXE_tumble"))
        .current_dir(root)
        .output()
        .expect("pytest runs");
    let report = text(&tests);
    println!("{report}");
    println!("pytest: {:.0} s", started.elapsed().as_secs_f64());
    assert!(tests.status.success(), "pytest failed:\n{report}");
    if std::env::var_os("TUMBLE_REQUIRE_PYTHON").is_some() {
        assert!(
            !report.contains("SKIPPED"),
            "TUMBLE_REQUIRE_PYTHON is set and tests were skipped:\n{report}"
        );
    }
}
