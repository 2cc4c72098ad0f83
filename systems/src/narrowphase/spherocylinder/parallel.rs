//! The fused pass on several threads, bitwise the one-thread pass.
//!
//! One pass adds each pair's share to both particles at once, which threads cannot share
//! as such. The members of the [team](crate::par) own fixed particle ranges
//! ([`crate::par::range`]) and with them the pairs whose first particle is theirs (a
//! contiguous block of the sorted list). Of its block, a member keeps apart the *cross*
//! pairs, whose second particle belongs to a later member, from the *inner* ones, both
//! particles its own (the plan, [`Part`], made again only when the list changes).
//!
//! The one-thread pass adds to particle `k`, in pair order, first the pairs where it comes
//! second, then those where it comes first (sorted pairs with `i < j`), so its sequence of
//! additions is: the cross pairs of earlier members where `k` is second, then its member's
//! inner pairs that name it, in pair order, then its member's cross pairs where it is first.
//! Hence two rounds: the members work out the shares of all cross pairs (in equal shares of
//! them: the last member has no cross pair of its own) into two buffers of sum records, one
//! in the order the first particles' owners read them, one in the order the second
//! particles' owners do; then every member adds to its particles' records the earlier
//! members' cross shares (negated, as particle j takes them), sweeps its inner pairs adding
//! to both particles at once as the one-thread pass does (the same records, the same
//! offsets, the same packed additions), adds its own cross shares and copies its
//! particles' sums out. The same additions in the same order: the same sums, bit for bit,
//! whatever the number of threads. Only the cross pairs go through the buffers (few at
//! N = 16384: their handling costs under 2 instructions per particle-step); every pair is
//! worked out once.

use super::fused::{
    add_batch_rows, add_share, take_sums, Accumulate, Share, Shares, SumRecord, Swept,
};
use super::pair_lanes::{Batch, Consts, PairLanes, PairTable};
use super::{Packed, PairGeometry, SpineContacts};
use crate::broadphase::PairIndex;
use crate::error::SimError;
use crate::forces::{Accumulators, Configuration};
use crate::lanes::AddPairs;
use crate::par::{each, members, range};
use crate::space::Space2;
use glam::DMat2;

/// Pairs the tests' packings hold at least twice over, so that every member of a team of
/// up to three has inner and cross pairs of its own.
#[cfg(test)]
const PAIR_CHUNK: usize = 2048;

/// A member's pairs: the block of the sorted list whose first particle is its own, and that
/// block split into inner and cross pairs (each in pair order, with their places in the list).
#[derive(Clone, Debug, Default)]
pub(super) struct Part {
    /// The block as it was when the split was made (the split holds while it is the same).
    block: Vec<(u32, u32)>,
    /// Where the block starts in the list.
    from: usize,
    /// The particles there were, and the member's own.
    n: usize,
    own: std::ops::Range<usize>,
    /// Both particles the member's own.
    inner: Vec<(u32, u32)>,
    inner_at: Vec<u32>,
    /// `[8 i, 8 j]` of each inner pair (see [`Batch`]), if `8 n` fits a `u32` (empty
    /// otherwise).
    inner_offsets: Vec<[u32; 2]>,
    /// The second particle a later member's.
    cross: Vec<(u32, u32)>,
    cross_at: Vec<u32>,
    /// `[8 i, 8 j]` of each cross pair, as `inner_offsets`.
    cross_offsets: Vec<[u32; 2]>,
    /// The first particle of each cross pair.
    cross_first: Vec<u32>,
    /// The constants of each inner pair, with their offsets (empty without them).
    inner_consts: PairTable,
    /// The version of the list the split was made of ([`Candidates::version`]), if it has
    /// one: while the list's is the same, so are its pairs, and the block need not be
    /// compared.
    ///
    /// [`Candidates::version`]: crate::broadphase::Candidates::version
    version: Option<u64>,
}

