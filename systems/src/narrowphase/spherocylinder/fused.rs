//! The fused pass: spine contacts, harmonic repulsion and the per-particle sums in one sweep.
//!
//! The general pipeline writes a contact for every candidate pair, lets the force law read
//! and update the list, then reads it once more to sum forces per particle. Here each pair is
//! read once: its force, torques, energy and virial are added on the spot, in the same order
//! (pair order) and from the same expressions, so the sums are bitwise those of the general
//! pipeline. Pairs go through the lane version of the pair routine several at a time (one
//! packed square root and division for all of them: four pairs with AVX, two otherwise, see
//! [`SpineContacts::dispatch_with`]), and are summed one after the other. The sweep has no
//! branch on the outcome of a pair: a pair out of contact adds exact zeros, selected rather
//! than branched over (a dense packing makes the contact test a coin flip).

use super::pair_lanes::{element, Batch, BoxLanes, Consts, PairLanes, Sources, V2};
use super::{PairGeometry, SpineContacts};
use crate::broadphase::Candidates;
use crate::contact::{Contact, ContactList};
use crate::error::SimError;
use crate::forces::{Accumulators, Configuration, Outputs};
#[cfg(target_arch = "x86_64")]
use crate::lanes::F4;
use crate::lanes::{AddPairs, Lanes, LoadLanes, F2};
use crate::space::{Space, Space2};
use crate::system::{Deepest, Totals};
use glam::{DMat2, DVec2};

/// `body` for each lane `l` of a width `n` of two or four, written out: every copy sees its
/// lane as a constant, so lanes come straight out of their registers (a loop over the lanes,
/// which the compiler does not unroll when the body is large, takes each one through memory;
/// a closure would not be compiled for AVX).
macro_rules! each_lane {
    ($n:expr, $l:ident, $body:block) => {{
        debug_assert!($n == 2 || $n == 4);
        {
            let $l = 0;
            $body
        }
        {
            let $l = 1;
            $body
        }
        if $n == 4 {
            {
                let $l = 2;
                $body
            }
            {
                let $l = 3;
                $body
            }
        }
    }};
}

/// What one pair adds to the sums.
pub(super) struct Share {
    pub force: DVec2,
    pub torque_i: f64,
    pub energy: f64,
    /// `1 - xi` in contact, minus infinity out of it.
    pub overlap: f64,
    /// `-force` and `-tau_j` (the torque on j): what particle j adds. `a - b` is `a + (-b)` bit for bit
    /// (IEEE subtraction is the addition of the negation), and an addition takes its
    /// operand from memory where a subtraction from memory would need a load first; the
    /// lanes negate four pairs' shares in one instruction.
    pub neg_force: DVec2,
    pub neg_torque_j: f64,
}

impl PairGeometry {
    /// The harmonic law's share of this pair: `k_e (1 - xi) grad xi`, its torques and energy,
    /// exact zeros out of contact. `CENTRAL` (disks): the torques are zero (see
    /// [`Narrowphase::central`](crate::forces::Narrowphase::central)).
    #[inline(always)]
    fn harmonic<const CENTRAL: bool>(&self, stiffness: f64) -> Share {
        let overlap = 1.0 - self.xi;
        // As the general law forms it: added to a zero pair force.
        let force = DVec2::ZERO + self.grad * (stiffness * overlap);
        let energy = 0.5 * stiffness * overlap * overlap;
        let (torque_i, torque_j) = if CENTRAL {
            (0.0, 0.0)
        } else {
            (
                Space2::cross(self.arm_i, force),
                Space2::cross(self.arm_j, force),
            )
        };
        let keep = self.touching;
        let force = if keep { force } else { DVec2::ZERO };
        let torque_j = if keep { torque_j } else { 0.0 };
        Share {
            force,
            torque_i: if keep { torque_i } else { 0.0 },
            energy: if keep { energy } else { 0.0 },
            overlap: if keep { overlap } else { f64::NEG_INFINITY },
            neg_force: -force,
            // Zero rather than minus zero for central forces (the same sums either way).
            neg_torque_j: if CENTRAL { 0.0 } else { -torque_j },
        }
    }
}

/// [`Share`] of a pair per lane.
pub(super) struct Shares<L> {
    pub force: V2<L>,
    pub torque_i: L,
    pub torque_j: L,
    pub energy: L,
    pub overlap: L,
}

