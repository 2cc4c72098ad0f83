//! `narrowphase::spine::closest_points` against two independent oracles (an exact enumeration
//! of candidate minima, and parry2d's segment-segment closest points), on seeded random pairs
//! and on the degenerate configurations where segment-segment codes usually go wrong.

use glam::DVec2;
use parry2d_f64::math::Vector as PVec;
use parry2d_f64::query::closest_points::closest_points_segment_segment_with_locations_nD;
use parry2d_f64::shape::Segment;
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use tumble_systems::narrowphase::spine::{closest_points, SpineClosest};

/// Mirrors the kernel's private threshold on `1 - (ui.uj)^2`.
const PARALLEL_EPS: f64 = 1e-10;

#[derive(Clone, Copy, Debug)]
struct Pair {
    ci: DVec2,
    ui: DVec2,
    hi: f64,
    cj: DVec2,
    uj: DVec2,
    hj: f64,
}

impl Pair {
    fn eval(&self) -> SpineClosest {
        closest_points(self.ci, self.ui, self.hi, self.cj, self.uj, self.hj)
    }
    fn swapped(&self) -> Pair {
        Pair {
            ci: self.cj,
            ui: self.uj,
            hi: self.hj,
            cj: self.ci,
            uj: self.ui,
            hj: self.hi,
        }
    }
    /// |sin| of the angle between the axes.
    fn sin(&self) -> f64 {
        self.ui.perp_dot(self.uj).abs()
    }
    fn in_parallel_band(&self) -> bool {
        self.sin() * self.sin() <= PARALLEL_EPS
    }
    /// Length scale of the configuration, for tolerances.
    fn scale(&self) -> f64 {
        1.0 + (self.ci - self.cj).length() + self.hi + self.hj
    }
    fn point_i(&self, s: f64) -> DVec2 {
        self.ci + s * self.ui
    }
    fn point_j(&self, s: f64) -> DVec2 {
        self.cj + s * self.uj
    }
}

fn unit(angle: f64) -> DVec2 {
    DVec2::new(angle.cos(), angle.sin())
}

fn uniform(rng: &mut Xoshiro256PlusPlus) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

fn range(rng: &mut Xoshiro256PlusPlus, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * uniform(rng)
}

/// A mix of generic pairs and of the families where the algorithm has special cases.
fn random_pair(rng: &mut Xoshiro256PlusPlus) -> Pair {
    let ai = range(rng, 0.0, std::f64::consts::TAU);
    let ui = unit(ai);
    let mut hi = range(rng, 0.0, 1.5);
    let mut hj = range(rng, 0.0, 1.5);
    let ci = DVec2::new(range(rng, -2.0, 2.0), range(rng, -2.0, 2.0));
    let kind = rng.next_u64() % 10;
    let flip = if rng.next_u64() % 2 == 0 { 0.0 } else { 1.0 };
    let sign = if rng.next_u64() % 2 == 0 { 1.0 } else { -1.0 };
    let offset = DVec2::new(range(rng, -3.0, 3.0), range(rng, -3.0, 3.0));
    let (uj, cj) = match kind {
        // Near parallel or antiparallel, from 1e-15 rad (deep in the parallel band) to 1e-2.
        0 | 1 => {
            let da = sign * 10f64.powf(range(rng, -15.0, -2.0));
            (unit(ai + flip * std::f64::consts::PI + da), ci + offset)
        }
        // Exactly parallel (same or reversed axis vector).
        2 => ((1.0 - 2.0 * flip) * ui, ci + offset),
        // Nearly collinear: j's center close to i's line, axes nearly aligned.
        3 => {
            let da = sign * 10f64.powf(range(rng, -14.0, -3.0));
            let along = range(rng, -3.0, 3.0);
            let perp = sign * 10f64.powf(range(rng, -12.0, -1.0));
            (
                unit(ai + flip * std::f64::consts::PI + da),
                ci + along * ui + perp * ui.perp(),
            )
        }
        // Crossing: j built through a chosen interior point of i.
        4 => {
            let uj = unit(range(rng, 0.0, std::f64::consts::TAU));
            let si = range(rng, -hi, hi);
            let sj = range(rng, -hj, hj);
            (uj, ci + si * ui - sj * uj)
        }
        // Zero half lengths: disks, or a disk against a segment.
        5 => {
            match rng.next_u64() % 3 {
                0 => hi = 0.0,
                1 => hj = 0.0,
                _ => {
                    hi = 0.0;
                    hj = 0.0;
                }
            }
            (unit(range(rng, 0.0, std::f64::consts::TAU)), ci + offset)
        }
        _ => (unit(range(rng, 0.0, std::f64::consts::TAU)), ci + offset),
    };
    Pair {
        ci,
        ui,
        hi,
        cj,
        uj,
        hj,
    }
}

