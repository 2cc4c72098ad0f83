//! Oracles for the Perram-Wertheim ellipsoid kernel.
//!
//! Every check is independent of the kernel's own algebra: a brute-force maximisation of the
//! contact function with an adjugate inverse, the separating-axis characterisation of the
//! touching scale (`delta = max_m m.r / (h_i(m) + h_j(m))`, `h` the support function), a GJK
//! distance from parry3d, closed forms, the geometry of the contact, finite differences and the
//! i <-> j symmetry. Each is tight enough that a wrong sign, factor of two or frame fails it.

use glam::{DMat3, DQuat, DVec3};
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use tumble_systems::narrowphase::ellipsoid::{
    inverse_shape_matrix, perram_wertheim, shape_matrix, PwContact,
};

// ---------------------------------------------------------------------------------------------
// Random configurations.

fn unif(rng: &mut Xoshiro256PlusPlus) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

fn range(rng: &mut Xoshiro256PlusPlus, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * unif(rng)
}

/// Uniform on SO(3) (Shoemake).
fn rand_quat(rng: &mut Xoshiro256PlusPlus) -> DQuat {
    let (u1, u2, u3) = (unif(rng), unif(rng), unif(rng));
    let tau = std::f64::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    DQuat::from_xyzw(
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
        b * (tau * u3).cos(),
    )
    .normalize()
}