impl<L: Lanes> PairLanes<L> {
    /// [`PairGeometry::harmonic`] on lanes. Unless `OBSERVED`, the force is not added to
    /// zero first (which turns a `-0` into `+0`): only the sums read it then, and they are
    /// the same either way (they start at `+0`, and a sum is `-0` only when both terms
    /// are), as are the torques it gives wherever they are not masked to zero.
    /// `CENTRAL` (disks): the torques are zero, and the arms are formed only for an observed
    /// pair's contact.
    #[inline(always)]
    fn harmonic<const OBSERVED: bool, const CENTRAL: bool>(&self, stiffness: f64) -> Shares<L> {
        let k = L::splat(stiffness);
        let overlap = L::splat(1.0) - self.xi;
        let magnitude = k * overlap;
        let force = if OBSERVED {
            let zero = L::zero();
            V2 {
                x: zero + self.grad.x * magnitude,
                y: zero + self.grad.y * magnitude,
            }
        } else {
            self.grad.scale(magnitude)
        };
        let energy = L::splat(0.5 * stiffness) * overlap * overlap;
        let (torque_i, torque_j) = if CENTRAL {
            (L::zero(), L::zero())
        } else {
            (
                (self.arm_i.x * force.y) - (self.arm_i.y * force.x),
                (self.arm_j.x * force.y) - (self.arm_j.y * force.x),
            )
        };
        let keep = self.touching;
        Shares {
            force: V2 {
                x: keep & force.x,
                y: keep & force.y,
            },
            torque_i: keep & torque_i,
            torque_j: keep & torque_j,
            energy: keep & energy,
            overlap: L::select(keep, overlap, L::splat(f64::NEG_INFINITY)),
        }
    }

    /// Lane `l` as a [`PairGeometry`].
    #[inline(always)]
    fn lane(&self, l: usize) -> PairGeometry {
        let v = |v: V2<L>| {
            let (x, y) = v.lane(l);
            DVec2::new(x, y)
        };
        PairGeometry {
            touching: self.touching.is_set(l),
            crossed: self.crossed.is_set(l),
            xi: self.xi.lane(l),
            grad: v(self.grad),
            normal: v(self.normal),
            arm_i: v(self.arm_i),
            arm_j: v(self.arm_j),
            shift: v(self.shift),
            dij: self.dij.lane(l),
        }
    }
}

/// Sums of one sweep beside the per-particle ones.
pub(super) struct Swept {
    pub found: usize,
    pub crossed: Option<(usize, usize)>,
    pub energy: f64,
    pub virial: DMat2,
    /// The deepest overlap and the index of its pair (minus infinity: no contact).
    pub deepest: (f64, usize),
}

impl Swept {
    pub fn new(virial: DMat2) -> Self {
        Swept {
            found: 0,
            crossed: None,
            energy: 0.0,
            virial,
            deepest: (f64::NEG_INFINITY, 0),
        }
    }
}

/// Where a sweep puts each pair's share, one pair after the other in pair order.
pub(super) trait Accumulate {
    /// Takes the share `s` of pair `(i, j)`, of geometry `p` (read only when `OBSERVED`).
    ///
    /// # Safety
    /// `i` and `j` must be particles of the sums, and when `OBSERVED` there must be a slot
    /// for one more contact.
    unsafe fn add<const OBSERVED: bool>(&mut self, i: u32, j: u32, p: &PairGeometry, s: &Share);
    /// Takes the shares `s` of the pairs of `batch`, lane `l` for pair `batch[l]` (of
    /// geometry `p`, read only when `OBSERVED`), one pair after the other in pair order;
    /// `CENTRAL`: their torques are zero (and need not be added).
    ///
    /// # Safety
    /// As [`add`](Self::add) for every pair of `batch`, which holds `L::N` pairs.
    #[inline(always)]
    unsafe fn add_batch<
        L: AddPairs,
        const SCALED: bool,
        const OBSERVED: bool,
        const CENTRAL: bool,
    >(
        &mut self,
        batch: Batch<'_, SCALED>,
        p: &PairLanes<L>,
        s: &Shares<L>,
    ) where
        Self: Sized,
    {
        // SAFETY: the caller's promise.
        unsafe { add_each::<_, L, OBSERVED>(self, batch.pairs, p, s) }
    }
    /// The sums beside the per-particle ones.
    fn swept(&mut self) -> &mut Swept;
}

/// [`Accumulate::add_batch`] one lane after the other through [`Accumulate::add`].
///
/// # Safety
/// As [`Accumulate::add_batch`].
#[inline(always)]
unsafe fn add_each<A: Accumulate, L: Lanes, const OBSERVED: bool>(
    sink: &mut A,
    batch: &[(u32, u32)],
    p: &PairLanes<L>,
    s: &Shares<L>,
) {
    // (For central forces `torque_j` is zero and `-0` is added: the same sums as `+0`.)
    let (neg_fx, neg_fy, neg_tj) = (-s.force.x, -s.force.y, -s.torque_j);
    each_lane!(L::N, l, {
        // SAFETY: a batch holds `L::N` pairs.
        let (i, j) = unsafe { *batch.get_unchecked(l) };
        let share = Share {
            force: DVec2::new(s.force.x.lane(l), s.force.y.lane(l)),
            torque_i: s.torque_i.lane(l),
            energy: s.energy.lane(l),
            overlap: s.overlap.lane(l),
            neg_force: DVec2::new(neg_fx.lane(l), neg_fy.lane(l)),
            neg_torque_j: neg_tj.lane(l),
        };
        // Only what the sums read is taken out of the lanes unless observed.
        let geometry = if OBSERVED {
            p.lane(l)
        } else {
            PairGeometry::UNUSED
        };
        unsafe { sink.add::<OBSERVED>(i, j, &geometry, &share) };
    });
}

