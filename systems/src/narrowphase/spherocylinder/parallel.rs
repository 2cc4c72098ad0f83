//! The fused pass on several threads, bitwise the one-thread pass.
//!
//! One pass adds each pair's share to both particles at once, which threads cannot share. So
//! the work is split in two: fixed chunks of pairs write their shares into a buffer, one slot
//! per pair (the pair kernel, in parallel), then every particle sums its own shares from the
//! buffer (in parallel over particles), found through the list's [`PairIndex`]: first the
//! pairs where it comes second, in pair order, then those where it comes first. Sorted pairs
//! with `i < j` put every pair where a particle comes second before every pair where it comes
//! first, so that is exactly the sequence of additions of the one-thread pass: the same sums,
//! bit for bit, whatever the number of threads.

use super::fused::{Accumulate, Share, Swept};
use super::{PairGeometry, SpineContacts};
use crate::broadphase::PairIndex;
use crate::error::SimError;
use crate::forces::{Accumulators, Configuration};
use crate::space::Space2;
use glam::{DMat2, DVec2};
use rayon::prelude::*;

/// Pairs per task of the pair kernel (a multiple of every lane width, so that each task but
/// the last runs whole batches).
const PAIR_CHUNK: usize = 2048;
/// Particles per task of the sums.
const PARTICLE_CHUNK: usize = 1024;

/// Writes each pair's force and torques into its slot: `[f_x, f_y, tau_i, tau_j]`.
struct Record<'a> {
    shares: &'a mut [[f64; 4]],
    next: usize,
    swept: Swept,
}

impl Accumulate for Record<'_> {
    #[inline(always)]
    unsafe fn add<const OBSERVED: bool>(&mut self, _i: u32, _j: u32, _p: &PairGeometry, s: &Share) {
        debug_assert!(!OBSERVED, "observed sums stay on one thread");
        self.shares[self.next] = [s.force.x, s.force.y, s.torque_i, s.torque_j];
        self.next += 1;
    }

    fn swept(&mut self) -> &mut Swept {
        &mut self.swept
    }
}

impl SpineContacts {
    /// The unobserved fused pass over `pairs` on the current thread pool; `index` is theirs,
    /// and every pair names particles of `self.packed`.
    pub(super) fn fused_in_parallel(
        &self,
        cfg: &Configuration<Space2>,
        pairs: &[(u32, u32)],
        index: &PairIndex,
        stiffness: f64,
        acc: &mut Accumulators<Space2>,
        shares: &mut Vec<[f64; 4]>,
    ) -> Result<Swept, SimError> {
        let n = self.packed.len();
        let consistent = index.first.len() == n + 1
            && index.second_start.len() == n + 1
            && index.second.len() == pairs.len()
            && index.first[n] as usize == pairs.len();
        if !consistent {
            return Err(SimError::Config(
                "the pair index does not belong to the candidate pairs".into(),
            ));
        }
        // Every pair writes its own slot, out of contact too (zeros): the buffer is not
        // cleared first, only sized.
        shares.resize(pairs.len(), [0.0; 4]);
        let chunks: Vec<Swept> = pairs
            .par_chunks(PAIR_CHUNK)
            .zip(shares.par_chunks_mut(PAIR_CHUNK))
            .map(|(pairs, shares)| {
                let mut record = Record {
                    shares,
                    next: 0,
                    swept: Swept::new(DMat2::ZERO),
                };
                // SAFETY: the caller checked every pair's particles; unobserved, no slots.
                unsafe { self.dispatch::<_, false>(cfg, pairs, stiffness, &mut record) };
                record.swept
            })
            .collect();
        let mut swept = Swept::new(DMat2::ZERO);
        for (c, chunk) in chunks.into_iter().enumerate() {
            if swept.crossed.is_none() {
                swept.crossed = chunk.crossed;
            }
            let (overlap, at) = chunk.deepest;
            let at = at + c * PAIR_CHUNK;
            let best = swept.deepest;
            if overlap > best.0 || (overlap == best.0 && at > best.1) {
                swept.deepest = (overlap, at);
            }
        }
        let shares = &shares[..];
        acc.force
            .par_chunks_mut(PARTICLE_CHUNK)
            .zip(acc.torque.par_chunks_mut(PARTICLE_CHUNK))
            .enumerate()
            .for_each(|(c, (force, torque))| {
                for (at, (f, t)) in force.iter_mut().zip(torque.iter_mut()).enumerate() {
                    let k = c * PARTICLE_CHUNK + at;
                    let (mut sum, mut turn) = (*f, *t);
                    let seconds =
                        index.second_start[k] as usize..index.second_start[k + 1] as usize;
                    for &p in &index.second[seconds] {
                        let s = shares[p as usize];
                        sum -= DVec2::new(s[0], s[1]);
                        turn -= s[3];
                    }
                    for s in &shares[index.first[k] as usize..index.first[k + 1] as usize] {
                        sum += DVec2::new(s[0], s[1]);
                        turn += s[2];
                    }
                    *f = sum;
                    *t = turn;
                }
            });
        Ok(swept)
    }
}

#[cfg(test)]
mod tests {
    use crate::broadphase::{Candidates, PairIndex};
    use crate::contact::ContactList;
    use crate::forces::{Accumulators, Configuration, Outputs};
    use crate::narrowphase::spherocylinder::fused::tests::{packing, pipeline};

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
