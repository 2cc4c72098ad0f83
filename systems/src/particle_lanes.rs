//! The per-particle sweeps of the 2D model on [`F2`] lanes, two particles at a time: turning
//! orientations ([`Space2::rotate`], bitwise the same) and the largest speed and non-affine
//! displacement the neighbor list needs every step.
//!
//! Heun's fused sweeps under mean-field drag (the predictor, the corrector and the drag's
//! velocities at the start of a step) run four particles at a time on [`F4`] lanes where the
//! CPU has AVX (chosen at run time; the last few of a count two at a time), two elsewhere:
//! the same IEEE operations per particle in the same order, so the same bits on any
//! machine. They load each array's records (a number, a `DVec2`, an `Angle2`) four at a
//! time with whole-register loads and a transpose, and store them back the same way.
//!
//! The short series of `sin` and `cos` that turns an axis by one step's small angle costs
//! five divisions by constants (a reciprocal would round differently), which on lanes are
//! packed two to an instruction; `x^2/12` is taken as `(x^2/6)/2`, the same number (halving
//! is exact, and where `x^2/12` would be subnormal the term is far below the rounding of the
//! `1 -` it is subtracted from). Angles outside the series' range take the scalar routine.
//!
//! [`Space2::rotate`]: crate::space::Space::rotate

use crate::bodies::KinematicsMut;
use crate::forces::{Accumulators, Configuration};
use crate::integrate::heun::{Corrected, Corrector, Measure, Predictor, Started};
use crate::lanes::compiled_for_avx;
#[cfg(target_arch = "x86_64")]
use crate::lanes::F4;
use crate::lanes::{Lanes, F2};
use crate::narrowphase::spherocylinder::SumRecord;
use crate::sim_box::{Flow, Geometry, ROUNDING_MAGIC};
use crate::space::{scalar_largest_move, Angle2, Space, Space2, SMALL_ANGLE};
use glam::DVec2;

/// Turns `q[k]` by the angle `w[k] * dt` into `out[k]` for every `k`.
pub(crate) fn rotate_all(q: &[Angle2], w: &[f64], dt: f64, out: &mut [Angle2]) {
    let n = q.len().min(w.len()).min(out.len());
    let (q, w, out) = (&q[..n], &w[..n], &mut out[..n]);
    let turn = Turn::<F2>::by(dt);
    for ((q, w), out) in q
        .chunks_exact(2)
        .zip(w.chunks_exact(2))
        .zip(out.chunks_exact_mut(2))
    {
        (out[0], out[1]) = turn.pair(&q[0], &q[1], F2::new(w[0], w[1]));
    }
    if n % 2 == 1 {
        out[n - 1] = Space2::rotate(&q[n - 1], w[n - 1] * dt);
    }
}

/// [`Space2::rotate`] by `w dt` of a lane's orientation, bitwise: two orientations at a time
/// on [`F2`], four on [`F4`].
///
/// [`Space2::rotate`]: crate::space::Space::rotate
#[derive(Clone, Copy)]
struct Turn<L = F2> {
    dt: f64,
    dt2: L,
    abs_mask: L,
    small_angle: L,
}

impl<L: Lanes> Turn<L> {
    #[inline(always)]
    fn by(dt: f64) -> Self {
        Turn {
            dt,
            dt2: L::splat(dt),
            abs_mask: L::splat(f64::from_bits(!(1u64 << 63))),
            small_angle: L::splat(SMALL_ANGLE),
        }
    }

    /// Whether the angle `w dt` of each lane is within the series' range (a mask).
    #[inline(always)]
    fn in_range(self, w: L) -> L {
        ((w * self.dt2) & self.abs_mask).lt(self.small_angle)
    }

    /// The orientations `(theta, ux, uy)` of the lanes turned at the rates of the lanes of
    /// `w` by the series, as `(theta, axis x, axis y)`: right where
    /// [`in_range`](Self::in_range), to be redone elsewhere.
    #[inline(always)]
    fn series_lanes(self, theta: L, ux: L, uy: L, w: L) -> (L, L, L) {
        let x = w * self.dt2;
        let (s, c) = series(x);
        turn_by(theta, ux, uy, x, s, c)
    }

    /// The turn at the one rate `w` of every lane, its series formed once, if `w dt` is
    /// within the series' range (see [`Uniform`]).
    #[inline(always)]
    fn uniform(self, w: f64) -> Option<Uniform<L>> {
        let w = L::splat(w);
        if !self.in_range(w).is_set(0) {
            return None;
        }
        let x = w * self.dt2;
        let (s, c) = series(x);
        Some(Uniform { w, x, s, c })
    }
}

/// `(theta, ux, uy)` turned by the angle `x` whose series are `s` and `c`: the rotation of
/// [`Turn::series_lanes`].
#[inline(always)]
fn turn_by<L: Lanes>(theta: L, ux: L, uy: L, x: L, s: L, c: L) -> (L, L, L) {
    let rx = c * ux - s * uy;
    let ry = s * ux + c * uy;
    // One Newton step back onto the unit circle, as `Space2::rotate`.
    let scale = L::splat(1.5) - L::splat(0.5) * (rx * rx + ry * ry);
    (theta + x, rx * scale, ry * scale)
}

/// One rate of turning `w` for every particle, its angle `x = w dt` and series `s`, `c`
/// formed once per sweep: disks turn at the flow's vorticity alone (no torques, no
/// anisotropy), so every particle's rate is the same number, and the series (five
/// divisions, about twenty instructions per four particles) need not be formed per
/// particle. A sweep that takes it turns every particle by it and collects the bits in
/// which each particle's own rate differs from `w` (an `xor`, an `or`); where any does, it
/// redoes those particles' turns by the scalar routine after the loop
/// ([`redo_other_rates`]): the same bits as [`Turn::series_lanes`] for every particle
/// either way.
#[derive(Clone, Copy)]
struct Uniform<L> {
    w: L,
    x: L,
    s: L,
    c: L,
}

impl<L: Lanes> Uniform<L> {
    /// [`Turn::series_lanes`] at rate `self.w`.
    #[inline(always)]
    fn turn(self, theta: L, ux: L, uy: L) -> (L, L, L) {
        turn_by(theta, ux, uy, self.x, self.s, self.c)
    }
}

/// Redoes by [`Space2::rotate`] the turns of `q` at rates `w` into `out` wherever the rate
/// is not bitwise `uniform` (a sweep turned them by [`Uniform`] at that rate); returns
/// whether those are finite.
fn redo_other_rates(dt: f64, q: &[Angle2], w: &[f64], uniform: f64, out: &mut [Angle2]) -> bool {
    let mut finite = true;
    for ((q, w), out) in q.iter().zip(w).zip(out.iter_mut()) {
        if w.to_bits() == uniform.to_bits() {
            continue;
        }
        *out = Space2::rotate(q, w * dt);
        finite &= Space2::orientation_is_finite(out);
    }
    finite
}

/// Whether every bit of every lane is zero.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn no_bits(x: F4) -> bool {
    (0..4).all(|l| x.lane(l).to_bits() == 0)
}

impl Turn<F2> {
    /// `a` and `b` turned at the rates of the lanes of `w` by the series, right when
    /// [`in_range`](Self::in_range) (otherwise to be replaced by [`pair`](Self::pair)'s):
    /// a loop without a call in its body keeps its numbers in registers.
    #[inline(always)]
    fn series_pair(self, a: &Angle2, b: &Angle2, w: F2) -> (Angle2, Angle2) {
        let (ux, uy) = split(a.axis, b.axis);
        let (theta, ax, ay) = self.series_lanes(F2::new(a.theta, b.theta), ux, uy, w);
        let (theta, ax, ay) = (theta.to_array(), ax.to_array(), ay.to_array());
        (
            Angle2 {
                theta: theta[0],
                axis: DVec2::new(ax[0], ay[0]),
            },
            Angle2 {
                theta: theta[1],
                axis: DVec2::new(ax[1], ay[1]),
            },
        )
    }

    /// Redoes by [`pair`](Self::pair) the turns of `q` at rates `w` into `out` of every two
    /// particles (from the first) not [`in_range`](Self::in_range); returns whether those
    /// are finite.
    fn redo_out_of_range(self, q: &[Angle2], w: &[f64], out: &mut [Angle2]) -> bool {
        let mut finite = true;
        for ((q, w), out) in q
            .chunks_exact(2)
            .zip(w.chunks_exact(2))
            .zip(out.chunks_exact_mut(2))
        {
            let w = F2::new(w[0], w[1]);
            if self.in_range(w).bitmask() != 3 {
                (out[0], out[1]) = self.pair(&q[0], &q[1], w);
                finite &= Space2::orientation_is_finite(&out[0])
                    && Space2::orientation_is_finite(&out[1]);
            }
        }
        finite
    }

    /// `a` and `b` turned at the rates of the lanes of `w`.
    #[inline(always)]
    fn pair(self, a: &Angle2, b: &Angle2, w: F2) -> (Angle2, Angle2) {
        let x = w * self.dt2;
        if (x & self.abs_mask).lt(self.small_angle).bitmask() == 3 {
            self.series_pair(a, b, w)
        } else {
            let [wa, wb] = w.to_array();
            (
                Space2::rotate(a, wa * self.dt),
                Space2::rotate(b, wb * self.dt),
            )
        }
    }
}

/// Redoes by [`Space2::rotate`] (bitwise the series within its range, the full sine and
/// cosine beyond) the turns of `q` at rates `w` into `out` of every particle not within
/// the series' range, four at a time (as the four-lane sweeps turn them); returns whether
/// those are finite. Scalar code: it runs only where some angle was out of range.
///
/// [`Space2::rotate`]: crate::space::Space::rotate
#[cfg(target_arch = "x86_64")]
fn redo_out_of_range4(dt: f64, q: &[Angle2], w: &[f64], out: &mut [Angle2]) -> bool {
    let mut finite = true;
    for ((q, w), out) in q.iter().zip(w).zip(out.iter_mut()) {
        // The test of `Turn::in_range`, of one lane.
        if (w * dt).abs() < SMALL_ANGLE {
            continue;
        }
        *out = Space2::rotate(q, w * dt);
        finite &= Space2::orientation_is_finite(out);
    }
    finite
}

/// `x` and `y` of two vectors, as lanes.
#[inline(always)]
fn split(a: DVec2, b: DVec2) -> (F2, F2) {
    (F2::new(a.x, b.x), F2::new(a.y, b.y))
}

/// Lane-wise maximum that ignores NaN in `x`, as `f64::max` does.
#[inline(always)]
fn max<L: Lanes>(m: L, x: L) -> L {
    L::select(x.gt(m), x, m)
}

/// The largest lane, ignoring NaN as `f64::max` does.
#[inline(always)]
fn reduce<L: Lanes>(m: L) -> f64 {
    (1..L::N).fold(m.lane(0), |a, l| a.max(m.lane(l)))
}

/// Whether every lane is `+0` or `-0` (the sums of [`naught`]s of finite numbers).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn all_zero<L: Lanes>(x: L) -> bool {
    (0..L::N).all(|l| x.lane(l) == 0.0)
}

/// `Geometry::min_image` on lanes, for a box whose lattice is `(L_x, 0)`, `(offset, L_y)`
/// (still or simple shear): the same operations in the same order, so the same numbers.
#[derive(Clone, Copy)]
struct Lattice<L = F2> {
    magic: L,
    offset: L,
    lx: L,
    ly: L,
    inv_lx: L,
    inv_ly: L,
}

impl<L: Lanes> Lattice<L> {
    /// A lattice that is not read (a loop that measures nothing).
    #[inline(always)]
    fn zero() -> Self {
        let zero = L::zero();
        Lattice {
            magic: zero,
            offset: zero,
            lx: zero,
            ly: zero,
            inv_lx: zero,
            inv_ly: zero,
        }
    }

    #[inline(always)]
    fn of(geom: &Geometry<Space2>) -> Self {
        Lattice {
            magic: L::splat(ROUNDING_MAGIC),
            offset: L::splat(geom.le_offset),
            lx: L::splat(geom.sides.x),
            ly: L::splat(geom.sides.y),
            inv_lx: L::splat(geom.inv_sides.x),
            inv_ly: L::splat(geom.inv_sides.y),
        }
    }

    /// `nearest_integer` of `sim_box`.
    #[inline(always)]
    fn round(self, x: L) -> L {
        (x + self.magic) - self.magic
    }

    /// The minimum image of `(dx, dy)` (also `Geometry::wrap` of a position).
    #[inline(always)]
    fn min_image(self, dx: L, dy: L) -> (L, L) {
        let ny = self.round(dy * self.inv_ly);
        let dy = dy - ny * self.ly;
        let dx = dx - ny * self.offset;
        let dx = dx - self.round(dx * self.inv_lx) * self.lx;
        (dx, dy)
    }
}

/// The largest move of each lane (particles `l`, `l + N`, `l + 2 N`, ... for lane `l` of
/// `N`, numbered from 0) and where it is, as the scalar rule of [`Space::largest_move`] keeps
/// them; the lanes are merged at the end.
struct Worst<L = F2> {
    worst: L,
    worst_at: L,
    at: L,
}

/// The lanes' mask of NaN.
trait IsNan {
    fn nan(self) -> Self;
}

impl IsNan for F2 {
    #[inline(always)]
    fn nan(self) -> F2 {
        self.is_nan()
    }
}

#[cfg(target_arch = "x86_64")]
impl IsNan for F4 {
    #[inline(always)]
    fn nan(self) -> F4 {
        self.is_nan()
    }
}

impl<L: Lanes + IsNan> Worst<L> {
    #[inline(always)]
    fn new() -> Self {
        Worst {
            worst: L::zero(),
            worst_at: L::iota(),
            at: L::iota(),
        }
    }

    /// The moves of the next `N` particles.
    #[inline(always)]
    fn push(&mut self, frac: L) {
        let worse = frac.gt(self.worst) | frac.nan();
        self.worst = L::select(worse, frac, self.worst);
        self.worst_at = L::select(worse, self.at, self.worst_at);
        self.at = self.at + L::splat(L::N as f64);
    }

    /// The largest move of the particles pushed, by the scalar rule.
    #[inline(always)]
    fn merged(self) -> (f64, usize) {
        let mut lanes = [(0.0, 0usize); 4];
        for (l, lane) in lanes.iter_mut().enumerate().take(L::N) {
            *lane = (self.worst.lane(l), self.worst_at.lane(l) as usize);
        }
        let lanes = &mut lanes[..L::N];
        // The lanes interleave: taken in the order of where their moves are, of two NaN the
        // later particle wins, of two equal numbers the earlier; a lane that holds its start
        // `(0, l)` loses to anything an earlier one has.
        lanes.sort_unstable_by_key(|&(_, at)| at);
        lanes[1..].iter().fold(lanes[0], |a, &b| later_move(a, b))
    }
}

