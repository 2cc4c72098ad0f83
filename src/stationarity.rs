//! Whether a run's observables were stationary over its averaging window: a trend test on
//! block means, so that a point still drifting (not at steady state) is flagged.
//!
//! The steady-state samples of an observable (rows of `timeseries.csv` from the discarded
//! transient on) are cut into the scene's `blocks` equal blocks (at least 4); the block means,
//! nearly independent when blocks are longer than the correlation time, are fitted by a
//! straight line against block index. A slope whose two-sided p-value (Student's t with
//! blocks - 2 degrees of freedom) is below [`P_TREND`] is a trend. S2 and the pressure are
//! tested; the run is stationary when neither shows a trend. At that level about 2% of runs
//! that are in fact stationary are flagged.

use serde_json::{json, Value};
use std::path::Path;

/// p-value below which a slope counts as a trend.
pub const P_TREND: f64 = 0.01;

/// Observables tested, when the time series has them.
pub const TESTED: [&str; 2] = ["S2", "pressure"];

/// Fewest blocks the test uses.
pub const MIN_BLOCKS: usize = 4;

/// Slope of the least-squares line through `(k, y_k)` and its t statistic.
fn trend(y: &[f64]) -> (f64, f64) {
    let n = y.len() as f64;
    let xm = (n - 1.0) / 2.0;
    let ym = y.iter().sum::<f64>() / n;
    let sxx: f64 = (0..y.len()).map(|k| (k as f64 - xm).powi(2)).sum();
    let sxy: f64 = y
        .iter()
        .enumerate()
        .map(|(k, v)| (k as f64 - xm) * (v - ym))
        .sum();
    let slope = sxy / sxx;
    let rss: f64 = y
        .iter()
        .enumerate()
        .map(|(k, v)| (v - ym - slope * (k as f64 - xm)).powi(2))
        .sum();
    let se = (rss / (n - 2.0) / sxx).sqrt();
    let t = if se > 0.0 {
        slope / se
    } else if slope == 0.0 {
        0.0
    } else {
        f64::INFINITY
    };
    (slope, t)
}

