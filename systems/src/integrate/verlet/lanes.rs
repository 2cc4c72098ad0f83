//! The rotational half of velocity Verlet in 3D on lanes: several particles at a time, with
//! glam's formulas for the quaternion products written out in the same operations and the
//! same order (every lane operation is the IEEE operation, no fused multiply-add), so each
//! particle gets glam's scalar result to the last bit, on four AVX lanes or two SSE2 lanes.
//!
//! The scalar path (`Space3::angular_acceleration`, `rotate`, `angular_momentum`,
//! `angular_velocity`, each a handful of `DQuat * DVec3` products) spends most of its
//! instructions on scalar multiplies and adds and on the per-call shuffling of glam's
//! vectors; here a lane holds one particle, so the arithmetic is packed and the particles'
//! data are read and written once per step. The sine and cosine of the turn stay scalar
//! (`f64::sin_cos`, the function glam calls), one call per particle.

#[cfg(target_arch = "x86_64")]
use crate::lanes::F4;
use crate::lanes::{Lanes, F2, V3};
use glam::{DQuat, DVec3};

/// A quaternion `(x, y, z, w)`, one particle per lane.
#[derive(Clone, Copy)]
struct Q<L> {
    x: L,
    y: L,
    z: L,
    w: L,
}

impl<L: Lanes> Q<L> {
    #[inline(always)]
    fn load(q: &[DQuat], at: &[usize]) -> Self {
        Q {
            x: L::from_fn(|l| q[at[l]].x),
            y: L::from_fn(|l| q[at[l]].y),
            z: L::from_fn(|l| q[at[l]].z),
            w: L::from_fn(|l| q[at[l]].w),
        }
    }

    #[inline(always)]
    fn store(self, out: &mut [DQuat], k: usize, used: usize) {
        for l in 0..used {
            out[k + l] = DQuat::from_xyzw(
                self.x.lane(l),
                self.y.lane(l),
                self.z.lane(l),
                self.w.lane(l),
            );
        }
    }

    /// glam's `inverse` of a unit quaternion: the conjugate.
    #[inline(always)]
    fn inverse(self) -> Self {
        Q {
            x: -self.x,
            y: -self.y,
            z: -self.z,
            w: self.w,
        }
    }

    /// glam's `DQuat::mul_vec3`: `v (w^2 - b.b) + b (2 v.b) + (b x v) 2 w`, `b` the vector part.
    #[inline(always)]
    fn rotate(self, v: V3<L>) -> V3<L> {
        let b = V3 {
            x: self.x,
            y: self.y,
            z: self.z,
        };
        let two = L::splat(2.0);
        let b2 = b.dot(b);
        v.scale(self.w * self.w - b2)
            .add(b.scale(v.dot(b) * two))
            .add(b.cross(v).scale(self.w * two))
    }

    /// glam's `DQuat::mul_quat` (`self * o`).
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let (x0, y0, z0, w0) = (self.x, self.y, self.z, self.w);
        let (x1, y1, z1, w1) = (o.x, o.y, o.z, o.w);
        Q {
            x: w0 * x1 + x0 * w1 + y0 * z1 - z0 * y1,
            y: w0 * y1 - x0 * z1 + y0 * w1 + z0 * x1,
            z: w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1,
            w: w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1,
        }
    }

    /// glam's `DQuat::normalize`: each component times `1 / sqrt(q.q)`.
    #[inline(always)]
    fn normalize(self) -> Self {
        let dot = self.x * self.x + self.y * self.y + self.z * self.z + self.w * self.w;
        let r = L::splat(1.0) / dot.sqrt();
        Q {
            x: self.x * r,
            y: self.y * r,
            z: self.z * r,
            w: self.w * r,
        }
    }

    /// glam's `DQuat::from_scaled_axis`: the identity for a zero vector, else the turn by
    /// `|v|` about `v / |v|` (sine and cosine of the half angle by `f64::sin_cos`, lane by lane).
    #[inline(always)]
    fn from_scaled_axis(v: V3<L>) -> Self {
        let zero = L::zero();
        let length = v.dot(v).sqrt();
        // `length == 0.0` (false for NaN, as there): both `>=` tests hold only at zero.
        let none = length.ge(zero) & zero.ge(length);
        let axis = V3 {
            x: v.x / length,
            y: v.y / length,
            z: v.z / length,
        };
        let half = length * L::splat(0.5);
        let mut s = [0.0; 4];
        let mut c = [0.0; 4];
        for l in 0..L::N {
            (s[l], c[l]) = half.lane(l).sin_cos();
        }
        let (s, c) = (L::from_fn(|l| s[l]), L::from_fn(|l| c[l]));
        Q {
            x: L::select(none, zero, axis.x * s),
            y: L::select(none, zero, axis.y * s),
            z: L::select(none, zero, axis.z * s),
            w: L::select(none, L::splat(1.0), c),
        }
    }
}