fn rand_unit(rng: &mut Xoshiro256PlusPlus) -> DVec3 {
    loop {
        let v = DVec3::new(
            range(rng, -1.0, 1.0),
            range(rng, -1.0, 1.0),
            range(rng, -1.0, 1.0),
        );
        let l2 = v.length_squared();
        if l2 > 1e-4 && l2 <= 1.0 {
            return v / l2.sqrt();
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Ell {
    c: DVec3,
    q: DQuat,
    b: DVec3,
}

impl Ell {
    fn inv(&self) -> DMat3 {
        inverse_shape_matrix(self.q, self.b)
    }
    /// Support function `h(m) = max_{x in E} m.(x - c) = sqrt(m.B^-1.m)`.
    fn support(&self, m: DVec3) -> f64 {
        m.dot(self.inv() * m).sqrt()
    }
    /// Scale function `delta_e(p)^2`, from the shape matrix (not its inverse).
    fn scale2(&self, p: DVec3) -> f64 {
        let d = p - self.c;
        d.dot(shape_matrix(self.q, self.b) * d)
    }
}

fn pw(i: &Ell, j: &Ell) -> PwContact {
    perram_wertheim(i.c, i.inv(), j.c, j.inv())
}

/// Semi-axes of the model's prolate ellipsoids (small or big) at aspect ratio `alpha`.
fn prolate(alpha: f64, big: bool) -> DVec3 {
    let s = if big { 1.4 } else { 1.0 };
    let a1 = (1.0 + alpha).powf(2.0 / 3.0);
    let a2 = (1.0 + alpha).powf(-1.0 / 3.0);
    0.5 * s * DVec3::new(a1, a2, a2)
}

/// A random pair: half the time the model's bidisperse prolate shapes (alpha up to 0.7),
/// otherwise triaxial with aspect ratios up to 10. The separation is set from the support
/// distance along the center line, `t (h_i + h_j)`, which is a lower bound on delta, so pairs
/// range from deep overlap to clear separation.
fn rand_pair(rng: &mut Xoshiro256PlusPlus) -> (Ell, Ell) {
    let shape = |rng: &mut Xoshiro256PlusPlus| {
        if unif(rng) < 0.5 {
            prolate(range(rng, 0.0, 0.7), unif(rng) < 0.5)
        } else {
            DVec3::new(
                range(rng, 0.1, 1.0),
                range(rng, 0.1, 1.0),
                range(rng, 0.1, 1.0),
            )
        }
    };
    let bi = shape(rng);
    let bj = shape(rng);
    let ci = DVec3::new(
        range(rng, -5.0, 5.0),
        range(rng, -5.0, 5.0),
        range(rng, -5.0, 5.0),
    );
    let i = Ell {
        c: ci,
        q: rand_quat(rng),
        b: bi,
    };
    let j0 = Ell {
        c: DVec3::ZERO,
        q: rand_quat(rng),
        b: bj,
    };
    let n = rand_unit(rng);
    let t = range(rng, 0.3, 1.3);
    let dist = t * (i.support(n) + j0.support(n));
    let j = Ell {
        c: ci + dist * n,
        ..j0
    };
    (i, j)
}

// ---------------------------------------------------------------------------------------------
// Oracle (a): brute-force maximisation of F with an adjugate inverse.

fn adjugate_quad(y: &DMat3, r: DVec3) -> f64 {
    // Explicit cofactors, row-major view of the symmetric matrix; r.adj(Y).r / det(Y).
    let m = |a: usize, b: usize| y.col(b)[a];
    let c00 = m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1);
    let c01 = m(1, 2) * m(2, 0) - m(1, 0) * m(2, 2);
    let c02 = m(1, 0) * m(2, 1) - m(1, 1) * m(2, 0);
    let c11 = m(0, 0) * m(2, 2) - m(0, 2) * m(2, 0);
    let c12 = m(0, 1) * m(2, 0) - m(0, 0) * m(2, 1);
    let c22 = m(0, 0) * m(1, 1) - m(0, 1) * m(1, 0);
    let det = m(0, 0) * c00 + m(0, 1) * c01 + m(0, 2) * c02;
    let adj_r = DVec3::new(
        c00 * r.x + c01 * r.y + c02 * r.z,
        c01 * r.x + c11 * r.y + c12 * r.z,
        c02 * r.x + c12 * r.y + c22 * r.z,
    );
    r.dot(adj_r) / det
}

fn f_adj(lam: f64, r: DVec3, ai: &DMat3, aj: &DMat3) -> f64 {
    let y = *aj * lam + *ai * (1.0 - lam);
    lam * (1.0 - lam) * adjugate_quad(&y, r)
}

/// (lambda*, delta) by a 400-point scan followed by golden-section search.
fn oracle_scan(i: &Ell, j: &Ell) -> (f64, f64) {
    let r = j.c - i.c;
    let (ai, aj) = (i.inv(), j.inv());
    let n = 400;
    let mut best = (0usize, f64::MIN);
    for k in 1..n {
        let f = f_adj(k as f64 / n as f64, r, &ai, &aj);
        if f > best.1 {
            best = (k, f);
        }
    }
    let (mut a, mut b) = (
        (best.0 - 1) as f64 / n as f64,
        (best.0 + 1) as f64 / n as f64,
    );
    let gr = 0.5 * (5f64.sqrt() - 1.0);
    let mut x1 = b - gr * (b - a);
    let mut x2 = a + gr * (b - a);
    let (mut f1, mut f2) = (f_adj(x1, r, &ai, &aj), f_adj(x2, r, &ai, &aj));
    while b - a > 1e-11 {
        if f1 < f2 {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + gr * (b - a);
            f2 = f_adj(x2, r, &ai, &aj);
        } else {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - gr * (b - a);
            f1 = f_adj(x1, r, &ai, &aj);
        }
    }
    let lam = 0.5 * (a + b);
    (lam, f_adj(lam, r, &ai, &aj).sqrt())
}

/// Separating-axis ratio: the scale at which the ellipsoids' supporting planes with normal `m`
/// (pointing from i to j) coincide. Its maximum over `m` is delta, attained at the contact normal.
fn sat_ratio(i: &Ell, j: &Ell, m: DVec3) -> f64 {
    let m = m.normalize();
    m.dot(j.c - i.c) / (i.support(m) + j.support(-m))
}

#[test]
fn oracle_adjugate_scan() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x5eed_0001);
    let mut worst = (0.0f64, 0.0f64);
    for _ in 0..4000 {
        let (i, j) = rand_pair(&mut rng);
        let c = pw(&i, &j);
        let (lam, delta) = oracle_scan(&i, &j);
        let rel = (c.delta - delta).abs() / delta;
        worst.0 = worst.0.max(rel);
        worst.1 = worst.1.max((c.lambda - lam).abs());
        assert!(
            rel < 1e-12,
            "delta {} vs oracle {delta} ({i:?}, {j:?})",
            c.delta
        );
        // F is flat at its maximum, so golden section pins lambda only to ~sqrt(eps).
        assert!(
            (c.lambda - lam).abs() < 1e-6,
            "lambda {} vs {lam}",
            c.lambda
        );
        assert!(c.lambda > 0.0 && c.lambda < 1.0);
    }
    eprintln!(
        "adjugate oracle: worst rel delta {:.2e}, worst lambda {:.2e}",
        worst.0, worst.1
    );
}

