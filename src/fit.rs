//! Small fits for the sweep figures: the peak of a curve, `S0 + c x^beta`, and power laws.

/// The highest point of a curve `(x, y, y_error)` sorted by x: `(x_max, y_max, its error,
/// refined)`. When the highest point has a neighbour on each side, the parabola through the
/// three gives the vertex (if it opens downward and lies between them); else the point
/// itself.
pub fn peak(pts: &[(f64, f64, f64)]) -> Option<(f64, f64, f64, bool)> {
    let (k, best) = pts
        .iter()
        .enumerate()
        .max_by(|a, b| a.1 .1.total_cmp(&b.1 .1))?;
    if k > 0 && k + 1 < pts.len() {
        let (x0, y0, _) = pts[k - 1];
        let (x1, y1, _) = pts[k];
        let (x2, y2, _) = pts[k + 1];
        // Parabola through the three points: vertex where its slope is 0.
        let d = (x0 - x1) * (x0 - x2) * (x1 - x2);
        let a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / d;
        let b = (x2 * x2 * (y0 - y1) + x1 * x1 * (y2 - y0) + x0 * x0 * (y1 - y2)) / d;
        let c = y1 - a * x1 * x1 - b * x1;
        if a < 0.0 {
            let xv = -b / (2.0 * a);
            if (x0..=x2).contains(&xv) {
                return Some((xv, a * xv * xv + b * xv + c, best.2, true));
            }
        }
    }
    Some((best.0, best.1, best.2, false))
}

/// Least squares of `y = S0 + c x^beta` over points `(x, y, y_error)` (weights `1/error^2`
/// where errors are given): for each beta the linear problem in (S0, c) is solved exactly;
/// beta minimises the weighted residual (golden section on [0.01, 3]). Returns
/// `(S0, c, beta, weighted residual)`.
pub fn power_offset(points: &[(f64, f64, f64)]) -> Option<(f64, f64, f64, f64)> {
    let weights: Vec<f64> = points
        .iter()
        .map(|p| {
            if p.2.is_finite() && p.2 > 0.0 {
                1.0 / (p.2 * p.2)
            } else {
                1.0
            }
        })
        .collect();
    let solve = |beta: f64| -> (f64, f64, f64) {
        let (mut sw, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (p, w) in points.iter().zip(&weights) {
            let x = p.0.powf(beta);
            sw += w;
            sx += w * x;
            sy += w * p.1;
            sxx += w * x * x;
            sxy += w * x * p.1;
        }
        let det = sw * sxx - sx * sx;
        let c = (sw * sxy - sx * sy) / det;
        let s0 = (sy - c * sx) / sw;
        let rss: f64 = points
            .iter()
            .zip(&weights)
            .map(|(p, w)| w * (p.1 - s0 - c * p.0.powf(beta)).powi(2))
            .sum();
        (s0, c, rss)
    };
    let (mut lo, mut hi) = (0.01f64, 3.0f64);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..100 {
        let (m1, m2) = (hi - g * (hi - lo), lo + g * (hi - lo));
        if solve(m1).2 < solve(m2).2 {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    let beta = 0.5 * (lo + hi);
    let (s0, c, rss) = solve(beta);
    (s0.is_finite() && c.is_finite()).then_some((s0, c, beta, rss))
}

/// Least-squares line through `(ln x, ln y)` of the points with both positive: `y = A x^p`
/// as `(A, p)`.
pub fn power_law(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.0 > 0.0 && p.1 > 0.0)
        .map(|p| (p.0.ln(), p.1.ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let slope = sxy / sxx;
    Some(((my - slope * mx).exp(), slope))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_peak_of_a_sampled_parabola_is_its_vertex() {
        let f = |x: f64| 0.7 - 40.0 * (x - 0.813).powi(2);
        let pts: Vec<(f64, f64, f64)> = [0.78, 0.80, 0.82, 0.84, 0.86]
            .iter()
            .map(|&x| (x, f(x), 0.01))
            .collect();
        let (x, y, e, refined) = peak(&pts).unwrap();
        assert!(refined);
        assert!((x - 0.813).abs() < 1e-12 && (y - 0.7).abs() < 1e-12 && e == 0.01);
        // At the end of the range there is no vertex to find: the highest point.
        let rising: Vec<(f64, f64, f64)> = pts.iter().take(2).copied().collect();
        assert_eq!(peak(&rising).unwrap(), (0.80, f(0.80), 0.01, false));
    }

    #[test]
    fn power_offset_fits_recover_their_parameters() {
        let (s0, c, beta) = (0.25, 0.4, 0.3);
        let pts: Vec<(f64, f64, f64)> = [0.001, 0.01, 0.06, 0.25, 1.0]
            .iter()
            .map(|&a: &f64| (a, s0 + c * a.powf(beta), f64::NAN))
            .collect();
        let (fs0, fc, fb, rss) = power_offset(&pts).unwrap();
        assert!((fs0 - s0).abs() < 1e-6, "S0 {fs0}");
        assert!((fc - c).abs() < 1e-6, "c {fc}");
        assert!((fb - beta).abs() < 1e-6, "beta {fb}");
        assert!(rss < 1e-12);
        let (a, p) = power_law(&[
            (0.01, 2.0 * 0.01f64.powf(0.43)),
            (0.1, 2.0 * 0.1f64.powf(0.43)),
            (1.0, 2.0),
        ])
        .unwrap();
        assert!((a - 2.0).abs() < 1e-12 && (p - 0.43).abs() < 1e-12);
    }
}
