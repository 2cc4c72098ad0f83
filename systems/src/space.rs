//! Dimension as a type: the small set of vector operations that lets one system run in 2D and 3D.
//!
//! Following rapier's approach, systems are written against [`Space`] and instantiated for
//! [`Space2`] or [`Space3`]; nothing in a system branches on the dimension at run time.

use glam::{DVec2, DVec3};
use serde::{de::DeserializeOwned, Serialize};
use std::fmt::Debug;
use std::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

/// Elements of a real vector space that the engine stores, sends across threads and saves.
pub trait Linear:
    Copy
    + Debug
    + Default
    + PartialEq
    + Send
    + Sync
    + Serialize
    + DeserializeOwned
    + Add<Output = Self>
    + Sub<Output = Self>
    + Neg<Output = Self>
    + Mul<f64, Output = Self>
    + AddAssign
    + SubAssign
    + 'static
{
}

impl<T> Linear for T where
    T: Copy
        + Debug
        + Default
        + PartialEq
        + Send
        + Sync
        + Serialize
        + DeserializeOwned
        + Add<Output = T>
        + Sub<Output = T>
        + Neg<Output = T>
        + Mul<f64, Output = T>
        + AddAssign
        + SubAssign
        + 'static
{
}

/// Operations every position/force vector supports.
pub trait Vector: Linear {
    /// The zero vector.
    const ZERO: Self;
    /// Scalar product.
    fn dot(self, other: Self) -> f64;
    /// Component `k` (0 = x, flow; 1 = y, gradient; 2 = z, vorticity).
    fn get(self, k: usize) -> f64;
    /// Sets component `k`.
    fn set(&mut self, k: usize, value: f64);
    /// Whether every component is finite.
    fn is_finite(self) -> bool;
    /// Squared length.
    #[inline]
    fn length_squared(self) -> f64 {
        self.dot(self)
    }
}

impl Vector for DVec2 {
    const ZERO: Self = DVec2::ZERO;
    #[inline]
    fn dot(self, other: Self) -> f64 {
        DVec2::dot(self, other)
    }
    #[inline]
    fn get(self, k: usize) -> f64 {
        self[k]
    }
    #[inline]
    fn set(&mut self, k: usize, value: f64) {
        self[k] = value;
    }
    #[inline]
    fn is_finite(self) -> bool {
        DVec2::is_finite(self)
    }
}

impl Vector for DVec3 {
    const ZERO: Self = DVec3::ZERO;
    #[inline]
    fn dot(self, other: Self) -> f64 {
        DVec3::dot(self, other)
    }
    #[inline]
    fn get(self, k: usize) -> f64 {
        self[k]
    }
    #[inline]
    fn set(&mut self, k: usize, value: f64) {
        self[k] = value;
    }
    #[inline]
    fn is_finite(self) -> bool {
        DVec3::is_finite(self)
    }
}

/// Angular quantities: a scalar (z component) in 2D, a vector in 3D.
pub trait Angular: Linear {
    /// Zero angular quantity.
    const ZERO: Self;
    /// The z component (the vorticity axis of simple shear).
    fn z(self) -> f64;
    /// Whether every component is finite.
    fn is_finite(self) -> bool;
    /// Scalar product (the power of a torque on a spin).
    fn dot(self, other: Self) -> f64;
}

impl Angular for f64 {
    const ZERO: Self = 0.0;
    #[inline]
    fn z(self) -> f64 {
        self
    }
    #[inline]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline]
    fn dot(self, other: Self) -> f64 {
        self * other
    }
}

impl Angular for DVec3 {
    const ZERO: Self = DVec3::ZERO;
    #[inline]
    fn z(self) -> f64 {
        self.z
    }
    #[inline]
    fn is_finite(self) -> bool {
        DVec3::is_finite(self)
    }
    #[inline]
    fn dot(self, other: Self) -> f64 {
        DVec3::dot(self, other)
    }
}

/// How far [`Space::spine_gap_squared`]'s distance may exceed the true one, relative to the
/// spines' half lengths (the spine routine takes nearly parallel spines' closest points at
/// the middle of their overlap, which overshoots by at most about `1e-5` of it).
pub const SPINE_GAP_SLACK: f64 = 1e-4;