/// `ln Gamma(x)` for `x > 0` (Lanczos, g = 7, 9 terms; about 1e-15 relative).
fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = G[0];
    let t = x + 7.5;
    for (k, g) in G.iter().enumerate().skip(1) {
        a += g / (x + k as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Continued fraction of the incomplete beta function (modified Lentz).
fn beta_fraction(a: f64, b: f64, x: f64) -> f64 {
    let tiny = 1e-300;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < tiny {
        d = tiny;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..300 {
        let m = m as f64;
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 + aa * d;
        d = if d.abs() < tiny { tiny } else { d };
        c = 1.0 + aa / c;
        c = if c.abs() < tiny { tiny } else { c };
        d = 1.0 / d;
        h *= d * c;
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 + aa * d;
        d = if d.abs() < tiny { tiny } else { d };
        c = 1.0 + aa / c;
        c = if c.abs() < tiny { tiny } else { c };
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < 1e-15 {
            break;
        }
    }
    h
}

/// The regularized incomplete beta function `I_x(a, b)`.
fn incomplete_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let front =
        (ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln()).exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_fraction(a, b, x) / a
    } else {
        1.0 - front * beta_fraction(b, a, 1.0 - x) / b
    }
}

/// Two-sided p-value of Student's t statistic with `dof` degrees of freedom.
pub fn t_p_value(t: f64, dof: f64) -> f64 {
    if !t.is_finite() {
        return 0.0;
    }
    incomplete_beta(0.5 * dof, 0.5, dof / (dof + t * t))
}

/// Means of `blocks` equal consecutive blocks of `values` (the remainder spread as
/// `k n / blocks` boundaries do).
fn block_means(values: &[f64], blocks: usize) -> Vec<f64> {
    let n = values.len();
    (0..blocks)
        .map(|b| {
            let (lo, hi) = (b * n / blocks, (b + 1) * n / blocks);
            values[lo..hi].iter().sum::<f64>() / (hi - lo) as f64
        })
        .collect()
}

/// The trend test of one series of steady-state samples; `strain_per_sample` converts the
/// slope to a drift per unit strain.
pub fn test(values: &[f64], blocks: usize, strain_per_block: f64) -> Value {
    let blocks = blocks.max(MIN_BLOCKS);
    if values.len() < 2 * blocks || values.iter().any(|v| !v.is_finite()) {
        return json!({
            "trend": Value::Null,
            "reason": format!("{} finite samples are too few for {blocks} blocks", values.len()),
        });
    }
    let means = block_means(values, blocks);
    let (slope, t) = trend(&means);
    let p = t_p_value(t, (blocks - 2) as f64);
    let per_strain = slope / strain_per_block;
    json!({
        "trend": p < P_TREND,
        "p": p,
        "t": if t.is_finite() { json!(t) } else { Value::Null },
        "slope_per_strain": if per_strain.is_finite() { json!(per_strain) } else { Value::Null },
    })
}

/// Tests the steady-state part (rows from step `from_step` on) of the time series at `csv`;
/// the result goes into `summary.json` as `steady_state.stationarity`.
pub fn assess(csv: &Path, from_step: u64, blocks: usize) -> Value {
    let text = match std::fs::read_to_string(csv) {
        Ok(t) => t,
        Err(e) => return json!({ "stationary": Value::Null, "reason": e.to_string() }),
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n);
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .filter(|r: &Vec<f64>| r.len() == header.len())
        .filter(|r| col("step").is_some_and(|k| r[k] >= from_step as f64))
        .collect();
    let strain_span = col("strain")
        .and_then(|k| Some(rows.last()?[k] - rows.first()?[k]))
        .unwrap_or(f64::NAN);
    let b = blocks.max(MIN_BLOCKS);
    let mut observables = serde_json::Map::new();
    for name in TESTED {
        if let Some(k) = col(name) {
            let values: Vec<f64> = rows.iter().map(|r| r[k]).collect();
            observables.insert(name.into(), test(&values, b, strain_span / b as f64));
        }
    }
    let verdicts: Vec<Option<bool>> = observables.values().map(|o| o["trend"].as_bool()).collect();
    let stationary = if verdicts.is_empty() || verdicts.iter().any(Option::is_none) {
        Value::Null
    } else {
        json!(verdicts.iter().all(|t| *t == Some(false)))
    };
    let p_min = observables
        .values()
        .filter_map(|o| o["p"].as_f64())
        .fold(None, |m: Option<f64>, p| Some(m.map_or(p, |m| m.min(p))));
    json!({
        "stationary": stationary,
        "p_min": p_min,
        "blocks": b,
        "level": P_TREND,
        "test": "least-squares slope of the block means of S2 and pressure over the averaging window; a two-sided p-value (Student's t, blocks - 2 degrees of freedom) below `level` is a trend",
        "observables": Value::Object(observables),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn p_values_match_tables_of_students_t() {
        // Two-sided critical values: t(0.975, 8) = 2.306004, t(0.995, 8) = 3.355387,
        // t(0.975, 1) = 12.7062, t(0.995, 30) = 2.749996.
        for (t, dof, p) in [
            (2.306004, 8.0, 0.05),
            (3.355387, 8.0, 0.01),
            (12.7062, 1.0, 0.05),
            (2.749996, 30.0, 0.01),
        ] {
            let got = t_p_value(t, dof);
            assert!(
                (got - p).abs() < 2e-6,
                "t {t} dof {dof}: p {got}, expected {p}"
            );
        }
        assert_eq!(t_p_value(0.0, 8.0), 1.0);
    }

    #[test]
    fn a_drift_is_a_trend_and_noise_is_not() {
        // Deterministic pseudo-noise (a linear congruential sequence in [-0.5, 0.5)).
        let mut state = 12345u64;
        let mut noise = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let flat: Vec<f64> = (0..2000).map(|_| 0.5 + 0.05 * noise()).collect();
        let drift: Vec<f64> = (0..2000)
            .map(|k| 0.5 + 1e-4 * k as f64 + 0.05 * noise())
            .collect();
        let f = test(&flat, 10, 1.0);
        let d = test(&drift, 10, 1.0);
        assert_eq!(f["trend"], json!(false), "{f}");
        assert_eq!(d["trend"], json!(true), "{d}");
        // 2000 samples rising by 0.2 over 10 blocks: 0.02 per block.
        let slope = d["slope_per_strain"].as_f64().unwrap();
        assert!((slope - 0.02).abs() < 0.002, "{slope}");
        let constant = test(&[0.0; 100], 10, 1.0);
        assert_eq!(constant["trend"], json!(false));
        assert_eq!(test(&[1.0; 5], 10, 1.0)["trend"], Value::Null);
    }
}