/// Scratch of the parallel pass: the plan of each member and the cross pairs' shares.
#[derive(Clone, Debug, Default)]
pub(super) struct Scratch {
    parts: Vec<Part>,
    /// The cross pairs of every part, in pair order, their places in the list and their
    /// offsets (if every part has them).
    cross: Vec<(u32, u32)>,
    cross_at: Vec<u32>,
    cross_offsets: Vec<[u32; 2]>,
    /// The cross pairs' constants (with their offsets, empty without them), made where the
    /// gathered list is.
    cross_consts: PairTable,
    /// Whether `cross` must be gathered again though no part changed (a new team size).
    parts_changed: bool,
    /// Where each particle's cross pairs as second begin in `seconds`, in particle order
    /// (`n + 1` bounds), and where each cross pair's share goes there: the members read
    /// their particles' shares one after the other.
    second_start: Vec<u32>,
    second_slot: Vec<u32>,
    /// The second particle of the pair whose share is at each place of `seconds`: the
    /// members go through their places in order, each share to its particle (a loop over
    /// the shares, where a loop over the particles spent about 30 instructions per
    /// particle-step on particles with none).
    slot_second: Vec<u32>,
    /// What each cross pair adds to its first particle, `[f_x, f_y, tau_i, scratch]`, in the
    /// order of `cross`; zero between passes (the members zero what they read).
    firsts: Vec<SumRecord>,
    /// What each cross pair adds to its second particle, `[-f_x, -f_y, -tau_j, scratch]`,
    /// by second particle then pair order; zero between passes as `firsts`.
    seconds: Vec<SumRecord>,
}

impl Scratch {
    /// Gathers the parts' cross pairs (particles of `packed`, their constants with the half
    /// lengths if `halves`) and places their shares for the second particles.
    fn gather(&mut self, packed: &[Packed], halves: bool) {
        let n = packed.len();
        self.cross.clear();
        self.cross_at.clear();
        self.cross_offsets.clear();
        self.cross_consts.clear();
        for part in &self.parts {
            self.cross.extend_from_slice(&part.cross);
            self.cross_at.extend_from_slice(&part.cross_at);
            self.cross_offsets.extend_from_slice(&part.cross_offsets);
        }
        if self.cross_offsets.len() != self.cross.len() {
            self.cross_offsets.clear();
        } else {
            self.cross_consts.extend(packed, halves, &self.cross);
        }
        self.second_start.clear();
        self.second_start.resize(n + 1, 0);
        for &(_, j) in &self.cross {
            self.second_start[j as usize + 1] += 1;
        }
        for k in 0..n {
            self.second_start[k + 1] += self.second_start[k];
        }
        let mut fill = self.second_start.clone();
        self.second_slot.clear();
        self.second_slot.extend(self.cross.iter().map(|&(_, j)| {
            let slot = fill[j as usize];
            fill[j as usize] += 1;
            slot
        }));
        self.slot_second.clear();
        self.slot_second.resize(self.cross.len(), 0);
        for (&(_, j), &slot) in self.cross.iter().zip(&self.second_slot) {
            self.slot_second[slot as usize] = j;
        }
        // From zero: the shares are added to them (see `Record`).
        for buffer in [&mut self.firsts, &mut self.seconds] {
            buffer.clear();
            buffer.resize(self.cross.len(), SumRecord::default());
        }
    }
}

impl Part {
    /// Makes the split of `block` (pairs `from..` of the list of version `version`) for the
    /// member owning particles `own` of `n` (`packed`; the pairs' constants with the half
    /// lengths if `halves`); every pair must name particles of the sums, its first one the
    /// member's.
    fn split(
        &mut self,
        block: &[(u32, u32)],
        from: usize,
        own: std::ops::Range<usize>,
        packed: &[Packed],
        halves: bool,
        version: Option<u64>,
    ) -> Result<(), SimError> {
        let n = packed.len();
        self.version = None;
        self.inner_consts.clear();
        self.block.clear();
        self.inner.clear();
        self.inner_at.clear();
        self.inner_offsets.clear();
        self.cross.clear();
        self.cross_at.clear();
        self.cross_offsets.clear();
        self.cross_first.clear();
        self.n = n;
        self.own = own.clone();
        self.from = from;
        for (k, &(i, j)) in block.iter().enumerate() {
            if !own.contains(&(i as usize)) || j as usize >= n || j <= i {
                return Err(SimError::Config(format!(
                    "candidate pair ({i}, {j}) names a particle beyond the {n} there are, or is not in order"
                )));
            }
            let at = (from + k) as u32;
            if (j as usize) < own.end {
                self.inner.push((i, j));
                self.inner_at.push(at);
            } else {
                self.cross.push((i, j));
                self.cross_at.push(at);
            }
        }
        // Every index is below `n` (checked above), so `8 k` fits if `8 n` does.
        if n <= (u32::MAX / 8) as usize {
            let offsets = |&(i, j): &(u32, u32)| [8 * i, 8 * j];
            self.inner_offsets.extend(self.inner.iter().map(offsets));
            self.cross_offsets.extend(self.cross.iter().map(offsets));
            self.inner_consts.extend(packed, halves, &self.inner);
        }
        self.cross_first.extend(self.cross.iter().map(|&(i, _)| i));
        self.block.extend_from_slice(block);
        self.version = version;
        Ok(())
    }
}