/// A spatial dimension: its vector, orientation and tensor types and the few operations that
/// differ between 2D and 3D.
pub trait Space: Copy + Debug + Default + PartialEq + Send + Sync + 'static {
    /// Number of dimensions.
    const DIM: usize;
    /// Positions, velocities, forces.
    type Vector: Vector;
    /// Angular velocities and torques.
    type Angular: Angular;
    /// Orientation of a body.
    type Orientation: Copy
        + Debug
        + Default
        + PartialEq
        + Send
        + Sync
        + Serialize
        + DeserializeOwned
        + 'static;
    /// Second-rank tensors (stress, nematic order).
    type Tensor: Copy + Debug + Default + Send + Sync + 'static;
    /// Rigid-body inertia in the body frame: the moment about z (2D), the principal moments
    /// about the body axes (3D).
    type Inertia: Copy + Debug + Default + PartialEq + Send + Sync + 'static;

    /// `a x b` (the z component in 2D).
    fn cross(a: Self::Vector, b: Self::Vector) -> Self::Angular;
    /// `w x r`: velocity of a point at `r` on a body turning at `w`.
    fn angular_cross(w: Self::Angular, r: Self::Vector) -> Self::Vector;
    /// The body's symmetry axis (unit) in the lab frame.
    fn axis(q: &Self::Orientation) -> Self::Vector;
    /// The squared distance between two segments centered on `d` and on the origin, along
    /// unit axes `ui` and `uj`, of half lengths `hi` and `hj` (the spines of two particles
    /// whose center separation is `d`): the distance is at least the true one and at most
    /// [`SPINE_GAP_SLACK`]` * (hi + hj)` more. Zero where there is no such routine (3D):
    /// every pair then counts as near.
    fn spine_gap_squared(
        d: Self::Vector,
        ui: Self::Vector,
        hi: f64,
        uj: Self::Vector,
        hj: f64,
    ) -> f64;
    /// The largest `weight[k] |axis(orient[k]) - reference[k]|^2` (0 for none; a NaN is not
    /// counted: the integrators' finite checks stop a run on it).
    fn max_turn_squared(
        orient: &[Self::Orientation],
        reference: &[Self::Vector],
        weight: &[f64],
    ) -> f64 {
        let turns = orient.iter().zip(reference).zip(weight);
        turns.fold(0.0, |m, ((q, &u0), &w)| {
            m.max(w * (Self::axis(q) - u0).length_squared())
        })
    }
    /// The largest `weight[k] |omega[k]|^2` (0 for none; a NaN is not counted).
    fn max_spin_squared(omega: &[Self::Angular], weight: &[f64]) -> f64 {
        let spins = omega.iter().zip(weight);
        spins.fold(0.0, |m, (&w, &h)| m.max(h * w.dot(w)))
    }
    /// Turns an orientation by the rotation vector `w dt` (exact for a constant `w`).
    fn rotate(q: &Self::Orientation, rotation: Self::Angular) -> Self::Orientation;
    /// Turns every `q[k]` by `w[k] dt` into `out[k]`: [`rotate`](Self::rotate) for each
    /// particle, bitwise (a dimension may turn several at once).
    fn rotate_all(
        q: &[Self::Orientation],
        w: &[Self::Angular],
        dt: f64,
        out: &mut [Self::Orientation],
    ) {
        for ((o, q), w) in out.iter_mut().zip(q).zip(w) {
            *o = Self::rotate(q, *w * dt);
        }
    }
    /// Whether every `force[k]` and `torque[k]` holds only finite numbers.
    fn all_finite(force: &[Self::Vector], torque: &[Self::Angular]) -> bool {
        let mut finite = true;
        for (f, t) in force.iter().zip(torque) {
            finite &= f.is_finite() & t.is_finite();
        }
        finite
    }
    /// The largest `|v[k]|^2`, 0 for none (NaN entries ignored, as `f64::max` does).
    fn max_length_squared(v: &[Self::Vector]) -> f64 {
        v.iter().map(|v| v.length_squared()).fold(0.0, f64::max)
    }
    /// The largest squared non-affine displacement of `pos[k]` from `reference[k]` (taken
    /// at strain `from`): `min_image(pos - affine_map(reference, from))`, 0 for none. A bound
    /// for the neighbor list, so a dimension may round it differently.
    fn max_displacement_squared(
        geom: &crate::sim_box::Geometry<Self>,
        pos: &[Self::Vector],
        reference: &[Self::Vector],
        from: f64,
    ) -> f64 {
        use crate::sim_box::Flow;
        let mut max2: f64 = 0.0;
        match geom.flow {
            Flow::Pure(_) => {
                for (r, r0) in pos.iter().zip(reference) {
                    let d2 = geom
                        .min_image(*r - geom.affine_map(*r0, from))
                        .0
                        .length_squared();
                    max2 = max2.max(d2);
                }
            }
            // The flow's match taken once: the loop then has no branch but the maximum.
            Flow::None | Flow::Simple(_) => {
                let shear = match geom.flow {
                    Flow::Simple(_) => geom.strain - from,
                    _ => 0.0,
                };
                for (r, r0) in pos.iter().zip(reference) {
                    let mut mapped = *r0;
                    mapped.set(0, r0.get(0) + shear * r0.get(1));
                    let d2 = geom.min_image(*r - mapped).0.length_squared();
                    max2 = if d2 > max2 { d2 } else { max2 };
                }
            }
        }
        max2
    }
    /// The particle that moved most beyond the host flow, relative to its size, from
    /// `before` (positions at strain `from`) to `pos`: the largest
    /// `|min_image(pos[k] - affine_map(before[k], from))| / size[k]` and its `k`, the first of
    /// equals, a NaN over any number and the last NaN over the others; `(0, 0)` for none.
    /// Every dimension gives these exact numbers (the step's health check reports them).
    fn largest_move(
        geom: &crate::sim_box::Geometry<Self>,
        pos: &[Self::Vector],
        before: &[Self::Vector],
        from: f64,
        size: &[f64],
    ) -> (f64, usize) {
        scalar_largest_move(geom, pos, before, from, size, 0)
    }
    /// Whether the orientation holds only finite numbers.
    fn orientation_is_finite(q: &Self::Orientation) -> bool;
    /// The dyad `a b^T`.
    fn outer(a: Self::Vector, b: Self::Vector) -> Self::Tensor;
    /// The identity tensor.
    fn identity() -> Self::Tensor;
    /// Tensor sum.
    fn tensor_add(a: Self::Tensor, b: Self::Tensor) -> Self::Tensor;
    /// Tensor times scalar.
    fn tensor_scale(a: Self::Tensor, s: f64) -> Self::Tensor;
    /// Component (row, column).
    fn tensor_get(a: &Self::Tensor, row: usize, col: usize) -> f64;
    /// Sets component (row, column), bit for bit (checkpoints rebuild tensors with it).
    fn tensor_set(a: &mut Self::Tensor, row: usize, col: usize, value: f64);
    /// Largest eigenvalue of a symmetric tensor and its unit eigenvector.
    fn max_eigen(a: &Self::Tensor) -> (f64, Self::Vector);
    /// Volume (area in 2D) of a box with these side lengths.
    fn volume(sides: Self::Vector) -> f64;
    /// Polar angle of the point `arm` (relative to a particle's center) from the particle's
    /// `axis`: in `[0, 2 pi)` counter-clockwise in 2D, in `[0, pi]` in 3D.
    fn polar_angle(axis: Self::Vector, arm: Self::Vector) -> f64;
    /// A vector with every component `v`.
    fn splat(v: f64) -> Self::Vector;

    /// Angular momentum `I w` of a body of inertia `inertia` at orientation `q` (the inertia
    /// rotated to the lab frame; `w` and the result in the lab frame).
    fn angular_momentum(
        inertia: &Self::Inertia,
        q: &Self::Orientation,
        w: Self::Angular,
    ) -> Self::Angular;
    /// Angular velocity `I^-1 L` of a body with lab-frame angular momentum `l`.
    fn angular_velocity(
        inertia: &Self::Inertia,
        q: &Self::Orientation,
        l: Self::Angular,
    ) -> Self::Angular;
    /// Angular acceleration `I^-1 (tau - w x (I w))` in the lab frame: Euler's equations,
    /// with the gyroscopic term (which vanishes in 2D).
    fn angular_acceleration(
        inertia: &Self::Inertia,
        q: &Self::Orientation,
        w: Self::Angular,
        torque: Self::Angular,
    ) -> Self::Angular;

    /// The turn of velocity Verlet's predictor for every particle `k`: with
    /// `w_dot = angular_acceleration(I, q, w, tau)`, `q_new = rotate(q, (w + w_dot dt/2) dt)`,
    /// `l_half = angular_momentum(I, q, w) + tau dt/2` and
    /// `w_pred = angular_velocity(I, q_new, l_half + tau dt/2)`. A dimension may turn several
    /// particles at once, bitwise these functions' results.
    #[allow(clippy::too_many_arguments)]
    fn verlet_turn(
        inertia: &[Self::Inertia],
        q: &[Self::Orientation],
        w: &[Self::Angular],
        tau: &[Self::Angular],
        half_dt: f64,
        dt: f64,
        q_new: &mut [Self::Orientation],
        l_half: &mut [Self::Angular],
        w_pred: &mut [Self::Angular],
    ) {
        for k in 0..q.len() {
            let (i, w, tau) = (&inertia[k], w[k], tau[k]);
            let w_dot = Self::angular_acceleration(i, &q[k], w, tau);
            let qn = Self::rotate(&q[k], (w + w_dot * half_dt) * dt);
            let lh = Self::angular_momentum(i, &q[k], w) + tau * half_dt;
            q_new[k] = qn;
            l_half[k] = lh;
            w_pred[k] = Self::angular_velocity(i, &qn, lh + tau * half_dt);
        }
    }

    /// [`HarmonicRepulsion`](crate::forces::HarmonicRepulsion) of stiffness `k_e`, then
    /// [`ContactDamping`](crate::damping::ContactDamping) of coefficient `k_d` on `contacts`
    /// (their forces zero), then the per-particle sums, energy, virial and deepest contact
    /// into `acc` (zeroed), bitwise the general pipeline, if this dimension has such a sweep;
    /// `false` (nothing done) otherwise. Without `totals` it may leave energy and virial
    /// zero and set `acc.totals_pending` (see [`Accumulators`](crate::forces::Accumulators)).
    fn harmonic_damping_sums(
        _cfg: &crate::forces::Configuration<Self>,
        _k_e: f64,
        _k_d: f64,
        _contacts: &mut [crate::contact::Contact<Self>],
        _acc: &mut crate::forces::Accumulators<Self>,
        _totals: bool,
    ) -> bool {
        false
    }

    /// Velocity Verlet's translational predictor for every particle, with the measures asked
    /// for: [`predict_scalar`](crate::integrate::verlet::predict_scalar), bitwise (a
    /// dimension may move several particles at once).
    fn verlet_predict(
        p: crate::integrate::verlet::Predict<'_, Self>,
        out: crate::integrate::verlet::Predicted<'_, Self>,
    ) -> (f64, (f64, usize)) {
        crate::integrate::verlet::predict_scalar(p, out)
    }

    /// The angular velocities of velocity Verlet's corrector:
    /// `w[k] = angular_velocity(I, q, l_half + tau dt/2)` for every particle, bitwise (a
    /// dimension may compute several at once).
    fn verlet_spin(
        inertia: &[Self::Inertia],
        q: &[Self::Orientation],
        l_half: &[Self::Angular],
        tau: &[Self::Angular],
        half_dt: f64,
        w: &mut [Self::Angular],
    ) {
        for k in 0..q.len() {
            w[k] = Self::angular_velocity(&inertia[k], &q[k], l_half[k] + tau[k] * half_dt);
        }
    }
}