/// The largest `|v[k]|^2` (0 for none). Compiled for AVX where the CPU runs it (see
/// [`correct_flow`]).
pub(crate) fn max_length_squared(v: &[DVec2]) -> f64 {
    if crate::par::shared_out(v.len()) {
        let m = crate::par::members();
        return crate::par::each(crate::par::split(v, m), |_, v| longest_on_lanes(v))
            .into_iter()
            .fold(0.0, f64::max);
    }
    longest_on_lanes(v)
}

compiled_for_avx! {
    /// [`max_length_squared`] on one thread.
    fn longest_on_lanes(v: &[DVec2]) -> f64 = max_length_squared_at;
}

/// The body of [`max_length_squared`] on one thread.
#[inline(always)]
fn max_length_squared_at(v: &[DVec2]) -> f64 {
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

/// The largest `weight[k] |axis[k] - reference[k]|^2` over particles, `axis[k]` the axis of
/// `orient[k]` (0 for none; a NaN is not counted). Compiled for AVX where the CPU runs it.
pub(crate) fn max_turn_squared(orient: &[Angle2], reference: &[DVec2], weight: &[f64]) -> f64 {
    let n = orient.len().min(reference.len()).min(weight.len());
    let (orient, reference, weight) = (&orient[..n], &reference[..n], &weight[..n]);
    if crate::par::shared_out(n) {
        let m = crate::par::members();
        let parts = crate::par::split(orient, m)
            .into_iter()
            .zip(crate::par::split(reference, m))
            .zip(crate::par::split(weight, m))
            .collect();
        return crate::par::each(parts, |_, ((q, u0), w)| turn_on_lanes(q, u0, w))
            .into_iter()
            .fold(0.0, f64::max);
    }
    turn_on_lanes(orient, reference, weight)
}

compiled_for_avx! {
    /// [`max_turn_squared`] over arrays of the same length.
    fn turn_on_lanes(orient: &[Angle2], reference: &[DVec2], weight: &[f64]) -> f64 =
        turn_at, avx: turn_fours;
}

/// [`turn_at`] on AVX: the whole fours of particles on four lanes (their records loaded as
/// whole registers and transposed), the rest on two.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn turn_fours(orient: &[Angle2], reference: &[DVec2], weight: &[f64]) -> f64 {
    let n = orient.len().min(reference.len()).min(weight.len());
    let bulk = n - n % 4;
    let mut m = F4::zero();
    for k in (0..bulk).step_by(4) {
        // SAFETY: particles `k..k + 4` are within all three arrays; the CPU runs AVX (this
        // is reached from the AVX body only).
        let (x, y, x0, y0, w) = unsafe {
            let (_, x, y) = load_angles(orient, k);
            let (x0, y0) = load_vectors(reference, k);
            (x, y, x0, y0, F4::load(weight.as_ptr().add(k)))
        };
        let (dx, dy) = (x - x0, y - y0);
        m = max(m, w * (dx * dx + dy * dy));
    }
    reduce(m).max(turn_at(
        &orient[bulk..n],
        &reference[bulk..n],
        &weight[bulk..n],
    ))
}

/// The body of [`turn_on_lanes`].
#[inline(always)]
fn turn_at(orient: &[Angle2], reference: &[DVec2], weight: &[f64]) -> f64 {
    let mut m = F2::zero();
    let twos = orient
        .chunks_exact(2)
        .zip(reference.chunks_exact(2))
        .zip(weight.chunks_exact(2));
    for ((q, u0), w) in twos {
        let (x, y) = split(q[0].axis, q[1].axis);
        let (x0, y0) = split(u0[0], u0[1]);
        let (dx, dy) = (x - x0, y - y0);
        m = max(m, F2::new(w[0], w[1]) * (dx * dx + dy * dy));
    }
    let n = orient.len();
    let last = if n % 2 == 1 {
        weight[n - 1] * (orient[n - 1].axis - reference[n - 1]).length_squared()
    } else {
        0.0
    };
    reduce(m).max(last)
}

/// The largest `weight[k] omega[k]^2` over particles (0 for none; a NaN is not counted).
/// Compiled for AVX where the CPU runs it.
pub(crate) fn max_spin_squared(omega: &[f64], weight: &[f64]) -> f64 {
    let n = omega.len().min(weight.len());
    let (omega, weight) = (&omega[..n], &weight[..n]);
    if crate::par::shared_out(n) {
        let m = crate::par::members();
        let parts = crate::par::split(omega, m)
            .into_iter()
            .zip(crate::par::split(weight, m))
            .collect();
        return crate::par::each(parts, |_, (w, h)| spin_on_lanes(w, h))
            .into_iter()
            .fold(0.0, f64::max);
    }
    spin_on_lanes(omega, weight)
}

compiled_for_avx! {
    /// [`max_spin_squared`] over arrays of the same length.
    fn spin_on_lanes(omega: &[f64], weight: &[f64]) -> f64 = spin_at, avx: spin_fours;
}

/// [`spin_at`] on AVX: the whole fours on four lanes, the rest on two.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn spin_fours(omega: &[f64], weight: &[f64]) -> f64 {
    let n = omega.len().min(weight.len());
    let bulk = n - n % 4;
    let mut m = F4::zero();
    for k in (0..bulk).step_by(4) {
        // SAFETY: `k..k + 4` is within both arrays; the CPU runs AVX (the AVX body only).
        let (w, h) = unsafe {
            (
                F4::load(omega.as_ptr().add(k)),
                F4::load(weight.as_ptr().add(k)),
            )
        };
        m = max(m, h * (w * w));
    }
    reduce(m).max(spin_at(&omega[bulk..n], &weight[bulk..n]))
}

/// The body of [`spin_on_lanes`].
#[inline(always)]
fn spin_at(omega: &[f64], weight: &[f64]) -> f64 {
    let mut m = F2::zero();
    for (w, h) in omega.chunks_exact(2).zip(weight.chunks_exact(2)) {
        let w = F2::new(w[0], w[1]);
        m = max(m, F2::new(h[0], h[1]) * (w * w));
    }
    let n = omega.len();
    let last = if n % 2 == 1 {
        weight[n - 1] * (omega[n - 1] * omega[n - 1])
    } else {
        0.0
    };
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
        let m = crate::par::members();
        let parts = crate::par::split(pos, m)
            .into_iter()
            .zip(crate::par::split(reference, m))
            .collect();
        return crate::par::each(parts, |_, (pos, reference)| {
            displacement_on_lanes(geom, pos, reference, from, shear)
        })
        .into_iter()
        .fold(0.0, f64::max);
    }
    displacement_on_lanes(geom, pos, reference, from, shear)
}

compiled_for_avx! {
    /// [`max_displacement_squared`] on one thread, `shear` the strain since `from` (the box
    /// has no pure shear).
    fn displacement_on_lanes(
        geom: &Geometry<Space2>,
        pos: &[DVec2],
        reference: &[DVec2],
        from: f64,
        shear: f64,
    ) -> f64 = displacement_at;
}

/// The body of [`displacement_on_lanes`], over `pos` and `reference` of the same length.
#[inline(always)]
fn displacement_at(
    geom: &Geometry<Space2>,
    pos: &[DVec2],
    reference: &[DVec2],
    from: f64,
    shear: f64,
) -> f64 {
    let n = pos.len();
    let (lattice, shear) = (Lattice::<F2>::of(geom), F2::splat(shear));
    let mut m = F2::zero();
    for (r, r0) in pos.chunks_exact(2).zip(reference.chunks_exact(2)) {
        let (x, y) = split(r[0], r[1]);
        let (x0, y0) = split(r0[0], r0[1]);
        // A bound, not a result: any rounding will do, but this is `Geometry`'s rule.
        let (dx, dy) = lattice.min_image(x - (x0 + shear * y0), y - y0);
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

/// `x - x`: `+0` in a lane where `x` is finite, NaN elsewhere (a sum of these is `0` exactly
/// when every term's `x` was finite).
// `x - x` is the point.
#[allow(clippy::eq_op)]
#[inline(always)]
fn naught<L: Lanes>(x: L) -> L {
    x - x
}

/// Whether every force and torque is finite, two particles at a time: `x - x` is `+0` for a
/// finite `x` and NaN otherwise, and a sum of such terms is `0` exactly when all are finite.
pub(crate) fn all_finite(force: &[DVec2], torque: &[f64]) -> bool {
    let n = force.len().min(torque.len());
    let (force, torque) = (&force[..n], &torque[..n]);
    if crate::par::shared_out(n) {
        // Each member reads the sums it wrote: they stay in its cache.
        let m = crate::par::members();
        let parts = crate::par::split(force, m)
            .into_iter()
            .zip(crate::par::split(torque, m))
            .collect();
        return crate::par::each(parts, |_, (f, t)| finite_on_lanes(f, t))
            .into_iter()
            .all(|finite| finite);
    }
    finite_on_lanes(force, torque)
}

compiled_for_avx! {
    /// [`all_finite`] on one thread, of sums of equal lengths; compiled for AVX where the
    /// CPU runs it.
    fn finite_on_lanes(force: &[DVec2], torque: &[f64]) -> bool = finite_at;
}

/// The body of [`finite_on_lanes`].
// `x - x` is the point: it is `+0` only for a finite `x`.
#[allow(clippy::eq_op)]
#[inline(always)]
fn finite_at(force: &[DVec2], torque: &[f64]) -> bool {
    let n = force.len();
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
        let m = crate::par::members();
        let parts = crate::par::split(pos, m)
            .into_iter()
            .zip(
                crate::par::split(before, m)
                    .into_iter()
                    .zip(crate::par::split(size, m)),
            )
            .collect();
        return crate::par::each(parts, |t, (pos, (before, size))| {
            let (frac, at) = move_on_lanes(geom, pos, before, from, size, shear);
            (frac, at + crate::par::range(n, t, m).start)
        })
        .into_iter()
        .fold((0.0, 0), later_move);
    }
    move_on_lanes(geom, pos, before, from, size, shear)
}

/// [`largest_move`] on one thread, `shear` the strain since `from` (the box has no pure
/// shear).
fn move_on_lanes(
    geom: &Geometry<Space2>,
    pos: &[DVec2],
    before: &[DVec2],
    from: f64,
    size: &[f64],
    shear: f64,
) -> (f64, usize) {
    let n = pos.len();
    let (lattice, shear) = (Lattice::<F2>::of(geom), F2::splat(shear));
    let mut worst = Worst::<F2>::new();
    for ((r, r0), s) in pos
        .chunks_exact(2)
        .zip(before.chunks_exact(2))
        .zip(size.chunks_exact(2))
    {
        let (x, y) = split(r[0], r[1]);
        let (x0, y0) = split(r0[0], r0[1]);
        let (dx, dy) = lattice.min_image(x - (x0 + shear * y0), y - y0);
        worst.push((dx * dx + dy * dy).sqrt() / F2::new(s[0], s[1]));
    }
    let merged = worst.merged();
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

/// Heun's predictor in one pass, four or two particles at a time: `pos = r + v dt`
/// (unwrapped) and the orientations turned by `w dt` (as `heun::predict`), and, if
/// `job.measure` gives the box at the end of the step and the neighbor list's reference
/// (positions and their strain), [`max_displacement_squared`] of the predicted positions
/// from it, taken on the way: the same numbers as the separate passes.
pub(crate) fn heun_predict(
    job: &Predictor<'_, Space2>,
    pos: &mut [DVec2],
    orient: &mut [Angle2],
) -> Option<f64> {
    let n = pos.len().min(orient.len()).min(job.start.pos.len());
    let (pos, orient) = (&mut pos[..n], &mut orient[..n]);
    if crate::par::shared_out(n) {
        let m = crate::par::members();
        let parts = crate::par::split_mut(pos, m)
            .into_iter()
            .zip(crate::par::split_mut(orient, m))
            .collect();
        return crate::par::each(parts, |t, (pos, orient)| {
            predict_flow(job, crate::par::range(n, t, m).start, pos, orient)
        })
        .into_iter()
        .fold(job.measure.map(|_| 0.0), |a, b| {
            a.zip(b).map(|(a, b)| a.max(b))
        });
    }
    predict_flow(job, 0, pos, orient)
}

compiled_for_avx! {
    /// [`heun_predict`] of particles `from..from + pos.len()`: four at a time where the CPU
    /// runs AVX (the last few two at a time), two at a time elsewhere, with the same bits.
    fn predict_flow(
        job: &Predictor<'_, Space2>,
        from: usize,
        pos: &mut [DVec2],
        orient: &mut [Angle2],
    ) -> Option<f64> = predict_flow_at::<F2>, avx: predict_flow_fours;
}

/// [`predict_flow`] on AVX: the whole fours of particles on four lanes, the rest on two.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn predict_flow_fours(
    job: &Predictor<'_, Space2>,
    from: usize,
    pos: &mut [DVec2],
    orient: &mut [Angle2],
) -> Option<f64> {
    let n = pos.len().min(orient.len());
    let bulk = n - n % 4;
    let (pos, pos_tail) = pos[..n].split_at_mut(bulk);
    let (orient, orient_tail) = orient[..n].split_at_mut(bulk);
    let head = predict_flow_at::<F4>(job, from, pos, orient);
    let tail = predict_flow_at::<F2>(job, from + bulk, pos_tail, orient_tail);
    // Maxima ignoring NaN: the same number in any grouping.
    head.zip(tail).map(|(a, b)| a.max(b))
}

/// The body of [`predict_flow`], on lanes `L`.
#[inline(always)]
fn predict_flow_at<L: Sweeps>(
    job: &Predictor<'_, Space2>,
    from: usize,
    pos: &mut [DVec2],
    orient: &mut [Angle2],
) -> Option<f64> {
    let to = from + pos.len();
    let Some(Measure {
        geometry: geom,
        reference,
        strain,
    }) = job.measure
    else {
        L::predict_some::<false>(job, from, pos, orient, Lattice::zero(), 0.0);
        return None;
    };
    let shear = match geom.flow {
        Flow::None => 0.0,
        Flow::Simple(_) => geom.strain - strain,
        // Pure shear maps with an exponential: that rare case takes the separate pass.
        Flow::Pure(_) => {
            L::predict_some::<false>(job, from, pos, orient, Lattice::zero(), 0.0);
            let reference = &reference[from..to];
            return Some(max_displacement_squared(geom, pos, reference, strain));
        }
    };
    let lattice = Lattice::of(geom);
    Some(L::predict_some::<true>(
        job, from, pos, orient, lattice, shear,
    ))
}

/// The loop of [`predict_flow`] on two lanes; `MEASURE`: whether it measures the
/// displacement (as [`max_displacement_squared`] does for a box without pure shear, `shear`
/// its strain since the reference's).
#[inline(always)]
fn predict_some2<const MEASURE: bool>(
    job: &Predictor<'_, Space2>,
    from: usize,
    pos: &mut [DVec2],
    orient: &mut [Angle2],
    lattice: Lattice,
    shear: f64,
) -> f64 {
    let n = pos.len();
    let to = from + n;
    let start = job.start;
    let (r, v) = (&start.pos[from..to], &start.vel[from..to]);
    let (q, w) = (&start.orient[from..to], &start.omega[from..to]);
    predict_slices2::<MEASURE>(job, from, (r, v, q, w), pos, orient, lattice, shear)
}

/// [`predict_some2`] of the particles whose start is `r, v, q, w` (particles `from..` of
/// `job.measure`'s reference).
#[inline(always)]
#[allow(clippy::type_complexity)]
fn predict_slices2<const MEASURE: bool>(
    job: &Predictor<'_, Space2>,
    from: usize,
    (r, v, q, w): (&[DVec2], &[DVec2], &[Angle2], &[f64]),
    pos: &mut [DVec2],
    orient: &mut [Angle2],
    lattice: Lattice,
    shear: f64,
) -> f64 {
    let n = pos.len();
    let to = from + n;
    let (r, v, q, w) = (&r[..n], &v[..n], &q[..n], &w[..n]);
    let reference = match job.measure {
        Some(m) if MEASURE => &m.reference[from..to],
        // Not read.
        _ => r,
    };
    let orient = &mut orient[..n];
    let (turn, dt, shear) = (Turn::<F2>::by(job.dt), F2::splat(job.dt), F2::splat(shear));
    let mut m = F2::zero();
    let starts = (r.chunks_exact(2).zip(v.chunks_exact(2)))
        .zip(q.chunks_exact(2).zip(w.chunks_exact(2)))
        .zip(reference.chunks_exact(2));
    let outs = pos.chunks_exact_mut(2).zip(orient.chunks_exact_mut(2));
    let mut in_range = F2::zero().ge(F2::zero());
    for ((((r, v), (q, w)), r0), (pos, orient)) in starts.zip(outs) {
        let (x, y) = split(r[0], r[1]);
        let (vx, vy) = split(v[0], v[1]);
        let (x, y) = (x + vx * dt, y + vy * dt);
        let (px, py) = (x.to_array(), y.to_array());
        pos[0] = DVec2::new(px[0], py[0]);
        pos[1] = DVec2::new(px[1], py[1]);
        let w = F2::new(w[0], w[1]);
        (orient[0], orient[1]) = turn.series_pair(&q[0], &q[1], w);
        in_range = in_range & turn.in_range(w);
        if MEASURE {
            let (x0, y0) = split(r0[0], r0[1]);
            let (dx, dy) = lattice.min_image(x - (x0 + shear * y0), y - y0);
            m = max(m, dx * dx + dy * dy);
        }
    }
    if in_range.bitmask() != 3 {
        turn.redo_out_of_range(q, w, orient);
    }
    let mut last = 0.0;
    if n % 2 == 1 {
        let k = n - 1;
        pos[k] = r[k] + v[k] * job.dt;
        orient[k] = Space2::rotate(&q[k], w[k] * job.dt);
        if let Some(m) = job.measure.filter(|_| MEASURE) {
            // As the last of an odd count in `max_displacement_squared`.
            let d = pos[k] - m.geometry.affine_map(reference[k], m.strain);
            last = m.geometry.min_image(d).0.length_squared();
        }
    }
    reduce(m).max(last)
}

/// The per-particle coefficients of mean-field drag ([`MeanFieldDrag`]).
///
/// [`MeanFieldDrag`]: crate::drag::MeanFieldDrag
#[derive(Clone, Copy)]
pub(crate) struct DragCoefficients<'a> {
    /// `1 / (k_d v)`.
    pub inv_drag: &'a [f64],
    /// `1 / (k_d v I)`.
    pub inv_rot_drag: &'a [f64],
    /// The shape's `C` of the torque of the flow.
    pub anisotropy: &'a [f64],
}

