//! Figures of a sweep, drawn from its tables (`results.csv`, `results-combined.csv`) and its
//! points' observer tables, as SVG and PNG in `<sweep>/figures/`, each with a CSV of the
//! plotted numbers beside it (`<name>.csv`: panel, series, x, y, error, stationary).
//!
//! Whichever the sweep's axes allow:
//! - `<estimate>_vs_<x>`: S2, rotation, theta2, pressure and shear stress (log), P(pi/2)
//!   against phi (or, if phi is not swept, against the first swept of alpha, strain_rate,
//!   count, dt), one curve per combination of the other swept parameters (seeds combined),
//!   error bars, the jamming point of spheres as a dashed line, points not at steady state
//!   hollow;
//! - `S2max_vs_alpha` with the fit `S0 + c alpha^beta` over the five smallest alpha, and
//!   `phiJ_minus_phimax_vs_alpha` (log-log) with a power-law fit: the peak of each S2(phi)
//!   curve (a parabola through the highest point and its neighbours), for each alpha the
//!   curve at its smallest strain rate; the fits are in `fits.json`;
//! - `contact_angles`, `density_correlation`, `spectrum`: the observer tables of one point per
//!   alpha (its smallest strain rate, the phi nearest the jamming point, the first seed).

use crate::figure::{self, Plot, PlotError};
use serde_json::{json, Value};
use std::fs;
use std::path::{Path, PathBuf};

/// Jamming packing fraction of the spheres (alpha = 0) in 2D and 3D (the paper's values).
pub fn phi_jamming(dimension: usize) -> f64 {
    if dimension == 3 {
        0.649
    } else {
        0.8433
    }
}

/// Whether `dir` holds a sweep's results.
pub fn is_sweep(dir: &Path) -> bool {
    dir.join("results.csv").is_file()
}

mod alpha;
mod estimates;
mod observers;
mod table;

use table::varying;
pub use table::Table;

/// A sidecar CSV of what a figure plots.
fn data_csv(plots: &[Plot]) -> String {
    let mut out = String::from("panel,series,x,y,error,stationary\n");
    for p in plots {
        for s in &p.series {
            for d in &s.data {
                let err = if d.error.is_finite() {
                    format!("{:?}", d.error)
                } else {
                    String::new()
                };
                out.push_str(&format!(
                    "\"{}\",\"{}\",{:?},{:?},{err},{}\n",
                    p.title.replace('"', "'"),
                    s.label.replace('"', "'"),
                    d.x,
                    d.y,
                    !d.hollow
                ));
            }
        }
    }
    out
}

/// Writes a figure's SVG, PNG and the CSV of its numbers as `<out>/<name>.*`.
fn save(
    out: &Path,
    name: &str,
    grid: (usize, usize),
    plots: &[Plot],
) -> Result<Vec<PathBuf>, PlotError> {
    let stem = out.join(name);
    let mut files = figure::save(&stem, grid, (760, 500), plots)?;
    let csv = stem.with_extension("csv");
    fs::write(&csv, data_csv(plots)).map_err(|e| PlotError::io("write", &csv, e))?;
    files.push(csv);
    Ok(files)
}

/// Draws every figure the sweep's tables allow; returns the files written.
pub fn figures(dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let results = Table::read(&dir.join("results.csv"))?;
    let combined = Table::read(&dir.join("results-combined.csv"))?;
    let out = dir.join("figures");
    fs::create_dir_all(&out).map_err(|e| PlotError::io("create", &out, e))?;
    let mut files = Vec::new();
    let rows: Vec<usize> = (0..combined.rows.len()).collect();
    if rows.is_empty() {
        return Ok(files);
    }
    let vary = varying(&combined, &rows);
    estimates::estimate_figures(&combined, &rows, &vary, &out, &mut files)?;
    let mut fits = Value::Null;
    if vary.contains(&"alpha") && vary.contains(&"phi") {
        fits = alpha::alpha_figures(&combined, &out, &rows, &mut files)?;
    }
    let fits_path = out.join("fits.json");
    let text = serde_json::to_string_pretty(&json!({ "alpha": fits })).expect("json");
    fs::write(&fits_path, format!("{text}\n"))
        .map_err(|e| PlotError::io("write", &fits_path, e))?;
    files.push(fits_path);
    observers::table_figures(&results, dir, &out, &mut files)?;
    Ok(files)
}

/// The fits of `fits.json` as lines of text (for the terminal).
pub fn fit_lines(dir: &Path) -> Vec<String> {
    let Ok(text) = fs::read_to_string(dir.join("figures").join("fits.json")) else {
        return Vec::new();
    };
    let v: Value = serde_json::from_str(&text).unwrap_or(Value::Null);
    let mut out = Vec::new();
    for f in v["alpha"].as_array().into_iter().flatten() {
        let name = match f["curve"].as_str().unwrap_or("") {
            "" => String::new(),
            n => format!(" ({n})"),
        };
        let fit = &f["S2max_fit"];
        if let (Some(s0), Some(c), Some(b)) =
            (fit["S0"].as_f64(), fit["c"].as_f64(), fit["beta"].as_f64())
        {
            out.push(format!(
                "S2max = S0 + c alpha^beta{name}: S0 = {s0:.4}, c = {c:.4}, beta = {b:.4}"
            ));
        }
        let g = &f["gap_fit"];
        if let (Some(a), Some(d)) = (g["A"].as_f64(), g["Delta"].as_f64()) {
            out.push(format!(
                "phi_J - phi_max = A alpha^Delta{name}: A = {a:.4}, Delta = {d:.4}"
            ));
        }
    }
    out
}
