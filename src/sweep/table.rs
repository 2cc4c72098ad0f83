//! The results of a sweep as tables: one row per point (`results.csv`, `results.json`) and
//! one row per parameter set over seeds (`results-combined.csv`).
//!
//! Columns of `results.csv` (and keys of each `results.json` record), in this order:
//! - `index`, `key`, `status` (`done`, `failed`, `stopped`, `started`, `not_started`), `dir`
//!   (the point's folder, relative to the sweep's);
//! - the point's parameters, whether swept or not: `dimension`, `alpha`, `phi` (the target
//!   packing fraction), `count`, `box` (`LeesEdwards`, `PureShear`, `Still`), `strain_rate`,
//!   `dt`, `seed`, `total_steps`, `discard_steps`;
//! - every steady-state estimate of `summary.json` as `<name>` and `<name>_error`: `S2`,
//!   `theta2`, `S2_instantaneous_mean`, `rotation`, `pressure`, `shear_stress`,
//!   `normal_stress_difference`, `stress_angle`, `energy`, `contacts_per_particle` (those
//!   the scene's observers measure);
//! - `P_pi2`, `P_pi2_error`: the contact density `P(vartheta)` at the waist `vartheta = pi/2`
//!   (the bins next to `pi/2`, and to `3 pi/2` in 2D, averaged), the error from counting
//!   statistics only (a lower bound: successive samples are correlated);
//! - `stationary` (`true`/`false`: no significant trend of S2 and pressure over the averaging
//!   window, see [`crate::stationarity`]), `trend_p` (the smallest p-value of those tests);
//! - run facts: `steps`, `strain` (reached), `samples`, `measured_phi`, `wall_seconds`,
//!   `particle_steps_per_second`, `error` (the first line of `error.txt` of a failed point).
//!
//! Empty cells (`null` in JSON) mark what a point does not have. Numbers are written in
//! shortest round-trip form, so the tables are bitwise reproducible except for the two
//! timing columns `wall_seconds` and `particle_steps_per_second`.
//!
//! `results-combined.csv` groups the done points by every parameter but `seed`: `seeds` (how
//! many were combined), the parameters, then each estimate as the mean over seeds with
//! `<name>_error` the standard error over seeds (with one seed, that run's own error),
//! `P_pi2` likewise, and `stationary` (all of them).

use super::status::{self, State};
use super::Sweep;
use crate::sweep::SweepError;
use serde_json::{json, Map, Value};
use std::fs;
use std::path::Path;

/// The estimates in the order their columns appear; others found in summaries follow, sorted.
pub const ESTIMATES: &[&str] = &[
    "S2",
    "theta2",
    "S2_instantaneous_mean",
    "rotation",
    "pressure",
    "shear_stress",
    "normal_stress_difference",
    "stress_angle",
    "energy",
    "contacts_per_particle",
];

/// Parameter columns, in order.
pub const PARAMETERS: &[&str] = &[
    "dimension",
    "alpha",
    "phi",
    "count",
    "box",
    "strain_rate",
    "dt",
    "seed",
    "total_steps",
    "discard_steps",
];

/// Columns after the estimates, in order.
pub const FACTS: &[&str] = &[
    "P_pi2",
    "P_pi2_error",
    "stationary",
    "trend_p",
    "steps",
    "strain",
    "samples",
    "measured_phi",
    "wall_seconds",
    "particle_steps_per_second",
    "error",
];

/// What collecting found worth a warning.
#[derive(Debug, Default)]
pub struct Report {
    /// Points not at steady state, failed points.
    pub warnings: Vec<String>,
}