#[test]
fn oracle_extreme_shapes() {
    // Needles, pancakes and size ratios up to 1e3 push lambda* towards 0 or 1, where an
    // unguarded Newton iteration leaves [0, 1].
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x5eed_000b);
    let mut lam_range = (1.0f64, 0.0f64);
    let mut worst = 0.0f64;
    for _ in 0..1000 {
        let axes = |rng: &mut Xoshiro256PlusPlus| {
            let size = 10f64.powf(range(rng, -1.5, 1.5));
            size * DVec3::new(
                10f64.powf(range(rng, -1.0, 1.0)),
                10f64.powf(range(rng, -1.0, 1.0)),
                10f64.powf(range(rng, -1.0, 1.0)),
            )
        };
        let i = Ell {
            c: DVec3::new(0.5, -0.25, 1.0),
            q: rand_quat(&mut rng),
            b: axes(&mut rng),
        };
        let mut j = Ell {
            c: DVec3::ZERO,
            q: rand_quat(&mut rng),
            b: axes(&mut rng),
        };
        let n = rand_unit(&mut rng);
        j.c = i.c + range(&mut rng, 0.3, 1.3) * (i.support(n) + j.support(n)) * n;
        let c = pw(&i, &j);
        let (lam, delta) = oracle_scan(&i, &j);
        lam_range = (lam_range.0.min(c.lambda), lam_range.1.max(c.lambda));
        assert!(
            (c.delta - delta).abs() < 1e-11 * delta,
            "delta {} vs oracle {delta} ({i:?}, {j:?})",
            c.delta
        );
        assert!(
            (c.lambda - lam).abs() < 1e-5,
            "lambda {} vs {lam}",
            c.lambda
        );
        let d2 = c.delta * c.delta;
        worst =
            worst.max(((i.scale2(c.point) - d2).abs()).max((j.scale2(c.point) - d2).abs()) / d2);
        assert!((i.scale2(c.point) - d2).abs() < 1e-10 * d2);
        assert!((j.scale2(c.point) - d2).abs() < 1e-10 * d2);
    }
    assert!(
        lam_range.0 < 1e-2 && lam_range.1 > 0.99,
        "lambda range {lam_range:?}"
    );
    eprintln!("extreme shapes: lambda in {lam_range:?}, worst surface residual {worst:.2e}");
}