/// `Space3::angular_velocity`: `q ((q^-1 l) / I)`.
#[inline(always)]
fn angular_velocity<L: Lanes>(inertia: V3<L>, q: Q<L>, l: V3<L>) -> V3<L> {
    q.rotate(q.inverse().rotate(l).div(inertia))
}

/// The particles of the chunk at `k`, `L::N` of them, the last one repeated past `n`.
#[inline(always)]
fn chunk<L: Lanes>(k: usize, n: usize) -> ([usize; 4], usize) {
    let mut at = [0; 4];
    for (l, a) in at.iter_mut().enumerate().take(L::N) {
        *a = (k + l).min(n - 1);
    }
    (at, L::N.min(n - k))
}

/// The predictor's turn for every particle: with `w_dot = I^-1 (tau - w x (I w))`,
/// `q_new = rotate(q, (w + w_dot dt/2) dt)`, `l_half = I w + tau dt/2` and
/// `w_pred = I'^-1 (l_half + tau dt/2)`, each bitwise the scalar `Space3` functions'.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn turn_at<L: Lanes>(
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
    let n = q.len();
    let (half, step) = (L::splat(half_dt), L::splat(dt));
    for k in (0..n).step_by(L::N) {
        let (at, used) = chunk::<L>(k, n);
        let at = &at[..L::N];
        let (i, qk, wk, tk) = (
            V3::load(inertia, at),
            Q::load(q, at),
            V3::load(w, at),
            V3::load(tau, at),
        );
        // Euler's equations in the body frame (`Space3::angular_acceleration`).
        let qi = qk.inverse();
        let wb = qi.rotate(wk);
        let tb = qi.rotate(tk);
        let w_dot = qk.rotate(tb.sub(wb.cross(i.mul(wb))).div(i));
        // `Space3::rotate(q, (w + w_dot dt/2) dt)`.
        let turn = wk.add(w_dot.scale(half)).scale(step);
        let qn = Q::from_scaled_axis(turn).mul(qk).normalize();
        // `Space3::angular_momentum(I, q, w) + tau dt/2` (its `q^-1 w` is `wb`).
        let lh = qk.rotate(i.mul(wb)).add(tk.scale(half));
        let wp = angular_velocity(i, qn, lh.add(tk.scale(half)));
        qn.store(q_new, k, used);
        lh.store(l_half, k, used);
        wp.store(w_pred, k, used);
    }
}

/// The corrector's angular velocities: `w[k] = I'^-1 (l_half[k] + tau[k] dt/2)` at `q[k]`.
#[inline(always)]
fn spin_at<L: Lanes>(
    inertia: &[DVec3],
    q: &[DQuat],
    l_half: &[DVec3],
    tau: &[DVec3],
    half_dt: f64,
    w: &mut [DVec3],
) {
    let n = q.len();
    let half = L::splat(half_dt);
    for k in (0..n).step_by(L::N) {
        let (at, used) = chunk::<L>(k, n);
        let at = &at[..L::N];
        let l = V3::load(l_half, at).add(V3::load(tau, at).scale(half));
        angular_velocity(V3::load(inertia, at), Q::load(q, at), l).store(w, k, used);
    }
}

/// [`turn_at`] on four AVX lanes.
///
/// # Safety
/// The CPU runs AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[allow(clippy::too_many_arguments)]
unsafe fn turn_avx(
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
    turn_at::<F4>(inertia, q, w, tau, half_dt, dt, q_new, l_half, w_pred)
}