/// What an observed pair adds beside the per-particle sums: energy, virial and its contact
/// in the next slot (kept if the pair touches).
#[inline(always)]
fn observe(
    swept: &mut Swept,
    slots: &mut [Contact<Space2>],
    i: u32,
    j: u32,
    p: &PairGeometry,
    s: &Share,
) {
    swept.energy += s.energy;
    let separation = if p.touching {
        p.arm_j - p.arm_i
    } else {
        DVec2::ZERO
    };
    swept.virial = Space2::tensor_add(swept.virial, Space2::outer(separation, s.force));
    slots[swept.found] = p.contact(i, j, s.force);
    swept.found += p.touching as usize;
}

/// Adds each share to the per-particle sums at once, kept as separate force and torque
/// arrays: how the pass summed before [`Rows`], the tests' oracle for it.
#[cfg(test)]
struct Sink<'a> {
    force: &'a mut [DVec2],
    torque: &'a mut [f64],
    slots: &'a mut [Contact<Space2>],
    swept: Swept,
}

#[cfg(test)]
impl Accumulate for Sink<'_> {
    #[inline(always)]
    unsafe fn add<const OBSERVED: bool>(&mut self, i: u32, j: u32, p: &PairGeometry, s: &Share) {
        let (iu, ju) = (i as usize, j as usize);
        unsafe {
            *self.force.get_unchecked_mut(iu) += s.force;
            *self.force.get_unchecked_mut(ju) += s.neg_force;
            *self.torque.get_unchecked_mut(iu) += s.torque_i;
            *self.torque.get_unchecked_mut(ju) += s.neg_torque_j;
        }
        if OBSERVED {
            observe(&mut self.swept, self.slots, i, j, p, s);
        }
    }

    fn swept(&mut self) -> &mut Swept {
        &mut self.swept
    }
}

/// A particle's force and torque sums side by side, `[f_x, f_y, tau, scratch]`: the one-thread
/// pass adds a pair's share to each of its particles with one packed addition (four lanes'
/// shares come out of the lanes as rows by a transpose, [`AddRows`]), where separate sums
/// take an extract, an addition and a store for each number. Aligned to its size, so a
/// record never straddles two cache lines. The fourth number is scratch (the four-lane
/// sweep adds the other particle's torques there, which saves a shuffle): never read.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
pub(crate) struct SumRecord(pub(crate) [f64; 4]);

/// Adds each share to the per-particle records of the one-thread pass: the same additions
/// in the same order as [`Sink`], so the same sums.
struct Rows<'a> {
    records: &'a mut [SumRecord],
    slots: &'a mut [Contact<Space2>],
    swept: Swept,
}

impl Accumulate for Rows<'_> {
    #[inline(always)]
    unsafe fn add<const OBSERVED: bool>(&mut self, i: u32, j: u32, p: &PairGeometry, s: &Share) {
        // SAFETY: the caller's promise (a record per particle).
        unsafe { add_share(self.records.as_mut_ptr(), i, j, s) };
        if OBSERVED {
            observe(&mut self.swept, self.slots, i, j, p, s);
        }
    }

    #[inline(always)]
    unsafe fn add_batch<
        L: AddPairs,
        const SCALED: bool,
        const OBSERVED: bool,
        const CENTRAL: bool,
    >(
        &mut self,
        batch: Batch<'_, SCALED>,
        p: &PairLanes<L>,
        s: &Shares<L>,
    ) {
        if OBSERVED {
            // SAFETY: the caller's promise.
            return unsafe { add_each::<_, L, OBSERVED>(self, batch.pairs, p, s) };
        }
        // SAFETY: the caller's promise.
        unsafe { add_batch_rows::<L, SCALED, CENTRAL>(self.records.as_mut_ptr(), batch, s) }
    }

    fn swept(&mut self) -> &mut Swept {
        &mut self.swept
    }
}

/// Adds share `s` of pair `(i, j)` to the records at `r`: `[f_x, f_y, tau_i]` to particle
/// i's, then `[-f_x, -f_y, -tau_j]` to particle j's (what [`Rows`] and the parallel pass's
/// members add for a pair, one at a time).
///
/// # Safety
/// `r` points to records for particles `i` and `j` (`i != j` is not needed, the two records
/// are taken one after the other) that nothing else reads or writes meanwhile.
#[inline(always)]
pub(super) unsafe fn add_share(r: *mut SumRecord, i: u32, j: u32, s: &Share) {
    // SAFETY: the caller's promise.
    unsafe {
        (*r.add(i as usize)).add_first(s);
        (*r.add(j as usize)).add_second(s);
    }
}

