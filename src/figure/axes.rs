//! Axes: where a value sits on a linear or log axis, the ranges a panel shows, tick labels.

use super::Plot;

/// Display coordinate of a value on a linear or log axis (NaN where a log axis has none).
pub(super) fn display(v: f64, log: bool) -> f64 {
    if !log {
        v
    } else if v > 0.0 {
        v.log10()
    } else {
        f64::NAN
    }
}

pub(super) fn undisplay(v: f64, log: bool) -> f64 {
    if log {
        10f64.powf(v)
    } else {
        v
    }
}

/// The padded range of finite display values, in display coordinates.
fn span(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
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

impl Plot {
    /// The shown ranges, in display coordinates.
    pub(super) fn ranges(&self) -> Option<((f64, f64), (f64, f64))> {
        let xs = span(
            self.series
                .iter()
                .flat_map(|s| s.data.iter().map(|d| display(d.x, self.x_log)))
                .chain(self.vlines.iter().map(|r| display(r.at, self.x_log))),
        )?;
        let ys = match self.y_range {
            Some((a, b)) => (display(a, self.y_log), display(b, self.y_log)),
            None => span(
                self.series
                    .iter()
                    .flat_map(|s| {
                        s.data.iter().flat_map(|d| {
                            let e = if d.error.is_finite() { d.error } else { 0.0 };
                            [d.y - e, d.y + e].map(|v| display(v, self.y_log))
                        })
                    })
                    .chain(self.hlines.iter().map(|r| display(r.at, self.y_log))),
            )?,
        };
        (ys.0.is_finite() && ys.1.is_finite() && ys.1 > ys.0).then_some((xs, ys))
    }
}

/// A tick label: plain numbers on linear axes, powers of ten on log axes; `span` (the
/// axis length in display units) turns rounding noise around zero into 0.
pub(super) fn tick(v: f64, log: bool, span: f64) -> String {
    let v = if !log && v.abs() < 1e-9 * span {
        0.0
    } else {
        v
    };
    if log {
        let e = v.log10();
        if (1e-3..1e4).contains(&v) {
            // Two significant digits: 0.1, 0.13, 0.16, 0.2, ...
            let digits = (1 - e.floor() as i32).max(0) as usize;
            let s = format!("{v:.digits$}");
            return if s.contains('.') {
                s.trim_end_matches('0').trim_end_matches('.').to_string()
            } else {
                s
            };
        }
        if (e - e.round()).abs() < 1e-6 {
            return format!("1e{}", e.round() as i64);
        }
        return format!("{:.1e}", v);
    }
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e4).contains(&a) {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" {
            "0".into()
        } else {
            s.to_string()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_read_well() {
        assert_eq!(tick(0.5, false, 1.0), "0.5");
        assert_eq!(tick(0.8433, false, 1.0), "0.8433");
        assert_eq!(tick(1e-5, true, 1.0), "1e-5");
        assert_eq!(tick(0.1258925, true, 1.0), "0.13");
        assert_eq!(tick(1.0, true, 1.0), "1");
        assert_eq!(tick(2.5e-5, true, 1.0), "2.5e-5");
        assert_eq!(tick(2.0e-7, false, 1e-6), "2.0e-7");
        assert_eq!(tick(-2.8e-17, false, 1.0), "0");
    }
}