/// Puts each cross pair's share twice, into buffers that are zero (so that a share is
/// added to zero, which gives it as it is but for `-0` made `+0`, a difference no sum can
/// see: the sums start at `+0` and are `-0` only where both terms are): for its first
/// particle at its place in the cross pairs, for its second one at its slot. Added rather
/// than stored so that four lanes' shares go in as rows ([`AddRows`]), as the one-thread
/// pass adds them.
struct Record {
    firsts: *mut SumRecord,
    seconds: *mut SumRecord,
    slot: *const u32,
    next: usize,
    swept: Swept,
}

impl Accumulate for Record {
    #[inline(always)]
    unsafe fn add<const OBSERVED: bool>(&mut self, _i: u32, _j: u32, _p: &PairGeometry, s: &Share) {
        debug_assert!(!OBSERVED, "observed sums stay on one thread");
        // SAFETY: `firsts` and `slot` have a place for every pair of the sweep, and each
        // slot is a place of `seconds` that no other pair has.
        unsafe {
            let slot = *self.slot.add(self.next) as usize;
            (*self.firsts.add(self.next)).add_first(s);
            (*self.seconds.add(slot)).add_second(s);
        }
        self.next += 1;
    }

    #[inline(always)]
    unsafe fn add_batch<
        L: AddPairs,
        const SCALED: bool,
        const OBSERVED: bool,
        const CENTRAL: bool,
    >(
        &mut self,
        _batch: Batch<'_, SCALED>,
        _p: &PairLanes<L>,
        s: &Shares<L>,
    ) {
        debug_assert!(!OBSERVED, "observed sums stay on one thread");
        // SAFETY: as in `add`, for the batch's `L::N` pairs: lane `l` goes to record
        // `next + l` of `firsts` and to its slot of `seconds`; records are 32-byte aligned,
        // four `f64` each.
        unsafe {
            let (firsts, seconds) = (self.firsts.add(self.next), self.seconds);
            let slot = self.slot.add(self.next);
            if CENTRAL {
                // Zero torques: the buffers' stay zero.
                L::add_pairs(
                    |l| firsts.add(l) as *mut f64,
                    [s.force.x, s.force.y],
                    |l| seconds.add(*slot.add(l) as usize) as *mut f64,
                );
                self.next += L::N;
                return;
            }
            L::add_rows(
                |l| firsts.add(l) as *mut f64,
                [s.force.x, s.force.y, s.torque_i, s.torque_j],
                |l| seconds.add(*slot.add(l) as usize) as *mut f64,
            );
        }
        self.next += L::N;
    }

    fn swept(&mut self) -> &mut Swept {
        &mut self.swept
    }
}

/// Adds each inner pair's share to both particles' records at once, as the one-thread pass
/// does.
struct Direct {
    records: *mut SumRecord,
    swept: Swept,
}

impl Accumulate for Direct {
    #[inline(always)]
    unsafe fn add<const OBSERVED: bool>(&mut self, i: u32, j: u32, _p: &PairGeometry, s: &Share) {
        debug_assert!(!OBSERVED, "observed sums stay on one thread");
        // SAFETY: both particles are the member's own, which no other member touches.
        unsafe { add_share(self.records, i, j, s) }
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
        _p: &PairLanes<L>,
        s: &Shares<L>,
    ) {
        debug_assert!(!OBSERVED, "observed sums stay on one thread");
        // SAFETY: as in `add`, for the batch's pairs.
        unsafe { add_batch_rows::<L, SCALED, CENTRAL>(self.records, batch, s) }
    }

