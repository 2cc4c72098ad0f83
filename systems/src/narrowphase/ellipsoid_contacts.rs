//! Contacts of 3D ellipsoids: the Perram-Wertheim kernel behind two cheap rejection tests.
//!
//! Most candidate pairs of a dense packing are near misses, and the kernel (two 3x3
//! factorisations) costs far more than the tests that reject them:
//! 1. bounding spheres: centers farther apart than the sum of the major semi-axes;
//! 2. the center line as a separating axis: with `h(n) = sqrt(n.B^-1.n)` the support distance
//!    of an ellipsoid along the unit vector `n`, the separating-axis form of the touching scale,
//!    `delta = max_m (m.r) / (h_i(m) + h_j(m))`, gives `delta >= |r| / (h_i(n) + h_j(n))` for
//!    `n` along `r`, so pairs with `|r| >= h_i(n) + h_j(n)` cannot overlap. For nearly round
//!    particles the bound is close to `delta` itself.
//!
//! The kernel is warm-started from each pair's `lambda*` of the previous call, if the pair
//! reached the kernel then (see [`perram_wertheim_from`]); that roughly halves its cost. The
//! starts are kept per candidate pair and carried over, pair by pair, when the neighbor list
//! is rebuilt. A pair that fails a rejection test forgets its start, so the starts, and with
//! them the last bits of every result, depend only on the previous configuration evaluated,
//! not on the neighbor list's rebuild schedule or contents.

#[cfg(test)]
use super::ellipsoid::inverse_shape_matrix;
use super::ellipsoid::lanes::perram_wertheim_lanes;
use super::ellipsoid::{inverse_shape_matrices, perram_wertheim_from};
use crate::components::Ellipsoid;
use crate::contact::{Contact, ContactList};
use crate::error::SimError;
use crate::forces::{Configuration, Narrowphase, WarmStartState, WarmStarts};
#[cfg(target_arch = "x86_64")]
use crate::lanes::F4;
use crate::lanes::{Lanes, F2};
use crate::persist::{Persist, RestoreError};
use crate::shapes::shapes_in_order;
use crate::sim_box::{Geometry, ROUNDING_MAGIC};
use crate::space::Space3;
use glam::{DMat3, DVec3};
use hecs::World;

/// Narrowphase for prolate ellipsoids: `xi = delta_ij`, the Perram-Wertheim scale factor,
/// `aux = lambda*`.
#[derive(Clone, Debug, Default)]
pub struct PerramWertheim {
    semi_axes: Vec<DVec3>,
    // Inverse shape matrices of the configuration being evaluated, rebuilt on every call
    // (orientations change every step, and a predicted configuration differs from the state).
    inverse_shapes: Vec<DMat3>,
    // The candidate pairs of the last call and each one's last lambda* (NaN: none yet).
    warm_pairs: Vec<(u32, u32)>,
    // `indices_below(&warm_pairs)`, made wherever `warm_pairs` is: the kernels read the
    // particles of those pairs unchecked.
    warm_below: usize,
    warm_lambda: Vec<f64>,
    scratch_lambda: Vec<f64>,
    // The starts the last call began from (aligned with `warm_pairs`), for a checkpoint of an
    // integrator that evaluates that configuration again on resuming.
    start_lambda: Vec<f64>,
    // The candidates of the current call that pass both rejection tests.
    survivors: Vec<Survivor>,
}

/// A candidate pair that passed both rejection tests: its index in the candidate list (and
/// the warm starts), its minimum-image separation `r_i - r_j` and the lattice shift used.
#[derive(Clone, Copy, Debug)]
struct Survivor {
    slot: u32,
    d: DVec3,
    shift: DVec3,
}

impl PerramWertheim {
    /// A narrowphase with no shapes yet; [`Narrowphase::init`] reads them.
    pub fn new() -> Self {
        Self::default()
    }
}

