//! The per-particle sweeps of the 2D model on [`F2`] lanes, two particles at a time: turning
//! orientations ([`Space2::rotate`], bitwise the same) and the largest speed and non-affine
//! displacement the neighbor list needs every step.
//!
//! The short series of `sin` and `cos` that turns an axis by one step's small angle costs
//! five divisions by constants (a reciprocal would round differently), which on lanes are
//! packed two to an instruction; `x^2/12` is taken as `(x^2/6)/2`, the same number (halving
//! is exact, and where `x^2/12` would be subnormal the term is far below the rounding of the
//! `1 -` it is subtracted from). Angles outside the series' range take the scalar routine.
//!
//! [`Space2::rotate`]: crate::space::Space::rotate

use crate::lanes::F2;
use crate::sim_box::{Flow, Geometry, ROUNDING_MAGIC};
use crate::space::{scalar_largest_move, Angle2, Space, Space2, SMALL_ANGLE};
use glam::DVec2;

/// Turns `q[k]` by the angle `w[k] * dt` into `out[k]` for every `k`.
pub(crate) fn rotate_all(q: &[Angle2], w: &[f64], dt: f64, out: &mut [Angle2]) {
    let n = q.len().min(w.len()).min(out.len());
    let (q, w, out) = (&q[..n], &w[..n], &mut out[..n]);
    let abs_mask = F2::splat(f64::from_bits(!(1u64 << 63)));
    let (dt2, small_angle) = (F2::splat(dt), F2::splat(SMALL_ANGLE));
    for ((q, w), out) in q
        .chunks_exact(2)
        .zip(w.chunks_exact(2))
        .zip(out.chunks_exact_mut(2))
    {
        let x = F2::new(w[0], w[1]) * dt2;
        if (x & abs_mask).lt(small_angle).bitmask() == 3 {
            let (s, c) = series(x);
            let ux = F2::new(q[0].axis.x, q[1].axis.x);
            let uy = F2::new(q[0].axis.y, q[1].axis.y);
            let rx = c * ux - s * uy;
            let ry = s * ux + c * uy;
            // One Newton step back onto the unit circle, as `Space2::rotate`.
            let scale = F2::splat(1.5) - F2::splat(0.5) * (rx * rx + ry * ry);
            let (ax, ay) = ((rx * scale).to_array(), (ry * scale).to_array());
            let theta = (F2::new(q[0].theta, q[1].theta) + x).to_array();
            for l in 0..2 {
                out[l] = Angle2 {
                    theta: theta[l],
                    axis: DVec2::new(ax[l], ay[l]),
                };
            }
        } else {
            out[0] = Space2::rotate(&q[0], w[0] * dt);
            out[1] = Space2::rotate(&q[1], w[1] * dt);
        }
    }
    if n % 2 == 1 {
        out[n - 1] = Space2::rotate(&q[n - 1], w[n - 1] * dt);
    }
}

/// `x` and `y` of two vectors, as lanes.
#[inline(always)]
fn split(a: DVec2, b: DVec2) -> (F2, F2) {
    (F2::new(a.x, b.x), F2::new(a.y, b.y))
}

/// Lane-wise maximum that ignores NaN in `x`, as `f64::max` does.
#[inline(always)]
fn max(m: F2, x: F2) -> F2 {
    F2::select(x.gt(m), x, m)
}

/// The larger lane, ignoring NaN as `f64::max` does.
fn reduce(m: F2) -> f64 {
    let [a, b] = m.to_array();
    a.max(b)
}

/// The largest `|v[k]|^2` (0 for none).
pub(crate) fn max_length_squared(v: &[DVec2]) -> f64 {
    let mut m = F2::zero();
    let pairs = v.chunks_exact(2);
    let last = pairs
        .remainder()
        .first()
        .map_or(0.0, |v| v.length_squared());
    for v in pairs {
        let (x, y) = split(v[0], v[1]);
        m = max(m, x * x + y * y);
    }
    reduce(m).max(last)
}

