//! `tumble inspect`: what a trajectory file, or a run folder's trajectory segments, hold.

use super::{EXIT_BAD_SCENE, EXIT_OUTPUT};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use tumble::record::gaps::{gaps, Gaps};
use tumble::record::inspect::{InspectError, Inspection};

/// Reports on `file` (a trajectory or a run's folder), as text or JSON, and with `recover`
/// writes what could be read to a new file; returns the exit status.
pub fn inspect(file: &Path, json: bool, recover: Option<&Path>) -> ExitCode {
    if file.is_dir() && recover.is_none() {
        return inspect_folder(file, json);
    }
    let report = match tumble::record::inspect::inspect(file) {
        Ok(r) => r,
        Err(e) => return inspect_failure(e),
    };
    if json {
        outln!("{}", serde_json::to_string_pretty(&report).expect("json"));
    } else {
        out!("{report}");
        if let Some(g) = gaps(&[&report]) {
            out!("{g}");
        }
    }
    if let Some(out) = recover {
        match tumble::record::inspect::recover(file, out) {
            Ok(_) => eprintln!("recovered records written to {}", out.display()),
            Err(e) => return inspect_failure(e),
        }
    }
    ExitCode::SUCCESS
}

/// Reports why a trajectory could not be inspected: a file that is not MCAP is bad input
/// (status 2), one that cannot be read or written an output problem (status 4).
fn inspect_failure(e: InspectError) -> ExitCode {
    eprintln!("error: {e}");
    match e {
        InspectError::NotMcap(_) => ExitCode::from(EXIT_BAD_SCENE),
        InspectError::Io(_) => ExitCode::from(EXIT_OUTPUT),
    }
}

/// The segments of one run's trajectory, each with its report, and what is known of them
/// together.
struct Segments {
    /// Each segment's file and report, in the order they were written.
    reports: Vec<(PathBuf, Inspection)>,
    /// The frames and samples missing between and inside the segments.
    gaps: Option<Gaps>,
    /// The segments that had to be closed after their writer was killed.
    recovered: Vec<String>,
    /// How the run ended, as the last segment recorded it.
    status: String,
}

/// `tumble inspect` on a run's folder: every trajectory segment in order (a resumed run
/// writes `trajectory.mcap`, then `trajectory-001.mcap`, ...), and their sum.
fn inspect_folder(dir: &Path, json: bool) -> ExitCode {
    let segments = tumble::record::segments(dir);
    if segments.is_empty() {
        eprintln!(
            "error: {} holds no trajectory (trajectory.mcap)",
            dir.display()
        );
        return ExitCode::from(EXIT_OUTPUT);
    }
    let mut reports = Vec::new();
    for (_, path) in &segments {
        match tumble::record::inspect::inspect(path) {
            Ok(r) => reports.push((path.clone(), r)),
            Err(e) => return inspect_failure(e),
        }
    }
    let refs: Vec<&Inspection> = reports.iter().map(|(_, r)| r).collect();
    let gaps = gaps(&refs);
    let recovered = reports
        .iter()
        .filter(|(_, r)| r.recovered)
        .map(|(p, _)| p.display().to_string())
        .collect();
    let last = reports.last().and_then(|(_, r)| r.outcome.as_ref());
    let status = last
        .and_then(|o| o.get("status"))
        .map(String::as_str)
        .unwrap_or("no outcome recorded")
        .to_string();
    let all = Segments {
        reports,
        gaps,
        recovered,
        status,
    };
    if json {
        print_json(&all);
    } else {
        print_text(&all);
    }
    ExitCode::SUCCESS
}

/// The folder's report as one JSON document.
fn print_json(all: &Segments) {
    let list: Vec<serde_json::Value> = all
        .reports
        .iter()
        .map(|(p, r)| serde_json::json!({ "file": p.display().to_string(), "report": r }))
        .collect();
    let json = serde_json::json!({
        "segments": list,
        "gaps": all.gaps,
        "recovered": all.recovered,
        "status": all.status,
    });
    outln!("{}", serde_json::to_string_pretty(&json).expect("json"));
}

/// The folder's report as text: each segment's, then the sum over all of them.
fn print_text(all: &Segments) {
    let names: Vec<String> = all
        .reports
        .iter()
        .filter_map(|(p, _)| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    outln!(
        "segments: {} ({}), one trajectory in this order",
        all.reports.len(),
        names.join(", ")
    );
    for (path, r) in &all.reports {
        outln!("== {}", path.display());
        out!("{r}");
    }
    let steps = all
        .reports
        .iter()
        .filter_map(|(_, r)| r.steps)
        .fold(None, |acc: Option<(u64, u64)>, (a, b)| {
            Some(acc.map_or((a, b), |(x, y)| (x.min(a), y.max(b))))
        });
    let frames: u64 = all
        .reports
        .iter()
        .map(|(_, r)| r.messages(tumble::record::STATE_TOPIC))
        .sum();
    outln!("== all segments");
    if let Some((a, b)) = steps {
        outln!("steps: {a} to {b}, {frames} frames (a frame written again by a later segment counts twice)");
    }
    if let Some(g) = &all.gaps {
        out!("{g}");
    }
    if !all.recovered.is_empty() {
        outln!(
            "recovered: {} (closed after their writer was killed; each keeps what it had flushed)",
            all.recovered.join(", ")
        );
    }
    outln!("run: {}", all.status);
}