/// `v.M.v` for a symmetric `M`, reading only its upper triangle (the lanes of [`reject_at`]
/// compute the same expression).
#[cfg(test)]
#[inline(always)]
fn quadratic_form(m: &DMat3, v: DVec3) -> f64 {
    let (xx, xy, xz) = (m.x_axis.x, m.y_axis.x, m.z_axis.x);
    let (yy, yz, zz) = (m.y_axis.y, m.z_axis.y, m.z_axis.z);
    v.x * (xx * v.x + 2.0 * (xy * v.y + xz * v.z))
        + v.y * (yy * v.y + 2.0 * yz * v.z)
        + zz * v.z * v.z
}

impl PerramWertheim {
    /// Aligns the warm starts with `pairs`: unchanged lists keep them as they are, a rebuilt
    /// list takes over the values of the pairs it shares with the old one (both lists sorted,
    /// so one merge pass; any other order only costs cold starts).
    fn align_warm_starts(&mut self, pairs: &[(u32, u32)]) {
        if pair_bytes(&self.warm_pairs) == pair_bytes(pairs) {
            return;
        }
        self.scratch_lambda.clear();
        self.scratch_lambda.resize(pairs.len(), f64::NAN);
        let mut old = 0;
        for (new, pair) in pairs.iter().enumerate() {
            while old < self.warm_pairs.len() && self.warm_pairs[old] < *pair {
                old += 1;
            }
            if old < self.warm_pairs.len() && self.warm_pairs[old] == *pair {
                self.scratch_lambda[new] = self.warm_lambda[old];
            }
        }
        std::mem::swap(&mut self.warm_lambda, &mut self.scratch_lambda);
        self.warm_pairs.clear();
        self.warm_pairs.extend_from_slice(pairs);
        self.warm_below = indices_below(pairs);
    }
}

impl Persist for PerramWertheim {
    type State = Option<WarmStartState>;

    fn save(&self) -> Self::State {
        let known = |values: &[f64]| {
            let mut out = WarmStarts::default();
            for (p, v) in self.warm_pairs.iter().zip(values) {
                if !v.is_nan() {
                    out.pairs.push(*p);
                    out.values.push(*v);
                }
            }
            out
        };
        Some(WarmStartState {
            began: known(&self.start_lambda),
            next: known(&self.warm_lambda),
        })
    }

    // The next call begins from `next`; `began` is not needed, since every call records
    // afresh what it began from.
    fn restore(&mut self, state: Self::State) -> Result<(), RestoreError> {
        let Some(state) = state else {
            return Ok(());
        };
        let n = self.semi_axes.len() as u32;
        let sound = |w: &WarmStarts| {
            w.pairs.len() == w.values.len()
                && w.pairs.windows(2).all(|w| w[0] < w[1])
                && w.pairs.iter().all(|&(i, j)| i < j && j < n)
                && w.values.iter().all(|v| v.is_finite())
        };
        if !sound(&state.next) {
            return Err(RestoreError::invalid(
                "PerramWertheim: the saved warm starts are not sorted pairs of particles with finite values",
            ));
        }
        self.warm_pairs = state.next.pairs;
        self.warm_below = indices_below(&self.warm_pairs);
        self.warm_lambda = state.next.values;
        self.start_lambda.clone_from(&self.warm_lambda);
        Ok(())
    }
}

impl Narrowphase<Space3> for PerramWertheim {
    fn name(&self) -> &'static str {
        "PerramWertheim"
    }

    fn init(&mut self, world: &World) -> Result<(), SimError> {
        let shapes = shapes_in_order::<Ellipsoid>(world);
        if shapes.is_empty() {
            return Err(SimError::Config(
                "PerramWertheim needs ellipsoid particles".into(),
            ));
        }
        self.semi_axes = shapes.iter().map(|s| s.semi_axes).collect();
        self.warm_pairs.clear();
        self.warm_below = 0;
        self.warm_lambda.clear();
        Ok(())
    }

    fn contacts(
        &mut self,
        cfg: &Configuration<Space3>,
        pairs: &[(u32, u32)],
        out: &mut ContactList<Space3>,
    ) -> Result<(), SimError> {
        let pos = &cfg.kin.pos;
        let reach = &cfg.bodies.reach;
        inverse_shape_matrices(&cfg.kin.orient, &self.semi_axes, &mut self.inverse_shapes);
        self.align_warm_starts(pairs);
        // The starts become `start_lambda` (kept for a checkpoint) and this call's results
        // go to `warm_lambda`, every slot of which is written below: a swap, not a copy.
        std::mem::swap(&mut self.start_lambda, &mut self.warm_lambda);
        self.warm_lambda.resize(pairs.len(), f64::NAN);
        // SAFETY: `pairs` is `warm_pairs` now, whose indices are below `warm_below`.
        unsafe {
            reject(
                cfg.geometry,
                pos,
                reach,
                &self.inverse_shapes,
                pairs,
                self.warm_below,
                &mut self.warm_lambda,
                &mut self.survivors,
            )
        };
        // SAFETY: as for `reject`.
        unsafe {
            solve(
                pairs,
                self.warm_below,
                &self.survivors,
                &self.inverse_shapes,
                &self.start_lambda,
                &mut self.warm_lambda,
                out,
            )
        };
        Ok(())
    }
}