/// [`add_share`] for the pairs of `batch`, lane `l` for pair `batch[l]`, one pair after the
/// other: a transpose of the four shares into rows and one packed addition per particle
/// (`CENTRAL`: zero torques, so only the forces, two numbers per particle).
///
/// # Safety
/// As [`add_share`] for every pair of `batch`, which holds `L::N` pairs (and their offsets
/// when `SCALED`).
#[inline(always)]
pub(super) unsafe fn add_batch_rows<L: AddPairs, const SCALED: bool, const CENTRAL: bool>(
    r: *mut SumRecord,
    batch: Batch<'_, SCALED>,
    s: &Shares<L>,
) {
    // SAFETY: the caller's promise; records are 32-byte aligned, four `f64` each.
    unsafe {
        let at = |k: usize| element(r, k) as *mut f64;
        if CENTRAL {
            // The torques stay as they are: zero.
            return L::add_pairs(
                |l| at(batch.first(l)),
                [s.force.x, s.force.y],
                |l| at(batch.second(l)),
            );
        }
        // Particle i adds `[f_x, f_y, tau_i]` (and `tau_j` in the fourth number, which
        // nobody reads), particle j `[-f_x, -f_y, -tau_j]` (and `-tau_i`).
        L::add_rows(
            |l| at(batch.first(l)),
            [s.force.x, s.force.y, s.torque_i, s.torque_j],
            |l| at(batch.second(l)),
        );
    }
}

impl SumRecord {
    /// Adds what share `s` gives the pair's first particle, `[f_x, f_y, tau_i]`.
    #[inline(always)]
    pub(super) fn add_first(&mut self, s: &Share) {
        let a = &mut self.0;
        a[0] += s.force.x;
        a[1] += s.force.y;
        a[2] += s.torque_i;
    }

    /// Adds what share `s` gives the pair's second particle, `[-f_x, -f_y, -tau_j]`.
    #[inline(always)]
    pub(super) fn add_second(&mut self, s: &Share) {
        let b = &mut self.0;
        b[0] += s.neg_force.x;
        b[1] += s.neg_force.y;
        b[2] += s.neg_torque_j;
    }

    /// Adds `other`'s sums to this record's (as [`add_first`](Self::add_first) adds a
    /// share) and leaves `other` zero.
    #[inline(always)]
    pub(super) fn take_from(&mut self, other: &mut SumRecord) {
        for (a, b) in self.0.iter_mut().zip(other.0) {
            *a += b;
        }
        // Zero as a value the compiler cannot see, so that no store becomes a `memset`.
        *other = SumRecord([std::hint::black_box(0.0); 4]);
    }
}

/// Moves the records' sums into `force` and `torque` and leaves every record zero, ready
/// for the next sweep (so they need no zeroing pass of their own).
pub(super) fn take_sums(records: &mut [SumRecord], force: &mut [DVec2], torque: &mut [f64]) {
    let n = records.len();
    assert!(force.len() == n && torque.len() == n);
    #[cfg(target_arch = "x86_64")]
    let done = if crate::lanes::avx() {
        // SAFETY: the CPU runs AVX; the three have `n` elements.
        unsafe { take_sums_avx(records, force, torque) }
    } else {
        0
    };
    #[cfg(not(target_arch = "x86_64"))]
    let done = 0;
    take_sums_from(done, records, force, torque);
}

/// [`take_sums`] from record `from` on, one at a time.
fn take_sums_from(from: usize, records: &mut [SumRecord], force: &mut [DVec2], torque: &mut [f64]) {
    // Zero as a value the compiler cannot see, so that no store becomes a `memset` (see
    // `pack_zeroing`).
    let zero = SumRecord([std::hint::black_box(0.0); 4]);
    for ((r, f), t) in records[from..]
        .iter_mut()
        .zip(&mut force[from..])
        .zip(&mut torque[from..])
    {
        let [x, y, tau, _] = r.0;
        *f = DVec2::new(x, y);
        *t = tau;
        *r = zero;
    }
}

/// [`take_sums`] four records at a time, as far as they go (returns how far): two forces
/// per 32-byte store and four torques per store, the torques gathered two by two (measured:
/// 5.25 instructions per particle, where one at a time took 7).
///
/// # Safety
/// The CPU runs AVX, and the three slices have the same length.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn take_sums_avx(
    records: &mut [SumRecord],
    force: &mut [DVec2],
    torque: &mut [f64],
) -> usize {
    use std::arch::x86_64::*;
    let n = records.len() / 4 * 4;
    let (r, f, t) = (
        records.as_mut_ptr() as *mut f64,
        force.as_mut_ptr() as *mut f64,
        torque.as_mut_ptr(),
    );
    // SAFETY: records `k..k + 4` are within the three slices (`DVec2` is two `f64`); the
    // records are 32-byte aligned.
    unsafe {
        let zero = _mm256_setzero_pd();
        for k in (0..n).step_by(4) {
            let at = |m: usize| r.add(4 * (k + m));
            for pair in [0, 2] {
                let xy = _mm256_insertf128_pd::<1>(
                    _mm256_castpd128_pd256(_mm_load_pd(at(pair))),
                    _mm_load_pd(at(pair + 1)),
                );
                _mm256_storeu_pd(f.add(2 * (k + pair)), xy);
            }
            let t01 = _mm_unpacklo_pd(_mm_load_pd(at(0).add(2)), _mm_load_pd(at(1).add(2)));
            let t23 = _mm_unpacklo_pd(_mm_load_pd(at(2).add(2)), _mm_load_pd(at(3).add(2)));
            _mm256_storeu_pd(
                t.add(k),
                _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(t01), t23),
            );
            for m in 0..4 {
                _mm256_store_pd(at(m), zero);
            }
        }
    }
    n
}

