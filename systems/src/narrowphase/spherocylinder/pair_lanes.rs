//! [`SpineContacts::pair`] for several pairs at once, on [`Lanes`] (two with SSE2, four with
//! AVX): the same operations in the same order, so each lane holds bitwise what the scalar
//! routine gives for its pair, whatever the width.

use super::{Packed, PairConstants, SpineContacts};
use crate::bodies::Kinematics;
use crate::lanes::{Lanes, LoadLanes};
use crate::narrowphase::spine::PARALLEL_EPS;
use crate::sim_box::{Geometry, ROUNDING_MAGIC};
use crate::space::{Angle2, Space2};
use glam::DVec2;

/// What the lane kernel reads of the particles, taken out of the configuration and the
/// narrowphase once per sweep: held in locals, the arrays' addresses stay put while the
/// sweep writes the sums (read through the configuration, they are read again after every
/// store, which might have changed them as far as the compiler knows).
#[derive(Clone, Copy)]
pub(super) struct Sources<'a> {
    pos: &'a [DVec2],
    orient: &'a [Angle2],
    packed: &'a [Packed],
}

impl<'a> Sources<'a> {
    /// The arrays of configuration `kin` and of narrowphase `sc`.
    #[inline(always)]
    pub fn new(sc: &'a SpineContacts, kin: &'a Kinematics<Space2>) -> Self {
        Sources {
            pos: &kin.pos,
            orient: &kin.orient,
            packed: &sc.packed,
        }
    }
}

/// A batch of pairs as the lane kernel reads it: their indices, and for each lane its two
/// particles as eight times their indices, `8 k` (the byte offset of element `k` of an
/// `f64` array): every array the kernel reads or writes has a stride of 8, 16, 24 or 32
/// bytes, one, two, three or four times that, which x86 addressing takes as it is (scale
/// 1, 2, 4 or 8, or one `lea` for 24), where an index must be shifted for each stride.
/// `SCALED`: the offsets come from the list ([`Candidates::offsets`]), so no shift at all;
/// otherwise they are formed from the indices here.
///
/// [`Candidates::offsets`]: crate::broadphase::Candidates::offsets
#[derive(Clone, Copy)]
pub(super) struct Batch<'a, const SCALED: bool> {
    pub pairs: &'a [(u32, u32)],
    /// `[8 i, 8 j]` of each pair of `pairs` when `SCALED` (empty otherwise).
    pub offsets: &'a [[u32; 2]],
}

impl<const SCALED: bool> Batch<'_, SCALED> {
    /// `8 i` of the pair of lane `l`.
    ///
    /// # Safety
    /// The batch has a pair `l` (and its offsets when `SCALED`).
    #[inline(always)]
    pub unsafe fn first(self, l: usize) -> usize {
        debug_assert!(
            !SCALED || self.offsets[l][0] as usize == 8 * self.pairs[l].0 as usize,
            "offsets that are not the pairs'"
        );
        unsafe {
            if SCALED {
                self.offsets.get_unchecked(l)[0] as usize
            } else {
                8 * self.pairs.get_unchecked(l).0 as usize
            }
        }
    }

    /// `8 j` of the pair of lane `l`.
    ///
    /// # Safety
    /// As [`first`](Self::first).
    #[inline(always)]
    pub unsafe fn second(self, l: usize) -> usize {
        debug_assert!(
            !SCALED || self.offsets[l][1] as usize == 8 * self.pairs[l].1 as usize,
            "offsets that are not the pairs'"
        );
        unsafe {
            if SCALED {
                self.offsets.get_unchecked(l)[1] as usize
            } else {
                8 * self.pairs.get_unchecked(l).1 as usize
            }
        }
    }
}

/// The constants of each pair of a list, as the lane kernel reads them: in blocks of four
/// pairs, each constant of the four side by side (a row), so that the lanes of a batch's
/// pairs are one load per constant at a fixed distance from one pointer (the load folds
/// into the instruction that uses it), where forming them from the two diameters takes a
/// gather of both particles' diameters, a division and five more operations per batch (17
/// of the 124 instructions of four disk pairs). Made with the same operations as
/// [`PairConstants::new`], so the same bits. Spherocylinders' blocks hold the two half
/// lengths too, which saves their gather (and the register of its array). Made again only
/// when the list changes (see [`Candidates::version`]): 32 bytes per pair (48 with the
/// half lengths), read in order.
///
/// [`Candidates::version`]: crate::broadphase::Candidates::version
#[derive(Clone, Debug, Default)]
pub(super) struct PairTable {
    rows: Vec<Row>,
    len: usize,
    /// Whether the blocks hold the half lengths (rows [`WITH_HALVES`] each, [`DISK_ROWS`]
    /// otherwise).
    halves: bool,
}

