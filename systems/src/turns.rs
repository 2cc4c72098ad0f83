//! Turning many 2D orientations at once: [`Space2::rotate`] on two particles per step of the
//! loop, bitwise the same.
//!
//! The short series of `sin` and `cos` that turns an axis by one step's small angle costs
//! five divisions by constants (a reciprocal would round differently), which on lanes are
//! packed two to an instruction; `x^2/12` is taken as `(x^2/6)/2`, the same number (halving
//! is exact, and where `x^2/12` would be subnormal the term is far below the rounding of the
//! `1 -` it is subtracted from). Angles outside the series' range take the scalar routine.
//!
//! [`Space2::rotate`]: crate::space::Space::rotate

use crate::lanes::F2;
use crate::space::{Angle2, Space, Space2, SMALL_ANGLE};
use glam::DVec2;

/// Turns `q[k]` by the angle `w[k] * dt` into `out[k]` for every `k`.
pub(crate) fn rotate_all(q: &[Angle2], w: &[f64], dt: f64, out: &mut [Angle2]) {
    let n = q.len().min(w.len()).min(out.len());
    let (q, w, out) = (&q[..n], &w[..n], &mut out[..n]);
    let mut k = 0;
    while k + 1 < n {
        let x = F2::new(w[k] * dt, w[k + 1] * dt);
        let small = (x & F2::splat(f64::from_bits(!(1u64 << 63)))).lt(F2::splat(SMALL_ANGLE));
        if small.bitmask() == 3 {
            let (s, c) = series(x);
            let (s, c) = (s.to_array(), c.to_array());
            for l in 0..2 {
                out[k + l] = turn(&q[k + l], x.lane(l), s[l], c[l]);
            }
        } else {
            out[k] = Space2::rotate(&q[k], w[k] * dt);
            out[k + 1] = Space2::rotate(&q[k + 1], w[k + 1] * dt);
        }
        k += 2;
    }
    if k < n {
        out[k] = Space2::rotate(&q[k], w[k] * dt);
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

/// The rest of [`Space2::rotate`] once `sin` and `cos` are known.
#[inline(always)]
fn turn(q: &Angle2, rotation: f64, s: f64, c: f64) -> Angle2 {
    let u = q.axis;
    let rotated = DVec2::new(c * u.x - s * u.y, s * u.x + c * u.y);
    Angle2 {
        theta: q.theta + rotation,
        axis: rotated * (1.5 - 0.5 * rotated.length_squared()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