/// Heun's corrector under mean-field drag in one pass, four or two particles at a time: the
/// drag's velocities at the predicted end of the step (as `MeanFieldDrag::velocities`),
/// averaged with those of the start, the move by them wrapped into the box (as
/// `heun::correct`), the checks that the sums and the result are finite, the speed bound of
/// the corrected velocities ([`max_length_squared`]) and, if asked, the step's largest move
/// (as [`largest_move`]) and the corrected positions' displacement from the neighbor list's
/// reference (as [`max_displacement_squared`], for the next step's check): the same
/// operations in the same order for every particle, so the same bits. `out` holds the
/// predicted positions and orientations on entry.
///
/// `records`: the end-of-step sums as the fused pair pass's records (`job.end`'s arrays
/// are then not read), which the pass reads and leaves zero; empty: the sums are in
/// `job.end`'s arrays.
pub(crate) fn heun_drag_correct(
    drag: DragCoefficients<'_>,
    job: &Corrector<'_, Space2>,
    records: &mut [SumRecord],
    rates: Option<(&[f64], &[f64])>,
    out: KinematicsMut<'_, Space2>,
) -> Corrected {
    let n = out.pos.len();
    assert!(records.is_empty() || records.len() == n);
    let rates = rates.filter(|(h, s)| h.len() == n && s.len() == n);
    if crate::par::shared_out(n) {
        let m = crate::par::members();
        let KinematicsMut {
            pos,
            orient,
            vel,
            omega,
        } = out;
        let (pos, orient) = (&mut pos[..n], &mut orient[..n]);
        let (vel, omega) = (&mut vel[..n], &mut omega[..n]);
        let parts = crate::par::split_mut(pos, m)
            .into_iter()
            .zip(crate::par::split_mut(orient, m))
            .zip(
                crate::par::split_mut(vel, m)
                    .into_iter()
                    .zip(crate::par::split_mut(omega, m)),
            )
            .collect::<Vec<_>>();
        // Each member takes its own particles' records (none if there are none).
        let mut records = crate::par::split_mut(records, m).into_iter();
        let parts = parts
            .into_iter()
            .map(|part| (part, records.next().unwrap_or_default()))
            .collect();
        return crate::par::each(parts, |t, (((pos, orient), (vel, omega)), records)| {
            let out = KinematicsMut {
                pos,
                orient,
                vel,
                omega,
            };
            // (The rates are the one-thread pass's: each member reads the configuration.)
            let from = crate::par::range(n, t, m).start;
            correct_flow_taking(drag, job, from, records, None, out)
        })
        .into_iter()
        .fold(
            Corrected {
                forces_finite: true,
                finite: true,
                largest_move: job.moves.map(|_| (0.0, 0)),
                longest_squared: 0.0,
                moved_squared: Some(0.0),
            },
            merge_corrected,
        );
    }
    correct_flow_taking(drag, job, 0, records, rates, out)
}

/// What the corrector found of some particles, `a`, and of later ones, `b`, together (the
/// maxima ignore NaN, as `f64::max` does: the same numbers in any grouping).
fn merge_corrected(a: Corrected, b: Corrected) -> Corrected {
    Corrected {
        forces_finite: a.forces_finite && b.forces_finite,
        finite: a.finite && b.finite,
        largest_move: a
            .largest_move
            .zip(b.largest_move)
            .map(|(a, b)| later_move(a, b)),
        longest_squared: a.longest_squared.max(b.longest_squared),
        moved_squared: a.moved_squared.zip(b.moved_squared).map(|(a, b)| a.max(b)),
    }
}

compiled_for_avx! {
    /// [`heun_drag_correct`] of particles `from..from + out.pos.len()`: one loop per kind of
    /// flow and of check, so that the loop body has no branch; four at a time where the CPU
    /// runs AVX (the last few two at a time), two at a time elsewhere, with the same bits.
    ///
    /// Compiled for AVX where the CPU runs it: in SSE2's two-operand forms the two-lane loop
    /// spends 54 `movapd` in 233 instructions per two particles.
    fn correct_flow_taking(
        drag: DragCoefficients<'_>,
        job: &Corrector<'_, Space2>,
        from: usize,
        records: &mut [SumRecord],
        rates: Option<(&[f64], &[f64])>,
        out: KinematicsMut<'_, Space2>,
    ) -> Corrected = correct_flow_at_taking::<F2>, avx: correct_flow_fours;
}

/// [`correct_flow_taking`] with the sums in `job.end`'s arrays.
#[cfg(test)]
fn correct_flow(
    drag: DragCoefficients<'_>,
    job: &Corrector<'_, Space2>,
    from: usize,
    out: KinematicsMut<'_, Space2>,
) -> Corrected {
    correct_flow_taking(drag, job, from, &mut [], None, out)
}

/// [`correct_flow`] on AVX: the whole fours of particles on four lanes, the rest on two.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn correct_flow_fours(
    drag: DragCoefficients<'_>,
    job: &Corrector<'_, Space2>,
    from: usize,
    records: &mut [SumRecord],
    rates: Option<(&[f64], &[f64])>,
    out: KinematicsMut<'_, Space2>,
) -> Corrected {
    let n = out.pos.len();
    let bulk = n - n % 4;
    // The rates of particles `from..` (the last few read the configuration).
    let rates = rates.map(|(h, s)| (&h[from..from + bulk], &s[from..from + bulk]));
    let (records, records_tail) = records.split_at_mut(if records.is_empty() { 0 } else { bulk });
    let (pos, pos_tail) = out.pos.split_at_mut(bulk);
    let (orient, orient_tail) = out.orient[..n].split_at_mut(bulk);
    let (vel, vel_tail) = out.vel[..n].split_at_mut(bulk);
    let (omega, omega_tail) = out.omega[..n].split_at_mut(bulk);
    let head = KinematicsMut {
        pos,
        orient,
        vel,
        omega,
    };
    let tail = KinematicsMut {
        pos: pos_tail,
        orient: orient_tail,
        vel: vel_tail,
        omega: omega_tail,
    };
    let head = correct_flow_at_taking::<F4>(drag, job, from, records, rates, head);
    let tail = correct_flow_at_taking::<F2>(drag, job, from + bulk, records_tail, None, tail);
    merge_corrected(head, tail)
}

/// The body of [`correct_flow`], on lanes `L`, with the sums in `job.end`'s arrays.
#[cfg(test)]
#[inline(always)]
fn correct_flow_at<L: Sweeps>(
    drag: DragCoefficients<'_>,
    job: &Corrector<'_, Space2>,
    from: usize,
    out: KinematicsMut<'_, Space2>,
) -> Corrected {
    correct_flow_at_taking::<L>(drag, job, from, &mut [], None, out)
}

/// The body of [`correct_flow_taking`], on lanes `L`.
#[inline(always)]
fn correct_flow_at_taking<L: Sweeps>(
    drag: DragCoefficients<'_>,
    job: &Corrector<'_, Space2>,
    from: usize,
    records: &mut [SumRecord],
    rates: Option<(&[f64], &[f64])>,
    out: KinematicsMut<'_, Space2>,
) -> Corrected {
    let geom = job.geometry;
    let strain = job.moves.map_or(0.0, |(from, _)| geom.strain - from);
    // The next check's measure, as `max_displacement_squared` takes it (pure shear maps with
    // an exponential: that rare case is left to the check's own pass).
    let next = job.next.and_then(|(reference, strain)| match geom.flow {
        Flow::None => Some(Next {
            reference,
            strain,
            shear: 0.0,
        }),
        Flow::Simple(_) => Some(Next {
            reference,
            strain,
            shear: geom.strain - strain,
        }),
        Flow::Pure(_) => None,
    });
    let r = records;
    macro_rules! run {
        ($host:expr, $affine:expr) => {
            match (job.moves.is_some(), next.is_some()) {
                (true, true) => L::correct_some::<true, true>(
                    drag, job, from, r, rates, out, next, $host, $affine,
                ),
                (true, false) => L::correct_some::<true, false>(
                    drag, job, from, r, rates, out, next, $host, $affine,
                ),
                (false, true) => L::correct_some::<false, true>(
                    drag, job, from, r, rates, out, next, $host, $affine,
                ),
                (false, false) => L::correct_some::<false, false>(
                    drag, job, from, r, rates, out, next, $host, $affine,
                ),
            }
        };
    }
    // Each host velocity as `Geometry::flow_velocity` forms it, each map of the flow as
    // `largest_move` does.
    match geom.flow {
        Flow::None => run!(|_: L, _: L| (L::zero(), L::zero()), |x0: L, y0: L| (
            x0 + L::zero() * y0,
            y0
        )),
        Flow::Simple(rate) => {
            let (rate, shear) = (L::splat(rate), L::splat(strain));
            run!(|_: L, y: L| (rate * y, L::zero()), |x0: L, y0: L| (
                x0 + shear * y0,
                y0
            ))
        }
        Flow::Pure(rate) => {
            let (half, neg_half) = (L::splat(0.5 * rate), L::splat(-0.5 * rate));
            // `Geometry::affine_map`: the same exponential for every particle.
            let s = L::splat((0.5 * strain).exp());
            run!(|x: L, y: L| (half * x, neg_half * y), |x0: L, y0: L| (
                x0 * s,
                y0 / s
            ))
        }
    }
}