/// One constant of four pairs, aligned so that its load never straddles two cache lines.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
struct Row([f64; 4]);

/// Rows per block: `inv_dij, dij2, ratio_i, crossing`, then `h_i, h_j` with the half
/// lengths.
const DISK_ROWS: usize = 4;
const WITH_HALVES: usize = 6;

impl PairTable {
    /// No pairs.
    pub fn clear(&mut self) {
        self.rows.clear();
        self.len = 0;
    }

    /// The number of pairs.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Appends the constants of `pairs`, particles of `packed` (indices checked), with their
    /// half lengths if `halves` (a table holds them for all its pairs or for none: an empty
    /// table takes `halves`, others must have it already).
    pub fn extend(&mut self, packed: &[Packed], halves: bool, pairs: &[(u32, u32)]) {
        if self.len == 0 {
            self.halves = halves;
        }
        assert_eq!(
            self.halves, halves,
            "a table holds half lengths for all or none"
        );
        let width = if halves { WITH_HALVES } else { DISK_ROWS };
        for &(i, j) in pairs {
            let (a, b) = (packed[i as usize], packed[j as usize]);
            let c = PairConstants::new(a.diameter, b.diameter);
            let l = self.len % 4;
            if l == 0 {
                self.rows.resize(self.rows.len() + width, Row::default());
            }
            let block = self.rows.len() - width;
            let values = [
                c.inv_dij,
                c.dij2,
                c.ratio_i,
                c.crossing,
                a.half_length,
                b.half_length,
            ];
            for (r, v) in values.into_iter().take(width).enumerate() {
                self.rows[block + r].0[l] = v;
            }
            self.len += 1;
        }
    }

    /// The table as the kernel reads it.
    pub fn view(&self) -> Consts<'_> {
        Consts {
            rows: &self.rows,
            len: self.len,
            halves: self.halves,
        }
    }
}

/// A [`PairTable`] or a part of it from a block on, lent to the kernel.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Consts<'a> {
    rows: &'a [Row],
    len: usize,
    halves: bool,
}

/// A batch's constants, lane `l` for pair `k + l` (see [`Consts::lanes`]); the half lengths
/// are zero unless the table holds them.
pub(super) struct ConstLanes<L> {
    pub inv_dij: L,
    pub dij2: L,
    pub ratio_i: L,
    pub crossing: L,
    pub hi: L,
    pub hj: L,
}

impl<'a> Consts<'a> {
    /// The number of pairs.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the blocks hold the half lengths.
    pub fn halves(&self) -> bool {
        self.halves
    }

    /// Pairs `r`, if `r` starts a block (a multiple of 4) within the table.
    pub fn slice(self, r: std::ops::Range<usize>) -> Option<Self> {
        let width = if self.halves { WITH_HALVES } else { DISK_ROWS };
        (r.start % 4 == 0 && r.start <= r.end && r.end <= self.len).then(|| Consts {
            rows: &self.rows[r.start / 4 * width..],
            len: r.end - r.start,
            halves: self.halves,
        })
    }

    /// The constants of pairs `k..k + L::N`, with the half lengths if `halves` (a constant
    /// where the kernel is compiled, which it always inlines).
    ///
    /// # Safety
    /// The table holds those pairs, and `k` is a multiple of `L::N` (2 or 4), so that they
    /// are in one block; it holds the half lengths if and only if `halves`.
    #[inline(always)]
    pub unsafe fn lanes<L: LoadLanes>(self, k: usize, halves: bool) -> ConstLanes<L> {
        debug_assert!(k + L::N <= self.len && k % L::N == 0 && 4 % L::N == 0);
        debug_assert_eq!(self.halves, halves);
        let width = if halves { WITH_HALVES } else { DISK_ROWS };
        // SAFETY: the caller's promise: constant `c` of pair `k` is `f64` number
        // `4 (width (k / 4) + c) + k % 4` of the rows, and the `L::N` pairs from `k` are in
        // one block.
        unsafe {
            let p = (self.rows.as_ptr() as *const f64).add(4 * width * (k / 4) + k % 4);
            let row = |c: usize| L::load_at(p.add(4 * c));
            ConstLanes {
                inv_dij: row(0),
                dij2: row(1),
                ratio_i: row(2),
                crossing: row(3),
                hi: if halves { row(4) } else { L::zero() },
                hj: if halves { row(5) } else { L::zero() },
            }
        }
    }
}

/// Element `k` of `v`, from `at = 8 k` (see [`Batch`]), as a pointer to its first `f64`.
///
/// # Safety
/// `k` must be an index of `v`, and `T` a whole number of `f64` (its size `8 m`).
#[inline(always)]
pub(super) unsafe fn element<T>(v: *const T, at: usize) -> *const f64 {
    debug_assert_eq!(std::mem::size_of::<T>() % 8, 0);
    // SAFETY: the caller's promise: `at / 8 * size_of::<T>()` is the offset of element `k`.
    unsafe { (v as *const u8).add(at * (std::mem::size_of::<T>() / 8)) as *const f64 }
}