#[test]
fn oracle_separating_axis() {
    // At the kernel's normal the SAT ratio must equal delta (the scaled bodies share that
    // tangent plane), and no other direction may do better (delta is the maximum).
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x5eed_0002);
    for _ in 0..2000 {
        let (i, j) = rand_pair(&mut rng);
        let c = pw(&i, &j);
        let m = -c.normal;
        let at_normal = sat_ratio(&i, &j, m);
        assert!(
            (at_normal - c.delta).abs() < 1e-12 * c.delta,
            "SAT at normal {at_normal} vs delta {}",
            c.delta
        );
        for _ in 0..8 {
            for eps in [1e-3, 3e-2] {
                let probe = (m + eps * rand_unit(&mut rng)).normalize();
                assert!(sat_ratio(&i, &j, probe) <= c.delta * (1.0 + 1e-13));
            }
            assert!(sat_ratio(&i, &j, rand_unit(&mut rng)) <= c.delta * (1.0 + 1e-13));
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Oracle (b): parry3d GJK distance between the scaled ellipsoids, with a custom support map.

mod gjk_oracle {
    use super::Ell;
    use parry3d_f64::math::{Pose, Vector};
    use parry3d_f64::query::gjk::{self, CsoPoint, GJKResult, VoronoiSimplex};
    use parry3d_f64::shape::SupportMap;

    /// A lab-frame ellipsoid (the pose is the identity), scaled by `s` about its center.
    struct LabEllipsoid {
        c: Vector,
        inv: [[f64; 3]; 3],
        s: f64,
    }

    impl SupportMap for LabEllipsoid {
        fn local_support_point(&self, dir: Vector) -> Vector {
            let d = [dir.x, dir.y, dir.z];
            let md: Vec<f64> = (0..3)
                .map(|a| (0..3).map(|b| self.inv[a][b] * d[b]).sum())
                .collect();
            let h = (d[0] * md[0] + d[1] * md[1] + d[2] * md[2]).sqrt();
            if h == 0.0 {
                return self.c;
            }
            self.c + Vector::new(md[0], md[1], md[2]) * (self.s / h)
        }
    }

    fn lab(e: &Ell, s: f64) -> LabEllipsoid {
        let m = e.inv();
        LabEllipsoid {
            c: Vector::new(e.c.x, e.c.y, e.c.z),
            inv: [0, 1, 2].map(|a| [0, 1, 2].map(|b| m.col(b)[a])),
            s,
        }
    }

    /// The touching scale and the midpoint of the last pair of closest points. Newton on the
    /// GJK distance `d(s)`, which is convex and decreasing with slope `-(h_i + h_j)` along the
    /// separating axis, so iterates from a separated start approach the root from below and
    /// never overshoot into the intersecting regime where GJK gives no distance.
    pub fn touching_scale(i: &Ell, j: &Ell) -> (f64, glam::DVec3) {
        let r = j.c - i.c;
        let n = r.normalize();
        let mut s = r.length() / (i.support(n) + j.support(n));
        let pose = Pose::identity();
        let mut mid = glam::DVec3::ZERO;
        for _ in 0..60 {
            let (gi, gj) = (lab(i, s), lab(j, s));
            let mut simplex = VoronoiSimplex::new();
            let dir = Vector::new(n.x, n.y, n.z);
            simplex.reset(CsoPoint::from_shapes(&pose, &gi, &gj, dir));
            match gjk::closest_points(&pose, &gi, &gj, f64::MAX, true, &mut simplex) {
                GJKResult::ClosestPoints(p1, p2, axis) => {
                    // Newton on d(s) along GJK's axis m lands on the SAT ratio at m, which is a
                    // rigorous lower bound on the touching scale whatever GJK's tolerance.
                    let m = glam::DVec3::new(axis.x, axis.y, axis.z);
                    let next = super::sat_ratio(i, j, m);
                    mid = 0.5 * glam::DVec3::new(p1.x + p2.x, p1.y + p2.y, p1.z + p2.z);
                    if next <= s * (1.0 + 1e-15) {
                        break;
                    }
                    s = next;
                }
                _ => break,
            }
        }
        (s, mid)
    }
}

#[test]
fn oracle_parry_gjk() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x5eed_0003);
    let mut worst = (0.0f64, 0.0f64);
    for _ in 0..300 {
        let (i, j) = rand_pair(&mut rng);
        let c = pw(&i, &j);
        let (s, mid) = gjk_oracle::touching_scale(&i, &j);
        let rel = (c.delta - s).abs() / s;
        let dp = (c.point - mid).length();
        worst = (worst.0.max(rel), worst.1.max(dp));
        assert!(rel < 1e-9, "delta {} vs GJK {s} ({i:?}, {j:?})", c.delta);
        assert!(
            dp < 1e-5 * (j.c - i.c).length(),
            "point {} vs GJK {mid}",
            c.point
        );
    }
    eprintln!(
        "GJK oracle: worst rel delta {:.2e}, worst point {:.2e}",
        worst.0, worst.1
    );
}

// ---------------------------------------------------------------------------------------------
// Closed forms.

#[test]
fn spheres() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x5eed_0004);
    for _ in 0..500 {
        let (ra, rb) = (range(&mut rng, 0.1, 2.0), range(&mut rng, 0.1, 2.0));
        let i = Ell {
            c: DVec3::new(range(&mut rng, -3.0, 3.0), 0.3, -1.0),
            q: rand_quat(&mut rng),
            b: DVec3::splat(ra),
        };
        let r = range(&mut rng, 0.2, 1.5) * (ra + rb) * rand_unit(&mut rng);
        let j = Ell {
            c: i.c + r,
            q: rand_quat(&mut rng),
            b: DVec3::splat(rb),
        };
        let c = pw(&i, &j);
        let tol = 1e-13;
        assert!((c.delta - r.length() / (ra + rb)).abs() < tol * c.delta);
        assert!((c.lambda - ra / (ra + rb)).abs() < tol);
        assert!((c.point - (i.c + r * (ra / (ra + rb)))).length() < tol * r.length());
        assert!((c.normal + r.normalize()).length() < tol);
        // d|r|/(R_i+R_j) / d r_i = -r_hat / (R_i + R_j).
        assert!((c.grad_i + r.normalize() / (ra + rb)).length() < tol);
    }
}