fn point_parameters(point: &super::Point) -> Map<String, Value> {
    use crate::scene::{BoxSpec, Particles};
    let r = &point.resolved;
    let sc = &r.scene;
    let (shape, phi, count) = match &sc.particles {
        Particles::Bidisperse {
            shape, phi, count, ..
        } => (*shape, json!(phi), json!(count)),
        Particles::Explicit {
            shape, particles, ..
        } => (*shape, Value::Null, json!(particles.len())),
    };
    let kind = match sc.sim_box {
        BoxSpec::LeesEdwards { .. } => "LeesEdwards",
        BoxSpec::PureShear { .. } => "PureShear",
        BoxSpec::Still => "Still",
    };
    let mut m = Map::new();
    m.insert("dimension".into(), json!(shape.dim()));
    m.insert("alpha".into(), json!(shape.alpha()));
    m.insert("phi".into(), phi);
    m.insert("count".into(), count);
    m.insert("box".into(), json!(kind));
    m.insert("strain_rate".into(), json!(sc.sim_box.strain_rate()));
    m.insert("dt".into(), json!(r.dt()));
    m.insert("seed".into(), json!(sc.seed));
    m.insert("total_steps".into(), json!(r.steps));
    m.insert("discard_steps".into(), json!(r.discard_steps));
    m
}

/// `P(pi/2)` and its counting error from a `contact_angles.csv`.
pub fn waist_density(path: &Path) -> Option<(f64, f64)> {
    let text = fs::read_to_string(path).ok()?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next()?.split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n);
    let (lo, hi, p, c) = (
        col("theta_low")?,
        col("theta_high")?,
        col("P")?,
        col("count")?,
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .filter(|r: &Vec<f64>| r.len() == header.len())
        .collect();
    let range = rows.last()?[hi];
    let width = rows.first()?[hi] - rows.first()?[lo];
    let half = std::f64::consts::FRAC_PI_2;
    let targets: Vec<f64> = if range > std::f64::consts::PI + 0.5 * width {
        vec![half, 3.0 * half]
    } else {
        vec![half]
    };
    let near: Vec<&Vec<f64>> = rows
        .iter()
        .filter(|r| {
            let centre = 0.5 * (r[lo] + r[hi]);
            targets
                .iter()
                .any(|t| (centre - t).abs() <= 0.5 * width * (1.0 + 1e-9))
        })
        .collect();
    if near.is_empty() {
        return None;
    }
    let mean = near.iter().map(|r| r[p]).sum::<f64>() / near.len() as f64;
    let counts: f64 = near.iter().map(|r| r[c]).sum();
    let error = if counts > 0.0 {
        mean / counts.sqrt()
    } else {
        f64::NAN
    };
    Some((mean, error))
}

