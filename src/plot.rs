//! Figures of a run's results, as SVG files in `<output>/figures/`: the time series against
//! strain, and the observers' tables (contact locations, density correlation, spectra).
//!
//! They read only the files a run leaves (`timeseries.csv` and the tables), so they can be
//! redrawn at any time with `tumble plot OUTDIR`, also for a run still going or stopped.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::fs;
use std::path::{Path, PathBuf};

/// A CSV file of numbers: header and rows.
struct Columns {
    names: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Columns {
    fn read(path: &Path) -> Result<Option<Columns>, String> {
        if !path.exists() {
            return Ok(None);
        }
        let text =
            fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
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

    fn column(&self, name: &str) -> Option<Vec<f64>> {
        let k = self.names.iter().position(|n| n == name)?;
        Some(self.rows.iter().map(|r| r[k]).collect())
    }
}

fn finite_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return None;
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        lo.abs().max(1.0) * 0.05
    };
    Some((lo - pad, hi + pad))
}

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

/// One panel: curves `(label, x, y)` with shared axes.
fn panel(
    area: &Area,
    title: &str,
    x_label: &str,
    y_label: &str,
    curves: &[(&str, &[f64], &[f64])],
    log: bool,
) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| format!("cannot draw {title}: {e}");
    let transform = |v: f64| if log { v.log10() } else { v };
    let xs = finite_range(
        curves
            .iter()
            .flat_map(|c| c.1.iter().map(|v| transform(*v))),
    );
    let ys = finite_range(
        curves
            .iter()
            .flat_map(|c| c.2.iter().map(|v| transform(*v))),
    );
    let (Some((x0, x1)), Some((y0, y1))) = (xs, ys) else {
        return Ok(());
    };
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(&e))?;
    let (xd, yd) = if log {
        (format!("log10 {x_label}"), format!("log10 {y_label}"))
    } else {
        (x_label.to_string(), y_label.to_string())
    };
    chart
        .configure_mesh()
        .x_desc(xd)
        .y_desc(yd)
        .draw()
        .map_err(|e| err(&e))?;
    let palette = [BLUE, RED, GREEN, MAGENTA];
    for (k, (label, x, y)) in curves.iter().enumerate() {
        let color = palette[k % palette.len()];
        let points: Vec<(f64, f64)> = x
            .iter()
            .zip(y.iter())
            .map(|(a, b)| (transform(*a), transform(*b)))
            .filter(|(a, b)| a.is_finite() && b.is_finite())
            .collect();
        chart
            .draw_series(LineSeries::new(points, color.stroke_width(2)))
            .map_err(|e| err(&e))?
            .label(*label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color));
    }
    if curves.len() > 1 {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(&e))?;
    }
    Ok(())
}

/// How one observer table is drawn.
struct TableFigure {
    name: &'static str,
    x: &'static str,
    x_label: &'static str,
    ys: &'static [&'static str],
    title: &'static str,
    log: bool,
}

/// Draws every figure the results in `dir` allow; returns the files written.
pub fn figures(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let out = dir.join("figures");
    let series = Columns::read(&dir.join("timeseries.csv"))?
        .ok_or_else(|| format!("{} has no timeseries.csv to plot", dir.display()))?;
    fs::create_dir_all(&out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let mut written = Vec::new();
    let strain = series.column("strain").unwrap_or_default();

    let path = out.join("timeseries.svg");
    {
        let root = SVGBackend::new(&path, (1100, 800)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let panels = root.split_evenly((2, 2));
        let pairs: [(&str, &[&str]); 4] = [
            ("Nematic order", &["S2", "theta2"]),
            ("Rotation -<omega_z>/gammadot", &["rotation"]),
            ("Pressure and shear stress", &["pressure", "shear_stress"]),
            ("Energy per particle", &["energy"]),
        ];
        for (area, (title, names)) in panels.iter().zip(pairs) {
            let cols: Vec<(&str, Vec<f64>)> = names
                .iter()
                .filter_map(|n| series.column(n).map(|c| (*n, c)))
                .collect();
            let curves: Vec<(&str, &[f64], &[f64])> = cols
                .iter()
                .map(|(n, c)| (*n, &strain[..], &c[..]))
                .collect();
            panel(area, title, "strain", "", &curves, false)?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    written.push(path);

    let tables = [
        TableFigure {
            name: "contact_angles",
            x: "theta",
            x_label: "vartheta",
            ys: &["P"],
            title: "Contact locations P(vartheta)",
            log: false,
        },
        TableFigure {
            name: "density_correlation",
            x: "y",
            x_label: "y",
            ys: &["C"],
            title: "Transverse density correlation C(y)",
            log: false,
        },
        TableFigure {
            name: "spectrum",
            x: "omega_over_strain_rate",
            x_label: "omega/gammadot",
            ys: &["power_S2", "power_theta2"],
            title: "Spectra of S2 and theta2",
            log: true,
        },
    ];
    for TableFigure {
        name,
        x: x_name,
        x_label,
        ys: y_names,
        title,
        log,
    } in tables
    {
        let Some(t) = Columns::read(&dir.join(format!("{name}.csv")))? else {
            continue;
        };
        let Some(x) = t.column(x_name) else { continue };
        let cols: Vec<(&str, Vec<f64>)> = y_names
            .iter()
            .filter_map(|n| t.column(n).map(|c| (*n, c)))
            .collect();
        let curves: Vec<(&str, &[f64], &[f64])> =
            cols.iter().map(|(n, c)| (*n, &x[..], &c[..])).collect();
        let path = out.join(format!("{name}.svg"));
        {
            let root = SVGBackend::new(&path, (800, 520)).into_drawing_area();
            root.fill(&WHITE).map_err(|e| e.to_string())?;
            panel(
                &root,
                title,
                x_label,
                y_names.join(", ").as_str(),
                &curves,
                log,
            )?;
            root.present().map_err(|e| e.to_string())?;
        }
        written.push(path);
    }
    Ok(written)
}
