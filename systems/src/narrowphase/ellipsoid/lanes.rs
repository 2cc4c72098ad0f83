//! The common case of [`perram_wertheim_from`] for several pairs at once, on lanes: four
//! with AVX ([`F4`](crate::lanes::F4), chosen at run time by the caller), two ([`F2`])
//! elsewhere, with the same bits on both.
//!
//! In a simulation nearly every call is warm-started so close to `lambda*` that the first
//! Newton step is already small enough for the third-order finish: one factorisation, no
//! bracket updates beyond the first, no bisection. This module computes exactly that path,
//! with the same operations in the same order as the scalar kernel (lanes are the IEEE
//! operations of each lane, no fused multiply-add), so where it applies its results are the
//! scalar kernel's to the last bit. A lane whose start is unusable, whose separation is
//! degenerate or whose first step is not accepted for the finish is flagged, and the caller
//! runs the scalar kernel on that pair instead. What the lanes buy is the packed divisions
//! and square roots (seven and two per pair) and a half or a quarter of the arithmetic
//! instructions.

use super::{PwContact, MAX_ITER, POLISH_TOL};
#[cfg(test)]
use crate::lanes::F2;
use crate::lanes::{Lanes, V3};
use glam::{DMat3, DVec3};

/// The upper triangles of symmetric matrices, one per lane (the scalar kernel's `Sym3`).
#[derive(Clone, Copy)]
struct S3<L> {
    xx: L,
    xy: L,
    xz: L,
    yy: L,
    yz: L,
    zz: L,
}

impl<L: Lanes> S3<L> {
    /// The matrices' upper triangles, each entry above the diagonal read below it
    /// (`x_axis.y` for `y_axis.x`, and so on) where that lets two neighbours be loaded
    /// together: the same bits for the symmetric matrices the kernel is given (the inverse
    /// shape matrices are symmetric to the last bit by construction).
    #[inline(always)]
    fn new(m: &[&DMat3]) -> Self {
        // SAFETY: each pointer is to the first of two adjacent numbers of a matrix.
        let (xx, xy) = unsafe { L::load_pairs(|l| &m[l].x_axis.x as *const f64) };
        let (yy, yz) = unsafe { L::load_pairs(|l| &m[l].y_axis.y as *const f64) };
        S3 {
            xx,
            xy,
            xz: L::from_fn(|l| m[l].x_axis.z),
            yy,
            yz,
            zz: L::from_fn(|l| m[l].z_axis.z),
        }
    }

    #[inline(always)]
    fn mul_vec(&self, v: V3<L>) -> V3<L> {
        V3 {
            x: self.xx * v.x + self.xy * v.y + self.xz * v.z,
            y: self.xy * v.x + self.yy * v.y + self.yz * v.z,
            z: self.xz * v.x + self.yz * v.y + self.zz * v.z,
        }
    }

    #[inline(always)]
    fn sub(&self, o: &Self) -> Self {
        S3 {
            xx: self.xx - o.xx,
            xy: self.xy - o.xy,
            xz: self.xz - o.xz,
            yy: self.yy - o.yy,
            yz: self.yz - o.yz,
            zz: self.zz - o.zz,
        }
    }

    #[inline(always)]
    fn lerp(&self, t: L, o: &Self) -> Self {
        let u = L::splat(1.0) - t;
        S3 {
            xx: u * self.xx + t * o.xx,
            xy: u * self.xy + t * o.xy,
            xz: u * self.xz + t * o.xz,
            yy: u * self.yy + t * o.yy,
            yz: u * self.yz + t * o.yz,
            zz: u * self.zz + t * o.zz,
        }
    }
}

/// The scalar kernel's `Ldlt`, one per lane.
#[derive(Clone, Copy)]
struct Ldlt2<L> {
    l21: L,
    l31: L,
    l32: L,
    inv_d: V3<L>,
}

impl<L: Lanes> Ldlt2<L> {
    #[inline(always)]
    fn new(y: &S3<L>) -> Self {
        let one = L::splat(1.0);
        let inv_d1 = one / y.xx;
        let l21 = y.xy * inv_d1;
        let l31 = y.xz * inv_d1;
        let d2 = y.yy - l21 * y.xy;
        let inv_d2 = one / d2;
        let l32 = (y.yz - l31 * y.xy) * inv_d2;
        let d3 = y.zz - l31 * y.xz - l32 * l32 * d2;
        Ldlt2 {
            l21,
            l31,
            l32,
            inv_d: V3 {
                x: inv_d1,
                y: inv_d2,
                z: one / d3,
            },
        }
    }

