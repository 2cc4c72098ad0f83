//! The rotational half of velocity Verlet in 3D on lanes: several particles at a time, with
//! glam's formulas for the quaternion products written out in the same operations and the
//! same order (every lane operation is the IEEE operation, no fused multiply-add), so each
//! particle gets glam's scalar result to the last bit, on four AVX lanes or two SSE2 lanes.
//!
//! The scalar path (`Space3::angular_acceleration`, `rotate`, `angular_momentum`,
//! `angular_velocity`, each a handful of `DQuat * DVec3` products) spends most of its
//! instructions on scalar multiplies and adds and on the per-call shuffling of glam's
//! vectors; here a lane holds one particle, so the arithmetic is packed and the particles'
//! data are read and written once per step. The sine and cosine of the turn's half angle are
//! series on the lanes ([`half_turn_sin_cos`], which the scalar `Space3::rotate` calls
//! too), with `f64::sin_cos` for a lane past the series' range.

use super::{predict_scalar, Predict, Predicted};
#[cfg(target_arch = "x86_64")]
use crate::lanes::F4;
use crate::lanes::{Lanes, F2, V3};
use crate::sim_box::{Flow, Geometry, ROUNDING_MAGIC};
use crate::space::Space3;
use glam::{DQuat, DVec3};

/// Below this half angle [`half_turn_sin_cos`] takes its series.
pub(crate) const SERIES_BELOW: f64 = 0.125;

/// `h.sin_cos()` for `h`, half the angle of a turn: for `|h| < 1/8` by the Taylor series of
/// `sin(h) / h` to `h^8` and of `cos(h)` to `h^10` (Horner's form, no fused multiply-add),
/// else by `f64::sin_cos`. The series' truncation is below `h^10 / 11!`, relative, at most
/// 2.3e-17 (a fifth of half an ulp) at `h = 1/8`, and far less at a step's turn (`h` about
/// 1e-5 to 1e-3 in the scenes): each result is within about one ulp of the exact value, as
/// the library's are, for about a tenth of its cost. The same operations on every lane of
/// the four-lane turn, so both give the same bits.
#[inline]
pub(crate) fn half_turn_sin_cos(h: f64) -> (f64, f64) {
    if h.abs() < SERIES_BELOW {
        let h2 = h * h;
        (h * sin_over(h2), cos_of(h2))
    } else {
        h.sin_cos()
    }
}

/// The coefficients of the series of `sin(h) / h` in `h^2` past its 1 (`-1/3!` to `1/9!`).
pub(crate) const SIN_OVER: [f64; 4] = [-1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362880.0];

/// The coefficients of the series of `cos(h)` in `h^2` past its 1 (`-1/2!` to `-1/10!`).
pub(crate) const COS: [f64; 5] = [
    -0.5,
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40320.0,
    -1.0 / 3628800.0,
];

/// `sin(h) / h` from `h2 = h^2` ([`SIN_OVER`], Horner's form).
#[inline(always)]
fn sin_over(h2: f64) -> f64 {
    let a = SIN_OVER;
    1.0 + h2 * (a[0] + h2 * (a[1] + h2 * (a[2] + h2 * a[3])))
}

/// `cos(h)` from `h2 = h^2` ([`COS`], Horner's form).
#[inline(always)]
fn cos_of(h2: f64) -> f64 {
    let a = COS;
    1.0 + h2 * (a[0] + h2 * (a[1] + h2 * (a[2] + h2 * (a[3] + h2 * a[4]))))
}

/// glam's `DQuat::from_scaled_axis` with the sine and cosine of [`half_turn_sin_cos`]: the
/// identity for a zero vector, else the turn by `|v|` about `v / |v|`.
#[inline]
pub(crate) fn from_scaled_axis(v: DVec3) -> DQuat {
    let length = v.length();
    if length == 0.0 {
        return DQuat::IDENTITY;
    }
    let axis = v / length;
    let (s, c) = half_turn_sin_cos(length * 0.5);
    let v = axis * s;
    DQuat::from_xyzw(v.x, v.y, v.z, c)
}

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

    /// [`from_scaled_axis`]: the identity for a zero vector, else the turn by `|v|`
    /// about `v / |v|` (sine and cosine of the half angle by [`half_turn_sin_cos`]).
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
        // [`half_turn_sin_cos`] lane by lane: its series on every lane, the same
        // operations, and `f64::sin_cos` for a lane past the series' range (or NaN, which
        // fails the test as there).
        let h2 = half * half;
        let k = |x: f64| L::splat(x);
        let (a, b) = (SIN_OVER, COS);
        let sin_over = k(1.0) + h2 * (k(a[0]) + h2 * (k(a[1]) + h2 * (k(a[2]) + h2 * k(a[3]))));
        let cos = k(1.0)
            + h2 * (k(b[0]) + h2 * (k(b[1]) + h2 * (k(b[2]) + h2 * (k(b[3]) + h2 * k(b[4])))));
        let (mut s, mut c) = (half * sin_over, cos);
        let below = k(SERIES_BELOW);
        // `|h| < 1/8` as two comparisons (false for NaN).
        let series = half.lt(below) & (-half).lt(below);
        if series.bitmask() != (1 << L::N) - 1 {
            let (mut sl, mut cl) = ([0.0; 4], [0.0; 4]);
            for l in 0..L::N {
                (sl[l], cl[l]) = (s.lane(l), c.lane(l));
                if !series.is_set(l) {
                    (sl[l], cl[l]) = half.lane(l).sin_cos();
                }
            }
            (s, c) = (L::from_fn(|l| sl[l]), L::from_fn(|l| cl[l]));
        }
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