#[test]
fn parallel_ellipsoids_along_principal_axes() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x5eed_0005);
    for trial in 0..600 {
        let q = rand_quat(&mut rng);
        let bi = DVec3::new(
            range(&mut rng, 0.1, 1.0),
            range(&mut rng, 0.1, 1.0),
            range(&mut rng, 0.1, 1.0),
        );
        // Identical, then different shapes with the same principal frame.
        let bj = if trial % 2 == 0 {
            bi
        } else {
            DVec3::new(
                range(&mut rng, 0.1, 1.0),
                range(&mut rng, 0.1, 1.0),
                range(&mut rng, 0.1, 1.0),
            )
        };
        let k = trial % 3;
        let axis = q * DVec3::AXES[k];
        let d = range(&mut rng, 0.3, 1.5) * (bi[k] + bj[k]);
        let sign = if trial % 5 < 2 { -1.0 } else { 1.0 };
        let i = Ell {
            c: DVec3::new(1.0, -2.0, 0.5),
            q,
            b: bi,
        };
        let j = Ell {
            c: i.c + sign * d * axis,
            q,
            b: bj,
        };
        let c = pw(&i, &j);
        let expect = d / (bi[k] + bj[k]);
        assert!(
            (c.delta - expect).abs() < 1e-13 * expect,
            "axis {k}: delta {} vs {expect}",
            c.delta
        );
        assert!((c.lambda - bi[k] / (bi[k] + bj[k])).abs() < 1e-12);
        assert!((c.normal + sign * axis).length() < 1e-12);
        if trial % 2 == 0 {
            assert!((c.lambda - 0.5).abs() < 1e-14);
        }
    }
}

#[test]
fn parallel_identical_any_direction() {
    // Identical parallel ellipsoids: lambda* = 1/2 by symmetry, Y = B^-1, so
    // delta = sqrt(r.B.r) / 2 for any separation r.
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x5eed_0006);
    for _ in 0..500 {
        let q = rand_quat(&mut rng);
        let b = prolate(range(&mut rng, 0.0, 2.0), unif(&mut rng) < 0.5);
        let r = range(&mut rng, 0.2, 2.0) * rand_unit(&mut rng);
        let i = Ell {
            c: DVec3::new(0.1, 0.2, 0.3),
            q,
            b,
        };
        let j = Ell { c: i.c + r, q, b };
        let c = pw(&i, &j);
        let expect = r.dot(shape_matrix(q, b) * r).sqrt() / 2.0;
        assert!((c.delta - expect).abs() < 1e-13 * expect);
        assert!((c.point - (i.c + 0.5 * r)).length() < 1e-13);
    }
}

#[test]
fn shape_matrices() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x5eed_0007);
    for _ in 0..200 {
        let q = rand_quat(&mut rng);
        let b = DVec3::new(
            range(&mut rng, 0.1, 2.0),
            range(&mut rng, 0.1, 2.0),
            range(&mut rng, 0.1, 2.0),
        );
        let (m, minv) = (shape_matrix(q, b), inverse_shape_matrix(q, b));
        assert!((m * minv - DMat3::IDENTITY)
            .abs()
            .to_cols_array()
            .iter()
            .all(|&e| e < 1e-12));
        assert_eq!(m, m.transpose());
        assert_eq!(minv, minv.transpose());
        // The body axis k maps to the lab direction q * e_k, where the semi-axis is b_k.
        for k in 0..3 {
            let tip = (q * DVec3::AXES[k]) * b[k];
            assert!((tip.dot(m * tip) - 1.0).abs() < 1e-13);
        }
    }
}

#[test]
fn coincident_centers_are_finite() {
    let q = DQuat::from_rotation_y(0.3);
    let a = inverse_shape_matrix(q, prolate(0.2, false));
    let b = inverse_shape_matrix(DQuat::IDENTITY, prolate(0.2, true));
    let r = DVec3::new(0.4, -1.0, 2.0);
    let c = perram_wertheim(r, a, r, b);
    assert_eq!(c.delta, 0.0);
    assert!(c.lambda.is_finite() && c.point.is_finite() && c.grad_i.is_finite());
    assert!((c.normal.length() - 1.0).abs() < 1e-15);
    // NaN input must surface, not be mistaken for coincident centers, and must terminate.
    let c = perram_wertheim(r, a, DVec3::new(f64::NAN, 0.0, 0.0), b);
    assert!(c.delta.is_nan());
    // A tiny separation is well defined, since everything is homogeneous in r.
    let c = perram_wertheim(DVec3::ZERO, a, DVec3::splat(1e-150), b);
    assert!(c.delta > 0.0 && c.delta < 1e-140 && c.grad_i.is_finite() && c.normal.is_finite());
}

// ---------------------------------------------------------------------------------------------
// Geometry of the contact.

