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

use crate::figure::{self, Datum, Plot, Rule, Series, Style};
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

/// A CSV table with text cells.
pub struct Table {
    /// Column names.
    pub names: Vec<String>,
    /// Rows of cells.
    pub rows: Vec<Vec<String>>,
}

/// Splits one CSV line, honouring double quotes.
fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

impl Table {
    /// Reads a CSV file.
    pub fn read(path: &Path) -> Result<Table, String> {
        let text =
            fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let mut lines = text.lines();
        let names = split_csv(lines.next().unwrap_or(""));
        let rows = lines
            .filter(|l| !l.is_empty())
            .map(split_csv)
            .filter(|r| r.len() == names.len())
            .collect();
        Ok(Table { names, rows })
    }
    fn col(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }
    /// A cell as a number (NaN if empty or absent).
    pub fn num(&self, row: usize, name: &str) -> f64 {
        self.col(name)
            .and_then(|k| self.rows[row][k].parse().ok())
            .unwrap_or(f64::NAN)
    }
    /// A cell as text (empty if absent).
    pub fn text(&self, row: usize, name: &str) -> &str {
        self.col(name).map_or("", |k| self.rows[row][k].as_str())
    }
}

/// Parameters that may vary between curves, and how they are labelled.
const PARAMS: [(&str, &str); 6] = [
    ("alpha", "α"),
    ("strain_rate", "γ̇"),
    ("phi", "φ"),
    ("count", "N"),
    ("dt", "Δt"),
    ("box", ""),
];

fn varying(t: &Table, rows: &[usize]) -> Vec<&'static str> {
    PARAMS
        .iter()
        .map(|(p, _)| *p)
        .filter(|p| {
            let mut vals: Vec<&str> = rows.iter().map(|r| t.text(*r, p)).collect();
            vals.sort();
            vals.dedup();
            vals.len() > 1
        })
        .collect()
}

fn short(v: &str) -> String {
    v.parse::<f64>()
        .map(crate::sweep::spec::short_number)
        .unwrap_or_else(|_| v.to_string())
}