/// The box as the lane kernel reads it, every number spread over the lanes once per sweep.
#[derive(Clone, Copy, Debug)]
pub(super) struct BoxLanes<L> {
    sides_x: L,
    sides_y: L,
    inv_x: L,
    inv_y: L,
    offset: L,
}

impl<L: Lanes> BoxLanes<L> {
    #[inline(always)]
    pub fn new(geom: &Geometry<Space2>) -> Self {
        BoxLanes {
            sides_x: L::splat(geom.sides.x),
            sides_y: L::splat(geom.sides.y),
            inv_x: L::splat(geom.inv_sides.x),
            inv_y: L::splat(geom.inv_sides.y),
            offset: L::splat(geom.le_offset),
        }
    }
}

/// A 2D vector per lane.
#[derive(Clone, Copy, Debug)]
pub(super) struct V2<L> {
    pub x: L,
    pub y: L,
}

impl<L> From<(L, L)> for V2<L> {
    #[inline(always)]
    fn from((x, y): (L, L)) -> Self {
        V2 { x, y }
    }
}

impl<L: Lanes> V2<L> {
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        V2 {
            x: self.x - o.x,
            y: self.y - o.y,
        }
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        V2 {
            x: self.x + o.x,
            y: self.y + o.y,
        }
    }
    #[inline(always)]
    pub fn scale(self, s: L) -> Self {
        V2 {
            x: self.x * s,
            y: self.y * s,
        }
    }
    #[inline(always)]
    fn dot(self, o: Self) -> L {
        (self.x * o.x) + (self.y * o.y)
    }
    /// `self.x * o.y - self.y * o.x`, as glam's `perp_dot`.
    #[inline(always)]
    fn perp_dot(self, o: Self) -> L {
        (self.x * o.y) - (self.y * o.x)
    }
    /// Lane `l` as `(x, y)`.
    #[inline(always)]
    pub fn lane(self, l: usize) -> (f64, f64) {
        (self.x.lane(l), self.y.lane(l))
    }
}

/// A [`PairGeometry`](super::PairGeometry) per lane (masks for the booleans).
#[derive(Clone, Copy, Debug)]
pub(super) struct PairLanes<L> {
    pub touching: L,
    pub crossed: L,
    pub xi: L,
    pub grad: V2<L>,
    pub normal: V2<L>,
    pub arm_i: V2<L>,
    pub arm_j: V2<L>,
    pub shift: V2<L>,
    pub dij: L,
}

/// `x` limited to `[-h, h]`, exactly as the scalar `clamp` of the spine routine: its two
/// compare-and-selects are `maxpd` and `minpd` with the bound first (no branch, no blend).
#[inline(always)]
fn clamp<L: Lanes>(x: L, h: L) -> L {
    h.min((-h).max(x))
}

#[inline(always)]
fn nearest_integer<L: Lanes>(x: L) -> L {
    let magic = L::splat(ROUNDING_MAGIC);
    (x + magic) - magic
}