    #[inline(always)]
    fn forward(&self, v: V3<L>) -> V3<L> {
        let z1 = v.x;
        let z2 = v.y - self.l21 * z1;
        let z3 = v.z - self.l31 * z1 - self.l32 * z2;
        V3 {
            x: z1,
            y: z2,
            z: z3,
        }
    }

    #[inline(always)]
    fn backward(&self, z: V3<L>) -> V3<L> {
        let w = z.mul(self.inv_d);
        let x3 = w.z;
        let x2 = w.y - self.l32 * x3;
        let x1 = w.x - self.l21 * x2 - self.l31 * x3;
        V3 {
            x: x1,
            y: x2,
            z: x3,
        }
    }

    #[inline(always)]
    fn quad(&self, z: V3<L>) -> L {
        z.mul(z).dot(self.inv_d)
    }
}

/// [`perram_wertheim_lanes`] on two lanes.
#[cfg(test)]
pub(crate) fn perram_wertheim_pair(
    a: [&DMat3; 2],
    r: [DVec3; 2],
    c: [&DMat3; 2],
    lambda0: [f64; 2],
) -> [Option<PwContact>; 2] {
    let out = perram_wertheim_lanes::<F2>(&a, &r, &c, &lambda0);
    [out[0], out[1]]
}

/// [`perram_wertheim_from`](super::perram_wertheim_from)`(DVec3::ZERO, a[l], r[l], c[l],
/// lambda0[l])` for lanes `l < L::N` (each slice holds at least `L::N` entries; the answers
/// past `L::N` are `None`), where the scalar kernel would take its common path; `None` for a
/// lane where it would not (the caller then runs the scalar kernel). Where it returns a
/// contact, it is the scalar kernel's to the last bit, whatever the width.
#[inline(always)]
pub(crate) fn perram_wertheim_lanes<L: Lanes>(
    a: &[&DMat3],
    r: &[DVec3],
    c: &[&DMat3],
    lambda0: &[f64],
) -> [Option<PwContact>; 4] {
    let one = L::splat(1.0);
    let a = S3::<L>::new(a);
    let c = S3::<L>::new(c);
    // `r = rj - ri` with `ri = 0`: subtracting +0 changes no bit, so `r` is taken as it is.
    let r = V3::<L>::new(r);
    let lambda = L::from_fn(|l| lambda0[l]);
    // The scalar kernel's early return (`hi2 <= 0`) and its choice of start: a lane must pass
    // both, else the scalar kernel decides (a NaN fails every test here, as there).
    let hi2 = r.dot(a.mul_vec(r));
    let mut ok = hi2.gt(L::zero()) & lambda.gt(L::splat(1e-6)) & lambda.lt(L::splat(1.0 - 1e-6));

    let d = c.sub(&a);
    let fac = Ldlt2::new(&a.lerp(lambda, &c));
    let z = fac.forward(r);
    let g = fac.quad(z);
    let x = fac.backward(z);
    let ax = a.mul_vec(x);
    let cx = c.mul_vec(x);
    let (xax, xcx) = (x.dot(ax), x.dot(cx));
    let dx = cx.sub(ax);
    let xdx = xcx - xax;
    let u = fac.forward(dx);
    let dyd = fac.quad(u);
    let m = one - lambda;
    let l1 = lambda * m;
    let s = one - L::splat(2.0) * lambda;
    let f1 = m * m * xax - lambda * lambda * xcx;
    let f2 = L::splat(-2.0) * g - L::splat(2.0) * s * xdx + L::splat(2.0) * l1 * dyd;

    // The bracket after the first evaluation: `[lambda, 1]` if `F' > 0` there, else `[0, lambda]`.
    let rising = f1.gt(L::zero());
    let lo = L::select(rising, lambda, L::zero());
    let hi = L::select(rising, one, lambda);
    let step = -f1 / f2;
    let next = lambda + step;
    // The scalar test `f2 < 0 && lo <= next <= hi`, then `|step| < POLISH_TOL min(lambda, m)`
    // (written as two comparisons: equal to `abs` for every input, NaN included). The scalar
    // kernel's `iter >= MAX_ITER` cannot hold at the first iteration.
    const { assert!(MAX_ITER > 1) };
    let tol = L::splat(POLISH_TOL) * lambda.min(m);
    ok = ok & f2.lt(L::zero()) & next.ge(lo) & hi.ge(next) & step.lt(tol) & (-step).lt(tol);
    if ok.bitmask() == 0 {
        return [None; 4];
    }

    // The third-order finish, as in the scalar kernel.
    let y = fac.backward(u);
    let dy = d.mul_vec(y);
    let y2 = fac.backward(fac.forward(dy));
    let g3 = L::splat(-6.0) * y.dot(dy);
    let f3 = l1 * g3 + L::splat(6.0) * s * dyd + L::splat(6.0) * xdx;
    let raw = step - L::splat(0.5) * f3 / f2 * step * step;
    // `clamp(lo - lambda, hi - lambda)`: Rust's clamp of an ordered range.
    let (min, max) = (lo - lambda, hi - lambda);
    let step = L::select(raw.lt(min), min, raw);
    let step = L::select(step.gt(max), max, step);
    let lambda = lambda + step;
    let x = x.sub(y.scale(step)).add(y2.scale(step * step));
    let f0 = l1 * g;
    let delta2 = f0 + step * (f1 + step * (L::splat(0.5) * f2 + step * f3 / L::splat(6.0)));

    let delta = delta2.sqrt();
    let from_i = V3 {
        x: L::zero(),
        y: L::zero(),
        z: L::zero(),
    }
    .add(a.mul_vec(x).scale(one - lambda));
    let from_j = r.sub(c.mul_vec(x).scale(lambda));
    let point = V3::select(L::splat(0.5).ge(lambda), from_i, from_j);
    let normal = x.neg().scale(one / x.dot(x).sqrt());
    let grad_i = x.scale(-(delta / r.dot(x)));

    let mut out = [None; 4];
    for (l, slot) in out.iter_mut().enumerate().take(L::N) {
        if ok.is_set(l) {
            *slot = Some(PwContact {
                delta: delta.lane(l),
                lambda: lambda.lane(l),
                point: point.lane(l),
                normal: normal.lane(l),
                grad_i: grad_i.lane(l),
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::{inverse_shape_matrix, perram_wertheim_from};
    use super::*;
    use glam::DQuat;

    fn bits(c: &PwContact) -> [u64; 11] {
        let v = |v: DVec3| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
        let (p, n, g) = (v(c.point), v(c.normal), v(c.grad_i));
        [
            c.delta.to_bits(),
            c.lambda.to_bits(),
            p[0],
            p[1],
            p[2],
            n[0],
            n[1],
            n[2],
            g[0],
            g[1],
            g[2],
        ]
    }

    /// Random pairs of unequal ellipsoids, overlapping or not, started from their own
    /// `lambda*` nudged by various amounts (most within the finish's reach, some beyond) and
    /// from unusable starts: every lane the kernel answers equals the scalar kernel bit for
    /// bit, and the common case is answered in most lanes.
    #[test]
    fn lanes_are_the_scalar_kernel_bit_for_bit() {
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        let mut unif = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut answered, mut total) = (0, 0);
        for case in 0..4000 {
            let pair = |unif: &mut dyn FnMut() -> f64| {
                let mut quat = || {
                    DQuat::from_xyzw(unif() - 0.5, unif() - 0.5, unif() - 0.5, unif() - 0.5)
                        .normalize()
                };
                let (qi, qj) = (quat(), quat());
                let alpha = [0.0, 0.2, 0.7, 2.0][case % 4];
                let scale_j = [1.0, 1.4, 0.7][case % 3];
                let bi = crate::components::Ellipsoid::from_alpha(1.0, alpha).semi_axes;
                let bj = crate::components::Ellipsoid::from_alpha(scale_j, alpha).semi_axes;
                let (ai, aj) = (inverse_shape_matrix(qi, bi), inverse_shape_matrix(qj, bj));
                let r = DVec3::new(unif() - 0.5, unif() - 0.5, unif() - 0.5) * 2.5;
                let exact = perram_wertheim_from(DVec3::ZERO, ai, r, aj, f64::NAN).lambda;
                let nudge = [0.0, 1e-9, -1e-7, 3e-6, -2e-5, 1e-4, -3e-3, 0.3][(case / 4) % 8];
                let start = match case % 29 {
                    0 => f64::NAN,
                    1 => 0.0,
                    2 => 1.0,
                    _ => exact + nudge,
                };
                (ai, aj, r, start)
            };
            let p0 = pair(&mut unif);
            let p1 = pair(&mut unif);
            let lanes =
                perram_wertheim_pair([&p0.0, &p1.0], [p0.2, p1.2], [&p0.1, &p1.1], [p0.3, p1.3]);
            for (lane, p) in lanes.iter().zip([p0, p1]) {
                total += 1;
                let scalar = perram_wertheim_from(DVec3::ZERO, p.0, p.2, p.1, p.3);
                if let Some(c) = lane {
                    answered += 1;
                    assert_eq!(bits(c), bits(&scalar), "case {case}: {c:?} vs {scalar:?}");
                }
            }
        }
        // Starts within about 1e-5 of lambda* (five of the eight nudges) are the common case.
        assert!(answered * 2 > total, "{answered} of {total}");
    }

    /// Four AVX lanes answer exactly as two: the same cases as
    /// [`lanes_are_the_scalar_kernel_bit_for_bit`], four pairs at a time, each answer bitwise
    /// the scalar kernel's and answered where two lanes answer.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn four_lanes_are_two_lanes() {
        if !std::is_x86_feature_detected!("avx") {
            return;
        }
        // SAFETY: the CPU runs AVX.
        unsafe { four_lanes_avx() }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn four_lanes_avx() {
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut unif = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut answered = 0;
        for case in 0..2000 {
            let mut cases = Vec::new();
            for k in 0..4 {
                let mut quat = || {
                    DQuat::from_xyzw(unif() - 0.5, unif() - 0.5, unif() - 0.5, unif() - 0.5)
                        .normalize()
                };
                let (qi, qj) = (quat(), quat());
                let alpha = [0.0, 0.2, 0.7, 2.0][(case + k) % 4];
                let bi = crate::components::Ellipsoid::from_alpha(1.0, alpha).semi_axes;
                let bj = crate::components::Ellipsoid::from_alpha(1.4, alpha).semi_axes;
                let (ai, aj) = (inverse_shape_matrix(qi, bi), inverse_shape_matrix(qj, bj));
                let r = DVec3::new(unif() - 0.5, unif() - 0.5, unif() - 0.5) * 2.5;
                let exact = perram_wertheim_from(DVec3::ZERO, ai, r, aj, f64::NAN).lambda;
                let nudge = [0.0, 1e-9, -1e-7, 3e-6, -2e-5, 1e-4, -3e-3, 0.3][(case + k) % 8];
                let start = if (case + k) % 23 == 0 {
                    f64::NAN
                } else {
                    exact + nudge
                };
                cases.push((ai, aj, r, start));
            }
            let a: Vec<&DMat3> = cases.iter().map(|p| &p.0).collect();
            let c: Vec<&DMat3> = cases.iter().map(|p| &p.1).collect();
            let r: Vec<DVec3> = cases.iter().map(|p| p.2).collect();
            let st: Vec<f64> = cases.iter().map(|p| p.3).collect();
            let four = perram_wertheim_lanes::<crate::lanes::F4>(&a, &r, &c, &st);
            for half in 0..2 {
                let k = 2 * half;
                let two = perram_wertheim_lanes::<F2>(&a[k..], &r[k..], &c[k..], &st[k..]);
                for l in 0..2 {
                    let scalar = perram_wertheim_from(
                        DVec3::ZERO,
                        *a[k + l],
                        r[k + l],
                        *c[k + l],
                        st[k + l],
                    );
                    assert_eq!(four[k + l].is_some(), two[l].is_some(), "case {case}");
                    if let Some(got) = &four[k + l] {
                        answered += 1;
                        assert_eq!(bits(got), bits(&scalar), "case {case}");
                    }
                }
            }
        }
        assert!(answered > 4000, "{answered} of 8000");
    }

    /// A degenerate separation and unusable starts are left to the scalar kernel.
    #[test]
    fn unusual_lanes_are_declined() {
        let b = crate::components::Ellipsoid::from_alpha(1.0, 0.2).semi_axes;
        let a = inverse_shape_matrix(DQuat::IDENTITY, b);
        let r = DVec3::new(0.8, 0.1, 0.0);
        let good = perram_wertheim_from(DVec3::ZERO, a, r, a, f64::NAN).lambda;
        let out = perram_wertheim_pair([&a, &a], [DVec3::ZERO, r], [&a, &a], [good, good]);
        assert!(out[0].is_none() && out[1].is_some());
        for bad in [f64::NAN, 0.0, 1.0, 1e-7, -0.5] {
            let out = perram_wertheim_pair([&a, &a], [r, r], [&a, &a], [bad, good]);
            assert!(out[0].is_none() && out[1].is_some(), "{bad}");
        }
    }
}
