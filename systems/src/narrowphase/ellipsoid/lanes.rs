//! The common case of [`perram_wertheim_from`] for two pairs at once, on [`F2`] lanes.
//!
//! In a simulation nearly every call is warm-started so close to `lambda*` that the first
//! Newton step is already small enough for the third-order finish: one factorisation, no
//! bracket updates beyond the first, no bisection. This module computes exactly that path,
//! with the same operations in the same order as the scalar kernel (lanes are the IEEE
//! operations of each lane, no fused multiply-add), so where it applies its results are the
//! scalar kernel's to the last bit. A lane whose start is unusable, whose separation is
//! degenerate or whose first step is not accepted for the finish is flagged, and the caller
//! runs the scalar kernel on that pair instead. What the lanes buy is the packed divisions
//! and square roots (seven and two per pair) and half the arithmetic instructions.

use super::{PwContact, MAX_ITER, POLISH_TOL};
use crate::lanes::F2;
use glam::{DMat3, DVec3};

/// Three components, each two lanes.
#[derive(Clone, Copy)]
struct V3 {
    x: F2,
    y: F2,
    z: F2,
}

impl V3 {
    #[inline(always)]
    fn new(a: DVec3, b: DVec3) -> V3 {
        V3 {
            x: F2::new(a.x, b.x),
            y: F2::new(a.y, b.y),
            z: F2::new(a.z, b.z),
        }
    }

    #[inline(always)]
    fn lane(self, l: usize) -> DVec3 {
        DVec3::new(self.x.lane(l), self.y.lane(l), self.z.lane(l))
    }

    #[inline(always)]
    fn add(self, o: V3) -> V3 {
        V3 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }

    #[inline(always)]
    fn sub(self, o: V3) -> V3 {
        V3 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }

    /// `s * v` (glam's `f64 * DVec3`).
    #[inline(always)]
    fn scale(self, s: F2) -> V3 {
        V3 {
            x: s * self.x,
            y: s * self.y,
            z: s * self.z,
        }
    }

    /// Component-wise product.
    #[inline(always)]
    fn mul(self, o: V3) -> V3 {
        V3 {
            x: self.x * o.x,
            y: self.y * o.y,
            z: self.z * o.z,
        }
    }

    /// glam's order: `(x x' + y y') + z z'`.
    #[inline(always)]
    fn dot(self, o: V3) -> F2 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    #[inline(always)]
    fn neg(self) -> V3 {
        V3 {
            x: -self.x,
            y: -self.y,
            z: -self.z,
        }
    }

    #[inline(always)]
    fn select(mask: F2, a: V3, b: V3) -> V3 {
        V3 {
            x: F2::select(mask, a.x, b.x),
            y: F2::select(mask, a.y, b.y),
            z: F2::select(mask, a.z, b.z),
        }
    }
}

/// The upper triangle of two symmetric matrices (the scalar kernel's `Sym3`).
#[derive(Clone, Copy)]
struct S3 {
    xx: F2,
    xy: F2,
    xz: F2,
    yy: F2,
    yz: F2,
    zz: F2,
}

impl S3 {
    #[inline(always)]
    fn new(a: &DMat3, b: &DMat3) -> S3 {
        S3 {
            xx: F2::new(a.x_axis.x, b.x_axis.x),
            xy: F2::new(a.y_axis.x, b.y_axis.x),
            xz: F2::new(a.z_axis.x, b.z_axis.x),
            yy: F2::new(a.y_axis.y, b.y_axis.y),
            yz: F2::new(a.z_axis.y, b.z_axis.y),
            zz: F2::new(a.z_axis.z, b.z_axis.z),
        }
    }

    #[inline(always)]
    fn mul_vec(&self, v: V3) -> V3 {
        V3 {
            x: self.xx * v.x + self.xy * v.y + self.xz * v.z,
            y: self.xy * v.x + self.yy * v.y + self.yz * v.z,
            z: self.xz * v.x + self.yz * v.y + self.zz * v.z,
        }
    }