/// The loop of [`correct_flow`] on two lanes; `MOVES`: whether it measures the largest move.
#[inline(always)]
fn correct_some2<const MOVES: bool>(
    drag: DragCoefficients<'_>,
    job: &Corrector<'_, Space2>,
    from: usize,
    (force, torque): (&[DVec2], &[f64]),
    out: KinematicsMut<'_, Space2>,
    host: impl Fn(F2, F2) -> (F2, F2),
    affine: impl Fn(F2, F2) -> (F2, F2),
) -> Corrected {
    let n = out.pos.len();
    let to = from + n;
    let (geom, start) = (job.geometry, job.start);
    let size = match job.moves {
        Some((_, size)) if MOVES => &size[from..to],
        // Not read.
        _ => &drag.inv_drag[from..to],
    };
    let at = Particles {
        r0: &start.pos[from..to],
        q0: &start.orient[from..to],
        v0: &start.vel[from..to],
        w0: &start.omega[from..to],
        force: &force[..n],
        torque: &torque[..n],
        inv_drag: &drag.inv_drag[from..to],
        inv_rot_drag: &drag.inv_rot_drag[from..to],
        anisotropy: &drag.anisotropy[from..to],
        size,
    };
    let KinematicsMut {
        pos,
        orient,
        vel,
        omega,
    } = out;
    let out: KinematicsMut<'_, Space2> = KinematicsMut {
        pos,
        orient: &mut orient[..n],
        vel: &mut vel[..n],
        omega: &mut omega[..n],
    };
    let (vorticity, exx, exy) = geom.plane_rates();
    let step = CorrectorStep {
        lattice: Lattice::of(geom),
        turn: Turn::<F2>::by(job.dt),
        dt: F2::splat(job.dt),
        vorticity: F2::splat(vorticity),
        exx: F2::splat(exx),
        exy: F2::splat(exy),
        host,
        affine,
    };
    // The sums' check, the state's and whether every turn was within the series' range.
    let mut checks = (F2::zero(), F2::zero(), F2::zero().ge(F2::zero()));
    let mut worst = Worst::<F2>::new();
    // Views of two particles each, so that the body indexes within known lengths.
    let outs = (out
        .pos
        .chunks_exact_mut(2)
        .zip(out.orient.chunks_exact_mut(2)))
    .zip(
        out.vel
            .chunks_exact_mut(2)
            .zip(out.omega.chunks_exact_mut(2)),
    )
    .map(|((pos, orient), (vel, omega))| KinematicsMut {
        pos,
        orient,
        vel,
        omega,
    });
    for (two, mut out) in at.pairs().zip(outs) {
        let frac = step.pair::<MOVES>(&two, &mut out, 0, 1, &mut checks);
        if MOVES {
            worst.push(frac);
        }
    }
    // The last of an odd count in both lanes.
    let tail = (n % 2 == 1).then(|| {
        let k = n - 1;
        let mut out = KinematicsMut {
            pos: &mut out.pos[k..],
            orient: &mut out.orient[k..],
            vel: &mut out.vel[k..],
            omega: &mut out.omega[k..],
        };
        let frac = step.pair::<MOVES>(&at.from(k), &mut out, 0, 0, &mut checks);
        (frac.lane(0), from + k)
    });
    let mut turned_finite = true;
    if checks.2.bitmask() != 3 {
        let (q0, w, orient) = (at.q0, &*out.omega, &mut *out.orient);
        turned_finite = step.turn.redo_out_of_range(q0, w, orient);
        if n % 2 == 1 {
            let k = n - 1;
            orient[k] = Space2::rotate(&q0[k], w[k] * job.dt);
            turned_finite &= Space2::orientation_is_finite(&orient[k]);
        }
    }
    let ([s0, s1], [t0, t1]) = (checks.0.to_array(), checks.1.to_array());
    let largest_move = MOVES.then(|| {
        let (frac, at) = worst.merged();
        let merged = (frac, from + at);
        tail.map_or(merged, |t| later_move(merged, t))
    });
    Corrected {
        forces_finite: s0 == 0.0 && s1 == 0.0,
        finite: t0 == 0.0 && t1 == 0.0 && turned_finite,
        largest_move,
        longest_squared: 0.0,
        moved_squared: None,
    }
}

/// The neighbor list's reference to measure the corrected positions from for the next
/// step's check (`max_displacement_squared` from `reference`, taken at `strain`), `shear`
/// the strain of the box at the end of the step since then (the box has no pure shear).
#[derive(Clone, Copy)]
struct Next<'a> {
    reference: &'a [DVec2],
    strain: f64,
    shear: f64,
}

/// What the fused corrector reads of each particle.
struct Particles<'a> {
    r0: &'a [DVec2],
    q0: &'a [Angle2],
    v0: &'a [DVec2],
    w0: &'a [f64],
    force: &'a [DVec2],
    torque: &'a [f64],
    inv_drag: &'a [f64],
    inv_rot_drag: &'a [f64],
    anisotropy: &'a [f64],
    size: &'a [f64],
}

impl<'a> Particles<'a> {
    /// The particles from `k` on.
    fn from(&self, k: usize) -> Particles<'a> {
        Particles {
            r0: &self.r0[k..],
            q0: &self.q0[k..],
            v0: &self.v0[k..],
            w0: &self.w0[k..],
            force: &self.force[k..],
            torque: &self.torque[k..],
            inv_drag: &self.inv_drag[k..],
            inv_rot_drag: &self.inv_rot_drag[k..],
            anisotropy: &self.anisotropy[k..],
            size: &self.size[k..],
        }
    }

    /// Views of two particles each (the last of an odd count left out).
    fn pairs(&self) -> impl Iterator<Item = Particles<'a>> {
        let start = (self.r0.chunks_exact(2).zip(self.q0.chunks_exact(2)))
            .zip(self.v0.chunks_exact(2).zip(self.w0.chunks_exact(2)));
        let sums = self.force.chunks_exact(2).zip(self.torque.chunks_exact(2));
        let drag = (self
            .inv_drag
            .chunks_exact(2)
            .zip(self.inv_rot_drag.chunks_exact(2)))
        .zip(self.anisotropy.chunks_exact(2));
        start
            .zip(sums)
            .zip(drag.zip(self.size.chunks_exact(2)))
            .map(
                |(
                    (((r0, q0), (v0, w0)), (force, torque)),
                    (((inv_drag, inv_rot_drag), anisotropy), size),
                )| {
                    Particles {
                        r0,
                        q0,
                        v0,
                        w0,
                        force,
                        torque,
                        inv_drag,
                        inv_rot_drag,
                        anisotropy,
                        size,
                    }
                },
            )
    }
}

/// The constants of the fused corrector's loop, and its body.
struct CorrectorStep<H, A> {
    lattice: Lattice,
    turn: Turn,
    dt: F2,
    vorticity: F2,
    exx: F2,
    exy: F2,
    host: H,
    affine: A,
}

impl<H: Fn(F2, F2) -> (F2, F2), A: Fn(F2, F2) -> (F2, F2)> CorrectorStep<H, A> {
    /// Particles `a` and `b` (the same one, for the last of an odd count): corrects them in
    /// `out` (which holds their predicted positions and orientations), adds to the checks of
    /// the sums and of the state (`+0` while finite), and gives their moves if `MOVES`.
    #[inline(always)]
    fn pair<const MOVES: bool>(
        &self,
        at: &Particles<'_>,
        out: &mut KinematicsMut<'_, Space2>,
        a: usize,
        b: usize,
        checks: &mut (F2, F2, F2),
    ) -> F2 {
        let lanes = |x: &[f64]| F2::new(x[a], x[b]);
        // The drag's velocities at the end of the step, as `MeanFieldDrag::velocities`.
        let (x, y) = split(out.pos[a], out.pos[b]);
        let (fx, fy) = split(at.force[a], at.force[b]);
        let inv = lanes(at.inv_drag);
        let (hx, hy) = (self.host)(x, y);
        let (v1x, v1y) = (hx + fx * inv, hy + fy * inv);
        let (ux, uy) = split(out.orient[a].axis, out.orient[b].axis);
        let cos2 = ux * ux - uy * uy;
        let sin2 = F2::splat(2.0) * ux * uy;
        let tau = lanes(at.torque);
        let w1 = self.vorticity
            + lanes(at.anisotropy) * (self.exy * cos2 - self.exx * sin2)
            + tau * lanes(at.inv_rot_drag);
        checks.0 = checks.0 + (naught(fx) + naught(fy)) + naught(tau);
        // The corrector, as `heun::correct`.
        let half = F2::splat(0.5);
        let (v0x, v0y) = split(at.v0[a], at.v0[b]);
        let (vx, vy) = ((v0x + v1x) * half, (v0y + v1y) * half);
        let w = (lanes(at.w0) + w1) * half;
        let (x0, y0) = split(at.r0[a], at.r0[b]);
        let (x, y) = self.lattice.min_image(x0 + vx * self.dt, y0 + vy * self.dt);
        // Turns beyond the series' range are redone after the loop, and checked there.
        let (qa, qb) = self.turn.series_pair(&at.q0[a], &at.q0[b], w);
        let inside = self.turn.in_range(w);
        let both = F2::unpack_lo(inside, inside) & F2::unpack_hi(inside, inside);
        checks.2 = checks.2 & inside;
        let (theta, ax, ay) = (
            F2::new(qa.theta, qb.theta),
            F2::new(qa.axis.x, qb.axis.x),
            F2::new(qa.axis.y, qb.axis.y),
        );
        let turned = (naught(theta) + naught(ax) + naught(ay)) & both;
        checks.1 = checks.1 + (naught(x) + naught(y)) + turned;
        let (vx, vy, w) = (vx.to_array(), vy.to_array(), w.to_array());
        let (px, py) = (x.to_array(), y.to_array());
        out.vel[a] = DVec2::new(vx[0], vy[0]);
        out.vel[b] = DVec2::new(vx[1], vy[1]);
        (out.omega[a], out.omega[b]) = (w[0], w[1]);
        out.pos[a] = DVec2::new(px[0], py[0]);
        out.pos[b] = DVec2::new(px[1], py[1]);
        (out.orient[a], out.orient[b]) = (qa, qb);
        if MOVES {
            // The move beyond the host flow, as `largest_move`.
            let (mx, my) = (self.affine)(x0, y0);
            let (dx, dy) = self.lattice.min_image(x - mx, y - my);
            (dx * dx + dy * dy).sqrt() / lanes(at.size)
        } else {
            F2::zero()
        }
    }
}

/// The loops of the fused Heun sweeps at one lane width: [`F2`] (two particles at a time, the
/// last of an odd count in both lanes) and [`F4`] (four at a time, of whole fours only: the
/// rest take the two-lane loops). Each lane runs the same IEEE operations in the same order,
/// so both give every particle the same bits.
trait Sweeps: Lanes + IsNan {
    /// The corrector's loop ([`correct_some2`]), with the speed bound of the corrected
    /// velocities ([`max_length_squared`]) and, if `NEXT`, the displacement of the corrected
    /// positions from `next` ([`max_displacement_squared`]), bitwise those passes'.
    #[allow(clippy::too_many_arguments)]
    fn correct_some<const MOVES: bool, const NEXT: bool>(
        drag: DragCoefficients<'_>,
        job: &Corrector<'_, Space2>,
        from: usize,
        records: &mut [SumRecord],
        rates: Option<(&[f64], &[f64])>,
        out: KinematicsMut<'_, Space2>,
        next: Option<Next<'_>>,
        host: impl Fn(Self, Self) -> (Self, Self),
        affine: impl Fn(Self, Self) -> (Self, Self),
    ) -> Corrected;
    /// The predictor's loop ([`predict_some2`]).
    fn predict_some<const MEASURE: bool>(
        job: &Predictor<'_, Space2>,
        from: usize,
        pos: &mut [DVec2],
        orient: &mut [Angle2],
        lattice: Lattice<Self>,
        shear: f64,
    ) -> f64;
}

impl Sweeps for F2 {
    /// On two lanes (where the CPU has no AVX, and the last few particles where it does),
    /// the speed bound and the next displacement are taken by those passes themselves,
    /// after the loop: the same functions, so the same bits.
    #[inline(always)]
    fn correct_some<const MOVES: bool, const NEXT: bool>(
        drag: DragCoefficients<'_>,
        job: &Corrector<'_, Space2>,
        from: usize,
        records: &mut [SumRecord],
        _rates: Option<(&[f64], &[f64])>,
        out: KinematicsMut<'_, Space2>,
        next: Option<Next<'_>>,
        host: impl Fn(F2, F2) -> (F2, F2),
        affine: impl Fn(F2, F2) -> (F2, F2),
    ) -> Corrected {
        let n = out.pos.len();
        // Sums handed over as records (the last few of a four-lane pass, where those take
        // records) are taken out of them first, and the records left zero.
        let (mut few_forces, mut few_torques) = ([DVec2::ZERO; 4], [0.0; 4]);
        let (mut forces, mut torques) = (Vec::new(), Vec::new());
        let sums = if records.is_empty() {
            (
                &job.end.force[from..from + n],
                &job.end.torque[from..from + n],
            )
        } else {
            let (force, torque): (&mut [DVec2], &mut [f64]) = if n <= 4 {
                (&mut few_forces[..n], &mut few_torques[..n])
            } else {
                forces.resize(n, DVec2::ZERO);
                torques.resize(n, 0.0);
                (&mut forces, &mut torques)
            };
            let zero = SumRecord([std::hint::black_box(0.0); 4]);
            for ((r, f), t) in records[..n].iter_mut().zip(&mut *force).zip(&mut *torque) {
                let [x, y, tau, _] = std::mem::replace(r, zero).0;
                (*f, *t) = (DVec2::new(x, y), tau);
            }
            (&*force, &*torque)
        };
        let KinematicsMut {
            pos,
            orient,
            vel,
            omega,
        } = out;
        let n = pos.len();
        let (vel, to) = (&mut vel[..n], from + n);
        let out = KinematicsMut {
            pos: &mut *pos,
            orient,
            vel: &mut *vel,
            omega,
        };
        let done = correct_some2::<MOVES>(drag, job, from, sums, out, host, affine);
        let moved_squared = next.filter(|_| NEXT).map(|next| {
            let reference = &next.reference[from..to];
            displacement_at(job.geometry, pos, reference, next.strain, next.shear)
        });
        Corrected {
            longest_squared: max_length_squared_at(vel),
            moved_squared,
            ..done
        }
    }

    #[inline(always)]
    fn predict_some<const MEASURE: bool>(
        job: &Predictor<'_, Space2>,
        from: usize,
        pos: &mut [DVec2],
        orient: &mut [Angle2],
        lattice: Lattice<F2>,
        shear: f64,
    ) -> f64 {
        predict_some2::<MEASURE>(job, from, pos, orient, lattice, shear)
    }
}

/// Whether a `DVec2` is laid out as `[x, y]` (glam's `repr(C)`), as the four-lane loops load
/// and store it whole (otherwise they gather lane by lane).
#[cfg(target_arch = "x86_64")]
const VECTOR_RECORDS: bool = std::mem::size_of::<DVec2>() == 16
    && std::mem::offset_of!(DVec2, x) == 0
    && std::mem::offset_of!(DVec2, y) == 8;

/// Where an `Angle2`'s angle and axis are, in `f64` from its start: Rust does not promise
/// the order of its fields (this build puts the axis first).
#[cfg(target_arch = "x86_64")]
const THETA_AT: usize = std::mem::offset_of!(Angle2, theta) / 8;
#[cfg(target_arch = "x86_64")]
const AXIS_AT: usize = std::mem::offset_of!(Angle2, axis) / 8;