fn number(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

/// The row of one point, from its folder.
fn row(sweep: &Sweep, point: &super::Point) -> (Map<String, Value>, State) {
    let dir = sweep.point_dir(point);
    let st = status::state(point, &dir);
    let mut m = Map::new();
    m.insert("index".into(), json!(point.index));
    m.insert("key".into(), json!(point.key));
    m.insert("status".into(), json!(st.word()));
    m.insert("dir".into(), json!(format!("points/{}", point.key)));
    m.extend(point_parameters(point));
    let summary: Option<Value> = (st == State::Done)
        .then(|| fs::read_to_string(dir.join("summary.json")).ok())
        .flatten()
        .and_then(|t| serde_json::from_str(&t).ok());
    if let Some(s) = &summary {
        if let Some(est) = s["steady_state"]["estimates"].as_object() {
            for (name, e) in est {
                m.insert(name.clone(), e["mean"].clone());
                m.insert(format!("{name}_error"), e["error"].clone());
            }
        }
        if let Some((p, e)) = waist_density(&dir.join("contact_angles.csv")) {
            m.insert("P_pi2".into(), number(p));
            m.insert("P_pi2_error".into(), number(e));
        }
        let st = &s["steady_state"]["stationarity"];
        m.insert("stationary".into(), st["stationary"].clone());
        m.insert("trend_p".into(), st["p_min"].clone());
        m.insert("steps".into(), s["steps"].clone());
        m.insert("strain".into(), s["strain"].clone());
        m.insert("samples".into(), s["samples"].clone());
        m.insert("measured_phi".into(), s["phi"].clone());
        m.insert(
            "wall_seconds".into(),
            s["performance"]["wall_seconds"].clone(),
        );
        m.insert(
            "particle_steps_per_second".into(),
            s["performance"]["particle_steps_per_second"].clone(),
        );
    } else {
        let step = match &st {
            State::Stopped { step } | State::Started { step } => Some(*step),
            _ => status::last_step(&dir.join("timeseries.csv")),
        };
        if let Some(step) = step {
            m.insert("steps".into(), json!(step));
            m.insert("strain".into(), number(status::strain_at(point, step)));
        }
    }
    if let State::Failed(e) = &st {
        m.insert("error".into(), json!(e));
    }
    (m, st)
}

/// The columns of a set of rows: fixed ones first, then estimates, then facts.
pub fn columns(rows: &[Map<String, Value>]) -> Vec<String> {
    let mut cols: Vec<String> = ["index", "key", "status", "dir"]
        .iter()
        .chain(PARAMETERS)
        .map(|s| s.to_string())
        .collect();
    let mut extra: Vec<String> = rows
        .iter()
        .flat_map(|r| r.keys())
        .filter(|k| {
            let base = k.strip_suffix("_error").unwrap_or(k);
            !cols.contains(k)
                && !ESTIMATES.contains(&base)
                && !FACTS.contains(&k.as_str())
                && !["index", "key", "status", "dir"].contains(&base)
        })
        .cloned()
        .collect();
    extra.sort();
    extra.dedup();
    let present = |k: &str| rows.iter().any(|r| r.contains_key(k));
    for e in ESTIMATES {
        if present(e) {
            cols.push(e.to_string());
            cols.push(format!("{e}_error"));
        }
    }
    cols.extend(extra);
    cols.extend(FACTS.iter().map(|s| s.to_string()));
    cols
}

/// A cell as CSV text: numbers in shortest round-trip form, text quoted when it must be.
fn cell(v: Option<&Value>) -> String {
    match v {
        None | Some(Value::Null) => String::new(),
        Some(Value::Number(n)) => match n.as_f64() {
            Some(x) if n.is_f64() => format!("{x:?}"),
            _ => n.to_string(),
        },
        Some(Value::Bool(b)) => b.to_string(),
        Some(Value::String(s)) => {
            if s.contains([',', '"', '\n']) {
                format!("\"{}\"", s.replace('"', "\"\"").replace('\n', " "))
            } else {
                s.clone()
            }
        }
        Some(other) => other.to_string(),
    }
}

/// Rows as CSV text.
pub fn to_csv(rows: &[Map<String, Value>], cols: &[String]) -> String {
    let mut out = cols.join(",");
    out.push('\n');
    for r in rows {
        let cells: Vec<String> = cols.iter().map(|c| cell(r.get(c))).collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

fn write(path: &Path, text: &str) -> Result<(), SweepError> {
    Ok(crate::run::write_atomically(path, text.as_bytes())?)
}

/// Writes `sweep.json`, the sweep's axes and points.
pub fn write_sweep_json(sweep: &Sweep) -> Result<(), SweepError> {
    fs::create_dir_all(&sweep.dir).map_err(|e| SweepError::io("create", &sweep.dir, e))?;
    let text = serde_json::to_string_pretty(&sweep.to_json()).expect("json");
    write(&sweep.dir.join("sweep.json"), &format!("{text}\n"))
}

/// Mean and standard error over seeds of a column among rows (one value: its own error).
fn combine(rows: &[&Map<String, Value>], name: &str) -> (Value, Value) {
    let vals: Vec<f64> = rows.iter().filter_map(|r| r.get(name)?.as_f64()).collect();
    if vals.len() != rows.len() || vals.is_empty() {
        return (Value::Null, Value::Null);
    }
    let n = vals.len() as f64;
    let mean = vals.iter().sum::<f64>() / n;
    if vals.len() == 1 {
        let own = rows[0].get(&format!("{name}_error")).cloned();
        return (number(mean), own.unwrap_or(Value::Null));
    }
    let var = vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (number(mean), number((var / n).sqrt()))
}

/// Rows of `results-combined.csv`: done points grouped by every parameter but the seed.
pub fn combined(rows: &[Map<String, Value>], cols: &[String]) -> Vec<Map<String, Value>> {
    let params: Vec<&str> = PARAMETERS
        .iter()
        .copied()
        .filter(|p| *p != "seed")
        .collect();
    let done: Vec<&Map<String, Value>> = rows
        .iter()
        .filter(|r| r.get("status").and_then(Value::as_str) == Some("done"))
        .collect();
    type Group<'a> = (Vec<String>, Vec<&'a Map<String, Value>>);
    let mut groups: Vec<Group> = Vec::new();
    for r in done {
        let id: Vec<String> = params.iter().map(|p| cell(r.get(*p))).collect();
        match groups.iter_mut().find(|(g, _)| *g == id) {
            Some((_, members)) => members.push(r),
            None => groups.push((id, vec![r])),
        }
    }
    let estimates: Vec<&String> = cols
        .iter()
        .filter(|c| {
            !c.ends_with("_error")
                && cols.contains(&format!("{c}_error"))
                && !PARAMETERS.contains(&c.as_str())
        })
        .collect();
    groups
        .into_iter()
        .map(|(_, members)| {
            let mut m = Map::new();
            m.insert("seeds".into(), json!(members.len()));
            for p in &params {
                m.insert(
                    p.to_string(),
                    members[0].get(*p).cloned().unwrap_or(Value::Null),
                );
            }
            for e in &estimates {
                let (mean, err) = combine(&members, e);
                m.insert(e.to_string(), mean);
                m.insert(format!("{e}_error"), err);
            }
            let stationary = members
                .iter()
                .map(|r| r.get("stationary").and_then(Value::as_bool))
                .collect::<Option<Vec<bool>>>()
                .map(|v| json!(v.iter().all(|s| *s)))
                .unwrap_or(Value::Null);
            m.insert("stationary".into(), stationary);
            m
        })
        .collect()
}

/// The columns of `results-combined.csv`.
pub fn combined_columns(cols: &[String]) -> Vec<String> {
    let mut out = vec!["seeds".to_string()];
    out.extend(
        PARAMETERS
            .iter()
            .filter(|p| **p != "seed")
            .map(|s| s.to_string()),
    );
    for c in cols {
        if !c.ends_with("_error") && cols.contains(&format!("{c}_error")) {
            out.push(c.clone());
            out.push(format!("{c}_error"));
        }
    }
    out.push("stationary".into());
    out
}

/// Gathers every point's results from its folder and writes `results.csv`, `results.json`,
/// `results-combined.csv` and `sweep.json`.
pub fn collect(sweep: &Sweep) -> Result<Report, SweepError> {
    write_sweep_json(sweep)?;
    let mut report = Report::default();
    let mut rows = Vec::with_capacity(sweep.points.len());
    let mut hollow = Vec::new();
    for p in &sweep.points {
        let (r, _) = row(sweep, p);
        if r.get("stationary").and_then(Value::as_bool) == Some(false) {
            hollow.push(format!("{} {}", p.index, p.key));
        }
        rows.push(r);
    }
    if !hollow.is_empty() {
        report.warnings.push(format!(
            "{} points show a trend over their averaging window (not at steady state; drawn hollow): {}",
            hollow.len(),
            hollow.join(", ")
        ));
    }
    let cols = columns(&rows);
    write(&sweep.dir.join("results.csv"), &to_csv(&rows, &cols))?;
    let records: Vec<Value> = rows
        .iter()
        .map(|r| {
            Value::Object(
                cols.iter()
                    .map(|c| (c.clone(), r.get(c).cloned().unwrap_or(Value::Null)))
                    .collect(),
            )
        })
        .collect();
    let text = serde_json::to_string_pretty(&Value::Array(records)).expect("json");
    write(&sweep.dir.join("results.json"), &format!("{text}\n"))?;
    let ccols = combined_columns(&cols);
    write(
        &sweep.dir.join("results-combined.csv"),
        &to_csv(&combined(&rows, &cols), &ccols),
    )?;
    Ok(report)
}
