//! Figures of a run's results, as SVG and PNG files in `<output>/figures/`: the time series
//! against strain, and the observers' tables (contact locations, density correlation,
//! spectra).
//!
//! They read only the files a run leaves (`timeseries.csv`, `summary.json` and the tables),
//! so they can be redrawn at any time with `tumble plot OUTDIR`, also for a run still going
//! or stopped. The time series' y ranges are set by the steady part (from the discarded
//! transient on), so the start transient, clipped at the panel's edge, does not flatten it;
//! a dashed line marks where averaging starts and dotted lines the steady-state estimates.

use crate::figure::{self, Datum, Plot, PlotError, Rule, Series, Style};
use std::fs;
use std::path::{Path, PathBuf};

/// A CSV file of numbers: header and rows.
pub struct Columns {
    /// Column names.
    pub names: Vec<String>,
    /// Rows of numbers (NaN for empty or unreadable cells).
    pub rows: Vec<Vec<f64>>,
}

impl Columns {
    /// Reads a CSV of numbers; `None` if the file does not exist or is empty.
    pub fn read(path: &Path) -> Result<Option<Columns>, PlotError> {
        if !path.exists() {
            return Ok(None);
        }
        let text = fs::read_to_string(path).map_err(|e| PlotError::io("read", path, e))?;
        let mut lines = text.lines();
        let names: Vec<String> = match lines.next() {
            Some(h) => h.split(',').map(|s| s.trim().to_string()).collect(),
            None => return Ok(None),
        };
        let rows = lines
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                l.split(',')
                    .map(|v| v.trim().parse::<f64>().unwrap_or(f64::NAN))
                    .collect::<Vec<f64>>()
            })
            .filter(|r| r.len() == names.len())
            .collect();
        Ok(Some(Columns { names, rows }))
    }

    /// One column by name.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let k = self.names.iter().position(|n| n == name)?;
        Some(self.rows.iter().map(|r| r[k]).collect())
    }
}

/// Symbol and unit of each time-series column, as axis labels.
pub fn label(column: &str) -> &'static str {
    match column {
        "S2" => "S₂",
        "theta2" => "θ₂ (rad)",
        "rotation" => "−⟨ω_z⟩/γ̇",
        "pressure" => "p (k_e/D_s^d)",
        "shear_stress" => "σ = −P_xy (k_e/D_s^d)",
        "normal_stress_difference" => "N₁ (k_e/D_s^d)",
        "stress_angle" => "stress axis angle (rad)",
        "energy" => "U per particle (k_e)",
        "contacts_per_particle" => "contacts per particle",
        _ => "",
    }
}

/// Sorted copy of the finite values.
fn sorted(values: &[f64]) -> Vec<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    v
}

/// The y range that shows the steady part: its 0.5%-99.5% quantiles and the estimates,
/// padded; `None` leaves the data's own range.
fn steady_range(steady: &[&[f64]], marks: &[f64], log: bool) -> Option<(f64, f64)> {
    let all: Vec<f64> = steady.iter().flat_map(|s| s.iter().copied()).collect();
    let v = sorted(&all);
    if v.len() < 10 {
        return None;
    }
    let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
    let (mut lo, mut hi) = (q(0.005), q(0.995));
    for m in marks.iter().filter(|m| m.is_finite()) {
        lo = lo.min(*m);
        hi = hi.max(*m);
    }
    if log {
        if lo <= 0.0 {
            return None;
        }
        let (a, b) = (lo.log10(), hi.log10());
        let pad = 0.1 * (b - a).max(0.05);
        return Some((10f64.powf(a - pad), 10f64.powf(b + pad)));
    }
    let pad = if hi > lo {
        0.1 * (hi - lo)
    } else {
        0.05 * lo.abs().max(1e-12)
    };
    Some((lo - pad, hi + pad))
}

/// Steady-state facts of a run: where averaging starts and the estimates, from summary.json.
struct Steady {
    from_strain: Option<f64>,
    estimates: serde_json::Value,
}

fn steady(dir: &Path) -> Steady {
    let summary: serde_json::Value = fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(serde_json::Value::Null);
    Steady {
        from_strain: summary["steady_state"]["from_strain"].as_f64(),
        estimates: summary["steady_state"]["estimates"].clone(),
    }
}