/// Whether an `Angle2` is three `f64` in one of the two orders the four-lane loops load and
/// store whole (otherwise they gather lane by lane).
#[cfg(target_arch = "x86_64")]
const ANGLE_RECORDS: bool = VECTOR_RECORDS
    && std::mem::size_of::<Angle2>() == 24
    && std::mem::offset_of!(Angle2, theta) % 8 == 0
    && std::mem::offset_of!(Angle2, axis) % 8 == 0
    && ((THETA_AT == 0 && AXIS_AT == 1) || (THETA_AT == 2 && AXIS_AT == 0));

/// Lanes of the numbers `v[k..k + 4]`.
///
/// # Safety
/// `k + 4 <= v.len()`; the CPU runs AVX (as for every function below).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn load(v: &[f64], k: usize) -> F4 {
    debug_assert!(k + 4 <= v.len());
    unsafe { F4::load(v.as_ptr().add(k)) }
}

/// Writes `x` to `v[k..k + 4]`.
///
/// # Safety
/// `k + 4 <= v.len()`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn store(x: F4, v: &mut [f64], k: usize) {
    debug_assert!(k + 4 <= v.len());
    unsafe { x.store(v.as_mut_ptr().add(k)) }
}

/// Lanes of the `x` and the `y` of `v[k..k + 4]`.
///
/// # Safety
/// `k + 4 <= v.len()`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn load_vectors(v: &[DVec2], k: usize) -> (F4, F4) {
    debug_assert!(k + 4 <= v.len());
    if VECTOR_RECORDS {
        unsafe { F4::load2(v.as_ptr().add(k).cast()) }
    } else {
        (F4::from_fn(|l| v[k + l].x), F4::from_fn(|l| v[k + l].y))
    }
}

/// Writes lanes `x` and `y` to `v[k..k + 4]`.
///
/// # Safety
/// `k + 4 <= v.len()`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn store_vectors(x: F4, y: F4, v: &mut [DVec2], k: usize) {
    debug_assert!(k + 4 <= v.len());
    if VECTOR_RECORDS {
        unsafe { F4::store2(x, y, v.as_mut_ptr().add(k).cast()) }
    } else {
        for l in 0..4 {
            v[k + l] = DVec2::new(x.lane(l), y.lane(l));
        }
    }
}

/// Lanes of the angle, axis `x` and axis `y` of `q[k..k + 4]`.
///
/// # Safety
/// `k + 4 <= q.len()`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn load_angles(q: &[Angle2], k: usize) -> (F4, F4, F4) {
    debug_assert!(k + 4 <= q.len());
    if ANGLE_RECORDS {
        let fields = unsafe { F4::load3(q.as_ptr().add(k).cast()) };
        let fields = [fields.0, fields.1, fields.2];
        (fields[THETA_AT], fields[AXIS_AT], fields[AXIS_AT + 1])
    } else {
        (
            F4::from_fn(|l| q[k + l].theta),
            F4::from_fn(|l| q[k + l].axis.x),
            F4::from_fn(|l| q[k + l].axis.y),
        )
    }
}

/// Writes lanes of angles and axes to `q[k..k + 4]`.
///
/// # Safety
/// `k + 4 <= q.len()`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn store_angles(theta: F4, ax: F4, ay: F4, q: &mut [Angle2], k: usize) {
    debug_assert!(k + 4 <= q.len());
    if ANGLE_RECORDS {
        let mut fields = [theta; 3];
        (fields[AXIS_AT], fields[AXIS_AT + 1]) = (ax, ay);
        unsafe {
            F4::store3(
                fields[0],
                fields[1],
                fields[2],
                q.as_mut_ptr().add(k).cast(),
            )
        }
    } else {
        for l in 0..4 {
            q[k + l] = Angle2 {
                theta: theta.lane(l),
                axis: DVec2::new(ax.lane(l), ay.lane(l)),
            };
        }
    }
}

// SAFETY (both loops): reached only from functions compiled for AVX after `lanes::avx` said
// yes; every slice holds the `n` particles, `n` a multiple of four, so every `k + 4 <= n`.
#[cfg(target_arch = "x86_64")]
impl Sweeps for F4 {
    #[inline(always)]
    fn correct_some<const MOVES: bool, const NEXT: bool>(
        drag: DragCoefficients<'_>,
        job: &Corrector<'_, Space2>,
        from: usize,
        records: &mut [SumRecord],
        rates: Option<(&[f64], &[f64])>,
        out: KinematicsMut<'_, Space2>,
        next: Option<Next<'_>>,
        host: impl Fn(F4, F4) -> (F4, F4),
        affine: impl Fn(F4, F4) -> (F4, F4),
    ) -> Corrected {
        let r = records;
        let none = Uniform {
            w: F4::zero(),
            x: F4::zero(),
            s: F4::zero(),
            c: F4::zero(),
        };
        match (r.is_empty(), rates) {
            (true, None) => correct_some4::<MOVES, NEXT, false, false, false>(
                drag, job, from, r, rates, out, next, host, affine, none,
            ),
            (false, None) => correct_some4::<MOVES, NEXT, true, false, false>(
                drag, job, from, r, rates, out, next, host, affine, none,
            ),
            (true, Some(_)) => correct_some4::<MOVES, NEXT, false, true, false>(
                drag, job, from, r, rates, out, next, host, affine, none,
            ),
            (false, Some((_, spin))) => {
                // The first particle's rate, as the loop forms it: every particle's, for
                // disks (no anisotropy, no torque), whose turns then take it (`Uniform`).
                let first = (!out.pos.is_empty() && drag.anisotropy[from] == 0.0)
                    .then(|| r[0].0[2])
                    .filter(|&tau| tau == 0.0)
                    .and_then(|tau| {
                        let w1 = spin[0] + tau * drag.inv_rot_drag[from];
                        Turn::<F4>::by(job.dt).uniform((job.start.omega[from] + w1) * 0.5)
                    });
                match first {
                    Some(u) => correct_some4::<MOVES, NEXT, true, true, true>(
                        drag, job, from, r, rates, out, next, host, affine, u,
                    ),
                    None => correct_some4::<MOVES, NEXT, true, true, false>(
                        drag, job, from, r, rates, out, next, host, affine, none,
                    ),
                }
            }
        }
    }
    #[inline(always)]
    fn predict_some<const MEASURE: bool>(
        job: &Predictor<'_, Space2>,
        from: usize,
        pos: &mut [DVec2],
        orient: &mut [Angle2],
        lattice: Lattice<F4>,
        shear: f64,
    ) -> f64 {
        let n = pos.len();
        assert!(n % 4 == 0);
        let to = from + n;
        let start = job.start;
        let (r, v) = (&start.pos[from..to], &start.vel[from..to]);
        let (q, w) = (&start.orient[from..to], &start.omega[from..to]);
        let reference = match job.measure {
            Some(m) if MEASURE => &m.reference[from..to],
            // Not read.
            _ => r,
        };
        let orient = &mut orient[..n];
        let (turn, dt, shear) = (Turn::<F4>::by(job.dt), F4::splat(job.dt), F4::splat(shear));
        let mut m = F4::zero();
        let mut in_range = F4::zero().ge(F4::zero());
        for k in (0..n).step_by(4) {
            unsafe {
                let (x, y) = load_vectors(r, k);
                let (vx, vy) = load_vectors(v, k);
                let (x, y) = (x + vx * dt, y + vy * dt);
                store_vectors(x, y, pos, k);
                let w = load(w, k);
                let (theta, ux, uy) = load_angles(q, k);
                let (theta, ax, ay) = turn.series_lanes(theta, ux, uy, w);
                store_angles(theta, ax, ay, orient, k);
                in_range = in_range & turn.in_range(w);
                if MEASURE {
                    let (x0, y0) = load_vectors(reference, k);
                    let (dx, dy) = lattice.min_image(x - (x0 + shear * y0), y - y0);
                    m = max(m, dx * dx + dy * dy);
                }
            }
        }
        if in_range.bitmask() != 0b1111 {
            redo_out_of_range4(job.dt, q, w, orient);
        }
        reduce(m)
    }
}

/// The four-lane corrector's loop ([`Sweeps::correct_some`]), the sums read from the records
/// (and left zero) if `RECORDS`, from `job.end`'s arrays otherwise.
///
/// SAFETY: reached only from functions compiled for AVX after `lanes::avx` said yes; every
/// slice holds the `n` particles, `n` a multiple of four, so every `k + 4 <= n`.
#[cfg(target_arch = "x86_64")]
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn correct_some4<
    const MOVES: bool,
    const NEXT: bool,
    const RECORDS: bool,
    const RATES: bool,
    const UNIFORM: bool,
>(
    drag: DragCoefficients<'_>,
    job: &Corrector<'_, Space2>,
    from: usize,
    records: &mut [SumRecord],
    rates: Option<(&[f64], &[f64])>,
    out: KinematicsMut<'_, Space2>,
    next: Option<Next<'_>>,
    host: impl Fn(F4, F4) -> (F4, F4),
    affine: impl Fn(F4, F4) -> (F4, F4),
    uniform: Uniform<F4>,
) -> Corrected {
    let n = out.pos.len();
    assert!(n % 4 == 0 && (!RECORDS || records.len() == n));
    let to = from + n;
    let (geom, start) = (job.geometry, job.start);
    let (r0, q0) = (&start.pos[from..to], &start.orient[from..to]);
    let (v0, w0) = (&start.vel[from..to], &start.omega[from..to]);
    // Not read when `RECORDS`.
    let (force, torque) = if RECORDS {
        (&[][..], &[][..])
    } else {
        (&job.end.force[from..to], &job.end.torque[from..to])
    };
    let records = records.as_mut_ptr() as *mut f64;
    // The rates of the predicted configuration, if `RATES` (not read otherwise).
    let (host_x, spin) = match rates {
        Some((h, s)) if RATES => (&h[..n], &s[..n]),
        _ => (&drag.inv_drag[from..to], &drag.inv_drag[from..to]),
    };
    let inv_drag = &drag.inv_drag[from..to];
    let inv_rot_drag = &drag.inv_rot_drag[from..to];
    let anisotropy = &drag.anisotropy[from..to];
    let size = match job.moves {
        Some((_, size)) if MOVES => &size[from..to],
        // Not read.
        _ => inv_drag,
    };
    let pos = out.pos;
    let (orient, vel, omega) = (&mut out.orient[..n], &mut out.vel[..n], &mut out.omega[..n]);
    let (vorticity, exx, exy) = geom.plane_rates();
    let (vorticity, exx, exy) = (F4::splat(vorticity), F4::splat(exx), F4::splat(exy));
    let (lattice, turn) = (Lattice::<F4>::of(geom), Turn::<F4>::by(job.dt));
    let (dt, half, two) = (F4::splat(job.dt), F4::splat(0.5), F4::splat(2.0));
    // The check of the sums and of the state in one (which of them failed is sought only
    // if one did), and whether every turn was within the series' range.
    let (mut sums, mut in_range) = (F4::zero(), F4::zero().ge(F4::zero()));
    // With records, the sums' check on its own: the records are zero after the loop, so
    // which check failed cannot be sought afterwards.
    let mut force_sums = F4::zero();
    let mut worst = Worst::<F4>::new();
    // The bits in which particles' rates differ from the uniform one (if `UNIFORM`).
    let mut other = F4::zero();
    let (reference, next_shear) = match next {
        Some(next) if NEXT => (&next.reference[from..to], F4::splat(next.shear)),
        // Not read.
        _ => (r0, F4::zero()),
    };
    // The speed bound and the next displacement, as `max_length_squared` and
    // `max_displacement_squared` take them.
    let (mut longest, mut moved) = (F4::zero(), F4::zero());
    for k in (0..n).step_by(4) {
        unsafe {
            // The rotation first, the translation after it, so that few numbers are
            // live at once (measured: 0.5 instructions per particle fewer). The drag's angular
            // velocity at the end of the step, as `MeanFieldDrag::velocities`.
            // SAFETY (records): four records per four particles, 32-byte aligned.
            let taken = if RECORDS {
                Some(F4::take_rows3(records.add(4 * k)))
            } else {
                None
            };
            let tau = match taken {
                Some((_, _, tau)) => tau,
                None => load(torque, k),
            };
            let turning = if RATES {
                load(spin, k)
            } else {
                let (_, ux, uy) = load_angles(orient, k);
                let cos2 = ux * ux - uy * uy;
                let sin2 = two * ux * uy;
                vorticity + load(anisotropy, k) * (exy * cos2 - exx * sin2)
            };
            let w1 = turning + tau * load(inv_rot_drag, k);
            // The corrector, as `heun::correct`.
            let w = (load(w0, k) + w1) * half;
            store(w, omega, k);
            // Turns beyond the series' range are redone after the loop, and checked there.
            let (theta0, u0x, u0y) = load_angles(q0, k);
            let turned = if UNIFORM {
                // Particles of another rate are redone after the loop (and their turns
                // checked there; those made here are finite where the start was).
                other = other | (w ^ uniform.w);
                let (theta, ax, ay) = uniform.turn(theta0, u0x, u0y);
                store_angles(theta, ax, ay, orient, k);
                naught(theta) + naught(ax) + naught(ay)
            } else {
                let (theta, ax, ay) = turn.series_lanes(theta0, u0x, u0y, w);
                let inside = turn.in_range(w);
                in_range = in_range & inside;
                store_angles(theta, ax, ay, orient, k);
                (naught(theta) + naught(ax) + naught(ay)) & inside
            };
            // The drag's velocity at the end of the step, and the move.
            let (fx, fy) = match taken {
                Some((fx, fy, _)) => (fx, fy),
                None => load_vectors(force, k),
            };
            let inv = load(inv_drag, k);
            let (hx, hy) = if RATES {
                (load(host_x, k), F4::zero())
            } else {
                let (x, y) = load_vectors(pos, k);
                host(x, y)
            };
            let (v1x, v1y) = (hx + fx * inv, hy + fy * inv);
            let (v0x, v0y) = load_vectors(v0, k);
            let (vx, vy) = ((v0x + v1x) * half, (v0y + v1y) * half);
            store_vectors(vx, vy, vel, k);
            longest = max(longest, vx * vx + vy * vy);
            let (x0, y0) = load_vectors(r0, k);
            let (x, y) = lattice.min_image(x0 + vx * dt, y0 + vy * dt);
            store_vectors(x, y, pos, k);
            let forces = (naught(fx) + naught(fy)) + naught(tau);
            if RECORDS {
                force_sums = force_sums + forces;
                sums = sums + ((naught(x) + naught(y)) + turned);
            } else {
                sums = sums + forces + ((naught(x) + naught(y)) + turned);
            }
        }
    }
    // The measures of the corrected positions in a loop of their own: in the one above they
    // kept more numbers live than AVX's sixteen registers hold (measured: 2.5 fewer
    // instructions per particle-step for the disks this way; the same split of the fused
    // `prepare` pass's measure cost 1.3 more).
    if MOVES || NEXT {
        for k in (0..n).step_by(4) {
            // SAFETY: as above.
            unsafe {
                let (x, y) = load_vectors(pos, k);
                if MOVES {
                    // The move beyond the host flow, as `largest_move`.
                    let (x0, y0) = load_vectors(r0, k);
                    let (mx, my) = affine(x0, y0);
                    let (dx, dy) = lattice.min_image(x - mx, y - my);
                    worst.push((dx * dx + dy * dy).sqrt() / load(size, k));
                }
                if NEXT {
                    let (x1, y1) = load_vectors(reference, k);
                    let (dx, dy) = lattice.min_image(x - (x1 + next_shear * y1), y - y1);
                    moved = max(moved, dx * dx + dy * dy);
                }
            }
        }
    }
    let turned_finite = if UNIFORM {
        no_bits(other) || redo_other_rates(job.dt, q0, omega, uniform.w.lane(0), orient)
    } else {
        in_range.bitmask() == 0b1111 || redo_out_of_range4(job.dt, q0, omega, orient)
    };
    let (forces_finite, finite) = if RECORDS {
        // Each sum is `+0` exactly when every number it took was finite.
        (all_zero(force_sums), all_zero(sums) && turned_finite)
    } else if all_zero(sums) {
        (true, turned_finite)
    } else {
        // Something is not finite: which, by the checks' scalar rules.
        let forces = force.iter().zip(torque);
        let state = pos.iter().zip(orient.iter());
        (
            forces.fold(true, |all, (f, t)| all & f.is_finite() & t.is_finite()),
            state.fold(true, |all, (r, q)| {
                all & r.is_finite() & Space2::orientation_is_finite(q)
            }),
        )
    };
    Corrected {
        forces_finite,
        finite,
        largest_move: MOVES.then(|| {
            let (frac, at) = worst.merged();
            (frac, from + at)
        }),
        longest_squared: reduce(longest),
        moved_squared: NEXT.then(|| reduce(moved)),
    }
}