/// Velocity Verlet's translational predictor in 3D on lanes (four with AVX, two SSE2 lanes
/// elsewhere): [`predict_scalar`]'s operations in its order lane by lane, the minimum image
/// as `Geometry::min_image` makes it, so the same bits. A box under pure shear (whose
/// largest move needs an exponential) takes the scalar loop. The two measures' maxima are
/// taken one particle after the other, in order, from the lanes' values, as the scalar
/// loop takes them.
pub(crate) fn predict(p: Predict<'_, Space3>, out: Predicted<'_, Space3>) -> (f64, (f64, usize)) {
    let n = p.pos.len();
    assert!(
        [p.vel.len(), p.force.len(), p.inv_mass.len(), out.pos.len()]
            .into_iter()
            .chain([out.half_vel.len(), out.vel.len()])
            .chain(p.displacement.map(|d| d.0.len()))
            .chain(p.moves.map(|m| m.0.len()))
            .all(|m| m == n),
        "the predictor's slices differ in length"
    );
    if n == 0 || matches!(p.geometry.flow, Flow::Pure(_)) {
        return predict_scalar(p, out);
    }
    #[cfg(target_arch = "x86_64")]
    if crate::lanes::avx() {
        // SAFETY: the CPU runs AVX.
        return unsafe { predict_avx(p, out) };
    }
    predict_at::<F2>(p, out)
}

/// [`predict_at`] on four lanes, compiled for AVX.
///
/// # Safety
/// The CPU runs AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn predict_avx(p: Predict<'_, Space3>, out: Predicted<'_, Space3>) -> (f64, (f64, usize)) {
    predict_at::<F4>(p, out)
}

/// `Geometry::min_image` on lanes: y first, its image moving x by the Lees-Edwards offset.
struct Image<L> {
    side: V3<L>,
    inv: V3<L>,
    le: L,
    magic: L,
}

impl<L: Lanes> Image<L> {
    #[inline(always)]
    fn new(geom: &Geometry<Space3>) -> Self {
        let v = |v: DVec3| V3 {
            x: L::splat(v.x),
            y: L::splat(v.y),
            z: L::splat(v.z),
        };
        Image {
            side: v(geom.sides),
            inv: v(geom.inv_sides),
            le: L::splat(geom.le_offset),
            magic: L::splat(ROUNDING_MAGIC),
        }
    }

    #[inline(always)]
    fn round(&self, x: L) -> L {
        (x + self.magic) - self.magic
    }

    /// The nearest image of `d`.
    #[inline(always)]
    fn of(&self, d: V3<L>) -> V3<L> {
        let ny = self.round(d.y * self.inv.y);
        let y = d.y - ny * self.side.y;
        let x = d.x - ny * self.le;
        let nx = self.round(x * self.inv.x);
        let x = x - nx * self.side.x;
        let nz = self.round(d.z * self.inv.z);
        let z = d.z - nz * self.side.z;
        V3 { x, y, z }
    }
}