impl SpineContacts {
    /// The fused pass (see [`Narrowphase::contacts_with_harmonic`]); `cfg` holds this
    /// narrowphase's particles (checked by `pack_zeroing`).
    ///
    /// [`Narrowphase::contacts_with_harmonic`]: crate::forces::Narrowphase::contacts_with_harmonic
    pub(super) fn fused(
        &mut self,
        cfg: &Configuration<Space2>,
        candidates: Candidates<'_>,
        stiffness: f64,
        acc: &mut Accumulators<Space2>,
        out: &mut ContactList<Space2>,
        outputs: Outputs,
    ) -> Result<(), SimError> {
        let pairs = candidates.pairs;
        let n = self.packed.len();
        assert!(acc.force.len() == n && acc.torque.len() == n);
        assert!(cfg.kin.pos.len() == n && cfg.kin.orient.len() == n);
        // A list that vouches for its indices (the neighbor list's near list, built for a
        // known number of particles) is not checked again at every evaluation: that was 25
        // to 31 instructions per particle-step. Any other is checked here: the largest index
        // first, without a branch per pair (a search tests and branches at every pair:
        // measured twice the instructions); the culprit is only looked for when there is one.
        let vouched = candidates.below().is_some_and(|below| below <= n);
        let largest = if vouched {
            0
        } else {
            pairs.iter().fold(0, |m, &(i, j)| m.max(i).max(j))
        };
        if !vouched && !pairs.is_empty() && largest as usize >= n {
            // The sums are left zero, as the general pipeline leaves them on this error.
            acc.force.fill(DVec2::ZERO);
            acc.torque.fill(0.0);
            let &(i, j) = pairs
                .iter()
                .find(|&&(i, j)| i.max(j) as usize >= n)
                .expect("a pair holds the largest index");
            return Err(SimError::Config(format!(
                "candidate pair ({i}, {j}) names a particle beyond the {n} there are"
            )));
        }
        // Observers see contacts, energy and virial together: one flag for both.
        let observed = outputs.contacts || outputs.totals;
        let swept = match candidates.index {
            // Sampled steps are rare: their extra sums stay on one thread.
            Some(index) if !observed && rayon::current_num_threads() > 1 => {
                // The members sum into the records, as one thread does, and copy their own
                // particles' sums out (leaving their records zero).
                self.pack_zeroing(cfg, None);
                // As on one thread: a caller that reads the records lends its own.
                let keep = acc.records.wanted;
                let (mut records, zero) = if keep {
                    let zero = acc.records.zero && !acc.records.held;
                    (std::mem::take(&mut acc.records.rows), zero)
                } else {
                    (std::mem::take(&mut self.records), self.records_zero)
                };
                (acc.records.held, acc.records.zero) = (false, false);
                if records.len() != n || !zero {
                    records.clear();
                    records.resize(n, SumRecord::default());
                }
                if !keep {
                    self.records_zero = false;
                }
                let mut shares = std::mem::take(&mut self.shares);
                let swept = self.fused_in_parallel(
                    cfg,
                    pairs,
                    index,
                    candidates.version.filter(|_| vouched),
                    stiffness,
                    outputs.deepest,
                    acc,
                    &mut records,
                    &mut shares,
                );
                self.shares = shares;
                let done = swept.is_ok();
                if keep {
                    acc.records.rows = records;
                    // The members left the sums in the records for the caller.
                    acc.records.held = done;
                } else {
                    self.records = records;
                    self.records_zero = done;
                }
                match swept {
                    Ok(swept) => swept,
                    Err(e) => {
                        // The sums are left zero, as the general pipeline leaves them.
                        acc.force.fill(DVec2::ZERO);
                        acc.torque.fill(0.0);
                        return Err(e);
                    }
                }
            }
            _ => {
                let slots = if observed {
                    out.slots(pairs.len())
                } else {
                    &mut []
                };
                // The records are zero between sweeps (`take_sums` and the passes that take
                // them leave them so), unless there are none yet for these particles or a
                // sweep was cut short. A caller that reads the sums from the records (see
                // `Records`) lends its own, and gets them back holding the sums.
                let keep = acc.records.wanted;
                let (mut records, zero) = if keep {
                    let zero = acc.records.zero && !acc.records.held;
                    (std::mem::take(&mut acc.records.rows), zero)
                } else {
                    (std::mem::take(&mut self.records), self.records_zero)
                };
                (acc.records.held, acc.records.zero) = (false, false);
                if records.len() != n || !zero {
                    records.clear();
                    records.resize(n, SumRecord::default());
                }
                if !keep {
                    self.records_zero = false;
                }
                let mut sink = Rows {
                    records: &mut records,
                    slots,
                    swept: Swept::new(DMat2::ZERO),
                };
                // The list's offsets of its pairs, if it keeps them (only a list that vouches
                // for its indices does, made with its pairs).
                let offsets = candidates
                    .offsets
                    .filter(|o| vouched && o.len() == pairs.len());
                // The pairs' constants, kept while the list is the same (its version).
                let consts = match (offsets, candidates.version) {
                    (Some(_), Some(version)) => {
                        if self.consts_version != Some(version) || self.consts.len() != pairs.len()
                        {
                            self.consts.clear();
                            self.consts.extend(&self.packed, !self.disks, pairs);
                            self.consts_version = Some(version);
                        }
                        Some(self.consts.view())
                    }
                    _ => None,
                };
                // SAFETY: every index of `pairs` is below `n` (checked above, or vouched for
                // by the list, whose offsets are its pairs'), `cfg` holds `n` particles,
                // there is a record for each, and in observed mode a slot for every pair.
                unsafe {
                    if observed {
                        self.dispatch_with::<_, true, true>(
                            cfg, pairs, offsets, consts, stiffness, &mut sink,
                        )
                    } else if outputs.deepest {
                        self.dispatch_with::<_, false, true>(
                            cfg, pairs, offsets, consts, stiffness, &mut sink,
                        )
                    } else {
                        self.dispatch_with::<_, false, false>(
                            cfg, pairs, offsets, consts, stiffness, &mut sink,
                        )
                    }
                }
                let swept = sink.swept;
                if keep && swept.crossed.is_none() {
                    // The caller takes the sums from the records (and leaves them zero).
                    acc.records.rows = records;
                    acc.records.held = true;
                } else {
                    take_sums(&mut records, &mut acc.force, &mut acc.torque);
                    if keep {
                        acc.records.rows = records;
                        acc.records.zero = true;
                    } else {
                        self.records = records;
                        self.records_zero = true;
                    }
                }
                swept
            }
        };
        if let Some(pair) = swept.crossed {
            return Err(SimError::SpinesCrossed { step: 0, pair });
        }
        out.commit(swept.found);
        // The general pipeline adds the law's energy to a zero total.
        let (overlap, at) = swept.deepest;
        acc.totals = Totals {
            energy: 0.0 + swept.energy,
            virial: swept.virial,
            deepest: (overlap > f64::NEG_INFINITY).then(|| Deepest {
                overlap,
                i: pairs[at].0,
                j: pairs[at].1,
            }),
        };
        Ok(())
    }