#[test]
fn contact_point_and_normals() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x5eed_0008);
    for _ in 0..2000 {
        let (i, j) = rand_pair(&mut rng);
        let c = pw(&i, &j);
        let d2 = c.delta * c.delta;
        assert!((i.scale2(c.point) - d2).abs() < 1e-12 * d2);
        assert!((j.scale2(c.point) - d2).abs() < 1e-12 * d2);
        // Outward normals of i and j at r_C, from the shape matrices.
        let ni = (shape_matrix(i.q, i.b) * (c.point - i.c)).normalize();
        let nj = (shape_matrix(j.q, j.b) * (c.point - j.c)).normalize();
        assert!(
            (ni + nj).length() < 1e-10,
            "normals not antiparallel: {ni} {nj}"
        );
        assert!(
            (c.normal - nj).length() < 1e-10,
            "normal {} vs j's {nj}",
            c.normal
        );
        assert!(c.normal.dot(i.c - j.c) > 0.0);
        assert!((c.normal.length() - 1.0).abs() < 1e-14);
        // The MODEL's gradient formula, from the normal.
        let g = c.delta * c.normal / (i.c - j.c).dot(c.normal);
        assert!((g - c.grad_i).length() < 1e-10 * g.length());
    }
}

// ---------------------------------------------------------------------------------------------
// Force and torque from finite differences of delta and of the energy.

fn rotate(e: &Ell, axis: DVec3, angle: f64) -> Ell {
    Ell {
        q: (DQuat::from_axis_angle(axis, angle) * e.q).normalize(),
        ..*e
    }
}

fn shift(e: &Ell, d: DVec3) -> Ell {
    Ell { c: e.c + d, ..*e }
}

#[test]
fn gradients_match_finite_differences() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x5eed_0009);
    let h = 1e-5;
    let energy = |d: f64| 0.5 * (1.0 - d) * (1.0 - d);
    for _ in 0..400 {
        let (i, j) = rand_pair(&mut rng);
        let c = pw(&i, &j);
        let scale = c.grad_i.length();
        let tol = 1e-7 * scale.max(1.0);
        let s_i = c.point - i.c;
        let s_j = c.point - j.c;
        let torque_i = s_i.cross(c.grad_i);
        let torque_j = s_j.cross(-c.grad_i);
        // The MODEL's force law (k_e = 1), to compare with -dU/dr_i.
        let force_i = c.delta * (1.0 - c.delta) * c.normal / (i.c - j.c).dot(c.normal);
        for k in 0..3 {
            let e = DVec3::AXES[k];
            let fd = |a: &Ell, b: &Ell, a2: &Ell, b2: &Ell| {
                (pw(a, b).delta - pw(a2, b2).delta) / (2.0 * h)
            };
            let di = fd(&shift(&i, h * e), &j, &shift(&i, -h * e), &j);
            assert!(
                (di - c.grad_i[k]).abs() < tol,
                "d/dr_i[{k}] {di} vs {}",
                c.grad_i[k]
            );
            let dj = fd(&i, &shift(&j, h * e), &i, &shift(&j, -h * e));
            assert!(
                (dj + c.grad_i[k]).abs() < tol,
                "d/dr_j[{k}] {dj} vs {}",
                -c.grad_i[k]
            );
            let ti = fd(&rotate(&i, e, h), &j, &rotate(&i, e, -h), &j);
            assert!(
                (ti - torque_i[k]).abs() < tol,
                "d/dtheta_i[{k}] {ti} vs {}",
                torque_i[k]
            );
            let tj = fd(&i, &rotate(&j, e, h), &i, &rotate(&j, e, -h));
            assert!(
                (tj - torque_j[k]).abs() < tol,
                "d/dtheta_j[{k}] {tj} vs {}",
                torque_j[k]
            );
            let du = (energy(pw(&shift(&i, h * e), &j).delta)
                - energy(pw(&shift(&i, -h * e), &j).delta))
                / (2.0 * h);
            assert!(
                (-du - force_i[k]).abs() < tol,
                "-dU/dr_i[{k}] {} vs {}",
                -du,
                force_i[k]
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Symmetry.

#[test]
fn swap_symmetry() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x5eed_000a);
    for _ in 0..2000 {
        let (i, j) = rand_pair(&mut rng);
        let a = pw(&i, &j);
        let b = pw(&j, &i);
        let len = (j.c - i.c).length();
        assert!((a.delta - b.delta).abs() < 1e-13 * a.delta);
        assert!((a.lambda + b.lambda - 1.0).abs() < 1e-10);
        assert!((a.point - b.point).length() < 1e-10 * len);
        assert!((a.normal + b.normal).length() < 1e-10);
        assert!((a.grad_i + b.grad_i).length() < 1e-10 * a.grad_i.length());
    }
}