impl SpineContacts {
    /// The contact geometry of pairs `batch[l]` of the particles `src`, lane `l` for
    /// `l < L::N`; when `TABLE`, the pair constants (and half lengths) are those of pairs
    /// `at..at + L::N` of `consts` (the batch's own: the same bits as formed here from the
    /// particles).
    ///
    /// # Safety
    /// `batch` must hold `L::N` pairs (and their offsets when `SCALED`), every index below
    /// the length of each array of `src`; when `TABLE`, `consts` must hold pairs
    /// `at..at + L::N` (`at` a multiple of `L::N`), with their half lengths unless `DISKS`.
    #[inline(always)]
    pub(super) unsafe fn pair_lanes<
        L: LoadLanes,
        const DISKS: bool,
        const SCALED: bool,
        const TABLE: bool,
    >(
        &self,
        src: Sources<'_>,
        geom: &BoxLanes<L>,
        batch: Batch<'_, SCALED>,
        consts: Consts<'_>,
        at: usize,
    ) -> PairLanes<L> {
        let Sources {
            pos: positions,
            orient,
            packed: particles,
        } = src;
        debug_assert!(batch.pairs.len() == L::N && (!SCALED || batch.offsets.len() == L::N));
        // SAFETY (every closure): the caller's promise. Each points to two numbers side by
        // side (`DVec2` and `Packed` are `repr(C)`, `axis` a `DVec2` within an `Angle2`).
        let i = |l: usize| unsafe { batch.first(l) };
        let j = |l: usize| unsafe { batch.second(l) };
        let pos = |at: usize| unsafe { element(positions.as_ptr(), at) };
        let axis = |at: usize| unsafe {
            element(orient.as_ptr(), at).byte_add(std::mem::offset_of!(Angle2, axis))
        };
        let packed = |at: usize| unsafe { element(particles.as_ptr(), at) };
        let (pos_i, pos_j) = unsafe {
            (
                V2::from(L::load_pairs(|l| pos(i(l)))),
                V2::from(L::load_pairs(|l| pos(j(l)))),
            )
        };
        // Minimum image of the center separation, as `Geometry::min_image`.
        let raw = pos_i.sub(pos_j);
        let ny = nearest_integer(raw.y * geom.inv_y);
        let dy = raw.y - ny * geom.sides_y;
        let x = raw.x - ny * geom.offset;
        let nx = nearest_integer(x * geom.inv_x);
        let d = V2 {
            x: x - nx * geom.sides_x,
            y: dy,
        };
        let shift = d.sub(raw);

        // Diameters and half lengths, and the pair constants as `PairConstants::new` forms
        // them (the same operations, so the same bits as the scalar routine's table), or
        // from the list's table.
        let ((di, hi), (dj, hj)) = unsafe {
            (
                L::load_pairs(|l| packed(i(l))),
                L::load_pairs(|l| packed(j(l))),
            )
        };
        let sum = di + dj;
        // `d_ij` only for an observed pair's contact: unread (and so not formed, nor the
        // diameters gathered for it) otherwise.
        let dij = L::splat(0.5) * sum;
        let (inv_dij, dij2, ratio_i, crossing, hi, hj) = if TABLE {
            // SAFETY: the caller's promise (the table holds the half lengths unless disks).
            let c = unsafe { consts.lanes::<L>(at, !DISKS) };
            (c.inv_dij, c.dij2, c.ratio_i, c.crossing, c.hi, c.hj)
        } else {
            let inv_sum = L::splat(1.0) / sum;
            let dij2 = dij * dij;
            let inv_dij = L::splat(2.0) * inv_sum;
            let ratio_i = di * inv_sum;
            let crossing = L::splat(super::CROSSING) * dij;
            (inv_dij, dij2, ratio_i, crossing, hi, hj)
        };

        let ui = V2::from(unsafe { L::load_pairs(|l| axis(i(l))) });
        let (closest, dist2, si) = if DISKS {
            (d, d.dot(d), L::zero())
        } else {
            let uj = V2::from(unsafe { L::load_pairs(|l| axis(j(l))) });
            closest_points(d, ui, hi, uj, hj)
        };
        let touching = dist2.lt(dij2);
        let r = dist2.sqrt();
        let normal = closest.scale(L::splat(1.0) / r);
        let on_i = if DISKS {
            V2 {
                x: L::zero(),
                y: L::zero(),
            }
        } else {
            ui.scale(si)
        };
        let point = on_i.sub(normal.scale(ratio_i * r));
        PairLanes {
            touching,
            // `r < crossing` implies `dist2 < dij2` (`crossing` is `1e-12 d_ij`), so this
            // is `touching & r.lt(crossing)`, the scalar routine's test, without the `and`.
            crossed: r.lt(crossing),
            xi: r * inv_dij,
            grad: normal.scale(inv_dij),
            normal,
            arm_i: point,
            arm_j: point.add(d),
            shift,
            dij,
        }
    }
}

/// `closest_points(0, ui, hi, -d, uj, hj)` of the spine routine on lanes: the vector between
/// the closest points, its squared length and the position along spine i.
#[inline(always)]
fn closest_points<L: Lanes>(d: V2<L>, ui: V2<L>, hi: L, uj: V2<L>, hj: L) -> (V2<L>, L, L) {
    // `0 - (-d)`, as the scalar routine forms `ci - cj`: `d` itself, but for `-0` made `+0`.
    let r = V2 {
        x: L::zero() + d.x,
        y: L::zero() + d.y,
    };
    let b = ui.dot(uj);
    let e = ui.dot(r);
    let f = uj.dot(r);
    let cross = ui.perp_dot(uj);
    let general = (cross * cross).gt(L::splat(PARALLEL_EPS));
    let neg_hi = -hi;
    let lo = (-e) - hj;
    let up = hj - e;
    let lo = neg_hi.max(lo);
    let up = hi.min(up);
    let s_par = L::splat(0.5) * (lo + up);
    let s_gen = uj.perp_dot(r) / L::select(general, cross, L::splat(1.0));
    let s0 = clamp(L::select(general, s_gen, s_par), hi);
    let t = clamp(b * s0 + f, hj);
    let s = clamp(b * t - e, hi);
    let c = r.add(ui.scale(s)).sub(uj.scale(t));
    (c, c.dot(c), s)
}
