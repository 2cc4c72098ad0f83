//! Spine distance (placeholder until the kernel lands).
use glam::DVec2;

/// Closest points between two spines.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpineClosest {
    /// Position along spine i.
    pub si: f64,
    /// Position along spine j.
    pub sj: f64,
    /// From closest point on j to closest point on i.
    pub d: DVec2,
    /// |d|^2.
    pub dist2: f64,
}

/// Closest points of two spines.
pub fn closest_points(
    ci: DVec2,
    ui: DVec2,
    hi: f64,
    cj: DVec2,
    uj: DVec2,
    hj: f64,
) -> SpineClosest {
    let r = ci - cj;
    let b = ui.dot(uj);
    let e = ui.dot(r);
    let f = uj.dot(r);
    let den = 1.0 - b * b;
    let mut si = if den > 1e-12 {
        ((b * f - e) / den).clamp(-hi, hi)
    } else {
        0.0
    };
    let mut sj = (f + b * si).clamp(-hj, hj);
    si = (b * sj - e).clamp(-hi, hi);
    sj = (f + b * si).clamp(-hj, hj);
    let d = ci + ui * si - cj - uj * sj;
    SpineClosest {
        si,
        sj,
        d,
        dist2: d.length_squared(),
    }
}
