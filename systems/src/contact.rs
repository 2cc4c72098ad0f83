//! Contacts: what the narrowphase hands to force laws.

use crate::space::Space;

/// One overlapping pair at one force evaluation (all zero by default).
///
/// Every contact law here derives from a potential of an overlap coordinate `xi` (contact
/// when `xi < 1`): `xi = r_ij / d_ij` for spherocylinders, the Perram-Wertheim `delta_ij` for
/// ellipsoids. The narrowphase provides `xi`, its gradient with respect to the position of i,
/// and the contact geometry; force laws need nothing else.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Contact<S: Space> {
    /// First particle.
    pub i: u32,
    /// Second particle.
    pub j: u32,
    /// Overlap coordinate, `< 1` in contact.
    pub xi: f64,
    /// `d xi / d r_i` (minus the gradient with respect to `r_j`).
    pub grad: S::Vector,
    /// Unit normal at the contact point, from j toward i.
    pub normal: S::Vector,
    /// Contact point relative to the center of i (the moment arm `s_ij`).
    pub arm_i: S::Vector,
    /// Contact point relative to the center of j's image (the moment arm `s_ji`).
    pub arm_j: S::Vector,
    /// Lattice vector: the image of j used here sits at `r_j - shift`.
    pub shift: S::Vector,
    /// A narrowphase-specific number: `d_ij` for spherocylinders, `lambda*` for ellipsoids.
    pub aux: f64,
    /// Total pair force on i (elastic plus any pair dissipation); j gets minus this.
    pub force: S::Vector,
}

impl<S: Space> Contact<S> {
    /// Separation `r_i - r_j` of the centers (through the image used).
    #[inline]
    pub fn separation(&self) -> S::Vector {
        self.arm_j - self.arm_i
    }
}

/// The contacts of one force evaluation.
///
/// The buffer only grows, and a narrowphase writes a candidate into the next free slot for
/// every pair, advancing the count only for pairs in contact: no branch on the outcome, which
/// a dense packing makes unpredictable.
#[derive(Clone, Debug, Default)]
pub struct ContactList<S: Space> {
    buf: Vec<Contact<S>>,
    len: usize,
}

impl<S: Space> ContactList<S> {
    /// An empty list.
    pub fn new() -> Self {
        ContactList {
            buf: Vec::new(),
            len: 0,
        }
    }
    /// Forgets every contact (keeps the buffer).
    pub fn clear(&mut self) {
        self.len = 0;
    }
    /// Number of contacts.
    pub fn len(&self) -> usize {
        self.len
    }
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// The contacts.
    pub fn as_slice(&self) -> &[Contact<S>] {
        &self.buf[..self.len]
    }
    /// The contacts, mutable.
    pub fn as_mut_slice(&mut self) -> &mut [Contact<S>] {
        &mut self.buf[..self.len]
    }
    /// Iterates over the contacts.
    pub fn iter(&self) -> std::slice::Iter<'_, Contact<S>> {
        self.as_slice().iter()
    }
    /// `n` writable slots after the current contacts; [`commit`](Self::commit) keeps the
    /// first `k` of them.
    pub fn slots(&mut self, n: usize) -> &mut [Contact<S>] {
        if self.buf.len() < self.len + n {
            self.buf.resize(self.len + n, Contact::default());
        }
        &mut self.buf[self.len..self.len + n]
    }
    /// Keeps `k` slots written after [`slots`](Self::slots).
    pub fn commit(&mut self, k: usize) {
        self.len += k;
        debug_assert!(self.len <= self.buf.len());
    }
    /// Fills the list from `pairs` by running `kernel` on fixed-size chunks of pairs, in
    /// parallel when there are several chunks. `kernel` writes one candidate per pair into
    /// its slots and returns how many of the leading ones it kept, plus any failure. Chunks
    /// are fixed in size and compacted in order, so the result (and the first failure
    /// reported) is the same for any number of threads.
    pub fn fill_in_chunks<E, F>(&mut self, pairs: &[(u32, u32)], kernel: F) -> Result<(), E>
    where
        E: Send,
        F: Fn(&[(u32, u32)], &mut [Contact<S>]) -> (usize, Option<E>) + Sync,
    {
        use rayon::prelude::*;
        const CHUNK: usize = 1024;
        // Waking worker threads costs more than the work of a few chunks (measured: two
        // threads slower than one at N = 1024), so small systems stay on one thread; on one
        // thread the chunked path would only add the compaction copies.
        const PARALLEL_FROM: usize = 8 * CHUNK;
        let start = self.len;
        let slots = self.slots(pairs.len());
        let results: Vec<(usize, Option<E>)> =
            if pairs.len() >= PARALLEL_FROM && rayon::current_num_threads() > 1 {
                pairs
                    .par_chunks(CHUNK)
                    .zip(slots.par_chunks_mut(CHUNK))
                    .map(|(p, s)| kernel(p, s))
                    .collect()
            } else {
                vec![kernel(pairs, slots)]
            };
        let mut end = start;
        for (k, (kept, failure)) in results.into_iter().enumerate() {
            if let Some(e) = failure {
                return Err(e);
            }
            let from = start + k * CHUNK;
            self.buf.copy_within(from..from + kept, end);
            end += kept;
        }
        self.len = end;
        Ok(())
    }

    /// Appends one contact.
    pub fn push(&mut self, c: Contact<S>) {
        self.slots(1)[0] = c;
        self.commit(1);
    }
}

impl<S: Space> std::ops::Index<usize> for ContactList<S> {
    type Output = Contact<S>;
    fn index(&self, k: usize) -> &Contact<S> {
        &self.as_slice()[k]
    }
}