/// The two rejection tests of every candidate pair, several pairs at a time (four AVX lanes,
/// two SSE2 lanes elsewhere): the survivors, in pair order, go to `survivors`, and each
/// rejected pair's warm start is forgotten (`warm[k] = NaN`). The minimum image and both
/// tests are the scalar expressions lane by lane (same operations, same order, no fused
/// multiply-add), so the survivors and their separations do not depend on the width;
/// `reject_scalar` (a test oracle) is the same sweep one pair at a time.
///
/// # Safety
/// Every index of `pairs` is below `below` ([`indices_below`] of the list, or more).
#[allow(clippy::too_many_arguments)]
unsafe fn reject(
    geom: &Geometry<Space3>,
    pos: &[DVec3],
    reach: &[f64],
    shapes: &[DMat3],
    pairs: &[(u32, u32)],
    below: usize,
    warm: &mut [f64],
    survivors: &mut Vec<Survivor>,
) {
    survivors.clear();
    if pairs.is_empty() {
        return;
    }
    // What the lanes read unchecked: every particle a pair names, and a start per pair.
    assert!(below <= pos.len() && below <= reach.len() && below <= shapes.len());
    assert_eq!(warm.len(), pairs.len());
    #[cfg(target_arch = "x86_64")]
    if crate::lanes::avx() {
        // SAFETY: the CPU runs AVX; the indices are checked above.
        return unsafe { reject_avx(geom, pos, reach, shapes, pairs, warm, survivors) };
    }
    // SAFETY: as above.
    unsafe { reject_at::<F2>(geom, pos, reach, shapes, pairs, warm, survivors) }
}

/// [`reject_at`] on four lanes, compiled for AVX.
///
/// # Safety
/// The CPU runs AVX, and the promises of [`reject_at`] hold.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn reject_avx(
    geom: &Geometry<Space3>,
    pos: &[DVec3],
    reach: &[f64],
    shapes: &[DMat3],
    pairs: &[(u32, u32)],
    warm: &mut [f64],
    survivors: &mut Vec<Survivor>,
) {
    unsafe { reject_at::<F4>(geom, pos, reach, shapes, pairs, warm, survivors) }
}

/// The bytes of a list of pairs, which are equal exactly where the lists are: compared as
/// bytes, one `memcmp`, where the comparison pair by pair cost about 10 instructions a pair
/// (measured: 47 per particle-step).
fn pair_bytes(pairs: &[(u32, u32)]) -> &[u8] {
    // Two `u32`s, no padding: every byte of the slice is initialised, and two pairs are
    // equal exactly where their bytes are.
    const { assert!(std::mem::size_of::<(u32, u32)>() == 8) };
    // SAFETY: `size_of_val(pairs)` initialised bytes (above), valid for the lifetime of
    // `pairs`; `u8` has no alignment requirement.
    unsafe { std::slice::from_raw_parts(pairs.as_ptr().cast::<u8>(), std::mem::size_of_val(pairs)) }
}

/// One more than the largest index of `pairs` (0 for none): every index is below it.
fn indices_below(pairs: &[(u32, u32)]) -> usize {
    pairs
        .iter()
        .map(|&(i, j)| i.max(j) as usize + 1)
        .max()
        .unwrap_or(0)
}

