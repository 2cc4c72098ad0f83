//! The estimates against the first swept parameter: S2, rotation, theta2, P(pi/2) and the
//! stresses, one curve per combination of the other swept parameters.

use super::table::{curve_label, curves, Table};
use super::{phi_jamming, save};
use crate::figure::{Datum, Plot, PlotError, Rule, Series, Style};
use std::path::{Path, PathBuf};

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

/// The figures of every estimate the table has against the first swept of phi, alpha,
/// strain_rate, count and dt (`<estimate>_vs_<x>`; the stresses share `stress_vs_<x>`).
pub(super) fn estimate_figures(
    combined: &Table,
    rows: &[usize],
    vary: &[&str],
    out: &Path,
    files: &mut Vec<PathBuf>,
) -> Result<(), PlotError> {
    let x = ["phi", "alpha", "strain_rate", "count", "dt"]
        .into_iter()
        .find(|p| vary.contains(p));
    if let Some(x) = x {
        let others: Vec<&str> = vary.iter().copied().filter(|p| *p != x).collect();
        let groups = curves(combined, rows, &others, x);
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
                combined, &groups, &others, x, est, title, log,
            )];
            if est == "pressure" && combined.col("shear_stress").is_some() {
                plots.push(estimate_plot(
                    combined,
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
            files.extend(save(out, &name, (1, plots.len()), &plots)?);
        }
    }
    Ok(())
}