/// The largest `|d_k|^2` over particles of the non-affine displacement
/// `d_k = min_image(pos[k] - affine_map(reference[k], from))` (0 for none).
pub(crate) fn max_displacement_squared(
    geom: &Geometry<Space2>,
    pos: &[DVec2],
    reference: &[DVec2],
    from: f64,
) -> f64 {
    let n = pos.len().min(reference.len());
    let (pos, reference) = (&pos[..n], &reference[..n]);
    // Pure shear maps with an exponential: that rare case takes the scalar rule.
    let shear = match geom.flow {
        Flow::None => 0.0,
        Flow::Simple(_) => geom.strain - from,
        Flow::Pure(_) => {
            return pos
                .iter()
                .zip(reference)
                .map(|(r, r0)| {
                    geom.min_image(*r - geom.affine_map(*r0, from))
                        .0
                        .length_squared()
                })
                .fold(0.0, f64::max);
        }
    };
    if crate::par::shared_out(n) {
        use rayon::prelude::*;
        let c = crate::par::PARTICLE_CHUNK;
        return pos
            .par_chunks(c)
            .zip(reference.par_chunks(c))
            .map(|(pos, reference)| max_displacement_squared(geom, pos, reference, from))
            .reduce(|| 0.0, f64::max);
    }
    let magic = F2::splat(ROUNDING_MAGIC);
    let round = |x: F2| (x + magic) - magic;
    let (shear, offset) = (F2::splat(shear), F2::splat(geom.le_offset));
    let (lx, ly) = (F2::splat(geom.sides.x), F2::splat(geom.sides.y));
    let (inv_lx, inv_ly) = (F2::splat(geom.inv_sides.x), F2::splat(geom.inv_sides.y));
    let mut m = F2::zero();
    for (r, r0) in pos.chunks_exact(2).zip(reference.chunks_exact(2)) {
        let (x, y) = split(r[0], r[1]);
        let (x0, y0) = split(r0[0], r0[1]);
        // A bound, not a result: any rounding will do, but this is `Geometry`'s rule.
        let dx = x - (x0 + shear * y0);
        let dy = y - y0;
        let ny = round(dy * inv_ly);
        let dy = dy - ny * ly;
        let dx = dx - ny * offset;
        let dx = dx - round(dx * inv_lx) * lx;
        m = max(m, dx * dx + dy * dy);
    }
    let last = if n % 2 == 1 {
        let (r, r0) = (pos[n - 1], reference[n - 1]);
        geom.min_image(r - geom.affine_map(r0, from))
            .0
            .length_squared()
    } else {
        0.0
    };
    reduce(m).max(last)
}

/// Whether every force and torque is finite, two particles at a time: `x - x` is `+0` for a
/// finite `x` and NaN otherwise, and a sum of such terms is `0` exactly when all are finite.
// `x - x` is the point: it is `+0` only for a finite `x`.
#[allow(clippy::eq_op)]
pub(crate) fn all_finite(force: &[DVec2], torque: &[f64]) -> bool {
    let n = force.len().min(torque.len());
    let (force, torque) = (&force[..n], &torque[..n]);
    let mut sum = F2::zero();
    for (f, t) in force.chunks_exact(2).zip(torque.chunks_exact(2)) {
        let (a, b) = (F2::new(f[0].x, f[0].y), F2::new(f[1].x, f[1].y));
        let t = F2::new(t[0], t[1]);
        sum = sum + ((a - a) + (b - b)) + (t - t);
    }
    let [x, y] = sum.to_array();
    let last = if n % 2 == 1 {
        force[n - 1].is_finite() && torque[n - 1].is_finite()
    } else {
        true
    };
    x == 0.0 && y == 0.0 && last
}