/// [`reject`] on lanes `L` (`pairs` not empty).
///
/// # Safety
/// Every index of `pairs` is below the lengths of `pos`, `reach` and `shapes` (the caller
/// checks [`indices_below`] of the list against them), and `warm` is as long as `pairs`.
#[inline(always)]
unsafe fn reject_at<L: Lanes>(
    geom: &Geometry<Space3>,
    pos: &[DVec3],
    reach: &[f64],
    shapes: &[DMat3],
    pairs: &[(u32, u32)],
    warm: &mut [f64],
    survivors: &mut Vec<Survivor>,
) {
    let n = pairs.len();
    let magic = L::splat(ROUNDING_MAGIC);
    let (sides, inv) = (geom.sides, geom.inv_sides);
    let (sx, sy, sz) = (L::splat(sides.x), L::splat(sides.y), L::splat(sides.z));
    let (ix, iy, iz) = (L::splat(inv.x), L::splat(inv.y), L::splat(inv.z));
    let le = L::splat(geom.le_offset);
    let two = L::splat(2.0);
    // Every pair may survive: each lane's survivor is written at the end of the list and
    // kept only if it passed (no branch per lane).
    survivors.clear();
    survivors.reserve(n);
    let out = survivors.as_mut_ptr();
    let mut len = 0;
    let (pos, reach, shapes) = (pos.as_ptr(), reach.as_ptr(), shapes.as_ptr());
    for start in (0..n).step_by(L::N) {
        let used = L::N.min(n - start);
        // SAFETY (here and below): `start + l.min(used - 1) < n`, and every index of
        // `pairs` is below the lengths of `pos`, `reach` and `shapes` (the caller's promise).
        let p: [(usize, usize); 4] = std::array::from_fn(|l| {
            let (i, j) = unsafe { *pairs.get_unchecked(start + l.min(used - 1)) };
            (i as usize, j as usize)
        });
        let at = |k: usize| unsafe { &*pos.add(k) };
        // `pos[i] - pos[j]`, then `Geometry::min_image`: y first, its image moving x by the
        // Lees-Edwards offset.
        let (xi, yi) = unsafe { L::load_pairs(|l| &at(p[l].0).x as *const f64) };
        let (xj, yj) = unsafe { L::load_pairs(|l| &at(p[l].1).x as *const f64) };
        let (dx, dy) = (xi - xj, yi - yj);
        let dz = L::from_fn(|l| at(p[l].0).z - at(p[l].1).z);
        let ny = nearest_integer(dy * iy, magic);
        let oy = dy - ny * sy;
        let x = dx - ny * le;
        let nx = nearest_integer(x * ix, magic);
        let ox = x - nx * sx;
        let nz = nearest_integer(dz * iz, magic);
        let oz = dz - nz * sz;
        let (hx, hy, hz) = (ox - dx, oy - dy, oz - dz);
        let dist2 = ox * ox + oy * oy + oz * oz;
        let bound = L::from_fn(|l| unsafe { *reach.add(p[l].0) + *reach.add(p[l].1) });
        let mi = unsafe { Upper::<L>::gather(shapes, |l| p[l].0) };
        let mj = unsafe { Upper::<L>::gather(shapes, |l| p[l].1) };
        let support = mi.form(ox, oy, oz, two).sqrt() + mj.form(ox, oy, oz, two).sqrt();
        // A pair is rejected by either test (a NaN passes both, as in the scalar loop).
        let rejected = (dist2.ge(bound * bound) | dist2.ge(support)).bitmask();
        let lanes =
            |v: L| -> [f64; 4] { std::array::from_fn(|l| if l < L::N { v.lane(l) } else { 0.0 }) };
        let (ox, oy, oz) = (lanes(ox), lanes(oy), lanes(oz));
        let (hx, hy, hz) = (lanes(hx), lanes(hy), lanes(hz));
        for l in 0..used {
            let k = start + l;
            let kept = rejected & (1 << l) == 0;
            // SAFETY: `len <= k < n`, within the capacity reserved; `warm` is as long as
            // `pairs`.
            unsafe {
                out.add(len).write(Survivor {
                    slot: k as u32,
                    d: DVec3::new(ox[l], oy[l], oz[l]),
                    shift: DVec3::new(hx[l], hy[l], hz[l]),
                });
                let w = warm.get_unchecked_mut(k);
                *w = if kept { *w } else { f64::NAN };
            }
            len += kept as usize;
        }
    }
    // SAFETY: the first `len` entries were written above.
    unsafe { survivors.set_len(len) };
}