/// [`spin_at`] on four AVX lanes.
///
/// # Safety
/// The CPU runs AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn spin_avx(
    inertia: &[DVec3],
    q: &[DQuat],
    l_half: &[DVec3],
    tau: &[DVec3],
    half_dt: f64,
    w: &mut [DVec3],
) {
    spin_at::<F4>(inertia, q, l_half, tau, half_dt, w)
}

/// The predictor's turn of every particle (see [`turn_at`]); all slices of one length.
#[allow(clippy::too_many_arguments)]
pub(crate) fn turn(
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
    let n = q.len();
    assert!(
        [
            inertia.len(),
            w.len(),
            tau.len(),
            q_new.len(),
            l_half.len(),
            w_pred.len()
        ]
        .iter()
        .all(|&m| m == n),
        "the turn's slices differ in length"
    );
    if n == 0 {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if crate::lanes::avx() {
        // SAFETY: the CPU runs AVX.
        return unsafe { turn_avx(inertia, q, w, tau, half_dt, dt, q_new, l_half, w_pred) };
    }
    turn_at::<F2>(inertia, q, w, tau, half_dt, dt, q_new, l_half, w_pred)
}

/// The corrector's angular velocities of every particle (see [`spin_at`]).
pub(crate) fn spin(
    inertia: &[DVec3],
    q: &[DQuat],
    l_half: &[DVec3],
    tau: &[DVec3],
    half_dt: f64,
    w: &mut [DVec3],
) {
    let n = q.len();
    assert!(
        [inertia.len(), l_half.len(), tau.len(), w.len()]
            .iter()
            .all(|&m| m == n),
        "the spin's slices differ in length"
    );
    if n == 0 {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if crate::lanes::avx() {
        // SAFETY: the CPU runs AVX.
        return unsafe { spin_avx(inertia, q, l_half, tau, half_dt, w) };
    }
    spin_at::<F2>(inertia, q, l_half, tau, half_dt, w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particle_lanes::tests::uniform;
    use crate::space::{Space, Space3};

    /// Random states of `n` particles: unit quaternions, angular velocities and torques of
    /// several scales, principal moments of the model's spread; every tenth particle at rest
    /// with no torque (the identity turn of `from_scaled_axis`).
    #[allow(clippy::type_complexity)]
    fn states(n: usize, seed: u64) -> (Vec<DVec3>, Vec<DQuat>, Vec<DVec3>, Vec<DVec3>) {
        let mut u = uniform(seed);
        let mut v3 = |s: f64| DVec3::new(u() - 0.5, u() - 0.5, u() - 0.5) * s;
        let mut inertia = Vec::new();
        let mut q = Vec::new();
        let mut w = Vec::new();
        let mut tau = Vec::new();
        for k in 0..n {
            let d = v3(1.0);
            inertia.push(DVec3::new(
                0.05 + d.x.abs(),
                0.1 + d.y.abs(),
                0.1 + d.z.abs(),
            ));
            let a = v3(2.0);
            q.push(DQuat::from_xyzw(a.x, a.y, a.z, v3(2.0).x).normalize());
            let scale = [1e-4, 0.1, 3.0][k % 3];
            if k % 10 == 9 {
                w.push(DVec3::ZERO);
                tau.push(DVec3::ZERO);
            } else {
                w.push(v3(scale));
                tau.push(v3(scale * 10.0));
            }
        }
        (inertia, q, w, tau)
    }

    fn same3(a: &[DVec3], b: &[DVec3], what: &str) {
        for (k, (x, y)) in a.iter().zip(b).enumerate() {
            for c in 0..3 {
                assert_eq!(
                    x[c].to_bits(),
                    y[c].to_bits(),
                    "{what} of particle {k}: {x} {y}"
                );
            }
        }
    }

    fn same_q(a: &[DQuat], b: &[DQuat]) {
        for (k, (x, y)) in a.iter().zip(b).enumerate() {
            let (x, y) = (x.to_array(), y.to_array());
            for c in 0..4 {
                assert_eq!(
                    x[c].to_bits(),
                    y[c].to_bits(),
                    "orientation of particle {k}"
                );
            }
        }
    }

    /// The lane turn and spin, on the widths this CPU runs, are bitwise the scalar `Space3`
    /// functions the general `Space` methods use (which glam computes), on every chunk size
    /// (counts 1 to 9 leave every remainder of two and four lanes).
    #[test]
    fn lanes_are_bitwise_the_scalar_turn() {
        for n in (1..10).chain([517]) {
            let (inertia, q, w, tau) = states(n, 0x5eed + n as u64);
            let (half_dt, dt) = (0.025, 0.05);
            // The scalar reference, as the `Space` trait's default methods compute it.
            let mut ref_q = vec![DQuat::IDENTITY; n];
            let mut ref_l = vec![DVec3::ZERO; n];
            let mut ref_w = vec![DVec3::ZERO; n];
            let mut ref_spin = vec![DVec3::ZERO; n];
            for k in 0..n {
                let w_dot = Space3::angular_acceleration(&inertia[k], &q[k], w[k], tau[k]);
                ref_q[k] = Space3::rotate(&q[k], (w[k] + w_dot * half_dt) * dt);
                ref_l[k] = Space3::angular_momentum(&inertia[k], &q[k], w[k]) + tau[k] * half_dt;
                ref_w[k] =
                    Space3::angular_velocity(&inertia[k], &ref_q[k], ref_l[k] + tau[k] * half_dt);
                // The corrector's spin at the new orientation, from a torque of its own.
                ref_spin[k] =
                    Space3::angular_velocity(&inertia[k], &ref_q[k], ref_l[k] + w[k] * half_dt);
            }
            let mut widths: Vec<&str> = vec!["two"];
            if cfg!(target_arch = "x86_64") && std::is_x86_feature_detected!("avx") {
                widths.push("dispatched");
            }
            for width in widths {
                let mut out_q = vec![DQuat::IDENTITY; n];
                let mut out_l = vec![DVec3::ZERO; n];
                let mut out_w = vec![DVec3::ZERO; n];
                let mut out_spin = vec![DVec3::ZERO; n];
                if width == "two" {
                    turn_at::<F2>(
                        &inertia, &q, &w, &tau, half_dt, dt, &mut out_q, &mut out_l, &mut out_w,
                    );
                    spin_at::<F2>(&inertia, &ref_q, &ref_l, &w, half_dt, &mut out_spin);
                } else {
                    Space3::verlet_turn(
                        &inertia, &q, &w, &tau, half_dt, dt, &mut out_q, &mut out_l, &mut out_w,
                    );
                    Space3::verlet_spin(&inertia, &ref_q, &ref_l, &w, half_dt, &mut out_spin);
                }
                same_q(&out_q, &ref_q);
                same3(&out_l, &ref_l, "half-step angular momentum");
                same3(&out_w, &ref_w, "predicted angular velocity");
                same3(&out_spin, &ref_spin, "corrected angular velocity");
            }
        }
    }

    /// A frame check beside the bitwise one: a free symmetric top (`I_x = I_y`) spinning about
    /// its body z axis keeps its spin, and turns about the lab axis it spins about, by
    /// `|w| dt`.
    #[test]
    fn a_spinning_top_turns_about_its_axis() {
        let q = DQuat::from_rotation_x(0.3);
        let axis = q * DVec3::Z;
        let w = axis * 2.0;
        let inertia = DVec3::new(0.4, 0.4, 0.7);
        let mut out_q = [DQuat::IDENTITY];
        let mut l = [DVec3::ZERO];
        let mut out_w = [DVec3::ZERO];
        let dt = 0.05;
        Space3::verlet_turn(
            &[inertia],
            &[q],
            &[w],
            &[DVec3::ZERO],
            0.5 * dt,
            dt,
            &mut out_q,
            &mut l,
            &mut out_w,
        );
        let expect = DQuat::from_axis_angle(axis, 2.0 * dt) * q;
        assert!(
            out_q[0].abs_diff_eq(expect, 1e-14),
            "{} {}",
            out_q[0],
            expect
        );
        assert!((l[0] - axis * (2.0 * 0.7)).length() < 1e-14);
        assert!((out_w[0] - w).length() < 1e-14);
    }
}
