//! Perram-Wertheim overlap of two ellipsoids.
//!
//! Ellipsoid `i` has center `r_i` and shape matrix `B_i = Q_i diag(b^-2) Q_i^T` (`b` the
//! semi-axes), so that `delta_i(p)^2 = (p - r_i).B_i.(p - r_i)`. With
//! `Y(lambda) = lambda B_j^-1 + (1 - lambda) B_i^-1` and `r = r_j - r_i`, the contact function
//! `F(lambda) = lambda (1 - lambda) r.Y^-1(lambda).r`, which equals
//! `min_p [lambda delta_i(p)^2 + (1 - lambda) delta_j(p)^2]`, is a pointwise minimum of
//! functions affine in `lambda`, hence concave on `[0, 1]`, zero at both ends and positive
//! inside. Its maximum is `delta_ij^2`, the square of the common factor by which both
//! ellipsoids must be scaled (centers fixed) to touch.
//!
//! Concavity is what makes the solve cheap and safe: a Newton iteration on `F'` kept inside a
//! bracket `[lo, hi]` with `F'(lo) > 0 > F'(hi)` (bisection whenever the Newton step leaves it)
//! converges quadratically and can neither escape `[0, 1]` nor cycle. From the start
//! `lambda_0 = h_i / (h_i + h_j)` (`h` the support distances along `r`; exact for spheres), one
//! Newton step usually brings the error to ~1e-5 for the model's shapes, and a third-order step
//! from the same factorisation finishes: two factorisations of `Y` per call.
//!
//! Derivatives used, with `x = Y^-1 r`, `D = B_j^-1 - B_i^-1` (so `dY/dlambda = D`),
//! `y = Y^-1 D x`, `g(lambda) = r.x` and `g^(n) = (-1)^n n! x.D.(Y^-1 D)^(n-1).x`:
//! - `g' = -x.D.x`, `g'' = 2 (D x).Y^-1.(D x)`, `g''' = -6 y.D.y`;
//! - `F' = (1 - 2 lambda) g - lambda (1 - lambda) x.D.x`, which also equals
//!   `delta_i(p(lambda))^2 - delta_j(p(lambda))^2 = (1 - lambda)^2 x.B_i^-1.x - lambda^2 x.B_j^-1.x`;
//! - `F'' = -2 g + 2 (1 - 2 lambda) g' + lambda (1 - lambda) g''`;
//! - `F''' = lambda (1 - lambda) g''' + 3 (1 - 2 lambda) g'' - 6 g'`.
//!
//! At `lambda*`, the stationarity condition gives `B_i (r_C - r_i) = (1 - lambda) x` and
//! `B_j (r_C - r_j) = -lambda x`, so the normal of `j` at the contact is simply `-x / |x|`, and
//! the envelope theorem gives `d delta / d r_i = -lambda (1 - lambda) x / delta
//! = -delta x / (r.x)`, with no derivative of `lambda*` needed.
//!
//! Only [`perram_wertheim`] sits in the hot loop; the shape-matrix builders run once per
//! particle per step.

use glam::{DMat3, DQuat, DVec3};

pub(crate) mod lanes;

/// Inverse shape matrix `B^-1 = Q diag(b^2) Q^T` of an ellipsoid with unit quaternion `q`
/// (body axes to lab) and semi-axes `semi_axes`.
#[inline]
pub fn inverse_shape_matrix(q: DQuat, semi_axes: DVec3) -> DMat3 {
    scaled_rotation_outer(q, semi_axes * semi_axes)
}

/// Shape matrix `B = Q diag(b^-2) Q^T` of an ellipsoid with unit quaternion `q` (body axes to
/// lab) and semi-axes `semi_axes`, so that `(r - c).B.(r - c) = 1` on its surface.
#[inline]
pub fn shape_matrix(q: DQuat, semi_axes: DVec3) -> DMat3 {
    scaled_rotation_outer(q, (semi_axes * semi_axes).recip())
}

