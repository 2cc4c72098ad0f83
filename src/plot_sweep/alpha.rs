//! The peak of nematic order against asphericity: for each alpha the peak of its S2(phi)
//! curve, S2max with the fit `S0 + c alpha^beta` and phi_J - phi_max with a power law
//! (`S2max_vs_alpha`, `phiJ_minus_phimax_vs_alpha`, and the fits for `fits.json`).

use super::table::{curve_label, curves, varying, Table};
use super::{phi_jamming, save};
use crate::figure::{Datum, Plot, PlotError, Series, Style};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// The peak of one S2(phi) curve: one alpha, at its smallest strain rate.
struct Peak {
    alpha: f64,
    strain_rate: f64,
    phi_max: f64,
    s2max: f64,
    error: f64,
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

/// For each alpha of a family of rows, the peak of its S2(phi) curve at its smallest strain
/// rate, in increasing alpha.
fn peaks_by_alpha(t: &Table, family: &[usize]) -> Vec<Peak> {
    let mut by_alpha: Vec<Peak> = Vec::new();
    for c in curves(t, family, &["alpha", "strain_rate"], "phi") {
        let alpha = t.num(c[0], "alpha");
        let rate = t.num(c[0], "strain_rate");
        if by_alpha
            .iter()
            .any(|p| p.alpha == alpha && p.strain_rate <= rate)
        {
            continue;
        }
        by_alpha.retain(|p| p.alpha != alpha);
        if let Some((phi_max, s2max, error, _)) = peak(t, &c) {
            by_alpha.push(Peak {
                alpha,
                strain_rate: rate,
                phi_max,
                s2max,
                error,
            });
        }
    }
    by_alpha.sort_by(|a, b| a.alpha.total_cmp(&b.alpha));
    by_alpha
}

/// The two panels, empty.
fn panels() -> (Plot, Plot) {
    let s2_plot = Plot {
        title: "Peak nematic order against asphericity".into(),
        x_label: "asphericity α".into(),
        y_label: "S₂,max".into(),
        x_log: true,
        ..Default::default()
    };
    let gap_plot = Plot {
        title: "Distance of the peak from jamming".into(),
        x_label: "asphericity α".into(),
        y_label: "φ_J − φ_max".into(),
        x_log: true,
        y_log: true,
        ..Default::default()
    };
    (s2_plot, gap_plot)
}

/// The S2max and phi_J - phi_max figures and their fits.
pub(super) fn alpha_figures(
    t: &Table,
    out: &Path,
    rows: &[usize],
    files: &mut Vec<PathBuf>,
) -> Result<Value, PlotError> {
    let others: Vec<&str> = varying(t, rows)
        .into_iter()
        .filter(|p| !["alpha", "phi", "strain_rate"].contains(p))
        .collect();
    let mut fits = Vec::new();
    let (mut s2_plot, mut gap_plot) = panels();
    let families = curves(t, rows, &others, "alpha");
    for (color, family) in families.iter().enumerate() {
        let label = curve_label(t, family[0], &others);
        let phij = phi_jamming(t.num(family[0], "dimension") as usize);
        let peaks = peaks_by_alpha(t, family);
        if peaks.len() < 2 {
            continue;
        }
        let named = |fallback: &str| {
            if label.is_empty() {
                fallback.to_string()
            } else {
                label.clone()
            }
        };
        s2_plot.series.push(Series {
            label: named("S₂,max"),
            data: peaks
                .iter()
                .map(|p| Datum {
                    x: p.alpha,
                    y: p.s2max,
                    error: p.error,
                    hollow: false,
                })
                .collect(),
            style: Style::Markers,
            color,
        });
        gap_plot.series.push(Series {
            label: named("φ_J − φ_max"),
            data: peaks
                .iter()
                .map(|p| Datum::at(p.alpha, phij - p.phi_max))
                .collect(),
            style: Style::Markers,
            color,
        });
        let mut fit = json!({
            "curve": label,
            "phi_J": phij,
            "peaks": peaks.iter().map(|p| json!({"alpha": p.alpha, "strain_rate": p.strain_rate, "phi_max": p.phi_max, "S2max": p.s2max, "S2max_error": p.error})).collect::<Vec<_>>(),
        });
        fit_s2max(&peaks, &mut fit, &mut s2_plot, color);
        fit_gap(&peaks, phij, &mut fit, &mut gap_plot, color);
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

/// The range of alpha the fit curves are drawn over: that of the peaks.
fn alpha_range(peaks: &[Peak]) -> (f64, f64) {
    (peaks[0].alpha, peaks[peaks.len() - 1].alpha)
}

/// Fits `S0 + c alpha^beta` to the five smallest alpha (the regime the form describes),
/// records it in `fit` and draws it; a family with fewer than four peaks records why not.
fn fit_s2max(peaks: &[Peak], fit: &mut Value, plot: &mut Plot, color: usize) {
    let smallest: Vec<(f64, f64, f64)> = peaks
        .iter()
        .take(5)
        .map(|p| (p.alpha, p.s2max, p.error))
        .collect();
    let (lo, hi) = alpha_range(peaks);
    if smallest.len() >= 4 {
        if let Some((s0, c, beta, rss)) = crate::fit::power_offset(&smallest) {
            fit["S2max_fit"] = json!({"form": "S0 + c alpha^beta", "S0": s0, "c": c, "beta": beta, "weighted_rss": rss, "points": smallest.len()});
            plot.series.push(Series {
                label: format!("S₀ + c α^β: S₀ = {s0:.3}, c = {c:.3}, β = {beta:.3}"),
                data: curve_points(lo, hi, |a| s0 + c * a.powf(beta)),
                style: Style::Dashed,
                color,
            });
        }
    } else {
        fit["S2max_fit"] = json!({"form": "S0 + c alpha^beta", "skipped": format!("{} values of alpha; the fit needs at least 4", smallest.len())});
    }
}

/// Fits `A alpha^Delta` to phi_J - phi_max over the five smallest alpha, when at least
/// three of those distances are positive (a log-log fit needs them); records and draws it.
fn fit_gap(peaks: &[Peak], phij: f64, fit: &mut Value, plot: &mut Plot, color: usize) {
    let gaps: Vec<(f64, f64)> = peaks
        .iter()
        .take(5)
        .map(|p| (p.alpha, phij - p.phi_max))
        .collect();
    let (lo, hi) = alpha_range(peaks);
    if gaps.iter().filter(|g| g.1 > 0.0).count() >= 3 {
        if let Some((a, delta)) = crate::fit::power_law(&gaps) {
            fit["gap_fit"] =
                json!({"form": "A alpha^Delta", "A": a, "Delta": delta, "points": gaps.len()});
            plot.series.push(Series {
                label: format!("A α^Δ: Δ = {delta:.3}"),
                data: curve_points(lo, hi, |x| a * x.powf(delta)),
                style: Style::Dashed,
                color,
            });
        }
    }
}