/// One time-series panel: the columns against strain, y range from the steady part.
fn series_panel(series: &Columns, names: &[&str], info: &Steady, title: &str) -> Option<Plot> {
    let strain = series.column("strain")?;
    let from = info.from_strain.unwrap_or_else(|| {
        let last = strain.iter().copied().fold(0.0, f64::max);
        0.2 * last
    });
    let start = strain.iter().position(|g| *g >= from).unwrap_or(0);
    let cols: Vec<(&str, Vec<f64>)> = names
        .iter()
        .filter_map(|n| series.column(n).map(|c| (*n, c)))
        .collect();
    if cols.is_empty() {
        return None;
    }
    let positive = cols
        .iter()
        .all(|(_, c)| c[start..].iter().all(|v| *v > 0.0));
    let log = names.contains(&"pressure") && positive;
    let mut plot = Plot {
        title: title.into(),
        x_label: "strain γ".into(),
        y_label: if cols.len() == 1 {
            label(cols[0].0).into()
        } else {
            names
                .iter()
                .map(|n| label(n))
                .collect::<Vec<_>>()
                .join(", ")
        },
        y_log: log,
        vlines: vec![Rule::gray(from, "averaging starts")],
        ..Default::default()
    };
    let mut marks = Vec::new();
    for (k, (name, c)) in cols.iter().enumerate() {
        plot.series.push(Series {
            label: if cols.len() > 1 {
                label(name).into()
            } else {
                String::new()
            },
            data: strain
                .iter()
                .zip(c)
                .map(|(x, y)| Datum::at(*x, *y))
                .collect(),
            style: Style::Trace,
            color: k,
        });
        let mean = info.estimates[*name]["mean"].as_f64();
        if let Some(m) = mean {
            marks.push(m);
            plot.hlines.push(Rule {
                at: m,
                label: if *name == "S2" {
                    "S₂ of ⟨T⟩ (steady state)".into()
                } else {
                    format!("steady mean of {}", label(name))
                },
                color: Some(k),
            });
        }
        if *name == "S2" {
            if let Some(m) = info.estimates["S2_instantaneous_mean"]["mean"].as_f64() {
                marks.push(m);
                plot.hlines.push(Rule {
                    at: m,
                    label: "⟨S₂(γ)⟩ (steady state)".into(),
                    color: Some(3),
                });
            }
        }
    }
    let steady_parts: Vec<&[f64]> = cols.iter().map(|(_, c)| &c[start..]).collect();
    plot.y_range = steady_range(&steady_parts, &marks, log);
    Some(plot)
}

/// Draws every figure the results in `dir` allow, as SVG and PNG; returns the files written.
pub fn figures(dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let out = dir.join("figures");
    let series =
        Columns::read(&dir.join("timeseries.csv"))?.ok_or_else(|| PlotError::NoTimeseries {
            dir: dir.to_path_buf(),
        })?;
    fs::create_dir_all(&out).map_err(|e| PlotError::io("create", &out, e))?;
    let info = steady(dir);
    let mut written = Vec::new();
    let panels: [(&str, &[&str]); 6] = [
        ("Nematic order S₂", &["S2"]),
        ("Director angle θ₂", &["theta2"]),
        ("Rotation rate", &["rotation"]),
        ("Pressure and shear stress", &["pressure", "shear_stress"]),
        ("Elastic energy", &["energy"]),
        ("Contacts", &["contacts_per_particle"]),
    ];
    let plots: Vec<Plot> = panels
        .iter()
        .filter_map(|(title, names)| series_panel(&series, names, &info, title))
        .collect();
    if !plots.is_empty() {
        let rows = plots.len().div_ceil(2);
        written.extend(figure::save(
            &out.join("timeseries"),
            (rows, 2),
            (620, 380),
            &plots,
        )?);
    }
    // The observers' tables, as their registry entries describe them.
    for t in crate::registry::ObserverSpec::tables() {
        let Some(table) = Columns::read(&dir.join(format!("{}.csv", t.name)))? else {
            continue;
        };
        let Some(x) = table.column(t.x) else { continue };
        let mut plot = Plot {
            title: t.title.into(),
            x_label: t.x_label.into(),
            y_label: t.y_label.into(),
            x_log: t.log,
            y_log: t.log,
            ..Default::default()
        };
        for (k, (col, name)) in t.ys.iter().enumerate() {
            if let Some(y) = table.column(col) {
                plot.series.push(Series {
                    label: if t.ys.len() > 1 {
                        name.to_string()
                    } else {
                        String::new()
                    },
                    data: x.iter().zip(&y).map(|(a, b)| Datum::at(*a, *b)).collect(),
                    style: Style::Line,
                    color: k,
                });
            }
        }
        if let Some(u) = t.uniform {
            plot.hlines.push(Rule::gray(u, "uniform (a sphere)"));
        }
        written.extend(figure::save(
            &out.join(t.name),
            (1, 1),
            (800, 520),
            &[plot],
        )?);
    }
    Ok(written)
}