    fn swept(&mut self) -> &mut Swept {
        &mut self.swept
    }
}

/// A pointer that members may share: each writes only what it owns.
#[derive(Clone, Copy)]
struct Shared<T>(*mut T);
// SAFETY: the members write disjoint elements (see each use).
unsafe impl<T> Send for Shared<T> {}
unsafe impl<T> Sync for Shared<T> {}

impl<T> Shared<T> {
    /// The pointer (a method, so that closures capture the whole `Shared`).
    fn get(self) -> *mut T {
        self.0
    }
}

/// Adds each share of `shares` to the record of its particle among `mine` (particles
/// `first..`), `whose`, in order, leaving the shares zero (compiled for AVX where the CPU
/// runs it: one packed addition per share).
fn take_shares(mine: &mut [SumRecord], first: usize, shares: &mut [SumRecord], whose: &[u32]) {
    #[cfg(target_arch = "x86_64")]
    if crate::lanes::avx() {
        // SAFETY: the CPU runs AVX.
        return unsafe { take_shares_avx(mine, first, shares, whose) };
    }
    take_shares_in(mine, first, shares, whose)
}

/// [`take_shares`] compiled for AVX.
///
/// # Safety
/// The CPU runs AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn take_shares_avx(
    mine: &mut [SumRecord],
    first: usize,
    shares: &mut [SumRecord],
    whose: &[u32],
) {
    take_shares_in(mine, first, shares, whose)
}

#[inline(always)]
fn take_shares_in(mine: &mut [SumRecord], first: usize, shares: &mut [SumRecord], whose: &[u32]) {
    assert_eq!(shares.len(), whose.len());
    for (share, &k) in shares.iter_mut().zip(whose) {
        mine[k as usize - first].take_from(share);
    }
}

/// Whether two pair lists are the same, compared as bytes: slices of integers are compared
/// by `memcmp`, many pairs per instruction, where slices of pairs are compared pair by pair
/// (measured: 56 instructions per particle-step at N = 16384, alpha = 1, most of what the
/// parallel pass spent beside the sweeps).
fn same_pairs(a: &[(u32, u32)], b: &[(u32, u32)]) -> bool {
    // A pair of `u32` has no padding: its bytes are its two numbers, so equal bytes are
    // equal pairs (whatever the order of the fields, the same for both).
    const _: () = assert!(std::mem::size_of::<(u32, u32)>() == 8);
    // SAFETY: each slice's memory holds `2 len` initialized `u32` (see above), aligned as
    // the pairs are (to 4 bytes).
    let words = |p: &[(u32, u32)]| unsafe {
        std::slice::from_raw_parts(p.as_ptr() as *const u32, 2 * p.len())
    };
    words(a) == words(b)
}

/// The deepest overlap and crossed pair of a sweep over `at`'s pairs, as places in the list.
fn in_list(swept: Swept, at: &[u32]) -> Swept {
    let (overlap, k) = swept.deepest;
    Swept {
        deepest: (overlap, at.get(k).map_or(0, |&a| a as usize)),
        ..swept
    }
}

/// Merges the sweeps of parts of the list as one sweep over it would have found them: the
/// first crossed pair in pair order (the smallest, pairs being sorted) and the deepest
/// overlap, of equals the latest pair.
fn merge(sweeps: impl IntoIterator<Item = Swept>) -> Swept {
    let mut all = Swept::new(DMat2::ZERO);
    for s in sweeps {
        all.crossed = match (all.crossed, s.crossed) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        let (overlap, at) = s.deepest;
        let best = all.deepest;
        if overlap > best.0 || (overlap == best.0 && at > best.1) {
            all.deepest = (overlap, at);
        }
    }
    all
}