/// `Q diag(w) Q^T` as a sum of outer products of the rotated body axes, each entry formed as
/// `w_k (e_k[m] e_k[n])` so the result is symmetric to the last bit.
#[inline]
fn scaled_rotation_outer(q: DQuat, w: DVec3) -> DMat3 {
    let rot = DMat3::from_quat(q);
    let (e0, e1, e2) = (rot.x_axis, rot.y_axis, rot.z_axis);
    // Written out rather than as a sum over k: the same operations in the same order (a float
    // sum starts from -0.0, which adding leaves every value as it is), without the indexing
    // the compiler kept in the loop form (about 300 instructions per particle, measured).
    let entry = |m0: f64, n0: f64, m1: f64, n1: f64, m2: f64, n2: f64| -> f64 {
        w.x * (m0 * n0) + w.y * (m1 * n1) + w.z * (m2 * n2)
    };
    let xx = entry(e0.x, e0.x, e1.x, e1.x, e2.x, e2.x);
    let xy = entry(e0.x, e0.y, e1.x, e1.y, e2.x, e2.y);
    let xz = entry(e0.x, e0.z, e1.x, e1.z, e2.x, e2.z);
    let yy = entry(e0.y, e0.y, e1.y, e1.y, e2.y, e2.y);
    let yz = entry(e0.y, e0.z, e1.y, e1.z, e2.y, e2.z);
    let zz = entry(e0.z, e0.z, e1.z, e1.z, e2.z, e2.z);
    DMat3::from_cols(
        DVec3::new(xx, xy, xz),
        DVec3::new(xy, yy, yz),
        DVec3::new(xz, yz, zz),
    )
}

/// [`inverse_shape_matrix`]`(orient[k], semi_axes[k])` of every particle into `out` (cleared
/// first), several particles at a time (four AVX lanes, two SSE2 lanes elsewhere): glam's
/// `DMat3::from_quat` and the written-out entries of `scaled_rotation_outer`, the same
/// operations in the same order lane by lane (no fused multiply-add), so the same bits.
pub(crate) fn inverse_shape_matrices(orient: &[DQuat], semi_axes: &[DVec3], out: &mut Vec<DMat3>) {
    assert_eq!(orient.len(), semi_axes.len());
    // Sized only (every entry is written below): no zeroing pass at every call.
    if out.len() != orient.len() {
        out.clear();
        out.resize(orient.len(), DMat3::ZERO);
    }
    if orient.is_empty() {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if crate::lanes::avx() {
        // SAFETY: the CPU runs AVX.
        return unsafe { inverse_shapes_avx(orient, semi_axes, out) };
    }
    inverse_shapes_at::<crate::lanes::F2>(orient, semi_axes, out)
}

/// [`inverse_shapes_at`] on four lanes, compiled for AVX.
///
/// # Safety
/// The CPU runs AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn inverse_shapes_avx(orient: &[DQuat], semi_axes: &[DVec3], out: &mut [DMat3]) {
    inverse_shapes_at::<crate::lanes::F4>(orient, semi_axes, out)
}

/// [`inverse_shape_matrices`] on lanes `L` (`out` sized, not empty).
#[inline(always)]
fn inverse_shapes_at<L: crate::lanes::Lanes>(
    orient: &[DQuat],
    semi_axes: &[DVec3],
    out: &mut [DMat3],
) {
    let n = orient.len();
    let one = L::splat(1.0);
    for start in (0..n).step_by(L::N) {
        let used = L::N.min(n - start);
        let k = |l: usize| start + l.min(used - 1);
        let (x, y, z, w) = (
            L::from_fn(|l| orient[k(l)].x),
            L::from_fn(|l| orient[k(l)].y),
            L::from_fn(|l| orient[k(l)].z),
            L::from_fn(|l| orient[k(l)].w),
        );
        // `semi_axes * semi_axes`, the weights of `inverse_shape_matrix`.
        let (bx, by, bz) = (
            L::from_fn(|l| semi_axes[k(l)].x),
            L::from_fn(|l| semi_axes[k(l)].y),
            L::from_fn(|l| semi_axes[k(l)].z),
        );
        let (wx_, wy_, wz_) = (bx * bx, by * by, bz * bz);
        // `DMat3::from_quat`.
        let (x2, y2, z2) = (x + x, y + y, z + z);
        let (xx, xy, xz) = (x * x2, x * y2, x * z2);
        let (yy, yz, zz) = (y * y2, y * z2, z * z2);
        let (wx, wy, wz) = (w * x2, w * y2, w * z2);
        let e0 = [one - (yy + zz), xy + wz, xz - wy];
        let e1 = [xy - wz, one - (xx + zz), yz + wx];
        let e2 = [xz + wy, yz - wx, one - (xx + yy)];
        let entry = |m: usize, n: usize| {
            wx_ * (e0[m] * e0[n]) + wy_ * (e1[m] * e1[n]) + wz_ * (e2[m] * e2[n])
        };
        let (mxx, mxy, mxz) = (entry(0, 0), entry(0, 1), entry(0, 2));
        let (myy, myz, mzz) = (entry(1, 1), entry(1, 2), entry(2, 2));
        for (l, o) in out[start..start + used].iter_mut().enumerate() {
            let (xy, xz, yz) = (mxy.lane(l), mxz.lane(l), myz.lane(l));
            *o = DMat3::from_cols(
                DVec3::new(mxx.lane(l), xy, xz),
                DVec3::new(xy, myy.lane(l), yz),
                DVec3::new(xz, yz, mzz.lane(l)),
            );
        }
    }
}