    /// The sweep for this narrowphase's shapes, at the widest lanes the CPU
    /// runs: four pairs at a time with AVX, two (SSE2) otherwise. This is the one place the
    /// width is chosen (the one-thread and the parallel pass both come here); both widths
    /// give every pair bitwise the same share and the sink the same shares in the same order,
    /// so the results do not depend on the machine. Finds the deepest overlap if `DEEPEST`
    /// (always when observed; otherwise it is left minus infinity), reads the particles at
    /// `offsets` if given (see [`Batch`]) and, where given with them, the pair constants
    /// from `consts` (a [`PairTable`](super::pair_lanes::PairTable) of `pairs`, one per
    /// pair: checked), which gives the same bits in fewer instructions than forming them.
    ///
    /// # Safety
    /// As [`Accumulate::add`], for every pair; every index below `self.packed.len()`, and
    /// `cfg` holds that many particles; `offsets` holds `[8 i, 8 j]` of each pair `(i, j)`
    /// of `pairs`.
    #[inline(always)]
    pub(super) unsafe fn dispatch_with<A: Accumulate, const OBSERVED: bool, const DEEPEST: bool>(
        &self,
        cfg: &Configuration<Space2>,
        pairs: &[(u32, u32)],
        offsets: Option<&[[u32; 2]]>,
        consts: Option<Consts<'_>>,
        stiffness: f64,
        sink: &mut A,
    ) {
        // The kernel reads the table unchecked: one entry per pair, with the half lengths
        // unless disks.
        assert!(consts.is_none_or(|c| c.len() == pairs.len() && c.halves() != self.disks));
        #[cfg(target_arch = "x86_64")]
        if crate::lanes::avx() {
            // SAFETY: the CPU runs AVX; the rest is the caller's promise.
            return unsafe {
                self.dispatch_avx_table::<A, OBSERVED, DEEPEST>(
                    cfg, pairs, offsets, consts, stiffness, sink,
                )
            };
        }
        // SAFETY: the caller's promise.
        unsafe {
            self.dispatch_at_table::<F2, A, OBSERVED, DEEPEST>(
                cfg, pairs, offsets, consts, stiffness, sink,
            )
        }
    }

    /// [`Self::dispatch_with`] on four lanes, compiled for AVX (so that its intrinsics inline).
    ///
    /// # Safety
    /// The CPU runs AVX, and as [`Accumulate::add`] for every pair.
    // The one-thread and the parallel pass go through `dispatch_with`; the tests pick a
    // width here.
    #[cfg(test)]
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    pub(super) unsafe fn dispatch_avx<A: Accumulate, const OBSERVED: bool>(
        &self,
        cfg: &Configuration<Space2>,
        pairs: &[(u32, u32)],
        stiffness: f64,
        sink: &mut A,
    ) {
        // SAFETY: the caller's promise.
        unsafe { self.dispatch_at::<F4, A, OBSERVED>(cfg, pairs, stiffness, sink) }
    }

