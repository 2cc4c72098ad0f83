//! Three dimensions: orientations as unit quaternions, angular velocities as vectors.

use super::Space;
use glam::{DMat3, DQuat, DVec3};

/// Three dimensions: x (flow), y (gradient), z (vorticity).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Space3;

impl Space for Space3 {
    const DIM: usize = 3;
    type Vector = DVec3;
    type Angular = DVec3;
    type Orientation = DQuat;
    type Tensor = DMat3;
    type Inertia = DVec3;

    #[inline]
    fn cross(a: DVec3, b: DVec3) -> DVec3 {
        a.cross(b)
    }
    #[inline]
    fn angular_cross(w: DVec3, r: DVec3) -> DVec3 {
        w.cross(r)
    }
    #[inline]
    fn axis(q: &DQuat) -> DVec3 {
        *q * DVec3::X
    }
    fn spine_gap_squared(_: DVec3, _: DVec3, _: f64, _: DVec3, _: f64) -> f64 {
        0.0
    }
    #[inline]
    fn rotate(q: &DQuat, rotation: DVec3) -> DQuat {
        (crate::integrate::verlet::lanes::from_scaled_axis(rotation) * *q).normalize()
    }
    #[inline]
    fn orientation_is_finite(q: &DQuat) -> bool {
        q.is_finite()
    }
    #[inline]
    fn outer(a: DVec3, b: DVec3) -> DMat3 {
        DMat3::from_cols(a * b.x, a * b.y, a * b.z)
    }
    fn identity() -> DMat3 {
        DMat3::IDENTITY
    }
    #[inline]
    fn tensor_add(a: DMat3, b: DMat3) -> DMat3 {
        a + b
    }
    #[inline]
    fn tensor_scale(a: DMat3, s: f64) -> DMat3 {
        a * s
    }
    #[inline]
    fn tensor_get(a: &DMat3, row: usize, col: usize) -> f64 {
        a.col(col)[row]
    }
    #[inline]
    fn tensor_set(a: &mut DMat3, row: usize, col: usize, value: f64) {
        a.col_mut(col)[row] = value;
    }
    fn max_eigen(a: &DMat3) -> (f64, DVec3) {
        symmetric_max_eigen3(a)
    }
    fn volume(sides: DVec3) -> f64 {
        sides.x * sides.y * sides.z
    }
    fn polar_angle(axis: DVec3, arm: DVec3) -> f64 {
        // atan2 of |cross| and dot: accurate near 0 and pi, where acos is not.
        axis.cross(arm).length().atan2(axis.dot(arm))
    }
    fn splat(v: f64) -> DVec3 {
        DVec3::splat(v)
    }
    // `q` takes body axes to the lab, so `I_lab = Q diag(I) Q^T`: rotating into the body frame,
    // applying the diagonal and rotating back is that product without forming the matrix.
    #[inline]
    fn angular_momentum(inertia: &DVec3, q: &DQuat, w: DVec3) -> DVec3 {
        *q * (*inertia * (q.inverse() * w))
    }
    #[inline]
    fn angular_velocity(inertia: &DVec3, q: &DQuat, l: DVec3) -> DVec3 {
        *q * ((q.inverse() * l) / *inertia)
    }
    #[inline]
    fn angular_acceleration(inertia: &DVec3, q: &DQuat, w: DVec3, torque: DVec3) -> DVec3 {
        // Euler's equations in the body frame, where the inertia is diagonal.
        let qi = q.inverse();
        let wb = qi * w;
        let tb = qi * torque;
        *q * ((tb - wb.cross(*inertia * wb)) / *inertia)
    }
    // On lanes, bitwise the scalar functions (tested in `integrate::verlet::lanes`).
    fn verlet_turn(
        inertia: &[DVec3],
        q: &[DQuat],
        w: &[DVec3],
        tau: &[DVec3],
        half_dt: f64,
        dt: f64,
        q_new: &mut [DQuat],
        l_half: &mut [DVec3],
        w_pred: &mut [DVec3],
    ) {
        crate::integrate::verlet::lanes::turn(
            inertia, q, w, tau, half_dt, dt, q_new, l_half, w_pred,
        );
    }
    fn harmonic_damping_sums(
        cfg: &crate::forces::Configuration<Self>,
        k_e: f64,
        k_d: f64,
        contacts: &mut [crate::contact::Contact<Self>],
        acc: &mut crate::forces::Accumulators<Self>,
        totals: bool,
    ) -> bool {
        crate::forces::lanes3::harmonic_damping_sums(cfg, k_e, k_d, contacts, acc, totals);
        acc.totals_pending = !totals;
        true
    }
    fn verlet_predict(
        p: crate::integrate::verlet::Predict<'_, Self>,
        out: crate::integrate::verlet::Predicted<'_, Self>,
    ) -> (f64, (f64, usize)) {
        crate::integrate::verlet::lanes::predict(p, out)
    }
    fn verlet_spin(
        inertia: &[DVec3],
        q: &[DQuat],
        l_half: &[DVec3],
        tau: &[DVec3],
        half_dt: f64,
        w: &mut [DVec3],
    ) {
        crate::integrate::verlet::lanes::spin(inertia, q, l_half, tau, half_dt, w);
    }
}

/// Largest eigenpair of a symmetric 3x3 matrix by cyclic Jacobi rotations (robust, exact
/// to rounding; the matrices here are small and few).
fn symmetric_max_eigen3(a: &DMat3) -> (f64, DVec3) {
    let mut m = [[0.0f64; 3]; 3];
    for (r, row) in m.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = 0.5 * (a.col(c)[r] + a.col(r)[c]);
        }
    }
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _sweep in 0..50 {
        let off = m[0][1].abs() + m[0][2].abs() + m[1][2].abs();
        if off < 1e-300 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if m[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (m[q][q] - m[p][p]) / (2.0 * m[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in m.iter_mut() {
                let (mkp, mkq) = (row[p], row[q]);
                row[p] = c * mkp - s * mkq;
                row[q] = s * mkp + c * mkq;
            }
            let (rp, rq) = (m[p], m[q]);
            for k in 0..3 {
                m[p][k] = c * rp[k] - s * rq[k];
                m[q][k] = s * rp[k] + c * rq[k];
            }
            for row in v.iter_mut() {
                let vp = row[p];
                let vq = row[q];
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut best = 0;
    for k in 1..3 {
        if m[k][k] > m[best][best] {
            best = k;
        }
    }
    (
        m[best][best],
        DVec3::new(v[0][best], v[1][best], v[2][best]).normalize(),
    )
}