/// [`predict`] on lanes `L` (`n > 0`, no pure shear).
#[inline(always)]
fn predict_at<L: Lanes>(p: Predict<'_, Space3>, out: Predicted<'_, Space3>) -> (f64, (f64, usize)) {
    let geom = p.geometry;
    let n = p.pos.len();
    let image = Image::<L>::new(geom);
    let (half_dt, dt) = (L::splat(p.half_dt), L::splat(p.dt));
    let zero = L::zero();
    // `Geometry::shift_velocity` without pure shear: `(rate shift.y, 0, 0)`, or zero.
    let rate = match geom.flow {
        Flow::Simple(rate) => Some(L::splat(rate)),
        _ => None,
    };
    // `Geometry::affine_map` from the step's start: x moves by the strain since times y
    // under simple shear, nothing moves without flow.
    let since = match geom.flow {
        Flow::Simple(_) => p.moves.map(|(_, from)| L::splat(geom.strain - from)),
        _ => None,
    };
    let mut max2: f64 = 0.0;
    let mut worst = (0.0f64, 0usize);
    for start in (0..n).step_by(L::N) {
        let used = L::N.min(n - start);
        let at: [usize; 4] = std::array::from_fn(|l| start + l.min(used - 1));
        let pos = V3::<L>::load(p.pos, &at);
        let v = V3::<L>::load(p.vel, &at);
        let acc = V3::<L>::load(p.force, &at).scale(L::from_fn(|l| p.inv_mass[at[l]]));
        let half = v.add(acc.scale(half_dt));
        let target = pos.add(half.scale(dt));
        let r = image.of(target);
        let shift = r.sub(target);
        let jump = V3 {
            x: rate.map_or(zero, |rate| rate * shift.y),
            y: zero,
            z: zero,
        };
        r.store(out.pos, start, used);
        half.add(jump).store(out.half_vel, start, used);
        v.add(acc.scale(dt)).add(jump).store(out.vel, start, used);
        if let Some((reference, shear)) = p.displacement {
            let r0 = V3::<L>::load(reference, &at);
            let mapped = V3 {
                x: r0.x + L::splat(shear) * r0.y,
                ..r0
            };
            let d = image.of(r.sub(mapped));
            let d2 = d.dot(d);
            for l in 0..used {
                let d2 = d2.lane(l);
                max2 = if d2 > max2 { d2 } else { max2 };
            }
        }
        if let Some((size, _)) = p.moves {
            let mapped = match since {
                Some(since) => V3 {
                    x: pos.x + since * pos.y,
                    ..pos
                },
                None => pos,
            };
            let d = image.of(r.sub(mapped));
            let frac = d.dot(d).sqrt() / L::from_fn(|l| size[at[l]]);
            for l in 0..used {
                let frac = frac.lane(l);
                if frac > worst.0 || frac.is_nan() {
                    worst = (frac, start + l);
                }
            }
        }
    }
    (max2, worst)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particle_lanes::tests::uniform;
    use crate::space::{Space, Space3};

    /// The series of the half angle are the sine and cosine to rounding: within one ulp of
    /// `f64::sin_cos` (itself within an ulp of the exact values) from the smallest angles to
    /// the end of their range, of either sign; past it, and for a NaN, they are `sin_cos`
    /// itself; at zero, exactly 0 and 1.
    #[test]
    fn half_turn_series_are_the_sine_and_cosine_to_rounding() {
        let ulps = |a: f64, b: f64| (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs();
        let mut u = uniform(0x5eed);
        let mut hs: Vec<f64> = (0..20000)
            .map(|_| 10f64.powf(-12.0 * u()) * 0.125)
            .collect();
        hs.extend([1e-300, 5e-324, 0.124_999_999_999_999_99, 1e-5, 3e-3]);
        let mut worst = (0, 0);
        for h in hs.iter().flat_map(|&h| [h, -h]) {
            if h.abs() >= SERIES_BELOW {
                continue;
            }
            let ((s, c), (s0, c0)) = (half_turn_sin_cos(h), h.sin_cos());
            worst = (worst.0.max(ulps(s, s0)), worst.1.max(ulps(c, c0)));
        }
        assert!(worst.0 <= 1 && worst.1 <= 1, "{worst:?} ulps");
        for h in [0.125, -0.125, 0.3, -2.0, 1e3, f64::INFINITY] {
            let ((s, c), (s0, c0)) = (half_turn_sin_cos(h), h.sin_cos());
            assert_eq!(
                (s.to_bits(), c.to_bits()),
                (s0.to_bits(), c0.to_bits()),
                "{h}"
            );
        }
        let (s, c) = half_turn_sin_cos(f64::NAN);
        assert!(s.is_nan() && c.is_nan());
        assert_eq!(half_turn_sin_cos(0.0), (0.0, 1.0));
        // On lanes, the turn of every lane is the scalar turn's bits, whether its lanes all
        // take the series, some do or none does (a zero vector and a NaN included).
        let turns = [
            DVec3::new(1e-4, -2e-4, 3e-5),
            DVec3::new(0.1, 0.2, -0.15),
            DVec3::new(0.3, 0.0, 0.0),
            DVec3::ZERO,
            DVec3::new(f64::NAN, 0.0, 1e-3),
            DVec3::new(-2.0, 1.0, 0.5),
        ];
        for a in turns {
            for b in turns {
                let q = Q::<F2>::from_scaled_axis(V3::new(&[a, b]));
                for (l, v) in [a, b].into_iter().enumerate() {
                    let want = from_scaled_axis(v).to_array().map(f64::to_bits);
                    let got = [q.x, q.y, q.z, q.w].map(|x| x.lane(l).to_bits());
                    let nan = |x: [u64; 4]| x.map(|b| f64::from_bits(b).is_nan());
                    if v.is_nan() {
                        assert_eq!(nan(got), nan(want), "{v}");
                    } else {
                        assert_eq!(got, want, "{v}");
                    }
                }
            }
        }
    }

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

    /// The lane predictor, on the widths this CPU runs, is bitwise the scalar loop: moved and
    /// wrapped positions (many across the sheared boundary), both velocities, the largest
    /// displacement and the largest move with its particle, for every chunk size, without
    /// flow, under simple shear and under pure shear (the scalar loop itself); with a NaN
    /// position (the last NaN is the largest move) and with two equal moves (the first is).
    #[test]
    fn predictor_lanes_are_the_scalar_loop() {
        use crate::sim_box::{Deformation, SimBox};
        let deformations = [
            Deformation::SimpleShear { strain_rate: 0.02 },
            Deformation::Still,
            Deformation::PureShear { strain_rate: 0.02 },
        ];
        for (case, deformation) in deformations.into_iter().enumerate() {
            for n in (1..10).chain([517]) {
                let mut u = uniform(0x9e37 + n as u64 + 1000 * case as u64);
                let mut v3 = |s: f64| DVec3::new(u() - 0.5, u() - 0.5, u() - 0.5) * s;
                let geom = SimBox::<Space3> {
                    sides: DVec3::new(6.0, 5.0, 7.0),
                    deformation,
                }
                .geometry(0.43);
                let mut pos: Vec<DVec3> = (0..n).map(|_| v3(6.0)).collect();
                let vel: Vec<DVec3> = (0..n).map(|_| v3(3.0)).collect();
                let force: Vec<DVec3> = (0..n).map(|_| v3(40.0)).collect();
                let inv_mass: Vec<f64> = (0..n).map(|k| [1.0, 0.37][k % 2]).collect();
                let mut reference: Vec<DVec3> = pos.iter().map(|&r| r + v3(0.2)).collect();
                let size: Vec<f64> = (0..n).map(|k| [1.0, 1.4][k % 2]).collect();
                if n > 5 {
                    // Particle 4 repeats particle 1: equal moves.
                    pos[4] = pos[1];
                    reference[4] = reference[1];
                }
                let mut vel = vel;
                let mut force = force;
                if n > 5 {
                    vel[4] = vel[1];
                    force[4] = force[1];
                }
                let mut inv_mass = inv_mass;
                let mut size = size;
                if n > 5 {
                    inv_mass[4] = inv_mass[1];
                    size[4] = size[1];
                }
                if n == 517 {
                    pos[300].y = f64::NAN;
                    pos[401].z = f64::NAN;
                }
                let run = |how: usize| {
                    let mut out = (
                        vec![DVec3::ZERO; n],
                        vec![DVec3::ZERO; n],
                        vec![DVec3::ZERO; n],
                    );
                    let p = Predict {
                        geometry: &geom,
                        pos: &pos,
                        vel: &vel,
                        force: &force,
                        inv_mass: &inv_mass,
                        half_dt: 0.025,
                        dt: 0.05,
                        displacement: Some((&reference[..], 0.31)),
                        moves: Some((&size[..], 0.41)),
                    };
                    let o = Predicted {
                        pos: &mut out.0,
                        half_vel: &mut out.1,
                        vel: &mut out.2,
                    };
                    let measures = match how {
                        0 => predict_scalar(p, o),
                        1 => predict(p, o),
                        _ => predict_at::<F2>(p, o),
                    };
                    (out, measures)
                };
                let (want, (want2, want_move)) = run(0);
                let widths = if matches!(deformation, Deformation::PureShear { .. }) {
                    vec![1]
                } else {
                    vec![1, 2]
                };
                for how in widths {
                    let (got, (got2, got_move)) = run(how);
                    same3(&got.0, &want.0, "position");
                    same3(&got.1, &want.1, "half-step velocity");
                    same3(&got.2, &want.2, "predicted velocity");
                    assert_eq!(got2.to_bits(), want2.to_bits(), "{n}");
                    assert_eq!(got_move.0.to_bits(), want_move.0.to_bits(), "{n}");
                    assert_eq!(got_move.1, want_move.1, "{n}");
                }
                // The cases the rule singles out do occur.
                if n == 517 {
                    assert!(want_move.0.is_nan() && want_move.1 == 401);
                    assert!(want.0.iter().any(|r| r.y.abs() > 2.0));
                }
                assert!(want2 > 0.0);
            }
        }
    }
}