    /// [`Self::dispatch_avx`], finding the deepest overlap if `DEEPEST`.
    ///
    /// # Safety
    /// As [`Self::dispatch_avx`].
    #[cfg(test)]
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn dispatch_avx_with<A: Accumulate, const OBSERVED: bool, const DEEPEST: bool>(
        &self,
        cfg: &Configuration<Space2>,
        pairs: &[(u32, u32)],
        offsets: Option<&[[u32; 2]]>,
        stiffness: f64,
        sink: &mut A,
    ) {
        // SAFETY: the caller's promise.
        unsafe {
            self.dispatch_avx_table::<A, OBSERVED, DEEPEST>(
                cfg, pairs, offsets, None, stiffness, sink,
            )
        }
    }

    /// [`Self::dispatch_with`] on four lanes, compiled for AVX (so that its
    /// intrinsics inline): the fused pass's hot loop.
    ///
    /// # Safety
    /// The CPU runs AVX, and as [`Self::dispatch_with`].
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    pub(super) unsafe fn dispatch_avx_table<
        A: Accumulate,
        const OBSERVED: bool,
        const DEEPEST: bool,
    >(
        &self,
        cfg: &Configuration<Space2>,
        pairs: &[(u32, u32)],
        offsets: Option<&[[u32; 2]]>,
        consts: Option<Consts<'_>>,
        stiffness: f64,
        sink: &mut A,
    ) {
        // SAFETY: the caller's promise.
        unsafe {
            self.dispatch_at_table::<F4, A, OBSERVED, DEEPEST>(
                cfg, pairs, offsets, consts, stiffness, sink,
            )
        }
    }

    /// The sweep on lanes `L`, for this narrowphase's shapes.
    ///
    /// # Safety
    /// As [`Self::dispatch_with`] (and `L` must run on this CPU).
    // The one-thread and the parallel pass go through `dispatch_with`; the tests pick a
    // width here.
    #[cfg(test)]
    #[inline(always)]
    pub(super) unsafe fn dispatch_at<L: LoadLanes, A: Accumulate, const OBSERVED: bool>(
        &self,
        cfg: &Configuration<Space2>,
        pairs: &[(u32, u32)],
        stiffness: f64,
        sink: &mut A,
    ) {
        unsafe { self.dispatch_at_with::<L, A, OBSERVED, true>(cfg, pairs, None, stiffness, sink) }
    }

    /// [`Self::dispatch_at`], finding the deepest overlap if `DEEPEST`.
    ///
    /// # Safety
    /// As [`Self::dispatch_at`].
    #[cfg(test)]
    #[inline(always)]
    unsafe fn dispatch_at_with<
        L: LoadLanes,
        A: Accumulate,
        const OBSERVED: bool,
        const DEEPEST: bool,
    >(
        &self,
        cfg: &Configuration<Space2>,
        pairs: &[(u32, u32)],
        offsets: Option<&[[u32; 2]]>,
        stiffness: f64,
        sink: &mut A,
    ) {
        unsafe {
            self.dispatch_at_table::<L, A, OBSERVED, DEEPEST>(
                cfg, pairs, offsets, None, stiffness, sink,
            )
        }
    }

    /// [`Self::dispatch_at_with`], reading the pair constants from `consts` where given
    /// with `offsets`.
    ///
    /// # Safety
    /// As [`Self::dispatch_with`] (and `L` must run on this CPU).
    #[inline(always)]
    unsafe fn dispatch_at_table<
        L: LoadLanes,
        A: Accumulate,
        const OBSERVED: bool,
        const DEEPEST: bool,
    >(
        &self,
        cfg: &Configuration<Space2>,
        pairs: &[(u32, u32)],
        offsets: Option<&[[u32; 2]]>,
        consts: Option<Consts<'_>>,
        stiffness: f64,
        sink: &mut A,
    ) {
        let none = Consts::default();
        unsafe {
            match (self.disks, offsets, consts) {
                (true, Some(o), Some(c)) => self
                    .sweep::<L, A, true, true, true, OBSERVED, DEEPEST>(
                        cfg, pairs, o, c, stiffness, sink,
                    ),
                (false, Some(o), Some(c)) => self
                    .sweep::<L, A, false, true, true, OBSERVED, DEEPEST>(
                        cfg, pairs, o, c, stiffness, sink,
                    ),
                (true, Some(o), None) => self.sweep::<L, A, true, true, false, OBSERVED, DEEPEST>(
                    cfg, pairs, o, none, stiffness, sink,
                ),
                (false, Some(o), None) => self
                    .sweep::<L, A, false, true, false, OBSERVED, DEEPEST>(
                        cfg, pairs, o, none, stiffness, sink,
                    ),
                (true, None, _) => self.sweep::<L, A, true, false, false, OBSERVED, DEEPEST>(
                    cfg,
                    pairs,
                    &[],
                    none,
                    stiffness,
                    sink,
                ),
                (false, None, _) => self.sweep::<L, A, false, false, false, OBSERVED, DEEPEST>(
                    cfg,
                    pairs,
                    &[],
                    none,
                    stiffness,
                    sink,
                ),
            }
        }
    }