/// Mean-field drag's velocities at the start of a step (as `MeanFieldDrag::velocities`) of
/// particles `from..from + vel.len()`, a whole number of fours, four at a time, with the
/// check that their forces and torques are finite (as [`all_finite`]) in the same pass,
/// which reads those sums anyway; returns whether they are. The same operations in the same
/// order as the drag's own loops, so the same bits.
///
/// # Safety
/// The CPU runs AVX (the caller is compiled for it).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) unsafe fn drag_start4(
    drag: DragCoefficients<'_>,
    cfg: &Configuration<Space2>,
    acc: &Accumulators<Space2>,
    from: usize,
    vel: &mut [DVec2],
    omega: &mut [f64],
) -> bool {
    // Each host velocity as `Geometry::flow_velocity` forms it.
    match cfg.geometry.flow {
        Flow::None => drag_start_some(drag, cfg, acc, from, vel, omega, |_, _| {
            (F4::zero(), F4::zero())
        }),
        Flow::Simple(rate) => {
            let rate = F4::splat(rate);
            drag_start_some(drag, cfg, acc, from, vel, omega, |_, y| {
                (rate * y, F4::zero())
            })
        }
        Flow::Pure(rate) => {
            let (half, neg_half) = (F4::splat(0.5 * rate), F4::splat(-0.5 * rate));
            drag_start_some(drag, cfg, acc, from, vel, omega, |x, y| {
                (half * x, neg_half * y)
            })
        }
    }
}

/// The loop of [`drag_start4`], `host` the host flow's velocity at a position.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn drag_start_some(
    drag: DragCoefficients<'_>,
    cfg: &Configuration<Space2>,
    acc: &Accumulators<Space2>,
    from: usize,
    vel: &mut [DVec2],
    omega: &mut [f64],
    host: impl Fn(F4, F4) -> (F4, F4),
) -> bool {
    let n = vel.len();
    assert!(n % 4 == 0);
    let to = from + n;
    let omega = &mut omega[..n];
    let (pos, orient) = (&cfg.kin.pos[from..to], &cfg.kin.orient[from..to]);
    let (force, torque) = (&acc.force[from..to], &acc.torque[from..to]);
    let inv_drag = &drag.inv_drag[from..to];
    let inv_rot_drag = &drag.inv_rot_drag[from..to];
    let anisotropy = &drag.anisotropy[from..to];
    let (vorticity, exx, exy) = cfg.geometry.plane_rates();
    let (vorticity, exx, exy) = (F4::splat(vorticity), F4::splat(exx), F4::splat(exy));
    let two = F4::splat(2.0);
    let mut sums = F4::zero();
    for k in (0..n).step_by(4) {
        // SAFETY: every slice holds the `n` particles, so `k + 4 <= n`; AVX (the caller's).
        unsafe {
            let (x, y) = load_vectors(pos, k);
            let (fx, fy) = load_vectors(force, k);
            let inv = load(inv_drag, k);
            let (hx, hy) = host(x, y);
            store_vectors(hx + fx * inv, hy + fy * inv, vel, k);
            let (_, ux, uy) = load_angles(orient, k);
            let cos2 = ux * ux - uy * uy;
            let sin2 = two * ux * uy;
            let tau = load(torque, k);
            let w = vorticity
                + load(anisotropy, k) * (exy * cos2 - exx * sin2)
                + tau * load(inv_rot_drag, k);
            store(w, omega, k);
            sums = sums + (naught(fx) + naught(fy)) + naught(tau);
        }
    }
    all_zero(sums)
}

/// Moves the sums `acc` holds as records ([`Records`](crate::forces::Records)) into its force
/// and torque arrays, leaving the records zero (nothing if it holds none).
pub(crate) fn settle(acc: &mut Accumulators<Space2>) {
    let r = &mut acc.records;
    if !r.held {
        return;
    }
    let zero = SumRecord([std::hint::black_box(0.0); 4]);
    let sums = acc.force.iter_mut().zip(acc.torque.iter_mut());
    for (row, (f, t)) in r.rows.iter_mut().zip(sums) {
        let [x, y, tau, _] = std::mem::replace(row, zero).0;
        (*f, *t) = (DVec2::new(x, y), tau);
    }
    (r.held, r.zero) = (false, true);
}

/// Mean-field drag's velocities at the start of a step and Heun's predictor in one pass, on
/// four lanes (the CPU runs AVX): `vel` and `omega` as [`drag_start4`] sets them (with the
/// check of the sums), then `pos` and `orient` predicted from the start configuration `cfg`
/// with them as [`heun_predict`] predicts (`job.start` is not read: its velocities are the
/// ones made here), and the displacement `job.measure` asks for, taken on the way: the same
/// operations in the same order for every particle, so the same bits as those passes. The
/// sums are read from `records` if it is not empty (and left zero there, their numbers
/// written to `acc`'s force and torque arrays, which the state hands on), from `acc`'s
/// arrays otherwise. `None` (nothing done): a box under pure shear, which the separate
/// passes take.
///
/// # Safety
/// The CPU runs AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn drag_start_predict(
    drag: DragCoefficients<'_>,
    cfg: &Configuration<Space2>,
    acc: &mut Accumulators<Space2>,
    records: &mut [SumRecord],
    vel: &mut [DVec2],
    omega: &mut [f64],
    job: &Predictor<'_, Space2>,
    end: &Geometry<Space2>,
    pos: &mut [DVec2],
    orient: &mut [Angle2],
    rates: (&mut [f64], &mut [f64]),
) -> Option<Started> {
    let n = cfg.kin.pos.len();
    assert!(rates.0.len() == n && rates.1.len() == n);
    let lengths = [
        cfg.kin.orient.len(),
        acc.force.len(),
        acc.torque.len(),
        vel.len(),
    ];
    let more = [omega.len(), pos.len(), orient.len(), drag.inv_drag.len()];
    let others = [drag.inv_rot_drag.len(), drag.anisotropy.len()];
    assert!(lengths.iter().chain(&more).chain(&others).all(|&l| l == n));
    assert!(records.is_empty() || records.len() == n);
    let (lattice, shear) = match job.measure {
        None => (Lattice::zero(), 0.0),
        Some(m) => {
            assert!(m.reference.len() == n);
            match m.geometry.flow {
                Flow::None => (Lattice::of(m.geometry), 0.0),
                Flow::Simple(_) => (Lattice::of(m.geometry), m.geometry.strain - m.strain),
                Flow::Pure(_) => return None,
            }
        }
    };
    // The host flow at the end of the step, as the corrector forms it (the same kind of
    // flow as at the start: one box).
    let end_rate = match (cfg.geometry.flow, end.flow) {
        (Flow::None, Flow::None) => None,
        (Flow::Simple(_), Flow::Simple(rate)) => Some(rate),
        _ => return None,
    };
    let bulk = n - n % 4;
    let (host_x, spin) = rates;
    let mut start = StartLoop {
        drag,
        cfg,
        force: &mut acc.force,
        torque: &mut acc.torque,
        records,
        vel,
        omega,
        job,
        pos,
        orient,
        host_x,
        spin,
        end,
        end_rate,
        bulk,
    };
    // Each host velocity as `Geometry::flow_velocity` forms it.
    let head = match (cfg.geometry.flow, job.measure.is_some()) {
        (Flow::Pure(_), _) => return None,
        (Flow::None, false) => start.run::<false>(lattice, shear, |_, _| (F4::zero(), F4::zero())),
        (Flow::None, true) => start.run::<true>(lattice, shear, |_, _| (F4::zero(), F4::zero())),
        (Flow::Simple(rate), measure) => {
            let rate = F4::splat(rate);
            let host = |_, y| (rate * y, F4::zero());
            if measure {
                start.run::<true>(lattice, shear, host)
            } else {
                start.run::<false>(lattice, shear, host)
            }
        }
    };
    // The last few: the sums out of the records first, then the drag's and the predictor's
    // own loops, as their passes take the last few of a count.
    let StartLoop {
        force,
        torque,
        records,
        vel,
        omega,
        pos,
        orient,
        host_x,
        spin,
        ..
    } = start;
    if !records.is_empty() {
        let zero = SumRecord([std::hint::black_box(0.0); 4]);
        for k in bulk..n {
            let [x, y, tau, _] = std::mem::replace(&mut records[k], zero).0;
            (force[k], torque[k]) = (DVec2::new(x, y), tau);
        }
    }
    let finite = head.0 && all_finite(&force[bulk..], &torque[bulk..]);
    let sums = (&force[..], &torque[..]);
    let (vel, omega) = (&mut vel[bulk..], &mut omega[bulk..]);
    crate::drag::velocities_of(drag, cfg, sums, bulk, vel, omega);
    let kin = &cfg.kin;
    let tail = (&kin.pos[bulk..], &vel[..], &kin.orient[bulk..], &omega[..]);
    let (pos_tail, orient_tail) = (&mut pos[bulk..], &mut orient[bulk..]);
    let last = match job.measure {
        Some(m) => {
            let lattice = Lattice::of(m.geometry);
            predict_slices2::<true>(job, bulk, tail, pos_tail, orient_tail, lattice, shear)
        }
        None => {
            let lattice = Lattice::zero();
            predict_slices2::<false>(job, bulk, tail, pos_tail, orient_tail, lattice, 0.0)
        }
    };
    // The corrector's rates of the last few, and of every particle again if a turn was
    // redone (beyond the series' range), by the same operations one at a time.
    let from = if head.2 { bulk } else { 0 };
    for k in from..n {
        let u = orient[k].axis;
        let cos2 = u.x * u.x - u.y * u.y;
        let sin2 = 2.0 * u.x * u.y;
        let (vorticity, exx, exy) = end.plane_rates();
        spin[k] = vorticity + drag.anisotropy[k] * (exy * cos2 - exx * sin2);
        host_x[k] = end_rate.map_or(0.0, |rate| rate * pos[k].y);
    }
    Some(Started {
        finite,
        moved_squared: job.measure.map(|_| head.1.max(last)),
    })
}

/// The arrays of [`drag_start_predict`]'s four-lane loop.
#[cfg(target_arch = "x86_64")]
struct StartLoop<'a, 'b> {
    drag: DragCoefficients<'a>,
    cfg: &'a Configuration<'b, Space2>,
    force: &'a mut [DVec2],
    torque: &'a mut [f64],
    records: &'a mut [SumRecord],
    vel: &'a mut [DVec2],
    omega: &'a mut [f64],
    job: &'a Predictor<'b, Space2>,
    pos: &'a mut [DVec2],
    orient: &'a mut [Angle2],
    /// The corrector's rates of the predicted configuration (see
    /// `HeunSweeps::start_predicting`).
    host_x: &'a mut [f64],
    spin: &'a mut [f64],
    /// The box at the end of the step, and its shear rate (`None`: still).
    end: &'a Geometry<Space2>,
    end_rate: Option<f64>,
    /// The whole fours of particles the loop takes.
    bulk: usize,
}

#[cfg(target_arch = "x86_64")]
impl StartLoop<'_, '_> {
    /// The loop over the whole fours, measuring the displacement if `MEASURE` (in `lattice`,
    /// `shear` the strain since the reference's); `host` the host flow's velocity at a
    /// position. Returns whether the sums were finite, the largest displacement and whether
    /// every turn was within the series' range.
    #[inline(always)]
    fn run<const MEASURE: bool>(
        &mut self,
        lattice: Lattice<F4>,
        shear: f64,
        host: impl Fn(F4, F4) -> (F4, F4),
    ) -> (bool, f64, bool) {
        // The first particle's rate, as the loop forms it: every particle's, for disks (no
        // anisotropy, no torque), whose turns then take it (`Uniform`).
        let (drag, kin) = (self.drag, self.cfg.kin);
        let first = (self.bulk > 0 && drag.anisotropy[0] == 0.0)
            .then(|| {
                if self.records.is_empty() {
                    self.torque[0]
                } else {
                    self.records[0].0[2]
                }
            })
            .filter(|&tau| tau == 0.0)
            .and_then(|tau| {
                let (vorticity, exx, exy) = self.cfg.geometry.plane_rates();
                let u = kin.orient[0].axis;
                let cos2 = u.x * u.x - u.y * u.y;
                let sin2 = 2.0 * u.x * u.y;
                let w = vorticity
                    + drag.anisotropy[0] * (exy * cos2 - exx * sin2)
                    + tau * drag.inv_rot_drag[0];
                Turn::<F4>::by(self.job.dt).uniform(w)
            });
        match first {
            Some(u) => self.run_with::<MEASURE, true>(lattice, shear, host, u),
            None => {
                let none = Uniform {
                    w: F4::zero(),
                    x: F4::zero(),
                    s: F4::zero(),
                    c: F4::zero(),
                };
                self.run_with::<MEASURE, false>(lattice, shear, host, none)
            }
        }
    }