/// Result of the Perram-Wertheim contact computation for a pair `(i, j)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PwContact {
    /// The Perram-Wertheim scale factor delta_ij (overlap when < 1).
    pub delta: f64,
    /// The maximiser lambda* in [0, 1].
    pub lambda: f64,
    /// The contact point r(lambda*), lab frame.
    pub point: DVec3,
    /// Unit outward normal of j at the contact point (points from j toward i).
    pub normal: DVec3,
    /// Gradient of delta with respect to r_i (envelope theorem): delta n / ((r_i - r_j).n).
    pub grad_i: DVec3,
}

/// Upper triangle of a symmetric 3x3 matrix; the kernel never needs the other half.
#[derive(Clone, Copy)]
struct Sym3 {
    xx: f64,
    xy: f64,
    xz: f64,
    yy: f64,
    yz: f64,
    zz: f64,
}

impl Sym3 {
    #[inline(always)]
    fn from_mat(m: &DMat3) -> Self {
        Sym3 {
            xx: m.x_axis.x,
            xy: m.y_axis.x,
            xz: m.z_axis.x,
            yy: m.y_axis.y,
            yz: m.z_axis.y,
            zz: m.z_axis.z,
        }
    }

    #[inline(always)]
    fn mul_vec(&self, v: DVec3) -> DVec3 {
        DVec3::new(
            self.xx * v.x + self.xy * v.y + self.xz * v.z,
            self.xy * v.x + self.yy * v.y + self.yz * v.z,
            self.xz * v.x + self.yz * v.y + self.zz * v.z,
        )
    }

    #[inline(always)]
    fn sub(&self, o: &Sym3) -> Sym3 {
        Sym3 {
            xx: self.xx - o.xx,
            xy: self.xy - o.xy,
            xz: self.xz - o.xz,
            yy: self.yy - o.yy,
            yz: self.yz - o.yz,
            zz: self.zz - o.zz,
        }
    }

    /// `(1 - t) self + t other`, formed as a convex combination rather than
    /// `self + t (other - self)`: near `t = 1` the latter cancels, with an absolute error set by
    /// the larger matrix, which for a small `j` next to a large `i` swamps `Y` itself.
    #[inline(always)]
    fn lerp(&self, t: f64, o: &Sym3) -> Sym3 {
        let u = 1.0 - t;
        Sym3 {
            xx: u * self.xx + t * o.xx,
            xy: u * self.xy + t * o.xy,
            xz: u * self.xz + t * o.xz,
            yy: u * self.yy + t * o.yy,
            yz: u * self.yz + t * o.yz,
            zz: u * self.zz + t * o.zz,
        }
    }
}

/// Square-root-free Cholesky factor `Y = L diag(d) L^T` of an SPD matrix. It has the stability
/// of Cholesky for SPD input, and `v.Y^-1.v = sum_k z_k^2 / d_k` with `z = L^-1 v` is positive
/// by construction (no cancellation), which is what `F` and `F''` need.
#[derive(Clone, Copy)]
struct Ldlt {
    l21: f64,
    l31: f64,
    l32: f64,
    inv_d: DVec3,
}