/// `Geometry`'s rounding to the nearest integer (`magic` holds `ROUNDING_MAGIC`), on lanes.
#[inline(always)]
fn nearest_integer<L: Lanes>(x: L, magic: L) -> L {
    (x + magic) - magic
}

/// The upper triangles of symmetric matrices, one per lane.
struct Upper<L> {
    xx: L,
    xy: L,
    xz: L,
    yy: L,
    yz: L,
    zz: L,
}

impl<L: Lanes> Upper<L> {
    /// `m[at(l)]` in lane `l`, the entries above the diagonal read below it (`x_axis.y`
    /// for `y_axis.x`, and so on; the same bits, the matrices being symmetric to the last
    /// bit) where that lets two neighbours be loaded together.
    ///
    /// # Safety
    /// Every `m.add(at(l))` points to a matrix.
    #[inline(always)]
    unsafe fn gather(m: *const DMat3, at: impl Fn(usize) -> usize) -> Self {
        let row = |l: usize| unsafe { &*m.add(at(l)) };
        let (xx, xy) = unsafe { L::load_pairs(|l| &row(l).x_axis.x as *const f64) };
        let (yy, yz) = unsafe { L::load_pairs(|l| &row(l).y_axis.y as *const f64) };
        Upper {
            xx,
            xy,
            xz: L::from_fn(|l| row(l).x_axis.z),
            yy,
            yz,
            zz: L::from_fn(|l| row(l).z_axis.z),
        }
    }

    /// `quadratic_form` of `(x, y, z)` (`two` holds 2).
    #[inline(always)]
    fn form(&self, x: L, y: L, z: L, two: L) -> L {
        x * (self.xx * x + two * (self.xy * y + self.xz * z))
            + y * (self.yy * y + two * self.yz * z)
            + self.zz * z * z
    }
}

/// [`reject`] one pair at a time, with the geometry's own minimum image (the loop the lanes
/// replaced, kept as their oracle).
#[cfg(test)]
fn reject_scalar(
    geom: &Geometry<Space3>,
    pos: &[DVec3],
    reach: &[f64],
    shapes: &[DMat3],
    pairs: &[(u32, u32)],
    warm: &mut [f64],
    survivors: &mut Vec<Survivor>,
) {
    survivors.clear();
    for (k, (&(i, j), warm)) in pairs.iter().zip(warm.iter_mut()).enumerate() {
        let (iu, ju) = (i as usize, j as usize);
        let (d, shift) = geom.min_image(pos[iu] - pos[ju]);
        let dist2 = d.length_squared();
        let bound = reach[iu] + reach[ju];
        if dist2 >= bound * bound {
            *warm = f64::NAN;
            continue;
        }
        let (ai, aj) = (&shapes[iu], &shapes[ju]);
        // Test 2 without dividing: |d| >= h_i + h_j with h = sqrt(d.B^-1.d) / |d|.
        let support = quadratic_form(ai, d).sqrt() + quadratic_form(aj, d).sqrt();
        if dist2 >= support {
            *warm = f64::NAN;
            continue;
        }
        survivors.push(Survivor {
            slot: k as u32,
            d,
            shift,
        });
    }
}

/// The kernel on the survivors, four at a time with AVX and two otherwise (the last one
/// repeated to fill the lanes), in pair order; a lane the packed kernel declines is solved by
/// the scalar kernel, which gives the same bits where both apply, so the contacts do not
/// depend on the width. Writes each survivor's `lambda*` to `warm` and appends its contact.
///
/// # Safety
/// Every index of `pairs` is below `below` ([`indices_below`] of the list, or more).
unsafe fn solve(
    pairs: &[(u32, u32)],
    below: usize,
    survivors: &[Survivor],
    shapes: &[DMat3],
    starts: &[f64],
    warm: &mut [f64],
    out: &mut ContactList<Space3>,
) {
    if survivors.is_empty() {
        return;
    }
    // What the lanes read unchecked: the shapes of the particles the pairs name.
    assert!(below <= shapes.len());
    #[cfg(target_arch = "x86_64")]
    if crate::lanes::avx() {
        // SAFETY: the CPU runs AVX; the indices are checked above.
        return unsafe { solve_avx(pairs, survivors, shapes, starts, warm, out) };
    }
    // SAFETY: as above.
    unsafe { solve_at::<F2>(pairs, survivors, shapes, starts, warm, out) }
}