    /// # Safety
    /// As [`Self::dispatch_with`]; when `SCALED`, `offsets` are the pairs' offsets; when
    /// `TABLE`, `consts` holds the pairs' constants.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    unsafe fn sweep<
        L: LoadLanes,
        A: Accumulate,
        const DISKS: bool,
        const SCALED: bool,
        const TABLE: bool,
        const OBSERVED: bool,
        const DEEPEST: bool,
    >(
        &self,
        cfg: &Configuration<Space2>,
        pairs: &[(u32, u32)],
        offsets: &[[u32; 2]],
        consts: Consts<'_>,
        stiffness: f64,
        sink: &mut A,
    ) {
        debug_assert!(!SCALED || offsets.len() == pairs.len());
        debug_assert!(!TABLE || consts.len() == pairs.len());
        let lanes = BoxLanes::<L>::new(cfg.geometry);
        let src = Sources::new(self, cfg.kin);
        let whole = pairs.len() / L::N;
        let rest = &pairs[whole * L::N..];
        // Crossings are collected as a mask and located afterwards: they end the run, so the
        // sweep does not pay for finding the first one as it goes. The mask stays in a
        // register (one `or` per batch, where taking its bits out takes one more; the
        // spherocylinder kernel spills it, and still takes fewer instructions this way:
        // measured 268 per particle-step at alpha = 1 with the bits taken, 263 without).
        let mut crossed_lanes = L::zero();
        // The deepest overlap so far and the index of its pair (a later pair wins a tie, as
        // in the general pipeline), taken pair by pair in pair order as the scalar routine
        // does, so the outcome is the same at any width. A batch is looked into only if one
        // of its overlaps is at least the deepest so far, which once a contact is found is
        // rare (a packing has few record overlaps): one comparison per batch and one
        // register, where tracking each lane's deepest pair took four registers, which the
        // kernel spilled (measured: 21 instructions per batch at alpha = 1, now about 4). The
        // test takes the overlaps before the contact mask makes the others minus infinity,
        // and the mask itself (`vtestpd` of the two, 2 instructions fewer than the select
        // and its constant): the same batches are looked into, but for those without a
        // contact while none was found yet, whose pairs would only have replaced the index
        // of a minus infinity that nobody reads.
        let mut best = (f64::NEG_INFINITY, 0usize);
        let mut best_lanes = L::splat(f64::NEG_INFINITY);
        for b in 0..whole {
            let batch = Batch::<SCALED> {
                // SAFETY: batch `b` is within the pairs.
                pairs: unsafe { pairs.get_unchecked(b * L::N..(b + 1) * L::N) },
                // SAFETY: when `SCALED`, there is an offset for every pair.
                offsets: if SCALED {
                    unsafe { offsets.get_unchecked(b * L::N..(b + 1) * L::N) }
                } else {
                    &[]
                },
            };
            // SAFETY: when `TABLE`, there are constants for every pair.
            let p = unsafe {
                self.pair_lanes::<L, DISKS, SCALED, TABLE>(src, &lanes, batch, consts, b * L::N)
            };
            crossed_lanes = crossed_lanes | p.crossed;
            let s = p.harmonic::<OBSERVED, DISKS>(stiffness);
            // `1 - xi` as the law forms it (the same expression, formed once).
            let overlap = L::splat(1.0) - p.xi;
            if (DEEPEST || OBSERVED) && (overlap.ge(best_lanes) & p.touching).bitmask() != 0 {
                for l in 0..L::N {
                    let overlap = s.overlap.lane(l);
                    if overlap >= best.0 {
                        best = (overlap, b * L::N + l);
                    }
                }
                best_lanes = L::splat(best.0);
            }
            // SAFETY: a batch holds `L::N` pairs; the rest is the caller's promise.
            unsafe { sink.add_batch::<L, SCALED, OBSERVED, DISKS>(batch, &p, &s) };
        }
        // The last pairs (fewer than a batch) one at a time: the scalar routine gives bitwise
        // what a lane would.
        let mut any_crossed = crossed_lanes.bitmask() != 0;
        for (k, &(i, j)) in rest.iter().enumerate() {
            let p = self.pair::<DISKS>(cfg, i, j);
            any_crossed |= p.crossed;
            let share = p.harmonic::<DISKS>(stiffness);
            if (DEEPEST || OBSERVED) && share.overlap >= best.0 {
                best = (share.overlap, pairs.len() - rest.len() + k);
            }
            unsafe { sink.add::<OBSERVED>(i, j, &p, &share) };
        }
        sink.swept().deepest = best;
        if any_crossed {
            sink.swept().crossed = pairs
                .iter()
                .find(|&&(i, j)| self.pair::<DISKS>(cfg, i, j).crossed)
                .map(|&(i, j)| (i as usize, j as usize));
        }
    }
}

impl PairGeometry {
    /// A placeholder where no geometry is read.
    const UNUSED: PairGeometry = PairGeometry {
        touching: false,
        crossed: false,
        xi: 0.0,
        grad: DVec2::ZERO,
        normal: DVec2::ZERO,
        arm_i: DVec2::ZERO,
        arm_j: DVec2::ZERO,
        shift: DVec2::ZERO,
        dij: 0.0,
    };
}

#[cfg(test)]
pub(super) mod tests;