fn random_pairs(seed: u64, n: usize) -> Vec<Pair> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    (0..n).map(|_| random_pair(&mut rng)).collect()
}

/// Squared distance from `p` to segment `[a, b]`, and the segment parameter in [0, 1].
fn point_segment(p: DVec2, a: DVec2, b: DVec2) -> (f64, f64) {
    let ab = b - a;
    let len2 = ab.length_squared();
    let u = if len2 > 0.0 {
        ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((p - (a + u * ab)).length_squared(), u)
}

/// Exact minimum by enumeration: a convex function on the rectangle [0,1]^2 of endpoint
/// parameters has its minimum either at an interior critical point or on one of the four
/// edges, and each edge is an endpoint-to-segment distance. In 2D an interior critical point
/// is a proper crossing, detected by orientation signs (distance exactly 0, points from a
/// 2x2 Cramer solve). Works on endpoints with non-unit directions, to share nothing with the
/// kernel. Returns (dist2, si, sj).
fn oracle_exact(p: &Pair) -> (f64, f64, f64) {
    let (ai, bi) = (p.ci - p.hi * p.ui, p.ci + p.hi * p.ui);
    let (aj, bj) = (p.cj - p.hj * p.uj, p.cj + p.hj * p.uj);
    // Parameter u in [0, 1] on [a, b] back to the signed position in [-h, h].
    let si_of = |u: f64| p.hi * (2.0 * u - 1.0);
    let sj_of = |u: f64| p.hj * (2.0 * u - 1.0);
    let mut best = (f64::INFINITY, 0.0, 0.0);
    let mut consider = |c: (f64, f64, f64)| {
        if c.0 < best.0 {
            best = c;
        }
    };
    let (q, u) = point_segment(ai, aj, bj);
    consider((q, -p.hi, sj_of(u)));
    let (q, u) = point_segment(bi, aj, bj);
    consider((q, p.hi, sj_of(u)));
    let (q, u) = point_segment(aj, ai, bi);
    consider((q, si_of(u), -p.hj));
    let (q, u) = point_segment(bj, ai, bi);
    consider((q, si_of(u), p.hj));
    let orient = |a: DVec2, b: DVec2, c: DVec2| (b - a).perp_dot(c - a);
    let (o1, o2) = (orient(ai, bi, aj), orient(ai, bi, bj));
    let (o3, o4) = (orient(aj, bj, ai), orient(aj, bj, bi));
    if o1 * o2 < 0.0 && o3 * o4 < 0.0 {
        // Minimise |w + x d1 - y d2|^2 for the crossing's parameters.
        let (d1, d2, w) = (bi - ai, bj - aj, ai - aj);
        let (a11, a12, a22) = (d1.dot(d1), -d1.dot(d2), d2.dot(d2));
        let (r1, r2) = (-d1.dot(w), d2.dot(w));
        let det = a11 * a22 - a12 * a12;
        let x = (r1 * a22 - a12 * r2) / det;
        let y = (a11 * r2 - a12 * r1) / det;
        consider((0.0, si_of(x), sj_of(y)));
    }
    best
}

/// parry2d's segment-segment closest points (Ericson's clamped variant on endpoints).
fn oracle_parry(p: &Pair) -> f64 {
    let v = |x: DVec2| PVec::new(x.x, x.y);
    let (ai, bi) = (v(p.ci - p.hi * p.ui), v(p.ci + p.hi * p.ui));
    let (aj, bj) = (v(p.cj - p.hj * p.uj), v(p.cj + p.hj * p.uj));
    let (li, lj) = closest_points_segment_segment_with_locations_nD((&ai, &bi), (&aj, &bj));
    let pi = Segment::new(ai, bi).point_at(&li);
    let pj = Segment::new(aj, bj).point_at(&lj);
    (pi - pj).length_squared()
}

/// How far `dist2` may be from the exact minimum: rounding, plus, in the parallel band, the
/// allowed excess of taking the middle of the overlap (the distance varies along the overlap
/// with slope |sin|, over at most min(hi, hj) from the middle to the best end).
fn dist_tolerance(p: &Pair) -> f64 {
    let rounding = 1e-13 * p.scale();
    if p.in_parallel_band() {
        rounding + 2.0 * p.sin() * p.scale()
    } else {
        rounding
    }
}

/// Checks that hold for any output: finite, on the segments, self-consistent.
fn assert_consistent(p: &Pair, c: &SpineClosest) {
    assert!(
        c.si.is_finite() && c.sj.is_finite() && c.d.is_finite() && c.dist2.is_finite(),
        "{p:?} -> {c:?}"
    );
    assert!(c.si.abs() <= p.hi && c.sj.abs() <= p.hj, "{p:?} -> {c:?}");
    assert_eq!(c.dist2, c.d.length_squared(), "{p:?} -> {c:?}");
    let d = p.point_i(c.si) - p.point_j(c.sj);
    assert!(
        (d - c.d).length() <= 1e-14 * p.scale(),
        "{p:?} -> {c:?}: d {} != {}",
        c.d,
        d
    );
}

#[test]
fn random_pairs_match_exact_oracle() {
    let pairs = random_pairs(0x5eed_0001, 20_000);
    let mut max_dist_err: f64 = 0.0;
    let mut max_point_err: f64 = 0.0;
    let mut points_checked = 0;
    for p in &pairs {
        let c = p.eval();
        assert_consistent(p, &c);
        let (q, si, sj) = oracle_exact(p);
        let err = (c.dist2.sqrt() - q.sqrt()).abs();
        assert!(
            err <= dist_tolerance(p),
            "{p:?} -> {c:?}: oracle dist2 {q}, si {si}, sj {sj}"
        );
        if !p.in_parallel_band() {
            max_dist_err = max_dist_err.max(err / p.scale());
        }
        // The minimiser is unique and well conditioned away from parallel (the Hessian's
        // smallest eigenvalue is 1 - |ui.uj|), so the points themselves must agree.
        if p.sin() > 1e-2 {
            let perr = (c.si - si).abs().max((c.sj - sj).abs());
            assert!(
                perr <= 1e-10 * p.scale(),
                "{p:?} -> {c:?}: oracle si {si}, sj {sj}"
            );
            max_point_err = max_point_err.max(perr / p.scale());
            points_checked += 1;
        }
    }
    assert!(points_checked > 10_000);
    eprintln!("max rel dist error {max_dist_err:e}, max rel point error {max_point_err:e}");
}

#[test]
fn random_pairs_match_parry() {
    let pairs = random_pairs(0x5eed_0002, 20_000);
    for p in &pairs {
        let c = p.eval();
        assert_consistent(p, &c);
        let q = oracle_parry(p);
        // parry treats as parallel only |d1|^2 |d2|^2 - (d1.d2)^2 below f64::EPSILON, and then
        // takes an endpoint, so near parallel both sides may exceed the minimum by the band's
        // allowance; the exact oracle above pins the kernel itself.
        // Its s = (b f - c e) / (a c - b^2) also cancels near parallel, to a distance error of
        // order eps_mach * scale / sin.
        let err = (c.dist2.sqrt() - q.sqrt()).abs();
        let tol = dist_tolerance(p) + 1e-15 * p.scale() / p.sin().min(1.0);
        assert!(err <= tol, "{p:?} -> {c:?}: parry dist2 {q}");
    }
}

#[test]
fn swapping_spines_mirrors_the_result() {
    let pairs = random_pairs(0x5eed_0003, 20_000);
    for p in &pairs {
        let c = p.eval();
        let m = p.swapped().eval();
        assert_consistent(&p.swapped(), &m);
        // The crossing point of nearly parallel lines is conditioned as eps_mach / sin; in the
        // band the two orders take the middle of the overlap on different axes, which differ
        // by order sin * length.
        let tol = if p.in_parallel_band() {
            1e-13 * p.scale() + 4.0 * p.sin() * p.scale()
        } else {
            1e-13 * p.scale() / p.sin().min(1.0)
        };
        assert!(
            (m.si - c.sj).abs() <= tol && (m.sj - c.si).abs() <= tol,
            "{p:?}: {c:?} vs swapped {m:?}"
        );
        assert!((m.d + c.d).length() <= tol, "{p:?}: {c:?} vs swapped {m:?}");
        assert!(
            (m.dist2.sqrt() - c.dist2.sqrt()).abs() <= dist_tolerance(p),
            "{p:?}: {c:?} vs swapped {m:?}"
        );
    }
}

/// Asserts the expected closest points, with d recomputed from them.
fn assert_closest(p: &Pair, si: f64, sj: f64, tol: f64) -> SpineClosest {
    let c = p.eval();
    assert_consistent(p, &c);
    assert!(
        (c.si - si).abs() <= tol && (c.sj - sj).abs() <= tol,
        "{p:?} -> {c:?}, expected si {si}, sj {sj}"
    );
    let d = p.point_i(si) - p.point_j(sj);
    assert!(
        (c.dist2 - d.length_squared()).abs() <= tol,
        "{p:?} -> {c:?}, expected dist2 {}",
        d.length_squared()
    );
    c
}

/// Spine i along a generic direction, so that no result is exact by accident of axis
/// alignment; positions are given in i's frame (along, across).
fn frame() -> (DVec2, DVec2) {
    (DVec2::new(0.3, -0.7), unit(0.61))
}

fn in_frame(along: f64, across: f64) -> DVec2 {
    let (c, u) = frame();
    c + along * u + across * u.perp()
}

fn rotate(v: DVec2, angle: f64) -> DVec2 {
    unit(angle).rotate(v)
}

#[test]
fn exactly_parallel_takes_middle_of_overlap() {
    let (ci, ui) = frame();
    // j's projection on i is [0.3 - 0.5, 0.3 + 0.5] = [-0.2, 0.8], overlap with [-0.5, 0.5]
    // is [-0.2, 0.5], middle 0.15, which is -0.15 on j.
    let p = Pair {
        ci,
        ui,
        hi: 0.5,
        cj: in_frame(0.3, 0.2),
        uj: ui,
        hj: 0.5,
    };
    let c = assert_closest(&p, 0.15, -0.15, 1e-14);
    assert!((c.dist2 - 0.04).abs() < 1e-15);
    assert!((c.d + 0.2 * ui.perp()).length() < 1e-15, "{c:?}");
    // Antiparallel: same segment as a set, j's parameter reversed.
    let a = Pair { uj: -ui, ..p };
    assert_closest(&a, 0.15, 0.15, 1e-14);
    // j inside i: the overlap is j itself.
    let inner = Pair {
        hi: 1.0,
        hj: 0.25,
        cj: in_frame(-0.4, -0.1),
        ..p
    };
    assert_closest(&inner, -0.4, 0.0, 1e-14);
    // i inside j.
    let outer = Pair {
        hi: 0.25,
        hj: 1.0,
        cj: in_frame(0.6, -0.1),
        ..p
    };
    assert_closest(&outer, 0.0, -0.6, 1e-14);
}

#[test]
fn parallel_disjoint_takes_nearest_endpoints() {
    let (ci, ui) = frame();
    // Projections [-0.5, 0.5] and [1.2, 1.8]: gap 0.7, offset 0.3.
    let p = Pair {
        ci,
        ui,
        hi: 0.5,
        cj: in_frame(1.5, 0.3),
        uj: ui,
        hj: 0.3,
    };
    let c = assert_closest(&p, 0.5, -0.3, 1e-14);
    assert!((c.dist2 - (0.49 + 0.09)).abs() < 1e-14);
    assert_closest(&Pair { uj: -ui, ..p }, 0.5, 0.3, 1e-14);
    // j on the other side.
    let q = Pair {
        cj: in_frame(-1.5, -0.3),
        ..p
    };
    assert_closest(&q, -0.5, 0.3, 1e-14);
    assert_closest(&Pair { uj: -ui, ..q }, -0.5, -0.3, 1e-14);
}

#[test]
fn collinear_overlapping_and_disjoint() {
    let (ci, ui) = frame();
    // Overlap [-0.1, 0.5] of [-0.5, 0.5] and [-0.1, 0.9]: middle 0.2, j at 0.2 - 0.4.
    let p = Pair {
        ci,
        ui,
        hi: 0.5,
        cj: in_frame(0.4, 0.0),
        uj: ui,
        hj: 0.5,
    };
    let c = assert_closest(&p, 0.2, -0.2, 1e-14);
    assert!(c.dist2 < 1e-30, "{c:?}");
    assert_closest(&Pair { uj: -ui, ..p }, 0.2, 0.2, 1e-14);
    // Disjoint by 1: nearest endpoints.
    let q = Pair {
        cj: in_frame(2.0, 0.0),
        ..p
    };
    let c = assert_closest(&q, 0.5, -0.5, 1e-14);
    assert!((c.dist2 - 1.0).abs() < 1e-14);
    assert!((c.d + ui).length() < 1e-14, "{c:?}");
    assert_closest(&Pair { uj: -ui, ..q }, 0.5, 0.5, 1e-14);
    // Touching end to end.
    let t = Pair {
        cj: in_frame(1.0, 0.0),
        ..p
    };
    let c = assert_closest(&t, 0.5, -0.5, 1e-14);
    assert!(c.dist2 < 1e-30, "{c:?}");
}

#[test]
fn nearly_parallel_stays_near_middle() {
    let (ci, ui) = frame();
    let base = Pair {
        ci,
        ui,
        hi: 0.5,
        cj: in_frame(0.3, 0.2),
        uj: ui,
        hj: 0.5,
    };
    for angle in [1e-12, -1e-12, 1e-8, -1e-8, 1e-6, -1e-6] {
        for (flip, sj) in [(0.0, -0.15), (std::f64::consts::PI, 0.15)] {
            let p = Pair {
                uj: rotate(ui, flip + angle),
                ..base
            };
            assert!(p.in_parallel_band());
            // Rotating j about its center by `angle` moves its projection by at most
            // hj * angle^2 / 2 and its end by hj * angle across, so the middle moves by O(angle).
            let c = assert_closest(&p, 0.15, sj, 2.0 * angle.abs() + 1e-14);
            let (q, _, _) = oracle_exact(&p);
            let excess = c.dist2.sqrt() - q.sqrt();
            assert!(
                excess >= -1e-14 && excess <= 0.5 * angle.abs() + 1e-14,
                "{p:?} -> {c:?}, exact {q}"
            );
        }
    }
}

#[test]
fn rotation_through_parallel_is_continuous() {
    let (ci, ui) = frame();
    for (flip, cj, hj) in [
        (0.0, in_frame(0.3, 0.2), 0.5),
        (std::f64::consts::PI, in_frame(-0.2, -0.05), 0.7),
        (0.0, in_frame(0.1, 0.05), 0.3),
    ] {
        let p = |angle: f64| Pair {
            ci,
            ui,
            hi: 0.5,
            cj,
            uj: rotate(ui, flip + angle),
            hj,
        };
        let n = 2000;
        let max_angle = 2e-6;
        let step = 2.0 * max_angle / n as f64;
        let mut prev = p(-max_angle).eval();
        for k in 1..=n {
            let pk = p(-max_angle + k as f64 * step);
            let c = pk.eval();
            assert_consistent(&pk, &c);
            let jump = (c.si - prev.si).abs().max((c.sj - prev.sj).abs());
            assert!(
                jump <= 4.0 * step * pk.scale() + 1e-15,
                "step {k}: {prev:?} -> {c:?}"
            );
            prev = c;
        }
        // The exact minimiser flips across the overlap through parallel: that is what the
        // middle rule removes, and what this test would catch.
        let (_, lo, _) = oracle_exact(&p(-max_angle));
        let (_, hi, _) = oracle_exact(&p(max_angle));
        assert!((lo - hi).abs() > 0.1, "{lo} {hi}");
    }
}

#[test]
fn distance_nearly_continuous_across_parallel_threshold() {
    // At |sin| = 1e-5 the kernel switches from the middle of the overlap to the exact
    // solution: the points jump there, the distance only by the middle rule's excess.
    let (ci, ui) = frame();
    let p = |angle: f64| Pair {
        ci,
        ui,
        hi: 0.5,
        cj: in_frame(0.3, 0.2),
        uj: rotate(ui, angle),
        hj: 0.5,
    };
    let (n, from, to) = (3000, 5e-6, 2e-5);
    let step = (to - from) / n as f64;
    let mut prev = p(from).eval();
    let mut switched = false;
    for k in 1..=n {
        let pk = p(from + k as f64 * step);
        let c = pk.eval();
        assert_consistent(&pk, &c);
        // The excess is 0.35 * sin here (overlap [-0.2, 0.5], middle 0.15).
        let jump = (c.dist2.sqrt() - prev.dist2.sqrt()).abs();
        assert!(jump <= 0.5e-5 + step * pk.scale(), "{prev:?} -> {c:?}");
        switched |= (c.si - prev.si).abs() > 0.1;
        prev = c;
    }
    assert!(switched, "the sweep should cross the threshold");
}

#[test]
fn crossing_spines_have_zero_distance() {
    let (ci, ui) = frame();
    // Perpendicular cross at i's 0.1, j's -0.2.
    let p = Pair {
        ci,
        ui,
        hi: 0.5,
        cj: in_frame(0.1, 0.2),
        uj: ui.perp(),
        hj: 0.5,
    };
    let c = assert_closest(&p, 0.1, -0.2, 1e-14);
    assert!(c.dist2 < 1e-30, "{c:?}");
    // Oblique and shallow crossings, through the centers and at an end.
    for angle in [0.3, 2.5, 1e-3, 2e-5] {
        let uj = rotate(ui, angle);
        for (si, sj) in [(0.0, 0.0), (0.37, -0.12), (0.5, 0.2), (-0.5, -0.5)] {
            let p = Pair {
                ci,
                ui,
                hi: 0.5,
                cj: ci + si * ui - sj * uj,
                uj,
                hj: 0.5,
            };
            let c = p.eval();
            assert_consistent(&p, &c);
            assert!(c.dist2 < 1e-28, "{p:?} -> {c:?}");
            // Points conditioned as eps_mach / sin(angle).
            let tol = 4e-15 / angle.sin();
            assert!(
                (c.si - si).abs() <= tol && (c.sj - sj).abs() <= tol,
                "{p:?} -> {c:?}"
            );
        }
    }
}

#[test]
fn t_configurations() {
    let (ci, ui) = frame();
    // Foot of j above the interior of i.
    let p = Pair {
        ci,
        ui,
        hi: 1.0,
        cj: in_frame(0.3, 0.8),
        uj: ui.perp(),
        hj: 0.5,
    };
    let c = assert_closest(&p, 0.3, -0.5, 1e-14);
    assert!((c.dist2 - 0.09).abs() < 1e-14);
    assert!((c.d + 0.3 * ui.perp()).length() < 1e-14);
    // Same with j reversed: the foot is now at +hj.
    assert_closest(
        &Pair {
            uj: -ui.perp(),
            ..p
        },
        0.3,
        0.5,
        1e-14,
    );
    // Foot beyond i's end: end to end.
    let q = Pair {
        cj: in_frame(1.5, 0.8),
        ..p
    };
    let c = assert_closest(&q, 1.0, -0.5, 1e-14);
    assert!((c.dist2 - 0.34).abs() < 1e-14);
    // Roles swapped: i's end against j's side.
    let r = Pair {
        ci,
        ui,
        hi: 0.5,
        cj: in_frame(0.9, 0.25),
        uj: ui.perp(),
        hj: 1.0,
    };
    let c = assert_closest(&r, 0.5, -0.25, 1e-14);
    assert!((c.dist2 - 0.16).abs() < 1e-14);
    // Oblique: i's end closest to j's interior, computed by hand in j's frame.
    let uj = rotate(ui, 2.0);
    let r = Pair {
        ci,
        ui,
        hi: 0.5,
        cj: ci + 1.2 * ui + 0.3 * uj.perp(),
        uj,
        hj: 1.0,
    };
    let end = ci + 0.5 * ui;
    let sj = (end - r.cj).dot(uj);
    assert!(sj.abs() < 1.0);
    let c = assert_closest(&r, 0.5, sj, 1e-14);
    let across = (end - r.cj).perp_dot(uj);
    assert!((c.dist2 - across * across).abs() < 1e-14);
}

#[test]
fn zero_length_spines_are_exact() {
    let (ci, ui) = frame();
    // Disk against disk: exactly the center distance, whatever the axes.
    for (cj, uj) in [
        (DVec2::new(1.1, 0.37), ui),
        (DVec2::new(-0.2, 2.0), ui.perp()),
        (DVec2::new(0.3 + 1e-9, -0.7), -ui),
        (ci, unit(1.0)),
    ] {
        let p = Pair {
            ci,
            ui,
            hi: 0.0,
            cj,
            uj,
            hj: 0.0,
        };
        let c = p.eval();
        assert_eq!(c.si, 0.0);
        assert_eq!(c.sj, 0.0);
        assert_eq!(c.d, ci - cj);
        assert_eq!(c.dist2, (ci - cj).length_squared());
    }
    // Disk against segment, projection inside, beyond either end, and parallel axes.
    for (across, along, uj_disk) in [
        (0.4, 0.3, ui.perp()),
        (-0.4, 0.3, ui),
        (0.2, 1.7, ui.perp()),
        (0.2, -1.3, -ui),
        (0.0, 0.6, ui),
    ] {
        let seg = Pair {
            ci,
            ui,
            hi: 1.0,
            cj: in_frame(along, across),
            uj: uj_disk,
            hj: 0.0,
        };
        let foot = along.clamp(-1.0, 1.0);
        let c = assert_closest(&seg, foot, 0.0, 1e-14);
        assert_eq!(c.sj, 0.0);
        let (q, _) = point_segment(seg.cj, ci - ui, ci + ui);
        assert!((c.dist2 - q).abs() < 1e-14, "{c:?} vs {q}");
        // Disk on the i side.
        let m = seg.swapped().eval();
        assert_eq!(m.si, 0.0);
        assert!((m.sj - foot).abs() < 1e-14, "{m:?}");
        assert!((m.dist2 - q).abs() < 1e-14, "{m:?} vs {q}");
    }
}

#[test]
fn identical_spines() {
    let (ci, ui) = frame();
    for uj in [ui, -ui] {
        let p = Pair {
            ci,
            ui,
            hi: 0.7,
            cj: ci,
            uj,
            hj: 0.7,
        };
        let c = p.eval();
        assert_eq!(c.si, 0.0);
        assert_eq!(c.sj, 0.0);
        assert_eq!(c.dist2, 0.0);
    }
}