    #[inline(always)]
    fn sub(&self, o: &S3) -> S3 {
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
    fn lerp(&self, t: F2, o: &S3) -> S3 {
        let u = F2::splat(1.0) - t;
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

/// The scalar kernel's `Ldlt`, two at a time.
#[derive(Clone, Copy)]
struct Ldlt2 {
    l21: F2,
    l31: F2,
    l32: F2,
    inv_d: V3,
}

impl Ldlt2 {
    #[inline(always)]
    fn new(y: &S3) -> Self {
        let one = F2::splat(1.0);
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
    fn forward(&self, v: V3) -> V3 {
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
    fn backward(&self, z: V3) -> V3 {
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
    fn quad(&self, z: V3) -> F2 {
        z.mul(z).dot(self.inv_d)
    }
}

/// [`perram_wertheim_from`](super::perram_wertheim_from)`(DVec3::ZERO, a[l], r[l], c[l],
/// lambda0[l])` for lanes `l = 0, 1`, where the scalar kernel would take its common path;
/// `None` for a lane where it would not (the caller then runs the scalar kernel). Where it
/// returns a contact, it is the scalar kernel's to the last bit.
#[inline]
pub(crate) fn perram_wertheim_pair(
    a: [&DMat3; 2],
    r: [DVec3; 2],
    c: [&DMat3; 2],
    lambda0: [f64; 2],
) -> [Option<PwContact>; 2] {
    let one = F2::splat(1.0);
    let a = S3::new(a[0], a[1]);
    let c = S3::new(c[0], c[1]);
    // `r = rj - ri` with `ri = 0`: subtracting +0 changes no bit, so `r` is taken as it is.
    let r = V3::new(r[0], r[1]);
    let lambda = F2::new(lambda0[0], lambda0[1]);
    // The scalar kernel's early return (`hi2 <= 0`) and its choice of start: both lanes must
    // pass, else the scalar kernel decides (a NaN fails every test here, as there).
    let hi2 = r.dot(a.mul_vec(r));
    let mut ok = hi2.gt(F2::zero()) & lambda.gt(F2::splat(1e-6)) & lambda.lt(F2::splat(1.0 - 1e-6));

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
    let s = one - F2::splat(2.0) * lambda;
    let f1 = m * m * xax - lambda * lambda * xcx;
    let f2 = F2::splat(-2.0) * g - F2::splat(2.0) * s * xdx + F2::splat(2.0) * l1 * dyd;

    // The bracket after the first evaluation: `[lambda, 1]` if `F' > 0` there, else `[0, lambda]`.
    let rising = f1.gt(F2::zero());
    let lo = F2::select(rising, lambda, F2::zero());
    let hi = F2::select(rising, one, lambda);
    let step = -f1 / f2;
    let next = lambda + step;
    // The scalar test `f2 < 0 && lo <= next <= hi`, then `|step| < POLISH_TOL min(lambda, m)`
    // (written as two comparisons: equal to `abs` for every input, NaN included). The scalar
    // kernel's `iter >= MAX_ITER` cannot hold at the first iteration.
    const { assert!(MAX_ITER > 1) };
    let tol = F2::splat(POLISH_TOL) * lambda.min(m);
    ok = ok & f2.lt(F2::zero()) & next.ge(lo) & hi.ge(next) & step.lt(tol) & (-step).lt(tol);
    if ok.bitmask() == 0 {
        return [None, None];
    }

    // The third-order finish, as in the scalar kernel.
    let y = fac.backward(u);
    let dy = d.mul_vec(y);
    let y2 = fac.backward(fac.forward(dy));
    let g3 = F2::splat(-6.0) * y.dot(dy);
    let f3 = l1 * g3 + F2::splat(6.0) * s * dyd + F2::splat(6.0) * xdx;
    let raw = step - F2::splat(0.5) * f3 / f2 * step * step;
    // `clamp(lo - lambda, hi - lambda)`: Rust's clamp of an ordered range.
    let (min, max) = (lo - lambda, hi - lambda);
    let step = F2::select(raw.lt(min), min, raw);
    let step = F2::select(step.gt(max), max, step);
    let lambda = lambda + step;
    let x = x.sub(y.scale(step)).add(y2.scale(step * step));
    let f0 = l1 * g;
    let delta2 = f0 + step * (f1 + step * (F2::splat(0.5) * f2 + step * f3 / F2::splat(6.0)));

    let delta = delta2.sqrt();
    let from_i = V3 {
        x: F2::zero(),
        y: F2::zero(),
        z: F2::zero(),
    }
    .add(a.mul_vec(x).scale(one - lambda));
    let from_j = r.sub(c.mul_vec(x).scale(lambda));
    let point = V3::select(F2::splat(0.5).ge(lambda), from_i, from_j);
    let normal = x.neg().scale(one / x.dot(x).sqrt());
    let grad_i = x.scale(-(delta / r.dot(x)));

    let mut out = [None, None];
    for (l, slot) in out.iter_mut().enumerate() {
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
