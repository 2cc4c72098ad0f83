//! Two dimensions: the orientation an angle and its unit vector, the torque a scalar.

use super::Space;
use glam::{DMat2, DVec2};
use serde::Serialize;

/// Two dimensions: x (flow) and y (gradient).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Space2;

/// Orientation in 2D: the unwrapped angle from +x (counter-clockwise) and its unit vector.
///
/// The unit vector is carried along so that a step needs no trigonometry; the unwrapped angle
/// accumulates whole turns, which gives exact time-averaged rotation rates.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Angle2 {
    /// Unwrapped angle of the axis from +x, counter-clockwise, in radians.
    pub theta: f64,
    /// `(cos theta, sin theta)`, kept consistent with `theta` to rounding.
    pub axis: DVec2,
}

impl Default for Angle2 {
    fn default() -> Self {
        Angle2::new(0.0)
    }
}

impl Angle2 {
    /// The orientation at angle `theta`.
    pub fn new(theta: f64) -> Self {
        let (s, c) = theta.sin_cos();
        Angle2 {
            theta,
            axis: DVec2::new(c, s),
        }
    }
}

/// Below this angle (radians) a turn takes the short series rather than `sin_cos`.
pub(crate) const SMALL_ANGLE: f64 = 1e-2;

/// `(sin x, cos x)` to full double precision; a short series for the tiny angles of one step.
#[inline]
fn small_sin_cos(x: f64) -> (f64, f64) {
    if x.abs() < SMALL_ANGLE {
        // Truncation error below x^8/8! ~ 2.5e-21 relative: below rounding.
        let x2 = x * x;
        let s = x * (1.0 - x2 / 6.0 * (1.0 - x2 / 20.0 * (1.0 - x2 / 42.0)));
        let c = 1.0 - x2 / 2.0 * (1.0 - x2 / 12.0 * (1.0 - x2 / 30.0));
        (s, c)
    } else {
        x.sin_cos()
    }
}

impl Space for Space2 {
    const DIM: usize = 2;
    type Vector = DVec2;
    type Angular = f64;
    type Orientation = Angle2;
    type Tensor = DMat2;
    type Inertia = f64;

    #[inline]
    fn cross(a: DVec2, b: DVec2) -> f64 {
        a.perp_dot(b)
    }
    #[inline]
    fn angular_cross(w: f64, r: DVec2) -> DVec2 {
        DVec2::new(-w * r.y, w * r.x)
    }
    #[inline]
    fn axis(q: &Angle2) -> DVec2 {
        q.axis
    }
    fn max_turn_squared(orient: &[Angle2], reference: &[DVec2], weight: &[f64]) -> f64 {
        crate::particle_lanes::max_turn_squared(orient, reference, weight)
    }
    fn max_spin_squared(omega: &[f64], weight: &[f64]) -> f64 {
        crate::particle_lanes::max_spin_squared(omega, weight)
    }
    fn spine_gap_squared(d: DVec2, ui: DVec2, hi: f64, uj: DVec2, hj: f64) -> f64 {
        // The narrowphase's own routine, whose distance is at least the true one, by at most
        // `sqrt(PARALLEL_EPS) / 2` of the spines' overlap: `SPINE_GAP_SLACK` covers it.
        crate::narrowphase::spine::closest_points(d, ui, hi, DVec2::ZERO, uj, hj).dist2
    }
    #[inline]
    fn rotate(q: &Angle2, rotation: f64) -> Angle2 {
        let (s, c) = small_sin_cos(rotation);
        let u = q.axis;
        let rotated = DVec2::new(c * u.x - s * u.y, s * u.x + c * u.y);
        // One Newton step back onto the unit circle keeps |u| = 1 over 1e10 steps without a sqrt.
        let axis = rotated * (1.5 - 0.5 * rotated.length_squared());
        Angle2 {
            theta: q.theta + rotation,
            axis,
        }
    }
    fn rotate_all(q: &[Angle2], w: &[f64], dt: f64, out: &mut [Angle2]) {
        crate::particle_lanes::rotate_all(q, w, dt, out)
    }
    fn max_length_squared(v: &[DVec2]) -> f64 {
        crate::particle_lanes::max_length_squared(v)
    }
    fn all_finite(force: &[DVec2], torque: &[f64]) -> bool {
        crate::particle_lanes::all_finite(force, torque)
    }
    fn max_displacement_squared(
        geom: &crate::sim_box::Geometry<Self>,
        pos: &[DVec2],
        reference: &[DVec2],
        from: f64,
    ) -> f64 {
        crate::particle_lanes::max_displacement_squared(geom, pos, reference, from)
    }
    fn largest_move(
        geom: &crate::sim_box::Geometry<Self>,
        pos: &[DVec2],
        before: &[DVec2],
        from: f64,
        size: &[f64],
    ) -> (f64, usize) {
        crate::particle_lanes::largest_move(geom, pos, before, from, size)
    }
    #[inline]
    fn orientation_is_finite(q: &Angle2) -> bool {
        q.theta.is_finite() && q.axis.is_finite()
    }
    #[inline]
    fn outer(a: DVec2, b: DVec2) -> DMat2 {
        DMat2::from_cols(a * b.x, a * b.y)
    }
    fn identity() -> DMat2 {
        DMat2::IDENTITY
    }
    #[inline]
    fn tensor_add(a: DMat2, b: DMat2) -> DMat2 {
        a + b
    }
    #[inline]
    fn tensor_scale(a: DMat2, s: f64) -> DMat2 {
        a * s
    }
    #[inline]
    fn tensor_get(a: &DMat2, row: usize, col: usize) -> f64 {
        a.col(col)[row]
    }
    #[inline]
    fn tensor_set(a: &mut DMat2, row: usize, col: usize, value: f64) {
        a.col_mut(col)[row] = value;
    }
    fn max_eigen(a: &DMat2) -> (f64, DVec2) {
        // Symmetric part only: the tensors passed here are symmetric up to rounding.
        let xx = a.x_axis.x;
        let yy = a.y_axis.y;
        let xy = 0.5 * (a.y_axis.x + a.x_axis.y);
        let mean = 0.5 * (xx + yy);
        let half_diff = 0.5 * (xx - yy);
        let radius = half_diff.hypot(xy);
        let angle = 0.5 * xy.atan2(half_diff);
        (mean + radius, DVec2::new(angle.cos(), angle.sin()))
    }
    fn volume(sides: DVec2) -> f64 {
        sides.x * sides.y
    }
    fn polar_angle(axis: DVec2, arm: DVec2) -> f64 {
        let angle = axis.perp_dot(arm).atan2(axis.dot(arm));
        if angle < 0.0 {
            angle + std::f64::consts::TAU
        } else {
            angle
        }
    }
    fn splat(v: f64) -> DVec2 {
        DVec2::splat(v)
    }
    #[inline]
    fn angular_momentum(inertia: &f64, _q: &Angle2, w: f64) -> f64 {
        inertia * w
    }
    #[inline]
    fn angular_velocity(inertia: &f64, _q: &Angle2, l: f64) -> f64 {
        l / inertia
    }
    #[inline]
    fn angular_acceleration(inertia: &f64, _q: &Angle2, _w: f64, torque: f64) -> f64 {
        torque / inertia
    }
}