    /// [`Self::run`], the turns by `uniform` if `UNIFORM`.
    #[inline(always)]
    fn run_with<const MEASURE: bool, const UNIFORM: bool>(
        &mut self,
        lattice: Lattice<F4>,
        shear: f64,
        host: impl Fn(F4, F4) -> (F4, F4),
        uniform: Uniform<F4>,
    ) -> (bool, f64, bool) {
        let n = self.bulk;
        let (drag, kin, job) = (self.drag, self.cfg.kin, self.job);
        let (r, q) = (&kin.pos[..n], &kin.orient[..n]);
        let (force, torque) = (&mut self.force[..n], &mut self.torque[..n]);
        let records = !self.records.is_empty();
        let rows = self.records.as_mut_ptr() as *mut f64;
        let (vel, omega) = (&mut self.vel[..n], &mut self.omega[..n]);
        let (pos, orient) = (&mut self.pos[..n], &mut self.orient[..n]);
        let inv_drag = &drag.inv_drag[..n];
        let inv_rot_drag = &drag.inv_rot_drag[..n];
        let anisotropy = &drag.anisotropy[..n];
        let reference = match job.measure {
            Some(m) if MEASURE => &m.reference[..n],
            // Not read.
            _ => r,
        };
        let (vorticity, exx, exy) = self.cfg.geometry.plane_rates();
        let (vorticity, exx, exy) = (F4::splat(vorticity), F4::splat(exx), F4::splat(exy));
        let two = F4::splat(2.0);
        let (turn, dt, shear) = (Turn::<F4>::by(job.dt), F4::splat(job.dt), F4::splat(shear));
        let (mut sums, mut m) = (F4::zero(), F4::zero());
        let mut in_range = F4::zero().ge(F4::zero());
        let mut other = F4::zero();
        let (host_x, spin) = (&mut self.host_x[..n], &mut self.spin[..n]);
        let (end_vorticity, end_exx, end_exy) = self.end.plane_rates();
        let (end_vorticity, end_exx, end_exy) = (
            F4::splat(end_vorticity),
            F4::splat(end_exx),
            F4::splat(end_exy),
        );
        let end_rate = self.end_rate.map(F4::splat);
        for k in (0..n).step_by(4) {
            // SAFETY: every slice holds the `n` particles, `n` a multiple of four, so
            // `k + 4 <= n`; the records (if any) are four `f64` per particle, 32-byte
            // aligned; AVX (the caller's).
            unsafe {
                let (fx, fy, tau) = if records {
                    let (fx, fy, tau) = F4::take_rows3(rows.add(4 * k));
                    store_vectors(fx, fy, force, k);
                    store(tau, torque, k);
                    (fx, fy, tau)
                } else {
                    let (fx, fy) = load_vectors(force, k);
                    (fx, fy, load(torque, k))
                };
                // The drag's velocities, as `drag_start4`.
                let (x, y) = load_vectors(r, k);
                let inv = load(inv_drag, k);
                let (hx, hy) = host(x, y);
                let (vx, vy) = (hx + fx * inv, hy + fy * inv);
                store_vectors(vx, vy, vel, k);
                let (theta, ux, uy) = load_angles(q, k);
                let cos2 = ux * ux - uy * uy;
                let sin2 = two * ux * uy;
                let w = vorticity
                    + load(anisotropy, k) * (exy * cos2 - exx * sin2)
                    + tau * load(inv_rot_drag, k);
                store(w, omega, k);
                sums = sums + (naught(fx) + naught(fy)) + naught(tau);
                // The predictor, as `predict_some` on four lanes.
                let (x, y) = (x + vx * dt, y + vy * dt);
                store_vectors(x, y, pos, k);
                let (theta, ax, ay) = if UNIFORM {
                    // Particles of another rate are redone after the loop.
                    other = other | (w ^ uniform.w);
                    uniform.turn(theta, ux, uy)
                } else {
                    in_range = in_range & turn.in_range(w);
                    turn.series_lanes(theta, ux, uy, w)
                };
                store_angles(theta, ax, ay, orient, k);
                // What the corrector reads of the predicted configuration, as it forms it:
                // the host flow's `x` velocity and the drag's rate of turning by the flow.
                let hx = match end_rate {
                    Some(rate) => rate * y,
                    None => F4::zero(),
                };
                store(hx, host_x, k);
                let cos2 = ax * ax - ay * ay;
                let sin2 = two * ax * ay;
                let turning =
                    end_vorticity + load(anisotropy, k) * (end_exy * cos2 - end_exx * sin2);
                store(turning, spin, k);
                if MEASURE {
                    let (x0, y0) = load_vectors(reference, k);
                    let (dx, dy) = lattice.min_image(x - (x0 + shear * y0), y - y0);
                    m = max(m, dx * dx + dy * dy);
                }
            }
        }
        // A redone turn leaves its rates to be formed again (`false`).
        let all_in_range = if UNIFORM {
            no_bits(other) || {
                redo_other_rates(job.dt, q, omega, uniform.w.lane(0), orient);
                false
            }
        } else {
            in_range.bitmask() == 0b1111 || {
                redo_out_of_range4(job.dt, q, omega, orient);
                false
            }
        };
        (all_zero(sums), reduce(m), all_in_range)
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
fn series<L: Lanes>(x: L) -> (L, L) {
    let one = L::splat(1.0);
    let x2 = x * x;
    let sixth = x2 / L::splat(6.0);
    let s = x * (one - sixth * (one - x2 / L::splat(20.0) * (one - x2 / L::splat(42.0))));
    let twelfth = sixth * L::splat(0.5);
    let c = one - x2 * L::splat(0.5) * (one - twelfth * (one - x2 / L::splat(30.0)));
    (s, c)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::sim_box::{Deformation, SimBox};

    /// Uniform numbers in [0, 1) from a xorshift generator seeded with `x`: the same
    /// sequence on every machine, for the tests' random particles.
    pub(crate) fn uniform(mut x: u64) -> impl FnMut() -> f64 {
        move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// The turn and spin measures on lanes (two, and four on AVX) are the scalar rule's
    /// (`Space`'s default methods), bit for bit, at every length and with the largest in any
    /// lane, among the last few too, also shared out among the members of a team.
    #[test]
    fn turn_and_spin_measures_are_the_scalar_rule() {
        let mut unif = uniform(0x6a09_e667_f3bc_c908);
        for n in (0..=13usize).chain([100, 101, 2 * crate::par::PARTICLE_CHUNK + 3]) {
            for big in [None, Some(0), Some(n / 2), Some(n.saturating_sub(1))] {
                let orient: Vec<Angle2> = (0..n).map(|_| Angle2::new(7.0 * unif())).collect();
                let mut axes: Vec<DVec2> = (0..n)
                    .map(|k| Angle2::new(orient[k].theta + 0.1 * unif() - 0.05).axis)
                    .collect();
                let weight: Vec<f64> = (0..n).map(|_| 0.25 + unif()).collect();
                let mut omega: Vec<f64> = (0..n).map(|_| unif() - 0.5).collect();
                if let Some(k) = big.filter(|&k| k < n) {
                    axes[k] = -axes[k];
                    omega[k] = 30.0;
                }
                let members = if n > 1000 { 3 } else { 1 };
                let (turn, spin) = crate::par::tests::with_members(members, || {
                    let turn = max_turn_squared(&orient, &axes, &weight);
                    (turn, max_spin_squared(&omega, &weight))
                });
                let want = orient
                    .iter()
                    .zip(&axes)
                    .zip(&weight)
                    .fold(0.0, |m, ((q, &u0), &w)| {
                        f64::max(m, w * (q.axis - u0).length_squared())
                    });
                assert_eq!(turn.to_bits(), want.to_bits(), "{n} {big:?}");
                let want = omega
                    .iter()
                    .zip(&weight)
                    .fold(0.0, |m, (&w, &h)| f64::max(m, h * (w * w)));
                assert_eq!(spin.to_bits(), want.to_bits(), "{n} {big:?}");
                if n > 0 && big.is_some() {
                    assert!(turn > 0.9 && spin > 200.0, "{n} {big:?}: {turn} {spin}");
                }
            }
        }
    }

    #[test]
    fn turning_many_is_bitwise_turning_each() {
        let mut unif = uniform(0x2545_f491_4f6c_dd1d);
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
        let mut unif = uniform(0x5851_f42d_4c95_7f2d);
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
        let mut unif = uniform(0x9e37_79b9_7f4a_7c15);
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

    /// The corrector's rates of configuration `kin` in box `geom` (a still box or simple
    /// shear): the host flow's `x` velocity and the drag's turning by the flow, scalar.
    fn rates_of(
        geom: &Geometry<Space2>,
        anisotropy: &[f64],
        kin: &crate::bodies::Kinematics<Space2>,
    ) -> (Vec<f64>, Vec<f64>) {
        let (vorticity, exx, exy) = geom.plane_rates();
        let rate = match geom.flow {
            Flow::Simple(rate) => rate,
            _ => 0.0,
        };
        let host = kin.pos.iter().map(|r| match geom.flow {
            Flow::Simple(_) => rate * r.y,
            _ => 0.0,
        });
        let spin = kin.orient.iter().zip(anisotropy).map(|(q, c)| {
            let u = q.axis;
            vorticity + c * (exy * (u.x * u.x - u.y * u.y) - exx * (2.0 * u.x * u.y))
        });
        (host.collect(), spin.collect())
    }

    /// The sums as the fused pass's records `[f_x, f_y, tau, ·]` (the fourth number junk).
    fn records_of(end: &Accumulators<Space2>) -> Vec<SumRecord> {
        let rows = end.force.iter().zip(&end.torque);
        rows.map(|(f, t)| SumRecord([f.x, f.y, *t, 0.25])).collect()
    }

    /// The corrector reading the end-of-step sums from the records gives every particle the
    /// bits and the verdicts it gives reading them from the arrays (sums that are not finite
    /// included, in a whole four and among the last few), and leaves the records zero.
    #[test]
    fn correcting_from_records_is_bitwise_correcting_from_arrays() {
        correcting_from_records_matches_correcting_from_arrays(0x3c6e_f372_fe94_f82b, false);
    }

    /// The corrector of disks (no anisotropy, no torques: one rate of turning for every
    /// particle, whose series it forms once) reading the records is bitwise the one reading
    /// the arrays (which forms each particle's series), also where some particles turn at
    /// another rate (a torque, a start rate of their own, within and beyond the series'
    /// range, not finite) or the one rate is beyond the range.
    #[test]
    fn correcting_disks_at_one_rate_is_bitwise_correcting_from_arrays() {
        correcting_from_records_matches_correcting_from_arrays(0x510e_527f_ade6_82d1, true);
    }

    /// The body of both tests above, on random particles drawn from `seed`: spherocylinders
    /// (random anisotropies, rates and torques), or `disks` (no anisotropy, one rate, no
    /// torques, and cases where some particles turn at another rate).
    fn correcting_from_records_matches_correcting_from_arrays(seed: u64, disks: bool) {
        use crate::bodies::Kinematics;
        let mut unif = uniform(seed);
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
            for n in (0..=13usize).chain([100, 20001]) {
                let per = |unif: &mut dyn FnMut() -> f64, a: f64, b: f64| -> Vec<f64> {
                    (0..n).map(|_| a + b * unif()).collect()
                };
                let (inv_drag, inv_rot_drag) = (per(&mut unif, 0.5, 1.0), per(&mut unif, 1.0, 3.0));
                // Disks: no anisotropy.
                let anisotropy = per(&mut unif, 0.0, if disks { 0.0 } else { 1.0 });
                let drag = DragCoefficients {
                    inv_drag: &inv_drag,
                    inv_rot_drag: &inv_rot_drag,
                    anisotropy: &anisotropy,
                };
                let mut start = Kinematics::<Space2>::default();
                let mut end = Accumulators::<Space2>::default();
                end.reset(n);
                for k in 0..n {
                    start
                        .pos
                        .push(DVec2::new(12.0 * unif() - 6.0, 9.0 * unif() - 4.5));
                    start.orient.push(Angle2::new(20.0 * unif() - 10.0));
                    start.vel.push(DVec2::new(unif() - 0.5, unif() - 0.5));
                    // Disks: one rate for all, as disks turn (no torques).
                    let omega = if disks {
                        0.03
                    } else {
                        let scale = if k % 5 == 3 { 2.0 } else { 0.1 };
                        scale * (unif() - 0.5)
                    };
                    start.omega.push(omega);
                    end.force[k] = DVec2::new(unif() - 0.5, unif() - 0.5) * 0.4;
                    end.torque[k] = if disks { 0.0 } else { 0.2 * (unif() - 0.5) };
                }
                let reference: Vec<DVec2> = (0..n)
                    .map(|k| geom.wrap(start.pos[k] + DVec2::new(unif(), unif()) - 0.5).0)
                    .collect();
                let size: Vec<f64> = (0..n).map(|k| [1.0, 1.4][k % 2]).collect();
                let mut predicted = start.clone();
                for k in 0..n {
                    predicted.pos[k] += DVec2::new(unif() - 0.5, unif() - 0.5) * 0.01;
                }
                // Sums that are not finite; disks: one rate, and some particles of another
                // rate (a torque, within and beyond the series' range, or not finite), or
                // of a start rate of their own; every rate beyond the range.
                let mut cases = vec![(end.clone(), start.clone())];
                if disks {
                    for k in [n / 2, n.saturating_sub(1), 5, 0] {
                        if k < n {
                            for tau in [0.1, 50.0, f64::NAN, -0.0] {
                                let mut other = end.clone();
                                other.torque[k] = tau;
                                cases.push((other, start.clone()));
                            }
                            let mut own = start.clone();
                            own.omega[k] = -0.02;
                            cases.push((end.clone(), own));
                        }
                    }
                    let mut fast = start.clone();
                    fast.omega.iter_mut().for_each(|w| *w = 40.0);
                    cases.push((end.clone(), fast));
                } else {
                    for k in [n / 2, n.saturating_sub(1), 5] {
                        if k < n {
                            let mut bad = end.clone();
                            bad.torque[k] = f64::NAN;
                            cases.push((bad, start.clone()));
                        }
                    }
                }
                for (end, start) in &cases {
                    let job = Corrector {
                        start,
                        end,
                        geometry: &geom,
                        dt: 0.1,
                        moves: Some((0.68, &size[..])),
                        next: Some((&reference[..], 0.66)),
                    };
                    let (mut arrays, mut rows) = (predicted.clone(), predicted.clone());
                    let a = heun_drag_correct(drag, &job, &mut [], None, view(&mut arrays));
                    // The arrays are not read: junk there.
                    let mut junk = end.clone();
                    junk.force
                        .iter_mut()
                        .for_each(|f| *f = DVec2::splat(f64::NAN));
                    let job = Corrector { end: &junk, ..job };
                    let mut records = records_of(end);
                    // With the rates of the predicted configuration (as `prepare` takes
                    // them), but under pure shear, which the fused `prepare` leaves.
                    let pure = matches!(deformation, Deformation::PureShear { .. });
                    let (host_x, spin) = rates_of(&geom, &anisotropy, &predicted);
                    let rates = (!pure).then_some((&host_x[..], &spin[..]));
                    let b = heun_drag_correct(drag, &job, &mut records, rates, view(&mut rows));
                    assert_eq!(a, b, "{deformation:?} {n}");
                    let bits = |k: &Kinematics<Space2>| -> Vec<u64> {
                        let mut out = Vec::new();
                        for i in 0..k.pos.len() {
                            let (r, q, v) = (k.pos[i], k.orient[i], k.vel[i]);
                            let all = [r.x, r.y, q.theta, q.axis.x, q.axis.y, v.x, v.y, k.omega[i]];
                            out.extend(all.map(f64::to_bits));
                        }
                        out
                    };
                    assert_eq!(bits(&arrays), bits(&rows), "{deformation:?} {n}");
                    assert!(records.iter().all(|r| r.0 == [0.0; 4]), "{n}");
                }
            }
        }
    }

    /// The fused start and predictor of `prepare` give the drag's start velocities, the
    /// check of the sums, the predicted configuration and the neighbor list's measure of it
    /// bitwise as the separate passes do, reading the sums from the records (which it leaves
    /// zero, their numbers in the arrays) or from the arrays.
    #[test]
    fn fused_start_and_predictor_are_bitwise_the_separate_passes() {
        fused_start_and_predictor_match_the_separate_passes(0xa54f_f53a_5f1d_36f1, false);
    }

    /// `fused_start_and_predictor_are_bitwise_the_separate_passes` for disks (no
    /// anisotropy, no torques: one rate of turning for every particle, whose series the
    /// fused pass forms once), also where some particles turn at another rate (a torque,
    /// within and beyond the series' range, not finite).
    #[test]
    fn fused_start_and_predictor_of_disks_are_bitwise_the_separate_passes() {
        fused_start_and_predictor_match_the_separate_passes(0x9b05_688c_2b3e_6c1f, true);
    }

    /// The body of both tests above, on random particles drawn from `seed`: spherocylinders
    /// (random anisotropies and torques), or `disks` (no anisotropy, no torques, and cases
    /// where some particles turn at another rate).
    fn fused_start_and_predictor_match_the_separate_passes(seed: u64, disks: bool) {
        use crate::bodies::{Bodies, Kinematics};
        use crate::drag::MeanFieldDrag;
        use crate::forces::Mobility;
        if !cfg!(target_arch = "x86_64") || !std::is_x86_feature_detected!("avx") {
            return;
        }
        let mut unif = uniform(seed);
        for deformation in [
            Deformation::Still,
            Deformation::SimpleShear { strain_rate: 0.3 },
            Deformation::PureShear { strain_rate: 0.3 },
        ] {
            let sim_box = SimBox::<Space2> {
                sides: DVec2::new(12.0, 9.0),
                deformation,
            };
            let (geom, end_geom) = (sim_box.geometry(0.7), sim_box.geometry(0.71));
            for n in (0..=13usize).chain([100]) {
                let inv_drag = (0..n).map(|_| 0.5 + unif()).collect();
                let inv_rot_drag = (0..n).map(|_| 1.0 + 3.0 * unif()).collect();
                let anisotropy: Vec<f64> = if disks {
                    vec![0.0; n]
                } else {
                    (0..n).map(|_| unif()).collect()
                };
                let drag =
                    MeanFieldDrag::with_coefficients(inv_drag, inv_rot_drag, anisotropy.clone());
                let mut kin = Kinematics::<Space2>::default();
                let mut acc = Accumulators::<Space2>::default();
                acc.reset(n);
                for k in 0..n {
                    kin.pos
                        .push(DVec2::new(12.0 * unif() - 6.0, 9.0 * unif() - 4.5));
                    kin.orient.push(Angle2::new(20.0 * unif() - 10.0));
                    kin.vel.push(DVec2::ZERO);
                    kin.omega.push(0.0);
                    acc.force[k] = DVec2::new(unif() - 0.5, unif() - 0.5) * 0.4;
                    // Disks: no torques; otherwise some turns beyond the series' range.
                    acc.torque[k] = if disks {
                        0.0
                    } else {
                        let scale = if k % 5 == 3 { 40.0 } else { 0.2 };
                        scale * (unif() - 0.5)
                    };
                }
                let reference: Vec<DVec2> = (0..n)
                    .map(|k| geom.wrap(kin.pos[k] + DVec2::new(unif(), unif()) - 0.5).0)
                    .collect();
                let bodies = Bodies::<Space2>::default();
                let measure = Measure {
                    geometry: &end_geom,
                    reference: &reference,
                    strain: 0.68,
                };
                // Disks: one rate; some particles of another (a torque, within and beyond the
                // series' range, or not finite).
                let mut cases = vec![acc.clone()];
                if n > 0 {
                    let mut bad = acc.clone();
                    bad.force[n - 1].x = f64::INFINITY;
                    cases.push(bad);
                }
                for k in [n / 2, n.saturating_sub(1), 5, 0] {
                    if disks && k < n {
                        for tau in [0.1, 50.0, f64::NAN, -0.0] {
                            let mut other = acc.clone();
                            other.torque[k] = tau;
                            cases.push(other);
                        }
                    }
                }
                for acc in &cases {
                    let cfg = Configuration {
                        kin: &kin,
                        bodies: &bodies,
                        geometry: &geom,
                    };
                    // The separate passes.
                    let mut want = kin.clone();
                    let sweeps = drag.heun_sweeps().unwrap();
                    let finite = sweeps.start(&cfg, acc, &mut want.vel, &mut want.omega);
                    for measure in [None, Some(measure)] {
                        let job = Predictor {
                            start: &want,
                            dt: 0.1,
                            measure,
                        };
                        let (mut pos, mut orient) = (want.pos.clone(), want.orient.clone());
                        let moved = sweeps.predict(&job, &mut pos, &mut orient);
                        for records in [false, true] {
                            let mut got = acc.clone();
                            if records {
                                got.records.rows = records_of(acc);
                                got.records.held = true;
                                got.force.iter_mut().for_each(|f| *f = DVec2::NAN);
                            }
                            let (mut vel, mut omega) = (vec![DVec2::NAN; n], vec![f64::NAN; n]);
                            let (mut p, mut q) = (vec![DVec2::NAN; n], vec![Angle2::default(); n]);
                            let job = Predictor { start: &kin, ..job };
                            let (mut host_x, mut spin) = (vec![f64::NAN; n], vec![f64::NAN; n]);
                            let rates = (&mut host_x[..], &mut spin[..]);
                            let done = sweeps.start_predicting(
                                &cfg, &mut got, &mut vel, &mut omega, &job, &end_geom, &mut p,
                                &mut q, rates,
                            );
                            let pure = matches!(deformation, Deformation::PureShear { .. });
                            let Some(done) = done else {
                                assert!(pure && !got.records.held, "{n}");
                                continue;
                            };
                            let what = format!("{deformation:?} {n} {records}");
                            assert_eq!(done.finite, finite, "{what}");
                            assert!(!got.records.held, "{what}");
                            assert!(got.records.rows.iter().all(|r| r.0 == [0.0; 4]), "{what}");
                            let f2 = |v: &[DVec2]| -> Vec<[u64; 2]> {
                                v.iter().map(|v| [v.x.to_bits(), v.y.to_bits()]).collect()
                            };
                            let f1 =
                                |v: &[f64]| -> Vec<u64> { v.iter().map(|x| x.to_bits()).collect() };
                            assert_eq!(f2(&got.force), f2(&acc.force), "{what}");
                            assert_eq!(f1(&got.torque), f1(&acc.torque), "{what}");
                            if !finite {
                                continue;
                            }
                            assert_eq!(f2(&vel), f2(&want.vel), "{what}");
                            assert_eq!(f1(&omega), f1(&want.omega), "{what}");
                            assert_eq!(f2(&p), f2(&pos), "{what}");
                            for k in 0..n {
                                let (a, b) = (q[k], orient[k]);
                                let same = [a.theta, a.axis.x, a.axis.y].map(f64::to_bits)
                                    == [b.theta, b.axis.x, b.axis.y].map(f64::to_bits);
                                assert!(same, "{what}: {k}");
                            }
                            assert_eq!(
                                done.moved_squared.map(f64::to_bits),
                                moved.map(f64::to_bits),
                                "{what}"
                            );
                            // The corrector's rates of the predicted configuration.
                            let mut ahead = want.clone();
                            (ahead.pos, ahead.orient) = (p.clone(), q.clone());
                            let (h, w) = rates_of(&end_geom, &anisotropy, &ahead);
                            assert_eq!(f1(&host_x), f1(&h), "{what}");
                            assert_eq!(f1(&spin), f1(&w), "{what}");
                        }
                    }
                }
            }
        }
    }

    /// All of `k` as one view.
    fn view(k: &mut crate::bodies::Kinematics<Space2>) -> KinematicsMut<'_, Space2> {
        crate::bodies::Kinematics::<Space2>::slices(
            &mut k.pos,
            &mut k.orient,
            &mut k.vel,
            &mut k.omega,
        )
    }

    /// The four-lane sweeps (taken where the CPU runs AVX) give every particle the bits of
    /// the two-lane ones, and the same verdicts and measures, for every count (whole fours
    /// and the last few), flow and choice of measures; with turns beyond the series' range,
    /// sums that are not finite and a particle thrown out of range among them.
    #[test]
    fn four_lane_sweeps_are_bitwise_two_lane() {
        use crate::bodies::Kinematics;
        use crate::integrate::heun::Measure;
        if !cfg!(target_arch = "x86_64") || !std::is_x86_feature_detected!("avx") {
            return;
        }
        let mut unif = uniform(0x6a09_e667_f3bc_c909);
        let bits = |k: &Kinematics<Space2>| -> Vec<u64> {
            let mut out = Vec::new();
            for i in 0..k.pos.len() {
                let (r, q, v) = (k.pos[i], k.orient[i], k.vel[i]);
                out.extend([r.x, r.y, q.theta, q.axis.x, q.axis.y, v.x, v.y, k.omega[i]]);
            }
            out.into_iter().map(f64::to_bits).collect()
        };
        let verdict = |c: Corrected| {
            (
                c.forces_finite,
                c.finite,
                c.largest_move.map(|(f, at)| (f.to_bits(), at)),
                c.longest_squared.to_bits(),
                c.moved_squared.map(f64::to_bits),
            )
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
            let (from, dt) = (0.68, 0.1);
            let geom = sim_box.geometry(0.71);
            for n in 0..=13usize {
                let per = |unif: &mut dyn FnMut() -> f64, a: f64, b: f64| -> Vec<f64> {
                    (0..n).map(|_| a + b * unif()).collect()
                };
                let (inv_drag, inv_rot_drag) = (per(&mut unif, 0.5, 1.0), per(&mut unif, 1.0, 3.0));
                let anisotropy = per(&mut unif, 0.0, 1.0);
                let drag = DragCoefficients {
                    inv_drag: &inv_drag,
                    inv_rot_drag: &inv_rot_drag,
                    anisotropy: &anisotropy,
                };
                let mut start = Kinematics::<Space2>::default();
                let mut end = Accumulators::<Space2>::default();
                end.reset(n);
                for k in 0..n {
                    start
                        .pos
                        .push(DVec2::new(12.0 * unif() - 6.0, 9.0 * unif() - 4.5));
                    start.orient.push(Angle2::new(20.0 * unif() - 10.0));
                    start.vel.push(DVec2::new(unif() - 0.5, unif() - 0.5));
                    // Every fifth turn beyond the series' range (the scalar route).
                    let fast = if k % 5 == 3 { 2.0 } else { 0.1 };
                    start.omega.push(fast * (unif() - 0.5));
                    end.force[k] = DVec2::new(unif() - 0.5, unif() - 0.5) * 0.4;
                    end.torque[k] = 0.2 * (unif() - 0.5);
                }
                let reference: Vec<DVec2> = (0..n)
                    .map(|k| geom.wrap(start.pos[k] + DVec2::new(unif(), unif()) - 0.5).0)
                    .collect();
                let size: Vec<f64> = (0..n).map(|k| [1.0, 1.4][k % 2]).collect();
                // The predictor, with and without the neighbor list's measure.
                let measure = Measure {
                    geometry: &geom,
                    reference: &reference,
                    strain: from,
                };
                let mut predicted = start.clone();
                for measure in [None, Some(measure)] {
                    let job = Predictor {
                        start: &start,
                        dt,
                        measure,
                    };
                    let (mut two, mut four) = (start.clone(), start.clone());
                    let a = predict_flow_at::<F2>(&job, 0, &mut two.pos, &mut two.orient);
                    let b = predict_flow(&job, 0, &mut four.pos, &mut four.orient);
                    assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits), "{n}");
                    assert_eq!(bits(&two), bits(&four), "{deformation:?} {n}: predicted");
                    predicted = four;
                }
                // The corrector, on random sums, then with one that is not finite (in a
                // whole four or among the last few) and with one that throws a particle
                // out of range.
                let mut cases = vec![end.clone()];
                if n > 0 {
                    let mut bad = end.clone();
                    bad.force[n / 2].y = f64::NAN;
                    cases.push(bad);
                    let mut far = end.clone();
                    far.force[n - 1] = DVec2::new(f64::MAX, 0.0);
                    far.torque[n - 1] = f64::MAX;
                    cases.push(far);
                }
                for end in &cases {
                    for moves in [None, Some((from, &size[..]))] {
                        for next in [None, Some((&reference[..], 0.66))] {
                            let job = Corrector {
                                start: &start,
                                end,
                                geometry: &geom,
                                dt,
                                moves,
                                next,
                            };
                            let (mut two, mut four) = (predicted.clone(), predicted.clone());
                            let a = correct_flow_at::<F2>(drag, &job, 0, view(&mut two));
                            let b = correct_flow(drag, &job, 0, view(&mut four));
                            assert_eq!(verdict(a), verdict(b), "{deformation:?} {n}");
                            assert_eq!(bits(&two), bits(&four), "{deformation:?} {n}");
                        }
                    }
                }
            }
        }
    }
}