impl Ldlt {
    #[inline(always)]
    fn new(y: &Sym3) -> Self {
        let inv_d1 = 1.0 / y.xx;
        let l21 = y.xy * inv_d1;
        let l31 = y.xz * inv_d1;
        let d2 = y.yy - l21 * y.xy;
        let inv_d2 = 1.0 / d2;
        let l32 = (y.yz - l31 * y.xy) * inv_d2;
        let d3 = y.zz - l31 * y.xz - l32 * l32 * d2;
        Ldlt {
            l21,
            l31,
            l32,
            inv_d: DVec3::new(inv_d1, inv_d2, 1.0 / d3),
        }
    }

    /// `z = L^-1 v`.
    #[inline(always)]
    fn forward(&self, v: DVec3) -> DVec3 {
        let z1 = v.x;
        let z2 = v.y - self.l21 * z1;
        let z3 = v.z - self.l31 * z1 - self.l32 * z2;
        DVec3::new(z1, z2, z3)
    }

    /// `x = L^-T diag(d)^-1 z`, completing `x = Y^-1 v` from `z = L^-1 v`.
    #[inline(always)]
    fn backward(&self, z: DVec3) -> DVec3 {
        let w = z * self.inv_d;
        let x3 = w.z;
        let x2 = w.y - self.l32 * x3;
        let x1 = w.x - self.l21 * x2 - self.l31 * x3;
        DVec3::new(x1, x2, x3)
    }

    /// `z.diag(d)^-1.z`, i.e. `v.Y^-1.v` for `z = L^-1 v`.
    #[inline(always)]
    fn quad(&self, z: DVec3) -> f64 {
        (z * z).dot(self.inv_d)
    }
}

/// Once a Newton step is below this fraction of the distance to the nearer end of [0, 1], one
/// third-order step finishes the solve: its error is of order the cube of that ratio (~1e-13).
/// Scaling by the distance to the end matters for very unequal pairs, where lambda* is close
/// to 0 or 1 and F varies on that scale.
const POLISH_TOL: f64 = 5e-5;

/// Far more than the solve ever needs (two or three Newton steps; bisection halves the bracket
/// each time it is used); a cap only so that NaN input cannot loop forever.
const MAX_ITER: usize = 64;

/// Perram-Wertheim contact of ellipsoids `i` and `j`, given their centers and inverse shape
/// matrices (see [`inverse_shape_matrix`]). `rj` is already the periodic image of `j` nearest
/// `i`. The matrices must be symmetric positive definite; only their upper triangles are read.
///
/// Degenerate case `ri == rj`: `F` vanishes identically, so `delta = 0`, and the normal is
/// undefined. The kernel then returns `lambda = 0.5`, `point = ri`, `normal = +x` and
/// `grad_i = 0` (no force): finite values, but the configuration must be avoided upstream,
/// because the true force direction is discontinuous there.
#[inline]
pub fn perram_wertheim(ri: DVec3, bi_inv: DMat3, rj: DVec3, bj_inv: DMat3) -> PwContact {
    perram_wertheim_from(ri, bi_inv, rj, bj_inv, f64::NAN)
}