/// [`Space::largest_move`] of the 2D model: two particles at a time, by `Geometry`'s rule for
/// the minimum image (the same operations in the same order, so the same numbers).
pub(crate) fn largest_move(
    geom: &Geometry<Space2>,
    pos: &[DVec2],
    before: &[DVec2],
    from: f64,
    size: &[f64],
) -> (f64, usize) {
    let n = pos.len().min(before.len()).min(size.len());
    let (pos, before, size) = (&pos[..n], &before[..n], &size[..n]);
    // Pure shear maps with an exponential: that rare case takes the scalar rule.
    let shear = match geom.flow {
        Flow::None => 0.0,
        Flow::Simple(_) => geom.strain - from,
        Flow::Pure(_) => return scalar_largest_move(geom, pos, before, from, size, 0),
    };
    if crate::par::shared_out(n) {
        use rayon::prelude::*;
        let c = crate::par::PARTICLE_CHUNK;
        return pos
            .par_chunks(c)
            .zip(before.par_chunks(c).zip(size.par_chunks(c)))
            .enumerate()
            .map(|(k, (pos, (before, size)))| {
                let (frac, at) = largest_move(geom, pos, before, from, size);
                (frac, at + k * c)
            })
            .reduce(|| (0.0, 0), later_move);
    }
    let magic = F2::splat(ROUNDING_MAGIC);
    let round = |x: F2| (x + magic) - magic;
    let (shear, offset) = (F2::splat(shear), F2::splat(geom.le_offset));
    let (lx, ly) = (F2::splat(geom.sides.x), F2::splat(geom.sides.y));
    let (inv_lx, inv_ly) = (F2::splat(geom.inv_sides.x), F2::splat(geom.inv_sides.y));
    // The largest of each lane (even and odd particles) and where it is, as the scalar rule
    // keeps them; the lanes are merged at the end.
    let (mut worst, mut worst_at) = (F2::zero(), F2::new(0.0, 1.0));
    let mut at = F2::new(0.0, 1.0);
    for ((r, r0), s) in pos
        .chunks_exact(2)
        .zip(before.chunks_exact(2))
        .zip(size.chunks_exact(2))
    {
        let (x, y) = split(r[0], r[1]);
        let (x0, y0) = split(r0[0], r0[1]);
        let dx = x - (x0 + shear * y0);
        let dy = y - y0;
        let ny = round(dy * inv_ly);
        let dy = dy - ny * ly;
        let dx = dx - ny * offset;
        let dx = dx - round(dx * inv_lx) * lx;
        let frac = (dx * dx + dy * dy).sqrt() / F2::new(s[0], s[1]);
        let worse = frac.gt(worst) | frac.is_nan();
        worst = F2::select(worse, frac, worst);
        worst_at = F2::select(worse, at, worst_at);
        at = at + F2::splat(2.0);
    }
    let (w, a) = (worst.to_array(), worst_at.to_array());
    let (even, odd) = ((w[0], a[0] as usize), (w[1], a[1] as usize));
    // The lanes interleave: of two NaN the later particle wins, of two equal numbers the
    // earlier; when the odd lane holds its start, (0, 1) loses to anything the even one has.
    let merged = if even.1 < odd.1 {
        later_move(even, odd)
    } else {
        later_move(odd, even)
    };
    if n % 2 == 1 {
        later_move(
            merged,
            scalar_largest_move(
                geom,
                &pos[n - 1..],
                &before[n - 1..],
                from,
                &size[n - 1..],
                n - 1,
            ),
        )
    } else {
        merged
    }
}

/// Of the largest move `a` of some particles and `b` of later ones, the largest of all by
/// the scalar rule: `b` only if it is larger or NaN, unless `a` is NaN and `b` is not.
fn later_move(a: (f64, usize), b: (f64, usize)) -> (f64, usize) {
    if b.0.is_nan() || (!a.0.is_nan() && b.0 > a.0) {
        b
    } else {
        a
    }
}