/// The scalar rule of [`Space::largest_move`] over particles numbered from `first`: the
/// default of every dimension, and the rule the 2D lanes reproduce bit for bit.
pub fn scalar_largest_move<S: Space>(
    geom: &crate::sim_box::Geometry<S>,
    pos: &[S::Vector],
    before: &[S::Vector],
    from: f64,
    size: &[f64],
    first: usize,
) -> (f64, usize) {
    let mut worst = (0.0f64, first);
    for (k, ((r, r0), s)) in pos.iter().zip(before).zip(size).enumerate() {
        let (d, _) = geom.min_image(*r - geom.affine_map(*r0, from));
        let frac = d.length_squared().sqrt() / s;
        if frac > worst.0 || frac.is_nan() {
            worst = (frac, first + k);
        }
    }
    worst
}

mod three;
mod two;

pub use three::Space3;
pub(crate) use two::SMALL_ANGLE;
pub use two::{Angle2, Space2};

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DMat2, DMat3, DQuat};

    #[test]
    fn rotation_by_small_angles_matches_trigonometry() {
        let mut q = Angle2::new(0.3);
        for _ in 0..100_000 {
            q = Space2::rotate(&q, -1.7e-3);
        }
        let exact = Angle2::new(0.3 - 170.0);
        assert!((q.theta - exact.theta).abs() < 1e-9);
        assert!(
            (q.axis - exact.axis).length() < 1e-9,
            "{:?} vs {:?}",
            q,
            exact
        );
        assert!((q.axis.length() - 1.0).abs() < 1e-14);
    }

    #[test]
    fn eigen2_of_a_rotated_diagonal() {
        let angle = 0.4f64;
        let u = DVec2::new(angle.cos(), angle.sin());
        let t = Space2::outer(u, u) * 3.0 + DMat2::IDENTITY * 0.5;
        let (l, v) = Space2::max_eigen(&t);
        assert!((l - 3.5).abs() < 1e-14);
        assert!(v.dot(u).abs() > 1.0 - 1e-14);
    }

    #[test]
    fn eigen3_of_a_rotated_diagonal() {
        let q = DQuat::from_euler(glam::EulerRot::ZYX, 0.3, -0.7, 1.1);
        let r = DMat3::from_quat(q);
        let t = r * DMat3::from_diagonal(DVec3::new(0.2, 1.5, -0.4)) * r.transpose();
        let (l, v) = Space3::max_eigen(&t);
        assert!((l - 1.5).abs() < 1e-13);
        assert!(v.dot(r.col(1)).abs() > 1.0 - 1e-13);
    }

    #[test]
    fn lab_frame_inertia_is_the_rotated_body_tensor() {
        let q = DQuat::from_euler(glam::EulerRot::ZYX, 0.3, -0.7, 1.1);
        let inertia = DVec3::new(0.2, 0.5, 0.7);
        let r = DMat3::from_quat(q);
        let lab = r * DMat3::from_diagonal(inertia) * r.transpose();
        let w = DVec3::new(0.4, -1.3, 0.6);
        let tau = DVec3::new(-0.2, 0.1, 0.9);
        let l = Space3::angular_momentum(&inertia, &q, w);
        assert!((l - lab * w).length() < 1e-14);
        assert!((Space3::angular_velocity(&inertia, &q, l) - w).length() < 1e-14);
        // Euler: I dw/dt = tau - w x (I w).
        let w_dot = Space3::angular_acceleration(&inertia, &q, w, tau);
        assert!((lab * w_dot - (tau - w.cross(lab * w))).length() < 1e-14);
        assert_eq!(
            Space2::angular_acceleration(&2.0, &Angle2::new(0.3), 5.0, 3.0),
            1.5
        );
    }

    #[test]
    fn cross_products_agree_with_3d() {
        let a = DVec2::new(0.3, -1.2);
        let b = DVec2::new(2.0, 0.7);
        assert_eq!(Space2::cross(a, b), a.extend(0.0).cross(b.extend(0.0)).z);
        let w = 0.9;
        let v = Space2::angular_cross(w, a);
        let v3 = DVec3::new(0.0, 0.0, w).cross(a.extend(0.0));
        assert!((v - v3.truncate()).length() < 1e-15);
    }
}