/// [`solve_at`] on four lanes, compiled for AVX (so that its intrinsics inline).
///
/// # Safety
/// The CPU runs AVX, and the promise of [`solve_at`] holds.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn solve_avx(
    pairs: &[(u32, u32)],
    survivors: &[Survivor],
    shapes: &[DMat3],
    starts: &[f64],
    warm: &mut [f64],
    out: &mut ContactList<Space3>,
) {
    unsafe { solve_at::<F4>(pairs, survivors, shapes, starts, warm, out) }
}

/// [`solve`] on lanes `L` (`survivors` not empty).
///
/// # Safety
/// Every index of `pairs` is below the length of `shapes`.
#[inline(always)]
unsafe fn solve_at<L: Lanes>(
    pairs: &[(u32, u32)],
    survivors: &[Survivor],
    shapes: &[DMat3],
    starts: &[f64],
    warm: &mut [f64],
    out: &mut ContactList<Space3>,
) {
    let n = survivors.len();
    // A slot for every survivor: each lane's contact is written to the next free one and
    // kept only if the pair overlaps (no branch on the outcome).
    let slots = out.slots(n);
    let mut kept = 0;
    let shape = |k: u32| unsafe { &*shapes.as_ptr().add(k as usize) };
    for at in (0..n).step_by(L::N) {
        let s: [Survivor; 4] = std::array::from_fn(|l| survivors[(at + l).min(n - 1)]);
        let ij = s.map(|s| pairs[s.slot as usize]);
        // SAFETY: the caller's promise.
        let a = ij.map(|(i, _)| shape(i));
        let c = ij.map(|(_, j)| shape(j));
        let start = s.map(|s| starts[s.slot as usize]);
        // Relative to the center of i, so the contact point is the moment arm directly.
        let r = s.map(|s| -s.d);
        let lanes = perram_wertheim_lanes::<L>(&a, &r, &c, &start);
        for l in 0..L::N.min(n - at) {
            let (Survivor { slot, d, shift }, (i, j)) = (s[l], ij[l]);
            let pw = lanes[l]
                .unwrap_or_else(|| perram_wertheim_from(DVec3::ZERO, *a[l], -d, *c[l], start[l]));
            warm[slot as usize] = pw.lambda;
            // SAFETY: `kept <= at + l < n`, the count of slots.
            *unsafe { slots.get_unchecked_mut(kept) } = Contact {
                i,
                j,
                xi: pw.delta,
                grad: pw.grad_i,
                normal: pw.normal,
                arm_i: pw.point,
                arm_j: pw.point + d,
                shift,
                aux: pw.lambda,
                force: DVec3::ZERO,
            };
            // Kept unless `delta >= 1` (a NaN is kept, as before).
            // Written as the negated test on purpose: it is one comparison and a carry (the
            // spelled-out `delta < 1 || delta.is_nan()` cost 14 instructions per
            // particle-step more, measured).
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            let overlaps = !(pw.delta >= 1.0);
            kept += overlaps as usize;
        }
    }
    out.commit(kept);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bodies::{Bodies, Kinematics};
    use crate::components::Species;
    use crate::shapes::Shape;
    use crate::sim_box::{Deformation, SimBox};
    use glam::DQuat;

    fn two(ri: DVec3, qi: DQuat, rj: DVec3, qj: DQuat, alpha: f64) -> Vec<Contact<Space3>> {
        let shape = Ellipsoid::from_alpha(1.0, alpha);
        let bodies = Bodies::<Space3> {
            kin: Kinematics {
                pos: vec![ri, rj],
                orient: vec![qi, qj],
                vel: vec![DVec3::ZERO; 2],
                omega: vec![DVec3::ZERO; 2],
            },
            species: vec![Species::Small; 2],
            reach: vec![shape.reach(); 2],
            measure: vec![shape.measure(); 2],
            spines: Vec::new(),
        };
        let geom = SimBox::<Space3> {
            sides: DVec3::splat(10.0),
            deformation: Deformation::Still,
        }
        .geometry(0.0);
        let mut np = PerramWertheim {
            semi_axes: vec![shape.semi_axes; 2],
            ..Default::default()
        };
        let cfg = Configuration {
            kin: &bodies.kin,
            bodies: &bodies,
            geometry: &geom,
        };
        let mut out = ContactList::new();
        np.contacts(&cfg, &[(0, 1)], &mut out).unwrap();
        out.as_slice().to_vec()
    }

    /// The rejection tests on lanes, at every width this CPU runs, keep exactly the pairs
    /// the scalar loop keeps, with the same separations and shifts to the bit, and forget the
    /// same warm starts: random pairs in a sheared box (many across its boundaries), at
    /// distances around both bounds, and a NaN position (which passes both tests).
    #[test]
    fn rejection_lanes_are_the_scalar_tests() {
        let mut u = crate::particle_lanes::tests::uniform(0xabcd);
        let n = 40;
        let geom = SimBox::<Space3> {
            sides: DVec3::new(4.0, 4.5, 5.0),
            deformation: Deformation::SimpleShear { strain_rate: 1e-3 },
        }
        .geometry(0.31);
        let mut pos: Vec<DVec3> = (0..n)
            .map(|_| DVec3::new(u() * 4.0, u() * 4.5, u() * 5.0) - DVec3::new(2.0, 2.25, 2.5))
            .collect();
        pos[7].y = f64::NAN;
        let alpha = 0.5;
        let shapes: Vec<DMat3> = (0..n)
            .map(|k| {
                let q = DQuat::from_xyzw(u() - 0.5, u() - 0.5, u() - 0.5, u() - 0.5).normalize();
                let e = Ellipsoid::from_alpha([1.0, 1.4][k % 2], alpha);
                inverse_shape_matrix(q, e.semi_axes)
            })
            .collect();
        let reach: Vec<f64> = (0..n)
            .map(|k| Ellipsoid::from_alpha([1.0, 1.4][k % 2], alpha).reach())
            .collect();
        let mut all = Vec::new();
        for i in 0..n as u32 {
            for j in i + 1..n as u32 {
                all.push((i, j));
            }
        }
        for count in (1..10).chain([all.len()]) {
            let pairs = &all[..count];
            let mut want_warm = vec![0.5; count];
            let mut want = Vec::new();
            reject_scalar(
                &geom,
                &pos,
                &reach,
                &shapes,
                pairs,
                &mut want_warm,
                &mut want,
            );
            let mut widths = vec![false];
            if cfg!(target_arch = "x86_64") && std::is_x86_feature_detected!("avx") {
                widths.push(true);
            }
            for dispatched in widths {
                let mut warm = vec![0.5; count];
                let mut got = Vec::new();
                let below = indices_below(pairs);
                // SAFETY: `below` is that of `pairs`, within the arrays (`reject` checks).
                if dispatched {
                    unsafe {
                        reject(
                            &geom, &pos, &reach, &shapes, pairs, below, &mut warm, &mut got,
                        )
                    };
                } else {
                    got.clear();
                    unsafe {
                        reject_at::<F2>(&geom, &pos, &reach, &shapes, pairs, &mut warm, &mut got)
                    };
                }
                let key = |s: &Survivor| {
                    // Every NaN alike: which NaN an operation returns is not specified.
                    let b = |v: DVec3| {
                        v.to_array()
                            .map(|x| if x.is_nan() { 1 } else { x.to_bits() })
                    };
                    (s.slot, b(s.d), b(s.shift))
                };
                assert_eq!(got.len(), want.len(), "{count}");
                for (g, w) in got.iter().zip(&want) {
                    assert_eq!(key(g), key(w), "{count}");
                }
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&warm), bits(&want_warm), "{count}");
            }
            if count == all.len() {
                // Both tests reject some pairs and keep some, across the boundaries too.
                assert!(
                    want.len() > 20 && want.len() < count / 4,
                    "{} of {count}",
                    want.len()
                );
                assert!(want.iter().any(|s| s.shift.y != 0.0));
                assert!(want.iter().any(|s| s.d.x.is_nan()));
            }
        }
    }

    #[test]
    fn spheres_have_delta_of_the_center_distance() {
        let c = two(
            DVec3::new(0.1, 0.2, 0.3),
            DQuat::IDENTITY,
            DVec3::new(0.1, 0.2, 0.3) + DVec3::new(0.6, -0.5, 0.2),
            DQuat::from_rotation_y(0.7),
            0.0,
        );
        assert_eq!(c.len(), 1);
        let r = DVec3::new(0.6, -0.5, 0.2).length();
        assert!((c[0].xi - r).abs() < 1e-14);
        assert!((c[0].normal + DVec3::new(0.6, -0.5, 0.2) / r).length() < 1e-14);
        // Contact point midway for equal spheres; arms from each center.
        assert!((c[0].arm_i - DVec3::new(0.3, -0.25, 0.1)).length() < 1e-14);
        assert!((c[0].arm_j + DVec3::new(0.3, -0.25, 0.1)).length() < 1e-14);
    }

    #[test]
    fn warm_starts_give_the_cold_result() {
        use crate::narrowphase::ellipsoid::perram_wertheim;
        // A small deterministic generator: the check needs variety, not statistics.
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut unif = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..2000 {
            let mut quat = || {
                DQuat::from_xyzw(unif() - 0.5, unif() - 0.5, unif() - 0.5, unif() - 0.5).normalize()
            };
            let (qi, qj) = (quat(), quat());
            let bi = Ellipsoid::from_alpha(1.0, 0.7).semi_axes;
            let bj = Ellipsoid::from_alpha(1.4, 0.7).semi_axes;
            let (ai, aj) = (inverse_shape_matrix(qi, bi), inverse_shape_matrix(qj, bj));
            let r = DVec3::new(unif() - 0.5, unif() - 0.5, unif() - 0.5) * 2.5;
            let cold = perram_wertheim(DVec3::ZERO, ai, r, aj);
            for start in [
                cold.lambda,
                cold.lambda + 1e-6,
                cold.lambda - 3e-3,
                0.02,
                0.98,
                0.0,
                1.0,
                f64::NAN,
            ] {
                let warm = perram_wertheim_from(DVec3::ZERO, ai, r, aj, start);
                assert!((warm.delta - cold.delta).abs() < 1e-13 * cold.delta);
                assert!((warm.lambda - cold.lambda).abs() < 1e-9, "{start}");
                assert!((warm.grad_i - cold.grad_i).length() < 1e-12 * cold.grad_i.length());
                assert!((warm.point - cold.point).length() < 1e-9);
                assert!((warm.normal - cold.normal).length() < 1e-9);
            }
        }
    }

    #[test]
    fn end_to_end_and_side_by_side_ellipsoids() {
        let alpha = 0.2;
        let b = Ellipsoid::from_alpha(1.0, alpha).semi_axes;
        // Parallel along x, end to end at distance 0.9 * 2 a: delta = 0.9.
        let c = two(
            DVec3::ZERO,
            DQuat::IDENTITY,
            DVec3::new(1.8 * b.x, 0.0, 0.0),
            DQuat::IDENTITY,
            alpha,
        );
        assert!((c[0].xi - 0.9).abs() < 1e-12);
        // Side by side along y: delta = |r| / (2 b_y).
        let c = two(
            DVec3::ZERO,
            DQuat::IDENTITY,
            DVec3::new(0.0, 1.9 * b.y, 0.0),
            DQuat::IDENTITY,
            alpha,
        );
        assert!((c[0].xi - 0.95).abs() < 1e-12);
        // Just outside the side-by-side contact: the separating-axis test rejects it.
        let c = two(
            DVec3::ZERO,
            DQuat::IDENTITY,
            DVec3::new(0.0, 2.01 * b.y, 0.0),
            DQuat::IDENTITY,
            alpha,
        );
        assert!(c.is_empty());
    }
}