/// The series of `small_sin_cos` in `space`, on lanes.
#[inline(always)]
fn series(x: F2) -> (F2, F2) {
    let one = F2::splat(1.0);
    let x2 = x * x;
    let sixth = x2 / F2::splat(6.0);
    let s = x * (one - sixth * (one - x2 / F2::splat(20.0) * (one - x2 / F2::splat(42.0))));
    let twelfth = sixth * F2::splat(0.5);
    let c = one - x2 * F2::splat(0.5) * (one - twelfth * (one - x2 / F2::splat(30.0)));
    (s, c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim_box::{Deformation, SimBox};

    #[test]
    fn turning_many_is_bitwise_turning_each() {
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        let mut unif = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let n = 1001;
        let q: Vec<Angle2> = (0..n).map(|_| Angle2::new(40.0 * unif() - 20.0)).collect();
        // Rates from rest to past the series' range, tiny ones included.
        let w: Vec<f64> = (0..n)
            .map(|k| match k % 5 {
                0 => 0.0,
                1 => 1e-160 * (unif() - 0.5),
                2 => 1e-4 * (unif() - 0.5),
                3 => 0.4 * (unif() - 0.5),
                _ => 2.0 * (unif() - 0.5),
            })
            .collect();
        let mut out = vec![Angle2::default(); n];
        for dt in [0.02, 0.005] {
            rotate_all(&q, &w, dt, &mut out);
            for k in 0..n {
                let each = Space2::rotate(&q[k], w[k] * dt);
                assert_eq!(out[k].theta.to_bits(), each.theta.to_bits(), "{k}");
                assert_eq!(out[k].axis.x.to_bits(), each.axis.x.to_bits(), "{k}");
                assert_eq!(out[k].axis.y.to_bits(), each.axis.y.to_bits(), "{k}");
            }
        }
    }

    #[test]
    fn all_finite_finds_any_infinity_or_nan() {
        for n in [0usize, 1, 2, 5, 64] {
            let force: Vec<DVec2> = (0..n)
                .map(|k| {
                    DVec2::new(
                        k as f64 - 3.0,
                        f64::MAX * if k % 2 == 0 { 1.0 } else { -1.0 },
                    )
                })
                .collect();
            let torque: Vec<f64> = (0..n).map(|k| 1e-310 * k as f64 - 0.0).collect();
            assert!(all_finite(&force, &torque), "{n}");
            for k in 0..n {
                for bad in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
                    let (mut f, mut t) = (force.clone(), torque.clone());
                    match k % 3 {
                        0 => f[k].x = bad,
                        1 => f[k].y = bad,
                        _ => t[k] = bad,
                    }
                    assert!(!all_finite(&f, &t), "{n} {k} {bad}");
                }
            }
        }
    }

    #[test]
    fn largest_move_on_lanes_is_bitwise_the_scalar_rule() {
        let mut x: u64 = 0x5851_f42d_4c95_7f2d;
        let mut unif = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        for deformation in [
            Deformation::Still,
            Deformation::SimpleShear { strain_rate: 0.3 },
            Deformation::PureShear { strain_rate: 0.3 },
        ] {
            let sim_box = SimBox::<Space2> {
                sides: DVec2::new(12.0, 9.0),
                deformation,
            };
            let geom = sim_box.geometry(0.71);
            // Past the size where the sweep is shared out over threads, too.
            for n in [0, 1, 2, 3, 7, 100, 20001] {
                let mut before: Vec<DVec2> = (0..n)
                    .map(|_| DVec2::new(12.0 * unif() - 6.0, 9.0 * unif() - 4.5))
                    .collect();
                let size: Vec<f64> = (0..n).map(|k| if k % 2 == 0 { 1.0 } else { 1.4 }).collect();
                let mut pos: Vec<DVec2> = before
                    .iter()
                    .map(|r| {
                        let step = DVec2::new(unif() - 0.5, unif() - 0.5) * 0.1;
                        geom.wrap(geom.affine_map(*r, 0.68) + step).0
                    })
                    .collect();
                let check = |pos: &[DVec2], before: &[DVec2], what: &str| {
                    let lanes = largest_move(&geom, pos, before, 0.68, &size);
                    let scalar = scalar_largest_move(&geom, pos, before, 0.68, &size, 0);
                    assert_eq!(lanes.0.to_bits(), scalar.0.to_bits(), "{what} {n}");
                    assert_eq!(lanes.1, scalar.1, "{what} {n}");
                    lanes
                };
                check(&pos, &before, "random");
                if n >= 7 {
                    // Two equal largest moves (one particle's twice, same size): the first
                    // wins; then NaN: the last NaN wins.
                    let (a, b) = (2, if n % 2 == 1 { n - 1 } else { n - 2 });
                    pos[a] = geom
                        .wrap(geom.affine_map(before[a], 0.68) + DVec2::new(0.3, 0.2))
                        .0;
                    (pos[b], before[b]) = (pos[a], before[a]);
                    assert_eq!(check(&pos, &before, "ties").1, a);
                    pos[1] = DVec2::NAN;
                    assert_eq!(check(&pos, &before, "one NaN").1, 1);
                    pos[n - 3] = DVec2::NAN;
                    assert_eq!(check(&pos, &before, "two NaN").1, n - 3);
                }
                // No move at all: (0, 0).
                let none = largest_move(&geom, &before, &before, 0.71, &size);
                assert_eq!((none.0, none.1), (0.0, 0), "{n}");
            }
        }
    }

    #[test]
    fn sweeps_agree_with_the_scalar_rules() {
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut unif = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        for deformation in [
            Deformation::Still,
            Deformation::SimpleShear { strain_rate: 0.3 },
            Deformation::PureShear { strain_rate: 0.3 },
        ] {
            let sim_box = SimBox::<Space2> {
                sides: DVec2::new(12.0, 9.0),
                deformation,
            };
            let geom = sim_box.geometry(0.71);
            for n in [0, 1, 2, 7, 100] {
                let reference: Vec<DVec2> = (0..n)
                    .map(|_| DVec2::new(12.0 * unif() - 6.0, 9.0 * unif() - 4.5))
                    .collect();
                let pos: Vec<DVec2> = reference
                    .iter()
                    .map(|r| {
                        geom.wrap(
                            geom.affine_map(*r, 0.68) + DVec2::new(unif() - 0.5, unif() - 0.5),
                        )
                        .0
                    })
                    .collect();
                let scalar = pos
                    .iter()
                    .zip(&reference)
                    .map(|(r, r0)| {
                        geom.min_image(*r - geom.affine_map(*r0, 0.68))
                            .0
                            .length_squared()
                    })
                    .fold(0.0, f64::max);
                let lanes = max_displacement_squared(&geom, &pos, &reference, 0.68);
                assert!(
                    (lanes - scalar).abs() <= 1e-12 * scalar.max(1.0),
                    "{lanes} {scalar}"
                );
                let longest = pos.iter().map(|v| v.length_squared()).fold(0.0, f64::max);
                assert_eq!(max_length_squared(&pos), longest);
            }
        }
    }
}
