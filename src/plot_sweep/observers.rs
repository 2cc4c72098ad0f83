//! The observer tables (contact angles, density correlation, spectrum) of one representative
//! point per value of the first swept parameter.

use super::table::{curve_label, short, varying, Table};
use super::{phi_jamming, save};
use crate::figure::{Datum, Plot, PlotError, Rule, Series, Style};
use std::path::{Path, PathBuf};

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
pub(super) fn table_figures(
    t: &Table,
    dir: &Path,
    out: &Path,
    files: &mut Vec<PathBuf>,
) -> Result<(), PlotError> {
    let all: Vec<usize> = (0..t.rows.len()).collect();
    let vary = varying(t, &all);
    let by = ["alpha", "strain_rate", "count", "dt", "box"]
        .into_iter()
        .find(|p| vary.contains(p));
    let reps = representatives(t, by);
    // The observers' tables, as their registry entries describe them: the first column.
    for spec in crate::registry::ObserverSpec::tables() {
        let (name, xcol, ycol) = (spec.name, spec.x, spec.ys[0].0);
        let mut plot = Plot {
            title: spec.first.0.into(),
            x_label: spec.x_label.into(),
            y_label: spec.first.1.into(),
            x_log: spec.log,
            y_log: spec.log,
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
        if let Some(level) = spec.uniform {
            plot.hlines.push(Rule::gray(level, "uniform (a sphere)"));
        }
        files.extend(save(out, name, (1, 1), &[plot])?);
    }
    Ok(())
}