/// [`perram_wertheim`] with the Newton iteration started at `lambda0` (a NaN or a value
/// outside `(0, 1)` selects the usual start).
///
/// In a simulation `lambda*` of a persisting contact moves by about 1e-6 per step, so the
/// previous step's value is a far better start than the support-distance estimate (off by
/// ~1e-3 at alpha = 0.2): the first Newton step is then already small enough for the final
/// third-order step, which saves one of the two factorisations of a typical call. The result
/// is the same maximiser to rounding whatever the start; only the last bits may differ.
#[inline]
pub fn perram_wertheim_from(
    ri: DVec3,
    bi_inv: DMat3,
    rj: DVec3,
    bj_inv: DMat3,
    lambda0: f64,
) -> PwContact {
    let r = rj - ri;
    let a = Sym3::from_mat(&bi_inv);
    let c = Sym3::from_mat(&bj_inv);

    // Support distances of each ellipsoid along r (up to the common factor |r|). The start
    // lambda = h_i / (h_i + h_j) is exact for spheres and for any pair sharing a principal axis
    // along r, and is within a few percent for moderate aspect ratios.
    let hi2 = r.dot(a.mul_vec(r));
    let hj2 = r.dot(c.mul_vec(r));
    // r = 0 (or so small that r.B^-1.r underflows): F vanishes identically and x is undefined.
    // NaN input is not caught here on purpose; it propagates to the output.
    if hi2 <= 0.0 {
        return PwContact {
            delta: 0.0,
            lambda: 0.5,
            point: ri,
            normal: DVec3::X,
            grad_i: DVec3::ZERO,
        };
    }
    // A usable start lies strictly inside (0, 1); the margin keeps the polish test, which is
    // relative to the distance to the nearer end, meaningful.
    let mut lambda = if lambda0 > 1e-6 && lambda0 < 1.0 - 1e-6 {
        lambda0
    } else {
        let (h_i, h_j) = (hi2.sqrt(), hj2.sqrt());
        h_i / (h_i + h_j)
    };

    let d = c.sub(&a);
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    let mut iter = 0;
    let (x, delta2) = loop {
        let fac = Ldlt::new(&a.lerp(lambda, &c));
        let z = fac.forward(r);
        let g = fac.quad(z);
        let x = fac.backward(z);
        let ax = a.mul_vec(x);
        let cx = c.mul_vec(x);
        let (xax, xcx) = (x.dot(ax), x.dot(cx));
        let dx = cx - ax;
        let xdx = xcx - xax;
        let u = fac.forward(dx);
        let dyd = fac.quad(u);
        let m = 1.0 - lambda;
        let l1 = lambda * m;
        let s = 1.0 - 2.0 * lambda;
        // F' = delta_i^2(r(lambda)) - delta_j^2(r(lambda)): the same value as
        // (1 - 2 lambda) g - l1 x.D.x, but its two terms are O(delta^2) rather than
        // O(delta^2 / l1), so the cancellation at the root costs far less near the ends.
        let f1 = m * m * xax - lambda * lambda * xcx;
        let f2 = -2.0 * g - 2.0 * s * xdx + 2.0 * l1 * dyd;

        if f1 > 0.0 {
            lo = lambda;
        } else {
            hi = lambda;
        }
        let step = -f1 / f2;
        let next = lambda + step;
        iter += 1;
        // `F'' < 0` is guaranteed by concavity; the test also rejects NaN. Equality with a
        // bracket end is allowed because a converged step may round onto it.
        if f2 < 0.0 && next >= lo && next <= hi {
            if step.abs() < POLISH_TOL * lambda.min(m) || iter >= MAX_ITER {
                // Finish without another factorisation: a third-order (Chebyshev) step for
                // lambda and Taylor series to the matching order for x and F, all from
                // y_k = (Y^-1 D)^k x, using g^(n) = (-1)^n n! x.D.(Y^-1 D)^(n-1).x.
                let y = fac.backward(u);
                let dy = d.mul_vec(y);
                let y2 = fac.backward(fac.forward(dy));
                let g3 = -6.0 * y.dot(dy);
                let f3 = l1 * g3 + 6.0 * s * dyd + 6.0 * xdx;
                let step = (step - 0.5 * f3 / f2 * step * step).clamp(lo - lambda, hi - lambda);
                lambda += step;
                let x = x - step * y + (step * step) * y2;
                let f0 = l1 * g;
                let delta2 = f0 + step * (f1 + step * (0.5 * f2 + step * f3 / 6.0));
                break (x, delta2);
            }
            lambda = next;
        } else {
            lambda = 0.5 * (lo + hi);
            if hi - lo < POLISH_TOL * POLISH_TOL || iter >= MAX_ITER {
                // Reached only if Newton kept failing: redo the solve at the final lambda.
                let fac = Ldlt::new(&a.lerp(lambda, &c));
                let z = fac.forward(r);
                break (fac.backward(z), lambda * (1.0 - lambda) * fac.quad(z));
            }
        }
    };

    let delta = delta2.sqrt();
    // Measure r_C from the center of the ellipsoid it is closer to (in the scaled sense): the
    // offset from the other one is nearly r itself, and subtracting r back would cancel.
    let point = if lambda <= 0.5 {
        ri + (1.0 - lambda) * a.mul_vec(x)
    } else {
        rj - lambda * c.mul_vec(x)
    };
    let normal = -x * x.length_recip();
    // The MODEL's delta n / ((r_i - r_j).n) with n along -x; r.x > 0 since Y is SPD.
    let grad_i = -(delta / r.dot(x)) * x;
    PwContact {
        delta,
        lambda,
        point,
        normal,
        grad_i,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The inverse shape matrices on lanes, at every width this CPU runs and for every count
    /// up to a few widths, are bitwise [`inverse_shape_matrix`] (random unit quaternions,
    /// the identity and a half turn, unequal semi-axes).
    #[test]
    fn inverse_shapes_on_lanes_are_the_scalar_matrices() {
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        let mut unif = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let n = 37;
        let orient: Vec<DQuat> = (0..n)
            .map(|k| match k {
                0 => DQuat::IDENTITY,
                1 => DQuat::from_rotation_z(std::f64::consts::PI),
                _ => DQuat::from_xyzw(unif() - 0.5, unif() - 0.5, unif() - 0.5, unif() - 0.5)
                    .normalize(),
            })
            .collect();
        let semi: Vec<DVec3> = (0..n)
            .map(|_| DVec3::new(0.3 + unif(), 0.1 + unif(), 0.1 + unif()))
            .collect();
        let bits = |m: &DMat3| m.to_cols_array().map(f64::to_bits);
        for count in (0..10).chain([n]) {
            let want: Vec<_> = (0..count)
                .map(|k| bits(&inverse_shape_matrix(orient[k], semi[k])))
                .collect();
            let mut got = vec![DMat3::IDENTITY; 3];
            inverse_shape_matrices(&orient[..count], &semi[..count], &mut got);
            assert_eq!(got.iter().map(bits).collect::<Vec<_>>(), want, "{count}");
            let mut two = vec![DMat3::ZERO; count];
            if count > 0 {
                inverse_shapes_at::<crate::lanes::F2>(&orient[..count], &semi[..count], &mut two);
            }
            assert_eq!(two.iter().map(bits).collect::<Vec<_>>(), want, "{count}");
        }
    }

    /// The written-out shape matrices are bitwise those of the sum over the body axes they
    /// replaced (`sum_k w_k (e_k[m] e_k[n])`), for inverse and direct shape matrices alike.
    #[test]
    fn shape_matrices_are_the_sum_over_axes() {
        let mut x: u64 = 0x853c_49e6_748f_ea9b;
        let mut unif = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let oracle = |q: DQuat, w: DVec3| {
            let rot = DMat3::from_quat(q);
            let e = [rot.x_axis, rot.y_axis, rot.z_axis];
            let w = [w.x, w.y, w.z];
            let entry =
                |m: usize, n: usize| -> f64 { (0..3).map(|k| w[k] * (e[k][m] * e[k][n])).sum() };
            DMat3::from_cols(
                DVec3::new(entry(0, 0), entry(0, 1), entry(0, 2)),
                DVec3::new(entry(1, 0), entry(1, 1), entry(1, 2)),
                DVec3::new(entry(2, 0), entry(2, 1), entry(2, 2)),
            )
        };
        let bits = |m: DMat3| m.to_cols_array().map(f64::to_bits);
        for case in 0..2000 {
            let q = if case == 0 {
                DQuat::IDENTITY
            } else {
                DQuat::from_xyzw(unif() - 0.5, unif() - 0.5, unif() - 0.5, unif() - 0.5).normalize()
            };
            let b = DVec3::new(0.3 + unif(), 0.1 + unif(), 0.1 + unif());
            assert_eq!(bits(inverse_shape_matrix(q, b)), bits(oracle(q, b * b)));
            assert_eq!(bits(shape_matrix(q, b)), bits(oracle(q, (b * b).recip())));
        }
    }
}