impl SpineContacts {
    /// The unobserved fused pass over `pairs` on the current team, finding the deepest
    /// overlap if `deepest`; `index` is theirs, and every pair names particles of
    /// `self.packed`. The members sum into `records` (one per particle, all zero) and copy
    /// their particles' sums into `acc`, leaving the records zero.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn fused_in_parallel(
        &self,
        cfg: &Configuration<Space2>,
        pairs: &[(u32, u32)],
        index: &PairIndex,
        version: Option<u64>,
        stiffness: f64,
        deepest: bool,
        acc: &mut Accumulators<Space2>,
        records: &mut [SumRecord],
        scratch: &mut Scratch,
    ) -> Result<Swept, SimError> {
        let n = self.packed.len();
        let consistent = index.first.len() == n + 1
            && records.len() == n
            && index.second_start.len() == n + 1
            && index.second.len() == pairs.len()
            && index.first[n] as usize == pairs.len()
            && acc.force.len() == n
            && acc.torque.len() == n;
        if !consistent {
            return Err(SimError::Config(
                "the pair index does not belong to the candidate pairs".into(),
            ));
        }
        let m = members();
        if scratch.parts.len() != m {
            scratch.parts.resize_with(m, Part::default);
            scratch.parts_changed = true;
        }
        let block = |t: usize| {
            let own = range(n, t, m);
            let (from, to) = (
                index.first[own.start] as usize,
                index.first[own.end] as usize,
            );
            (own, from..to)
        };
        // The plan, made again where the list changed.
        let changed = each(scratch.parts.iter_mut().collect(), |t, part: &mut Part| {
            let (own, at) = block(t);
            let current = &pairs[at.clone()];
            // A list of the same version holds the same pairs: its block need not be
            // compared (6 instructions per particle-step at N = 16384, alpha = 1).
            let same = part.n == n
                && part.own == own
                && part.from == at.start
                && part.block.len() == current.len()
                && match (version, part.version) {
                    (Some(v), Some(w)) => v == w,
                    _ => same_pairs(&part.block, current),
                };
            if !same {
                part.split(current, at.start, own, &self.packed, !self.disks, version)?;
            }
            Ok(!same)
        });
        // A part made again (even if another failed) must reach the gathered list.
        scratch.parts_changed |= changed.iter().any(|c| matches!(c, Ok(true) | Err(_)));
        changed.into_iter().collect::<Result<Vec<_>, SimError>>()?;
        if scratch.parts_changed {
            scratch.gather(&self.packed, !self.disks);
            scratch.parts_changed = false;
        }
        // Round one: the cross pairs' shares, all members taking equal shares of them (the
        // last member has none of its own: by owners this round would be unbalanced).
        let (firsts, seconds) = (
            Shared(scratch.firsts.as_mut_ptr()),
            Shared(scratch.seconds.as_mut_ptr()),
        );
        let (cross, cross_at, slots) = (
            &scratch.cross[..],
            &scratch.cross_at[..],
            &scratch.second_slot[..],
        );
        let cross_offsets =
            (scratch.cross_offsets.len() == cross.len()).then_some(&scratch.cross_offsets[..]);
        let cross_consts = (scratch.cross_consts.len() == cross.len())
            .then(|| scratch.cross_consts.view())
            .filter(|_| cross_offsets.is_some());
        let crossing = each(vec![(); m], |t, ()| {
            let r = range(cross.len(), t, m);
            let mut record = Record {
                // SAFETY: `firsts` has a place for every cross pair.
                firsts: unsafe { firsts.get().add(r.start) },
                seconds: seconds.get(),
                slot: slots[r.clone()].as_ptr(),
                next: 0,
                swept: Swept::new(DMat2::ZERO),
            };
            let offsets = cross_offsets.map(|o| &o[r.clone()]);
            // Every member's share starts a block (`range` gives multiples of 8).
            let consts = cross_consts.and_then(|c| c.slice(r.clone()));
            // SAFETY: the split checked every pair's particles (and made their offsets);
            // unobserved, no slots; the members write disjoint places of both buffers.
            unsafe {
                self.sweep_into(
                    cfg,
                    &cross[r.clone()],
                    offsets,
                    consts,
                    stiffness,
                    deepest,
                    &mut record,
                )
            };
            in_list(record.swept, &cross_at[r])
        });
        // Round two: every member's own sums, in the one-thread order.
        let sums = Shared(records.as_mut_ptr());
        let (force, torque) = (
            Shared(acc.force.as_mut_ptr()),
            Shared(acc.torque.as_mut_ptr()),
        );
        let keep = acc.records.wanted;
        let second_start = &scratch.second_start[..];
        let scratch_slot_second = &scratch.slot_second[..];
        // Where each member's cross pairs begin among all of them.
        let mut cross_from = Vec::with_capacity(m);
        let mut total = 0;
        for part in &scratch.parts {
            cross_from.push(total);
            total += part.cross.len();
        }
        let inner = each(scratch.parts.iter().collect(), |t, part: &Part| {
            let own = range(n, t, m);
            let (firsts, seconds) = (firsts.get(), seconds.get());
            // SAFETY: particles `own` are this member's alone in this round, and so are the
            // places of the buffers it reads: its particles' slots of `seconds` and its own
            // cross pairs' places of `firsts` (round one is over).
            let mine =
                unsafe { std::slice::from_raw_parts_mut(sums.get().add(own.start), own.len()) };
            // The earlier members' cross pairs where the particle comes second, first.
            let start = &second_start[own.start..=own.end];
            // SAFETY: slots `start[0]..start[own.len()]` are this member's particles'.
            let theirs = unsafe {
                std::slice::from_raw_parts_mut(
                    seconds.add(start[0] as usize),
                    (start[own.len()] - start[0]) as usize,
                )
            };
            let whose = &scratch_slot_second[start[0] as usize..start[own.len()] as usize];
            take_shares(mine, own.start, theirs, whose);
            let mut direct = Direct {
                records: sums.get(),
                swept: Swept::new(DMat2::ZERO),
            };
            let offsets =
                (part.inner_offsets.len() == part.inner.len()).then_some(&part.inner_offsets[..]);
            let consts = offsets.map(|_| part.inner_consts.view());
            // SAFETY: the split checked every pair's particles, both this member's own (and
            // made their offsets and constants).
            unsafe {
                self.sweep_into(
                    cfg,
                    &part.inner,
                    offsets,
                    consts,
                    stiffness,
                    deepest,
                    &mut direct,
                )
            };
            // Its own cross pairs, where the particle comes first, last (in pair order).
            let mine =
                unsafe { std::slice::from_raw_parts_mut(sums.get().add(own.start), own.len()) };
            // SAFETY: places `cross_from[t]..` of `firsts` are this member's cross pairs'.
            let shares = unsafe {
                std::slice::from_raw_parts_mut(firsts.add(cross_from[t]), part.cross.len())
            };
            take_shares(mine, own.start, shares, &part.cross_first);
            // The sums out, the records left zero.
            // SAFETY: as `mine`, for the member's particles' sums.
            let (f, q) = unsafe {
                (
                    std::slice::from_raw_parts_mut(force.get().add(own.start), own.len()),
                    std::slice::from_raw_parts_mut(torque.get().add(own.start), own.len()),
                )
            };
            // Unless the caller reads the sums from the records (`Records::wanted`).
            if !keep {
                take_sums(mine, f, q);
            }
            in_list(direct.swept, &part.inner_at)
        });
        Ok(merge(crossing.into_iter().chain(inner)))
    }

    /// The unobserved sweep over `pairs` into `sink`, reading the particles at `offsets` and
    /// the pairs' constants in `consts` if given, finding the deepest overlap if `deepest`.
    ///
    /// # Safety
    /// As [`SpineContacts::dispatch_with`].
    #[allow(clippy::too_many_arguments)]
    unsafe fn sweep_into<A: Accumulate>(
        &self,
        cfg: &Configuration<Space2>,
        pairs: &[(u32, u32)],
        offsets: Option<&[[u32; 2]]>,
        consts: Option<Consts<'_>>,
        stiffness: f64,
        deepest: bool,
        sink: &mut A,
    ) {
        // SAFETY: the caller's promise.
        unsafe {
            if deepest {
                self.dispatch_with::<_, false, true>(cfg, pairs, offsets, consts, stiffness, sink)
            } else {
                self.dispatch_with::<_, false, false>(cfg, pairs, offsets, consts, stiffness, sink)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::broadphase::{Candidates, PairIndex};
    use crate::contact::ContactList;
    use crate::forces::{Accumulators, Configuration, Outputs};
    use crate::narrowphase::spherocylinder::fused::tests::{packing, pipeline};

    /// A pair naming a particle that does not exist is an error on the team as on one
    /// thread (no hang, no write out of bounds), and the team works on afterwards.
    #[test]
    fn a_bad_pair_on_the_team_is_an_error() {
        let (world, bodies, geom, list) = packing(0.7, 3000, 0.83, 11);
        let mut pairs = list.pairs.clone();
        let mut index = PairIndex::default();
        index.rebuild(&pairs, bodies.len());
        let cfg = Configuration {
            kin: &bodies.kin,
            bodies: &bodies,
            geometry: &geom,
        };
        let mut p = pipeline(&world);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let mut evaluate = |pairs: &[(u32, u32)]| {
            let (mut acc, mut contacts) = (Accumulators::default(), ContactList::new());
            let candidates = Candidates {
                pairs,
                index: Some(&index),
                below: None,
                offsets: None,
                version: None,
            };
            pool.install(|| {
                p.evaluate_for(&cfg, candidates, &mut contacts, &mut acc, Outputs::FORCES)
            })
        };
        assert!(evaluate(&pairs).is_ok());
        let last = pairs.len() - 1;
        let good = pairs[last];
        pairs[last].1 = bodies.len() as u32 + 5;
        assert!(evaluate(&pairs).is_err(), "the bad pair went through");
        pairs[last] = good;
        assert!(evaluate(&pairs).is_ok(), "the team is stuck after an error");
    }

    /// As `threads_sum_bitwise_as_one_pass`, with teams of 2, 3 and 4 members whatever the
    /// machine's cores (which cap the members of a run).
    #[test]
    fn teams_of_any_size_sum_bitwise_as_one_pass() {
        for alpha in [0.0, 0.7] {
            let (world, bodies, geom, list) = packing(alpha, 3000, 0.83, 11);
            let pairs = &list.pairs[..];
            let mut index = PairIndex::default();
            index.rebuild(pairs, bodies.len());
            let cfg = Configuration {
                kin: &bodies.kin,
                bodies: &bodies,
                geometry: &geom,
            };
            let mut p = pipeline(&world);
            let mut evaluate = |members: usize, candidates: Candidates| {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(members)
                    .build()
                    .unwrap();
                let (mut acc, mut contacts) = (Accumulators::default(), ContactList::new());
                pool.install(|| {
                    crate::par::tests::with_members(members, || {
                        p.evaluate_for(&cfg, candidates, &mut contacts, &mut acc, Outputs::FORCES)
                    })
                })
                .unwrap();
                acc
            };
            let one = evaluate(1, pairs.into());
            for members in [2, 3, 4] {
                let candidates = Candidates {
                    pairs,
                    index: Some(&index),
                    below: None,
                    offsets: None,
                    version: None,
                };
                // Twice: the second evaluation reuses the plan.
                for _ in 0..2 {
                    let many = evaluate(members, candidates);
                    for k in 0..bodies.len() {
                        assert_eq!(one.force[k].x.to_bits(), many.force[k].x.to_bits(), "{k}");
                        assert_eq!(one.force[k].y.to_bits(), many.force[k].y.to_bits(), "{k}");
                        assert_eq!(one.torque[k].to_bits(), many.torque[k].to_bits(), "{k}");
                    }
                    assert_eq!(one.totals.deepest, many.totals.deepest);
                }
            }
        }
    }

    /// A team that evaluates one list, then another (a new plan, its shares' buffers and
    /// the records made again), then the first again, with and without the deepest
    /// overlap, sums each bitwise as one thread does: nothing of one evaluation (a share
    /// left in a buffer, a record not zero, a stale offset) reaches the next.
    #[test]
    fn a_team_sums_changing_lists_bitwise_as_one_pass() {
        for alpha in [0.0, 0.7] {
            let (world, bodies, geom, list) = packing(alpha, 3000, 0.83, 11);
            let full = list.pairs.clone();
            let thinned: Vec<_> = full
                .iter()
                .enumerate()
                .filter(|(k, _)| k % 7 != 3)
                .map(|(_, &p)| p)
                .collect();
            let index = |pairs: &[(u32, u32)]| {
                let mut index = PairIndex::default();
                index.rebuild(pairs, bodies.len());
                index
            };
            let (full_index, thinned_index) = (index(&full), index(&thinned));
            let cfg = Configuration {
                kin: &bodies.kin,
                bodies: &bodies,
                geometry: &geom,
            };
            let steps = [
                (&full, &full_index, Outputs::FORCES),
                (&thinned, &thinned_index, Outputs::SUMS),
                (&thinned, &thinned_index, Outputs::FORCES),
                (&full, &full_index, Outputs::SUMS),
            ];
            let mut q = pipeline(&world);
            let one: Vec<_> = steps
                .iter()
                .map(|&(pairs, _, outputs)| {
                    let (mut acc, mut contacts) = (Accumulators::default(), ContactList::new());
                    let candidates = Candidates::from(&pairs[..]);
                    q.evaluate_for(&cfg, candidates, &mut contacts, &mut acc, outputs)
                        .unwrap();
                    acc
                })
                .collect();
            for members in [2, 3] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(members)
                    .build()
                    .unwrap();
                let mut p = pipeline(&world);
                for (k, (&(pairs, index, outputs), one)) in steps.iter().zip(&one).enumerate() {
                    let candidates = Candidates {
                        pairs,
                        index: Some(index),
                        below: None,
                        offsets: None,
                        version: None,
                    };
                    let (mut acc, mut contacts) = (Accumulators::default(), ContactList::new());
                    pool.install(|| {
                        crate::par::tests::with_members(members, || {
                            p.evaluate_for(&cfg, candidates, &mut contacts, &mut acc, outputs)
                        })
                    })
                    .unwrap();
                    for i in 0..bodies.len() {
                        let (a, b) = (one.force[i], acc.force[i]);
                        assert_eq!(a.x.to_bits(), b.x.to_bits(), "{members} {k} {i}");
                        assert_eq!(a.y.to_bits(), b.y.to_bits(), "{members} {k} {i}");
                        let (a, b) = (one.torque[i], acc.torque[i]);
                        assert_eq!(a.to_bits(), b.to_bits(), "{members} {k} {i}");
                    }
                    assert_eq!(one.totals.deepest, acc.totals.deepest, "{members} {k}");
                }
            }
        }
    }

    /// Pair lists compared as bytes are equal exactly when they are pair by pair.
    #[test]
    fn pair_lists_compare_as_their_pairs() {
        let a = [(0, 1), (0, 5), (2, 3), (7, 9)];
        assert!(super::same_pairs(&a, &a.clone()));
        assert!(super::same_pairs(&[], &[]));
        assert!(!super::same_pairs(&a, &a[..3]));
        for k in 0..a.len() {
            for (di, dj) in [(1, 0), (0, 1)] {
                let mut b = a;
                b[k] = (a[k].0 + di, a[k].1 + dj);
                assert!(!super::same_pairs(&a, &b), "{k}");
            }
        }
        // The two numbers of a pair swapped are another pair.
        assert!(!super::same_pairs(&[(1, 2)], &[(2, 1)]));
    }

    #[test]
    fn threads_sum_bitwise_as_one_pass() {
        for alpha in [0.0, 0.7] {
            let (world, bodies, geom, list) = packing(alpha, 3000, 0.83, 11);
            let pairs = &list.pairs[..];
            assert!(pairs.len() > 2 * super::PAIR_CHUNK, "{} pairs", pairs.len());
            let mut index = PairIndex::default();
            index.rebuild(pairs, bodies.len());
            let cfg = Configuration {
                kin: &bodies.kin,
                bodies: &bodies,
                geometry: &geom,
            };
            let mut p = pipeline(&world);
            let mut evaluate = |threads: usize, candidates: Candidates| {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let (mut acc, mut contacts) = (Accumulators::default(), ContactList::new());
                pool.install(|| {
                    p.evaluate_for(&cfg, candidates, &mut contacts, &mut acc, Outputs::FORCES)
                })
                .unwrap();
                acc
            };
            let one = evaluate(1, pairs.into());
            for threads in [2, 3] {
                let many = evaluate(
                    threads,
                    Candidates {
                        pairs,
                        index: Some(&index),
                        below: None,
                        offsets: None,
                        version: None,
                    },
                );
                for k in 0..bodies.len() {
                    assert_eq!(one.force[k].x.to_bits(), many.force[k].x.to_bits(), "{k}");
                    assert_eq!(one.force[k].y.to_bits(), many.force[k].y.to_bits(), "{k}");
                    assert_eq!(one.torque[k].to_bits(), many.torque[k].to_bits(), "{k}");
                }
                assert_eq!(one.totals.deepest, many.totals.deepest);
            }
        }
    }
}
