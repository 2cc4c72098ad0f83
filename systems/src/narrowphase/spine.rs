//! Spine distance: the closest points of two 2D segments, the core of spherocylinder contact.
//!
//! A spherocylinder is the set of points within its radius of a segment, its spine, so two of
//! them touch when their spines come closer than the sum of the radii. This module gives the
//! closest points of two spines, after Pournin et al. (2005), "A generalization of deterministic
//! contact detection for spherocylinders" (the Lumelsky / Ericson segment-segment algorithm with
//! the clamping done in an order that keeps it exact).
//!
//! Spines are given by center, unit axis and half length, so the points are `ci + si * ui` and
//! `cj + sj * uj` with `si` in `[-hi, hi]`, `sj` in `[-hj, hj]`. With `r = ci - cj` the squared
//! distance is `|r|^2 + si^2 + sj^2 + 2 si (ui.r) - 2 sj (uj.r) - 2 si sj (ui.uj)`: unit axes
//! make both diagonal terms of the quadratic 1, which removes two divisions from the textbook
//! algorithm.

use glam::DVec2;

/// Below this value of `1 - (ui.uj)^2` (the squared sine of the angle between the spines) the
/// spines are treated as parallel.
///
/// The axes are unit, so the test is relative to the spines' own scale. Its square root, about
/// 1e-5 rad, is the angle under which the closest points are taken at the middle of the
/// overlap. There the exact closest points sit at one end of the overlap and flip to the other
/// end as the spines rotate through parallel, which would make the contact point (and torque)
/// jump; the middle moves continuously instead. The price is a distance exceeding the exact
/// minimum by at most about `sqrt(eps) * overlap / 2`, and a jump of the contact point at the
/// threshold itself, where the exact solution takes over.
pub(crate) const PARALLEL_EPS: f64 = 1e-10;

/// Closest points between two spines, each given by its center, unit axis and half length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpineClosest {
    /// Signed position of the closest point along spine i, in [-half_i, half_i].
    pub si: f64,
    /// Signed position of the closest point along spine j, in [-half_j, half_j].
    pub sj: f64,
    /// Vector from the closest point on spine j to the closest point on spine i.
    pub d: DVec2,
    /// Squared length of `d`.
    pub dist2: f64,
}

/// Closest points of spine i (center ci, unit axis ui, half length hi >= 0) and spine j.
/// `cj` is already the periodic image of j nearest to i (the caller applies boundaries).
///
/// Nearly parallel spines (`1 - (ui.uj)^2 < 1e-10`, an angle under about 1e-5 rad) get the
/// middle of the overlap of their projections on axis i, so that the contact point moves
/// continuously through parallel; disjoint projections give the nearest endpoints.
/// Zero half lengths (disks) are exact: both give `d == ci - cj`, one gives the point-segment
/// distance. There is no division by a quantity that can vanish, so no input of finite,
/// unit axes and nonnegative half lengths yields NaN.
#[inline]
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
    // For unit axes cross^2 == 1 - b^2 (Lagrange's identity), but it keeps full relative
    // precision at the small angles where 1 - b^2 cancels to rounding noise.
    let cross = ui.perp_dot(uj);
    let general = cross * cross > PARALLEL_EPS;

    // Parallel: spine j projects on axis i to [-e - hj, -e + hj]. The middle of its overlap
    // [lo, up] with [-hi, hi], once clamped, is also the nearest endpoint when they are
    // disjoint (lo > up), so that case needs no branch of its own.
    let (lo, up) = (-e - hj, hj - e);
    let lo = if lo < -hi { -hi } else { lo };
    let up = if up > hi { hi } else { up };
    let s_par = 0.5 * (lo + up);
    // Unconstrained minimum. The normal equations give (b f - e) / (1 - b^2); in 2D that is
    // where the lines cross, and for unit axes b f - e == cross * (uj x r), so the common factor
    // cancels. That saves work and, near parallel, an error of order eps_mach / cross^2 from the
    // cancellation in b f - e, leaving the problem's own eps_mach / cross. The safe
    // denominator keeps the unused lane finite however the choice is lowered (LLVM emits a
    // branch, taken almost always the same way: the band is 1e-5 rad wide).
    let s_gen = uj.perp_dot(r) / if general { cross } else { 1.0 };
    let s0 = clamp(if general { s_gen } else { s_par }, hi);

    // Best sj for that si, then si re-optimised against it: exact for a convex quadratic on a
    // rectangle (Ericson 2005, sec. 5.1.9), and never needed a second time. Ericson redoes si
    // only when sj was clamped; otherwise the redo returns si unchanged (an interior si solves
    // both normal equations, and a clamped one stays clamped), so it is done unconditionally
    // instead of a select. In the parallel band it moves the middle by O(angle * |r|) only.
    let t = clamp(b * s0 + f, hj);
    let s = clamp(b * t - e, hi);

    let d = r + s * ui - t * uj;
    SpineClosest {
        si: s,
        sj: t,
        d,
        dist2: d.length_squared(),
    }
}

/// `x` limited to `[-h, h]`, with `h >= 0`.
///
/// Written as compare-and-select so that it compiles to a bare `maxsd`/`minsd` pair:
/// `f64::clamp` asserts `-h <= h`, and `f64::max`/`min` must return the non-NaN operand, which
/// costs a compare and a blend each. A NaN `x` (impossible from finite inputs) propagates.
#[inline(always)]
fn clamp(x: f64, h: f64) -> f64 {
    let x = if x < -h { -h } else { x };
    if x > h {
        h
    } else {
        x
    }
}