/// The legend text of a curve: its values of the parameters that vary between curves.
fn curve_label(t: &Table, row: usize, params: &[&str]) -> String {
    params
        .iter()
        .map(|p| {
            let sym = PARAMS.iter().find(|(n, _)| n == p).map_or("", |(_, s)| *s);
            if sym.is_empty() {
                t.text(row, p).to_string()
            } else {
                format!("{sym} = {}", short(t.text(row, p)))
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Rows grouped into curves by their values of `params`, each sorted by `x`.
fn curves(t: &Table, rows: &[usize], params: &[&str], x: &str) -> Vec<Vec<usize>> {
    let mut groups: Vec<(Vec<String>, Vec<usize>)> = Vec::new();
    for &r in rows {
        let id: Vec<String> = params.iter().map(|p| t.text(r, p).to_string()).collect();
        match groups.iter_mut().find(|(g, _)| *g == id) {
            Some((_, m)) => m.push(r),
            None => groups.push((id, vec![r])),
        }
    }
    // Curves ordered by their parameter values (numerically where they are numbers).
    groups.sort_by(|a, b| {
        a.0.iter()
            .zip(&b.0)
            .map(|(x, y)| match (x.parse::<f64>(), y.parse::<f64>()) {
                (Ok(p), Ok(q)) => p.total_cmp(&q),
                _ => x.cmp(y),
            })
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    groups
        .into_iter()
        .map(|(_, mut m)| {
            m.sort_by(|a, b| t.num(*a, x).total_cmp(&t.num(*b, x)));
            m
        })
        .collect()
}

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

fn save(
    out: &Path,
    name: &str,
    grid: (usize, usize),
    plots: &[Plot],
) -> Result<Vec<PathBuf>, String> {
    let stem = out.join(name);
    let mut files = figure::save(&stem, grid, (760, 500), plots)?;
    let csv = stem.with_extension("csv");
    fs::write(&csv, data_csv(plots)).map_err(|e| format!("cannot write {}: {e}", csv.display()))?;
    files.push(csv);
    Ok(files)
}

/// Axis label of a parameter.
fn axis_label(p: &str) -> &'static str {
    match p {
        "phi" => "packing fraction φ",
        "alpha" => "asphericity α",
        "strain_rate" => "strain rate γ̇ (1/t₀)",
        "count" => "particles N",
        "dt" => "time step Δt (t₀)",
        _ => "",
    }
}

/// One panel of an estimate against `x`, a curve per group.
fn estimate_plot(
    t: &Table,
    groups: &[Vec<usize>],
    label_params: &[&str],
    x: &str,
    est: &str,
    title: &str,
    log: bool,
) -> Plot {
    let mut plot = Plot {
        title: title.into(),
        x_label: axis_label(x).into(),
        y_label: crate::plot::label(est).into(),
        x_log: x == "strain_rate",
        y_log: log,
        ..Default::default()
    };
    if est == "P_pi2" {
        plot.y_label = "P(π/2)".into();
        plot.hlines.push(Rule::gray(1.0, "sphere (uniform)"));
    }
    for (k, g) in groups.iter().enumerate() {
        let data: Vec<Datum> = g
            .iter()
            .map(|&r| Datum {
                x: t.num(r, x),
                y: t.num(r, est),
                error: t.num(r, &format!("{est}_error")),
                hollow: t.text(r, "stationary") == "false",
            })
            .filter(|d| d.y.is_finite())
            .collect();
        if data.is_empty() {
            continue;
        }
        plot.series.push(Series {
            label: curve_label(t, g[0], label_params),
            data,
            style: Style::Markers,
            color: k,
        });
    }
    if x == "phi" {
        let dim = t.num(groups[0][0], "dimension") as usize;
        plot.vlines.push(Rule::gray(
            phi_jamming(dim),
            format!("φ_J of spheres ({})", phi_jamming(dim)),
        ));
    }
    plot
}

/// The peak of an S2(phi) curve: (phi_max, S2max, its error, refined by a parabola).
fn peak(t: &Table, curve: &[usize]) -> Option<(f64, f64, f64, bool)> {
    let pts: Vec<(f64, f64, f64)> = curve
        .iter()
        .map(|&r| (t.num(r, "phi"), t.num(r, "S2"), t.num(r, "S2_error")))
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    crate::fit::peak(&pts)
}

/// Points of a fit curve over `[lo, hi]`, spaced in log.
fn curve_points(lo: f64, hi: f64, f: impl Fn(f64) -> f64) -> Vec<Datum> {
    (0..=60)
        .map(|k| {
            let x = lo * (hi / lo).powf(k as f64 / 60.0);
            Datum::at(x, f(x))
        })
        .collect()
}

/// The S2max and phi_J - phi_max figures and their fits.
fn alpha_figures(
    t: &Table,
    out: &Path,
    rows: &[usize],
    files: &mut Vec<PathBuf>,
) -> Result<Value, String> {
    let others: Vec<&str> = varying(t, rows)
        .into_iter()
        .filter(|p| !["alpha", "phi", "strain_rate"].contains(p))
        .collect();
    let mut fits = Vec::new();
    let mut s2_plot = Plot {
        title: "Peak nematic order against asphericity".into(),
        x_label: "asphericity α".into(),
        y_label: "S₂,max".into(),
        x_log: true,
        ..Default::default()
    };
    let mut gap_plot = Plot {
        title: "Distance of the peak from jamming".into(),
        x_label: "asphericity α".into(),
        y_label: "φ_J − φ_max".into(),
        x_log: true,
        y_log: true,
        ..Default::default()
    };
    let families = curves(t, rows, &others, "alpha");
    for (k, family) in families.iter().enumerate() {
        let label = curve_label(t, family[0], &others);
        let dim = t.num(family[0], "dimension") as usize;
        let phij = phi_jamming(dim);
        // For each alpha, the S2(phi) curve at its smallest strain rate.
        let mut by_alpha: Vec<(f64, f64, f64, f64, f64)> = Vec::new();
        for c in curves(t, family, &["alpha", "strain_rate"], "phi") {
            let alpha = t.num(c[0], "alpha");
            let rate = t.num(c[0], "strain_rate");
            if by_alpha.iter().any(|p| p.0 == alpha && p.1 <= rate) {
                continue;
            }
            by_alpha.retain(|p| p.0 != alpha);
            if let Some((phi_max, s2max, err, _)) = peak(t, &c) {
                by_alpha.push((alpha, rate, phi_max, s2max, err));
            }
        }
        by_alpha.sort_by(|a, b| a.0.total_cmp(&b.0));
        if by_alpha.len() < 2 {
            continue;
        }
        let color = k;
        s2_plot.series.push(Series {
            label: if label.is_empty() {
                "S₂,max".into()
            } else {
                label.clone()
            },
            data: by_alpha
                .iter()
                .map(|p| Datum {
                    x: p.0,
                    y: p.3,
                    error: p.4,
                    hollow: false,
                })
                .collect(),
            style: Style::Markers,
            color,
        });
        gap_plot.series.push(Series {
            label: if label.is_empty() {
                "φ_J − φ_max".into()
            } else {
                label.clone()
            },
            data: by_alpha
                .iter()
                .map(|p| Datum::at(p.0, phij - p.2))
                .collect(),
            style: Style::Markers,
            color,
        });
        let smallest: Vec<(f64, f64, f64)> =
            by_alpha.iter().take(5).map(|p| (p.0, p.3, p.4)).collect();
        let (lo, hi) = (by_alpha[0].0, by_alpha[by_alpha.len() - 1].0);
        let mut fit = json!({
            "curve": label,
            "phi_J": phij,
            "peaks": by_alpha.iter().map(|p| json!({"alpha": p.0, "strain_rate": p.1, "phi_max": p.2, "S2max": p.3, "S2max_error": p.4})).collect::<Vec<_>>(),
        });
        if smallest.len() >= 4 {
            if let Some((s0, c, beta, rss)) = crate::fit::power_offset(&smallest) {
                fit["S2max_fit"] = json!({"form": "S0 + c alpha^beta", "S0": s0, "c": c, "beta": beta, "weighted_rss": rss, "points": smallest.len()});
                s2_plot.series.push(Series {
                    label: format!("S₀ + c α^β: S₀ = {s0:.3}, c = {c:.3}, β = {beta:.3}"),
                    data: curve_points(lo, hi, |a| s0 + c * a.powf(beta)),
                    style: Style::Dashed,
                    color,
                });
            }
        } else {
            fit["S2max_fit"] = json!({"form": "S0 + c alpha^beta", "skipped": format!("{} values of alpha; the fit needs at least 4", smallest.len())});
        }
        let gaps: Vec<(f64, f64)> = by_alpha.iter().take(5).map(|p| (p.0, phij - p.2)).collect();
        if gaps.iter().filter(|g| g.1 > 0.0).count() >= 3 {
            if let Some((a, delta)) = crate::fit::power_law(&gaps) {
                fit["gap_fit"] =
                    json!({"form": "A alpha^Delta", "A": a, "Delta": delta, "points": gaps.len()});
                gap_plot.series.push(Series {
                    label: format!("A α^Δ: Δ = {delta:.3}"),
                    data: curve_points(lo, hi, |x| a * x.powf(delta)),
                    style: Style::Dashed,
                    color,
                });
            }
        }
        fits.push(fit);
    }
    if s2_plot.series.is_empty() {
        return Ok(Value::Null);
    }
    files.extend(save(out, "S2max_vs_alpha", (1, 1), &[s2_plot])?);
    files.extend(save(
        out,
        "phiJ_minus_phimax_vs_alpha",
        (1, 1),
        &[gap_plot],
    )?);
    Ok(Value::Array(fits))
}

/// One done point per value of `by` for the observer tables: smallest strain rate, phi
/// nearest the jamming point, first seed.
fn representatives(t: &Table, by: Option<&str>) -> Vec<usize> {
    let done: Vec<usize> = (0..t.rows.len())
        .filter(|&r| t.text(r, "status") == "done")
        .collect();
    let mut picked: Vec<usize> = Vec::new();
    for r in done {
        let same = |q: usize| by.is_none_or(|b| t.text(q, b) == t.text(r, b));
        let score = |q: usize| {
            let phij = phi_jamming(t.num(q, "dimension") as usize);
            let d = (t.num(q, "phi") - phij).abs();
            (
                t.num(q, "strain_rate"),
                if d.is_finite() { d } else { 0.0 },
                t.num(q, "seed"),
            )
        };
        match picked.iter().position(|&q| same(q)) {
            Some(k) => {
                let (a, b) = (score(r), score(picked[k]));
                let better = a.0 < b.0 || (a.0 == b.0 && (a.1 < b.1 || (a.1 == b.1 && a.2 < b.2)));
                if better {
                    picked[k] = r;
                }
            }
            None => picked.push(r),
        }
    }
    if let Some(b) = by {
        picked.sort_by(|x, y| t.num(*x, b).total_cmp(&t.num(*y, b)));
    }
    picked
}

/// The observer tables of the representative points, one curve each.
fn table_figures(
    t: &Table,
    dir: &Path,
    out: &Path,
    files: &mut Vec<PathBuf>,
) -> Result<(), String> {
    let all: Vec<usize> = (0..t.rows.len()).collect();
    let vary = varying(t, &all);
    let by = ["alpha", "strain_rate", "count", "dt", "box"]
        .into_iter()
        .find(|p| vary.contains(p));
    let reps = representatives(t, by);
    // (table, x column, y column, x label, y label, log-log)
    let specs = [
        (
            "contact_angles",
            "theta",
            "P",
            "contact angle ϑ from the axis (rad)",
            "P(ϑ)",
            false,
        ),
        ("density_correlation", "y", "C", "y (D_s)", "C(y)", false),
        (
            "spectrum",
            "omega_over_strain_rate",
            "power_S2",
            "ω/γ̇",
            "F[S₂] (power of S₂(γ))",
            true,
        ),
    ];
    for (name, xcol, ycol, xl, yl, log) in specs {
        let mut plot = Plot {
            title: match name {
                "contact_angles" => "Contact locations P(ϑ)".into(),
                "density_correlation" => "Transverse density correlation C(y)".into(),
                _ => "Spectrum of S₂(γ)".into(),
            },
            x_label: xl.into(),
            y_label: yl.into(),
            x_log: log,
            y_log: log,
            ..Default::default()
        };
        for (k, &r) in reps.iter().enumerate() {
            let path = dir.join(t.text(r, "dir")).join(format!("{name}.csv"));
            let Some(c) = crate::plot::Columns::read(&path)? else {
                continue;
            };
            let (Some(x), Some(y)) = (c.column(xcol), c.column(ycol)) else {
                continue;
            };
            let mut label = by.map(|b| curve_label(t, r, &[b])).unwrap_or_default();
            label.push_str(&format!(" (φ = {})", short(t.text(r, "phi"))));
            plot.series.push(Series {
                label: label.trim().to_string(),
                data: x.iter().zip(&y).map(|(a, b)| Datum::at(*a, *b)).collect(),
                style: Style::Line,
                color: k,
            });
        }
        if plot.series.is_empty() {
            continue;
        }
        if name == "contact_angles" {
            plot.hlines.push(Rule::gray(1.0, "uniform (a sphere)"));
        }
        files.extend(save(out, name, (1, 1), &[plot])?);
    }
    Ok(())
}

/// Draws every figure the sweep's tables allow; returns the files written.
pub fn figures(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let results = Table::read(&dir.join("results.csv"))?;
    let combined = Table::read(&dir.join("results-combined.csv"))?;
    let out = dir.join("figures");
    fs::create_dir_all(&out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let mut files = Vec::new();
    let rows: Vec<usize> = (0..combined.rows.len()).collect();
    if rows.is_empty() {
        return Ok(files);
    }
    let vary = varying(&combined, &rows);
    let x = ["phi", "alpha", "strain_rate", "count", "dt"]
        .into_iter()
        .find(|p| vary.contains(p));
    if let Some(x) = x {
        let others: Vec<&str> = vary.iter().copied().filter(|p| *p != x).collect();
        let groups = curves(&combined, &rows, &others, x);
        let estimates: [(&str, &str, bool); 5] = [
            ("S2", "Nematic order S₂", false),
            ("rotation", "Rotation rate −⟨ω_z⟩/γ̇", false),
            ("theta2", "Director angle θ₂", false),
            ("P_pi2", "Contact density at the waist P(π/2)", false),
            ("pressure", "Pressure", true),
        ];
        for (est, title, log) in estimates {
            if combined.col(est).is_none() {
                continue;
            }
            let mut plots = vec![estimate_plot(
                &combined, &groups, &others, x, est, title, log,
            )];
            if est == "pressure" && combined.col("shear_stress").is_some() {
                plots.push(estimate_plot(
                    &combined,
                    &groups,
                    &others,
                    x,
                    "shear_stress",
                    "Shear stress",
                    true,
                ));
            }
            if plots[0].series.is_empty() {
                continue;
            }
            let name = if est == "pressure" {
                format!("stress_vs_{x}")
            } else {
                format!("{est}_vs_{x}")
            };
            files.extend(save(&out, &name, (1, plots.len()), &plots)?);
        }
    }
    let mut fits = Value::Null;
    if vary.contains(&"alpha") && vary.contains(&"phi") {
        fits = alpha_figures(&combined, &out, &rows, &mut files)?;
    }
    let fits_path = out.join("fits.json");
    let text = serde_json::to_string_pretty(&json!({ "alpha": fits })).expect("json");
    fs::write(&fits_path, format!("{text}\n"))
        .map_err(|e| format!("cannot write {}: {e}", fits_path.display()))?;
    files.push(fits_path);
    table_figures(&results, dir, &out, &mut files)?;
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
