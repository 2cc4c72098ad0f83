//! Broadphase: a Verlet neighbor list built from a cell list, valid under box deformation.
//!
//! Cells are laid out in the lattice's fractional coordinates. Under Lees-Edwards shear the
//! lattice vectors are `(L_x, 0)` and `(offset, L_y)`, so in fractional coordinates the sheared
//! boundary is an ordinary periodic one and a plain periodic cell grid works; the cells are
//! parallelograms, made wide enough in x for the slant.
//!
//! A pair is listed when its centers are closer than `reach_i + reach_j + skin` (bounding
//! circles, so rotation never invalidates the list). The list is rebuilt when a listed-out pair
//! could have come into reach: particles move by their non-affine displacement `d` (the motion
//! beyond the host flow since the last build) and the flow changes a separation of length
//! at most `r` by at most `dgamma * r`, so the list stays valid while
//! `2 max|d| + dgamma (2 reach_max + skin) < skin`, with one more step of motion as margin.
//!
//! The force kernels read a second, nearer list: the pairs of the Verlet list within a much
//! smaller skin, refreshed from it (one pass over its pairs, no cell search) by the same rule
//! with the smaller skin. Most of a Verlet list's pairs are out of contact; the near list cuts
//! them while the cell search still runs only every few hundred steps. Both are valid lists,
//! and contacts come from actual distances in sorted pair order, so which list the kernels
//! read changes nothing in the results. One pass over the particles per step checks both: a
//! non-affine displacement since the Verlet build is at most the one since the near build
//! plus the one at the near build, carried by the flow since.
//!
//! Elongated particles' bounding circles hold much that is not particle: at alpha = 1 a fifth
//! of the near pairs, at alpha = 4 nearly two thirds, are farther apart than the skin by their
//! spines. When the particles are spherocylinders ([`Bodies::spines`]) whose spines are long
//! enough to pay for it ([`SPINES_FROM`]), the near list keeps a pair only if the distance
//! between the spines is within the two radii and the skin. A turn moves a spine's points
//! too, by at most the half length times the change of the axis, so the near list's check adds
//! the largest such move since the refresh to the largest non-affine displacement, and the
//! step's margin adds the turns the angular velocities can make in a step.

use crate::bodies::{Bodies, Spine};
use crate::error::SimError;
use crate::sim_box::{Flow, Geometry};
use crate::space::{Space, Vector, SPINE_GAP_SLACK};
use crate::system::{State, System};

/// Candidate pairs and the reference state that tells when they go stale.
#[derive(Clone, Debug)]
pub struct NeighborList<S: Space> {
    /// Extra distance beyond contact range that listed pairs may have.
    pub skin: f64,
    /// Candidate pairs `(i, j)`, `i < j`, sorted.
    pub pairs: Vec<(u32, u32)>,
    /// Number of builds so far.
    pub builds: u64,
    reference: Vec<S::Vector>,
    reference_strain: f64,
    max_reach: f64,
    built: bool,
    // Scratch of the cell list, kept to avoid reallocating on every build.
    cell_of: Vec<u32>,
    order: Vec<u32>,
    cell_start: Vec<u32>,
    near: Near<S>,
    // What an integrator measured of the configuration it left, for the next `CellList` check
    // (see `offer`); forgotten whenever the reference changes or the list is invalidated.
    measured: Option<Measured<S>>,
    // Counts the changes of the displacement reference (refreshes, builds, invalidations).
    epoch: u64,
}

/// What an integrator measured of the state it just made, on the way, for the neighbor
/// list's check at the start of the next step ([`CellList`]), which then need not read
/// every particle again: the speed bound of its velocities and the displacement of its
/// positions from the list's [`displacement_reference`](NeighborList::displacement_reference).
///
/// The check takes it only for the very state it was measured of: the same step, the same box
/// (the same geometry, strain included) and the same position and velocity arrays (their
/// buffers' addresses and lengths), with the list's reference unchanged since (a rebuild, a
/// refresh of the near list or [`NeighborList::invalidate`], which whoever changes positions
/// outside the dynamics calls, forgets it). It holds bitwise what the check would measure, so
/// taking it or not changes no decision.
#[derive(Clone, Copy, Debug)]
pub struct Measured<S: Space> {
    step: u64,
    geometry: Geometry<S>,
    pos: (usize, usize),
    vel: (usize, usize),
    longest_squared: f64,
    moved_squared: Option<f64>,
}

impl<S: Space> Measured<S> {
    /// The measures of state `kin` at `step` in box `geometry`: `longest_squared`, bitwise
    /// [`Space::max_length_squared`] of its velocities, and `moved_squared`, bitwise
    /// [`Space::max_displacement_squared`] of its positions from the list's
    /// [`displacement_reference`](NeighborList::displacement_reference) as it is now (`None`:
    /// not measured).
    pub fn of(
        kin: &crate::bodies::Kinematics<S>,
        step: u64,
        geometry: Geometry<S>,
        longest_squared: f64,
        moved_squared: Option<f64>,
    ) -> Self {
        Measured {
            step,
            geometry,
            pos: (kin.pos.as_ptr() as usize, kin.pos.len()),
            vel: (kin.vel.as_ptr() as usize, kin.vel.len()),
            longest_squared,
            moved_squared,
        }
    }

    /// Whether these are the measures of state `kin` at `step` in box `geometry`.
    fn are_of(
        &self,
        kin: &crate::bodies::Kinematics<S>,
        step: u64,
        geometry: &Geometry<S>,
    ) -> bool {
        self.step == step
            && self.geometry == *geometry
            && self.pos == (kin.pos.as_ptr() as usize, kin.pos.len())
            && self.vel == (kin.vel.as_ptr() as usize, kin.vel.len())
    }
}

/// Candidate pairs for the force kernels, with where each particle's pairs are if the list
/// keeps that.
#[derive(Clone, Copy, Debug)]
pub struct Candidates<'a> {
    /// Pairs `(i, j)`, `i < j`, sorted.
    pub pairs: &'a [(u32, u32)],
    /// Where each particle's pairs are in `pairs`.
    pub index: Option<&'a PairIndex>,
    /// A count every index of `pairs` is known to be below, if the list vouches for one:
    /// kernels that index particles unchecked then need not check the pairs again. Only
    /// this crate sets it, for lists whose indices it checked when they were made (see
    /// [`NeighborList::near`]); unsafe code relies on it.
    pub(crate) below: Option<usize>,
    /// `[8 i, 8 j]` for each pair `(i, j)` of `pairs`, if the list keeps them: the byte
    /// offsets of both particles' elements in arrays of `f64`, which the fused pair kernel
    /// addresses its arrays with as they are (saving a shift per index and stride). Only
    /// this crate sets it, with `below`, for lists that make both with their pairs (see
    /// [`NeighborList::near`]); unsafe code relies on it.
    pub(crate) offsets: Option<&'a [[u32; 2]]>,
    /// A number that names this very list of pairs, if the list gives one: no two refreshes
    /// of any list in the process give the same (see [`next_version`]), so a kernel may keep
    /// what it derived from the pairs (pair constants, a split among threads) as long as the
    /// version is the same. Only this crate sets it, with `below` and `offsets` (see
    /// [`NeighborList::near`]); unsafe code relies on it (with lengths checked).
    pub(crate) version: Option<u64>,
}

/// A version number no list had before ([`Candidates::version`]): one counter for the whole
/// process, so that a version names one refresh of one list, whatever list a kernel was
/// given before (a clone of a list keeps its version with its pairs, which is the same list).
fn next_version() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static NEXT: AtomicU64 = AtomicU64::new(1);
    NEXT.fetch_add(1, Ordering::Relaxed)
}

impl<'a> Candidates<'a> {
    /// [`below`](Self::below)'s count, if the list vouches for one.
    pub fn below(&self) -> Option<usize> {
        self.below
    }
}

impl<'a> From<&'a [(u32, u32)]> for Candidates<'a> {
    fn from(pairs: &'a [(u32, u32)]) -> Self {
        Candidates {
            pairs,
            index: None,
            below: None,
            offsets: None,
            version: None,
        }
    }
}

/// Where each particle's pairs sit in a sorted pair list: those where it comes first (a
/// contiguous range) and those where it comes second (in pair order). With it a kernel can
/// sum each particle's pair forces on its own, in the same order as one pass over the pairs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PairIndex {
    /// Pairs `first[k]..first[k + 1]` have `i == k`.
    pub first: Vec<u32>,
    /// `second[second_start[k]..second_start[k + 1]]` are the pairs with `j == k`, in order.
    pub second_start: Vec<u32>,
    /// Pair indices, grouped by `j`.
    pub second: Vec<u32>,
}

impl PairIndex {
    /// Rebuilds the index of `pairs` (sorted, `i < j`) among `n` particles.
    pub fn rebuild(&mut self, pairs: &[(u32, u32)], n: usize) {
        self.first.clear();
        self.first.resize(n + 1, 0);
        self.second_start.clear();
        self.second_start.resize(n + 1, 0);
        for &(i, j) in pairs {
            self.first[i as usize + 1] += 1;
            self.second_start[j as usize + 1] += 1;
        }
        for k in 0..n {
            self.first[k + 1] += self.first[k];
            self.second_start[k + 1] += self.second_start[k];
        }
        self.second.clear();
        self.second.resize(pairs.len(), 0);
        let mut fill = self.second_start.clone();
        for (p, &(_, j)) in pairs.iter().enumerate() {
            self.second[fill[j as usize] as usize] = p as u32;
            fill[j as usize] += 1;
        }
    }
}

/// Lists at least this long get a [`PairIndex`] (what lets the kernels share out the sums
/// over threads; shorter ones are not worth waking threads for).
pub const INDEXED_FROM: usize = 8192;

/// The near list: a subset of the Verlet list with a smaller skin, and its reference state.
#[derive(Clone, Debug)]
struct Near<S: Space> {
    /// Skin of the near list.
    skin: f64,
    pairs: Vec<(u32, u32)>,
    index: PairIndex,
    /// `[8 i, 8 j]` of each pair ([`Candidates::offsets`]), made with the pairs (empty if
    /// `8 count` does not fit a `u32`).
    offsets: Vec<[u32; 2]>,
    reference: Vec<S::Vector>,
    reference_strain: f64,
    /// The number of particles at the refresh: every index of `pairs` is below it (the
    /// refresh reads both particles of every pair it keeps, with bounds checks).
    count: usize,
    /// Largest non-affine displacement since the Verlet build, at the near build.
    carried: f64,
    built: bool,
    /// The refresh's [`Candidates::version`]: a new one at every refresh, the only place
    /// `pairs` and `offsets` are written.
    version: u64,
    /// Whether the refresh kept the pairs by their spines' distance (see the module's
    /// documentation), and then the axes at the refresh, against which turns are measured.
    by_spines: bool,
    axes: Vec<S::Vector>,
    /// The spines' squared half lengths, which weigh the changes of the axes.
    weights: Vec<f64>,
}

/// The near list goes by the spines' distance when some particle's spine half length is at
/// least this fraction of its radius (alpha = L / D at least this): shorter spines cut too
/// few pairs to pay for measuring the turns at every check. Measured at phi = 0.84, N =
/// 1024 (`benches/callgrind.sh`, instructions per particle-step, by circles and by spines):
/// alpha = 0.1: 324 and 330; alpha = 0.3: 332 and 330; alpha = 1: 372 and 339; alpha = 4:
/// 724 and 393.
pub const SPINES_FROM: f64 = 0.4;

/// The particles as the lists see them: centers and bounding radii, and for the near list
/// their orientations and spines ([`Bodies::spines`], empty if they have none).
struct Points<'a, S: Space> {
    pos: &'a [S::Vector],
    reach: &'a [f64],
    orient: &'a [S::Orientation],
    spines: &'a [Spine],
}

impl<S: Space> Clone for Points<'_, S> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<S: Space> Copy for Points<'_, S> {}

impl<'a, S: Space> Points<'a, S> {
    fn of(bodies: &'a Bodies<S>) -> Self {
        Points::at(&bodies.kin.pos, &bodies.kin.orient, bodies)
    }

    /// Particles `bodies` (their static part) at centers `pos` and orientations `orient`.
    fn at(pos: &'a [S::Vector], orient: &'a [S::Orientation], bodies: &'a Bodies<S>) -> Self {
        Points {
            pos,
            reach: &bodies.reach,
            orient,
            spines: &bodies.spines,
        }
    }
}

/// The near list's skin as a fraction of the Verlet skin. Smaller cuts more pairs but
/// refreshes more often; each refresh costs about what one force evaluation does.
const NEAR_FRACTION: f64 = 0.1;

impl<S: Space> NeighborList<S> {
    /// An empty list with the given skin; the first [`update`](Self::update) builds it.
    pub fn new(skin: f64) -> Self {
        NeighborList {
            skin,
            pairs: Vec::new(),
            builds: 0,
            reference: Vec::new(),
            reference_strain: 0.0,
            max_reach: 0.0,
            built: false,
            cell_of: Vec::new(),
            order: Vec::new(),
            cell_start: Vec::new(),
            near: Near {
                skin: NEAR_FRACTION * skin,
                pairs: Vec::new(),
                index: PairIndex::default(),
                offsets: Vec::new(),
                reference: Vec::new(),
                reference_strain: 0.0,
                count: 0,
                carried: 0.0,
                built: false,
                version: 0,
                by_spines: false,
                axes: Vec::new(),
                weights: Vec::new(),
            },
            measured: None,
            epoch: 0,
        }
    }

    /// The pairs the force kernels evaluate: the near list when it is current, otherwise
    /// the Verlet list. Either holds every pair in contact.
    pub fn near_pairs(&self) -> &[(u32, u32)] {
        self.near().pairs
    }

    /// [`near_pairs`](Self::near_pairs) with their index, if they have one. The near list
    /// vouches for its indices ([`Candidates::below`]): its pairs are private, made only by
    /// a refresh that read both particles of each. The Verlet list's pairs are public, so it
    /// does not.
    pub fn near(&self) -> Candidates<'_> {
        if self.near.built {
            let indexed = self.near.pairs.len() >= INDEXED_FROM;
            let offsets = &self.near.offsets;
            Candidates {
                pairs: &self.near.pairs,
                index: indexed.then_some(&self.near.index),
                below: Some(self.near.count),
                offsets: (offsets.len() == self.near.pairs.len()).then_some(&offsets[..]),
                version: Some(self.near.version),
            }
        } else {
            (&self.pairs[..]).into()
        }
    }

    /// Forgets the current list so that the next update rebuilds it (after any change of
    /// positions outside the dynamics).
    pub fn invalidate(&mut self) {
        self.epoch += 1;
        self.built = false;
        self.near.built = false;
        self.measured = None;
    }

    /// Keeps what an integrator measured of the state it just made for the next
    /// [`CellList`] check (see [`Measured`]), taken with the list as it is now.
    pub fn offer(&mut self, measured: Measured<S>) {
        self.measured = Some(measured);
    }

    /// The measures [`offer`](Self::offer)ed of state `kin` at `step` in box `geometry`, if
    /// those are of it; forgets them either way (they serve one check).
    fn take_measured(
        &mut self,
        kin: &crate::bodies::Kinematics<S>,
        step: u64,
        geometry: &Geometry<S>,
    ) -> Option<Measured<S>> {
        self.measured
            .take()
            .filter(|m| m.are_of(kin, step, geometry))
    }

    /// Rebuilds the list if it may have gone stale; returns whether it did (the near list is
    /// refreshed as needed too). `margin` is a bound on how far any point of a particle moves
    /// within the coming step, turns included.
    pub fn update(&mut self, bodies: &Bodies<S>, geom: &Geometry<S>, margin: f64) -> bool {
        self.check(Points::of(bodies), geom, margin, 0.0, None)
    }

    /// Makes both lists valid for the configuration with centers `pos` and orientations
    /// `orient` of particles `bodies` (their bounding radii and spines; their kinematics are
    /// not read) in box `geom`, rebuilding what is stale; returns whether the Verlet list was
    /// rebuilt. An integrator calls it for a configuration it evaluates beyond the state (a
    /// predicted one), whose motion no margin of the step's start can bound.
    pub fn ensure(
        &mut self,
        pos: &[S::Vector],
        orient: &[S::Orientation],
        bodies: &Bodies<S>,
        geom: &Geometry<S>,
    ) -> bool {
        self.ensure_measured(pos, orient, bodies, geom, None)
    }

    /// What [`ensure`](Self::ensure) for `n` particles measures the motion against, if it
    /// would measure it: the positions of the near list's last refresh and the strain then.
    /// A pass that makes the configuration anyway can take the measure on the way
    /// ([`Space::max_displacement_squared`] from these) and hand it to
    /// [`ensure_measured`](Self::ensure_measured).
    pub fn displacement_reference(&self, n: usize) -> Option<(&[S::Vector], f64)> {
        (self.built && self.near.built && self.near.reference.len() == n)
            .then(|| (&self.near.reference[..], self.near.reference_strain))
    }

    /// A count that changes whenever the [`displacement_reference`](Self::displacement_reference)
    /// may have (a refresh of the near list, a build, [`invalidate`](Self::invalidate)): a
    /// measure taken from the reference at one count holds at the same count.
    pub fn reference_epoch(&self) -> u64 {
        self.epoch
    }

    /// [`ensure`](Self::ensure) with the motion measured already: `moved_squared` is
    /// [`Space::max_displacement_squared`] of `pos` from
    /// [`displacement_reference`](Self::displacement_reference), taken with the list as it
    /// is now (with `None`, or with no such reference, it is measured here).
    pub fn ensure_measured(
        &mut self,
        pos: &[S::Vector],
        orient: &[S::Orientation],
        bodies: &Bodies<S>,
        geom: &Geometry<S>,
        moved_squared: Option<f64>,
    ) -> bool {
        let moved = moved_squared.filter(|_| self.displacement_reference(pos.len()).is_some());
        self.check(Points::at(pos, orient, bodies), geom, 0.0, 0.0, moved)
    }

    /// Whether the near list, as it is now, keeps its pairs by their spines' distance (and so
    /// its checks measure turns).
    pub fn near_by_spines(&self) -> bool {
        self.near.built && self.near.by_spines
    }

    /// Checks both lists for configuration `at`, rebuilding what is stale. `margin` bounds
    /// how far any center moves within the coming step, `turn_margin` how far any point of
    /// a spine moves by the turn of the step (read only when the near list goes by spines).
    fn check(
        &mut self,
        at: Points<S>,
        geom: &Geometry<S>,
        margin: f64,
        turn_margin: f64,
        moved_squared: Option<f64>,
    ) -> bool {
        if !self.built {
            self.build_from(at, geom);
            self.refresh_near(at, geom);
            return true;
        }
        if !self.near.built || self.near.reference.len() != at.pos.len() {
            if self.stale(at, geom, margin) {
                self.build_from(at, geom);
                self.refresh_near(at, geom);
                return true;
            }
            self.refresh_near(at, geom);
            return false;
        }
        // The one pass per step: displacements since the near build (unless the caller took
        // them in a pass of its own).
        let moved = match moved_squared {
            Some(d2) => d2.sqrt(),
            None => max_displacement(at, geom, &self.near.reference, self.near.reference_strain),
        };
        let since_near = strain_change(geom, self.near.reference_strain);
        let since_build = strain_change(geom, self.reference_strain);
        // Bound on the displacement since the Verlet build: the one at the near build, as the
        // flow has stretched it since (by at most 1 + dgamma, or exp(dgamma/2) under pure
        // shear), plus the one since.
        let stretch = (1.0 + since_near).max((0.5 * since_near).exp());
        let from_build = moved + stretch * self.near.carried;
        let range = 2.0 * self.max_reach + self.skin;
        if exceeds(
            2.0 * (from_build + margin) + since_build * range * 1.01,
            self.skin,
        ) {
            self.build_from(at, geom);
            self.refresh_near(at, geom);
            return true;
        }
        let near_range = 2.0 * self.max_reach + self.near.skin;
        // A pair's spine points move by their centers' motion and by their turns.
        let turned = if self.near.by_spines {
            self.turned(at) + turn_margin
        } else {
            0.0
        };
        if exceeds(
            2.0 * (moved + turned + margin) + since_near * near_range * 1.01,
            self.near.skin,
        ) {
            self.refresh_near(at, geom);
        }
        false
    }

    /// The farthest any point of a spine has moved by its particle's turn since the near
    /// list's refresh: the half length times the change of the axis, largest over the
    /// particles (infinite if the orientations are not as many as at the refresh).
    fn turned(&self, at: Points<S>) -> f64 {
        let near = &self.near;
        if at.orient.len() != near.axes.len() {
            return f64::INFINITY;
        }
        S::max_turn_squared(at.orient, &near.axes, &near.weights).sqrt()
    }

    /// What [`check`](Self::check) takes as the turn margin for the coming step of
    /// particles `bodies` at time step `dt`: twice the farthest a spine's point moves in
    /// `dt` at its particle's angular velocity (zero unless the near list goes by spines).
    fn turn_margin(&self, bodies: &Bodies<S>, dt: f64) -> f64 {
        let near = &self.near;
        if !near.by_spines || bodies.kin.omega.len() != near.weights.len() {
            return 0.0;
        }
        2.0 * S::max_spin_squared(&bodies.kin.omega, &near.weights).sqrt() * dt
    }

    fn stale(&self, at: Points<S>, geom: &Geometry<S>, margin: f64) -> bool {
        let moved = max_displacement(at, geom, &self.reference, self.reference_strain);
        let range = 2.0 * self.max_reach + self.skin;
        exceeds(
            2.0 * (moved + margin) + strain_change(geom, self.reference_strain) * range * 1.01,
            self.skin,
        )
    }

    /// Rebuilds the near list from the Verlet list (which must be valid).
    fn refresh_near(&mut self, at: Points<S>, geom: &Geometry<S>) {
        // A new reference: what was measured from the old one no longer applies.
        self.measured = None;
        self.epoch += 1;
        let near = &mut self.near;
        near.carried = max_displacement(at, geom, &self.reference, self.reference_strain);
        near.reference.clear();
        near.reference.extend_from_slice(at.pos);
        near.reference_strain = geom.strain;
        near.count = at.pos.len();
        near.pairs.clear();
        let (pos, reach, orient, spines) = (at.pos, at.reach, at.orient, at.spines);
        let n = pos.len();
        let long = spines
            .iter()
            .any(|s| s.half_length >= SPINES_FROM * s.radius);
        near.by_spines = spines.len() == n && orient.len() == n && long;
        near.axes.clear();
        near.weights.clear();
        if near.by_spines {
            near.axes.extend(orient.iter().map(S::axis));
            let squares = spines.iter().map(|s| s.half_length * s.half_length);
            near.weights.extend(squares);
        }
        let (skin, by_spines) = (near.skin, near.by_spines);
        near.pairs
            .extend(self.pairs.iter().copied().filter(|&(i, j)| {
                let (iu, ju) = (i as usize, j as usize);
                let (d, _) = geom.min_image(pos[iu] - pos[ju]);
                let within = reach[iu] + reach[ju] + skin;
                let in_circles = d.length_squared() < within * within;
                if !in_circles || !by_spines {
                    return in_circles;
                }
                // The spines within the radii and the skin, with room for the spine routine's
                // excess over the true distance and for rounding.
                let (a, b) = (spines[iu], spines[ju]);
                let (ui, uj) = (S::axis(&orient[iu]), S::axis(&orient[ju]));
                let gap = S::spine_gap_squared(d, ui, a.half_length, uj, b.half_length);
                let limit = a.radius
                    + b.radius
                    + skin
                    + SPINE_GAP_SLACK * (a.half_length + b.half_length)
                    + 1e-12 * within;
                gap < limit * limit
            }));
        if near.pairs.len() >= INDEXED_FROM {
            near.index.rebuild(&near.pairs, pos.len());
        }
        near.offsets.clear();
        if pos.len() <= (u32::MAX / 8) as usize {
            // Every index is below `pos.len()` (the filter read both particles), so `8 k`
            // fits.
            near.offsets
                .extend(near.pairs.iter().map(|&(i, j)| [8 * i, 8 * j]));
        }
        near.version = next_version();
        near.built = true;
    }

    /// Builds the list from scratch (the near list is left to the next
    /// [`update`](Self::update); until then the kernels read this one).
    pub fn build(&mut self, bodies: &Bodies<S>, geom: &Geometry<S>) {
        self.build_from(Points::of(bodies), geom)
    }

    fn build_from(&mut self, at: Points<S>, geom: &Geometry<S>) {
        self.epoch += 1;
        self.near.built = false;
        self.measured = None;
        let n = at.pos.len();
        self.max_reach = at.reach.iter().cloned().fold(0.0, f64::max);
        self.reference.clear();
        self.reference.extend_from_slice(at.pos);
        self.reference_strain = geom.strain;
        self.pairs.clear();
        self.builds += 1;
        self.built = true;

        let range = 2.0 * self.max_reach + self.skin;
        // Slant of the lattice: a lab distance `range` spans this much in fractional x.
        let slant = (geom.le_offset * geom.inv_sides.get(1)).abs();
        let mut dims = [1usize; 3];
        let mut brute = n < 2;
        for (k, dim) in dims.iter_mut().enumerate().take(S::DIM) {
            let width = if k == 0 { range * (1.0 + slant) } else { range };
            let cells = (geom.sides.get(k) / width).floor();
            // A non-finite geometry goes to the all-pairs path too, which needs no cell
            // arithmetic (a NaN count would make a grid of zero cells).
            if cells.is_nan() || cells < 3.0 {
                brute = true;
            }
            *dim = cells.clamp(1.0, 4096.0) as usize;
        }
        if brute {
            self.build_all_pairs(at, geom);
        } else {
            self.build_cells(at, geom, &dims[..S::DIM]);
        }
        self.pairs.sort_unstable();
    }

    #[inline]
    fn consider(&mut self, at: Points<S>, geom: &Geometry<S>, a: u32, b: u32) {
        let (i, j) = if a < b { (a, b) } else { (b, a) };
        let (iu, ju) = (i as usize, j as usize);
        let (d, _) = geom.min_image(at.pos[iu] - at.pos[ju]);
        let reach = at.reach[iu] + at.reach[ju] + self.skin;
        if d.length_squared() < reach * reach {
            self.pairs.push((i, j));
        }
    }

    fn build_all_pairs(&mut self, at: Points<S>, geom: &Geometry<S>) {
        let n = at.pos.len() as u32;
        for i in 0..n {
            for j in i + 1..n {
                self.consider(at, geom, i, j);
            }
        }
    }

    fn build_cells(&mut self, at: Points<S>, geom: &Geometry<S>, dims: &[usize]) {
        let n = at.pos.len();
        let total: usize = dims.iter().product();
        let shear = geom.le_offset * geom.inv_sides.get(1);
        // Bin every particle by its fractional lattice coordinates.
        self.cell_of.clear();
        for r in at.pos {
            let mut cell = 0usize;
            for k in (0..S::DIM).rev() {
                let x = if k == 0 {
                    r.get(0) - shear * r.get(1)
                } else {
                    r.get(k)
                };
                let s = x * geom.inv_sides.get(k) + 0.5;
                let s = s - s.floor();
                let c = ((s * dims[k] as f64) as usize).min(dims[k] - 1);
                cell = cell * dims[k] + c;
            }
            self.cell_of.push(cell as u32);
        }
        // Counting sort: particles of a cell are contiguous, in index order.
        self.cell_start.clear();
        self.cell_start.resize(total + 1, 0);
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..total {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.order.clear();
        self.order.resize(n, 0);
        let mut fill = self.cell_start.clone();
        for (i, &c) in self.cell_of.iter().enumerate() {
            self.order[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        let stencil = half_stencil(S::DIM);
        let order = std::mem::take(&mut self.order);
        let starts = std::mem::take(&mut self.cell_start);
        for cell in 0..total {
            let coords = unflatten(cell, dims);
            let own = &order[starts[cell] as usize..starts[cell + 1] as usize];
            for (a, &i) in own.iter().enumerate() {
                for &j in &own[a + 1..] {
                    self.consider(at, geom, i, j);
                }
            }
            for offset in &stencil {
                let mut other = 0usize;
                for k in (0..S::DIM).rev() {
                    let c = (coords[k] as isize + offset[k]).rem_euclid(dims[k] as isize);
                    other = other * dims[k] + c as usize;
                }
                let theirs = &order[starts[other] as usize..starts[other + 1] as usize];
                for &i in own {
                    for &j in theirs {
                        self.consider(at, geom, i, j);
                    }
                }
            }
        }
        self.order = order;
        self.cell_start = starts;
    }
}

/// Largest non-affine displacement of any particle from `reference` (positions at strain
/// `from`): its motion beyond what the host flow did since.
fn max_displacement<S: Space>(
    at: Points<S>,
    geom: &Geometry<S>,
    reference: &[S::Vector],
    from: f64,
) -> f64 {
    S::max_displacement_squared(geom, at.pos, reference, from).sqrt()
}

/// Whether the motion bound `need` uses up `skin` (a NaN does: the list is then stale).
fn exceeds(need: f64, skin: f64) -> bool {
    need >= skin || need.is_nan()
}

/// Strain of the flow since strain `from` (zero without flow).
fn strain_change<S: Space>(geom: &Geometry<S>, from: f64) -> f64 {
    match geom.flow {
        Flow::None => 0.0,
        Flow::Simple(_) | Flow::Pure(_) => (geom.strain - from).abs(),
    }
}

/// Offsets to half of the neighboring cells, so each unordered pair of cells is visited once.
fn half_stencil(dim: usize) -> Vec<[isize; 3]> {
    let mut out = Vec::new();
    let count = 3usize.pow(dim as u32);
    for code in 0..count {
        let mut o = [0isize; 3];
        let mut c = code;
        for v in o.iter_mut().take(dim) {
            *v = (c % 3) as isize - 1;
            c /= 3;
        }
        // Keep an offset if its last non-zero component is positive.
        if let Some(&last) = o[..dim].iter().rev().find(|&&v| v != 0) {
            if last > 0 {
                out.push(o);
            }
        }
    }
    out
}

fn unflatten(mut cell: usize, dims: &[usize]) -> [usize; 3] {
    let mut c = [0usize; 3];
    for k in 0..dims.len() {
        c[k] = cell % dims[k];
        cell /= dims[k];
    }
    c
}

/// The broadphase as a schedulable system: keeps `state.neighbors` valid.
#[derive(Clone, Debug, Default)]
pub struct CellList;

impl<S: Space> System<S> for CellList {
    fn name(&self) -> &'static str {
        "CellList"
    }

    fn run(&mut self, state: &mut State<S>) -> Result<(), SimError> {
        let geom = state.geometry();
        // What the integrator measured of this very state on the way, if it did: the same
        // numbers as the passes below.
        let measured = state
            .neighbors
            .take_measured(&state.bodies.kin, state.clock.step, &geom);
        // One step of the current velocities bounds the motion of the coming step.
        let vmax2 = match measured {
            Some(m) => m.longest_squared,
            None => S::max_length_squared(&state.bodies.kin.vel),
        };
        let margin = 2.0 * vmax2.sqrt() * state.clock.dt;
        let turn_margin = state.neighbors.turn_margin(&state.bodies, state.clock.dt);
        let moved_squared = measured.and_then(|m| m.moved_squared);
        let at = Points::of(&state.bodies);
        state
            .neighbors
            .check(at, &geom, margin, turn_margin, moved_squared);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_stencils_cover_each_neighbor_pair_once() {
        for dim in [2usize, 3] {
            let s = half_stencil(dim);
            assert_eq!(s.len(), (3usize.pow(dim as u32) - 1) / 2);
            for o in &s {
                let neg = [-o[0], -o[1], -o[2]];
                assert!(!s.contains(&neg));
            }
        }
    }

    /// What an integrator offers is taken once, and only for the very state it measured:
    /// not at another step, in another box, of other arrays, nor after the reference changed
    /// or the list was invalidated.
    #[test]
    fn measures_are_taken_only_for_the_state_they_are_of() {
        use crate::sim_box::{Deformation, SimBox};
        use crate::space::Space2;
        use glam::DVec2;
        let mut bodies = Bodies::<Space2>::default();
        for k in 0..40 {
            let k = k as f64;
            bodies
                .kin
                .pos
                .push(DVec2::new((k * 1.3) % 10.0 - 5.0, (k * 0.7) % 10.0 - 5.0));
            bodies.kin.vel.push(DVec2::new(0.01 * k, 0.0));
            bodies.reach.push(0.5);
        }
        let sim_box = SimBox::<Space2> {
            sides: DVec2::new(10.0, 10.0),
            deformation: Deformation::SimpleShear { strain_rate: 0.1 },
        };
        let geom = sim_box.geometry(0.01);
        let mut list = NeighborList::<Space2>::new(0.3);
        list.update(&bodies, &geom, 0.0);
        let offer = |list: &mut NeighborList<Space2>| {
            list.offer(Measured::of(&bodies.kin, 7, geom, 0.25, Some(0.5)));
        };
        offer(&mut list);
        let taken = list.take_measured(&bodies.kin, 7, &geom).unwrap();
        assert_eq!(
            (taken.longest_squared, taken.moved_squared),
            (0.25, Some(0.5))
        );
        assert!(list.take_measured(&bodies.kin, 7, &geom).is_none(), "once");
        offer(&mut list);
        assert!(
            list.take_measured(&bodies.kin, 8, &geom).is_none(),
            "another step"
        );
        offer(&mut list);
        let other = sim_box.geometry(0.02);
        assert!(
            list.take_measured(&bodies.kin, 7, &other).is_none(),
            "another box"
        );
        offer(&mut list);
        let copy = bodies.kin.clone();
        assert!(
            list.take_measured(&copy, 7, &geom).is_none(),
            "other arrays"
        );
        offer(&mut list);
        list.invalidate();
        assert!(
            list.take_measured(&bodies.kin, 7, &geom).is_none(),
            "invalidated"
        );
        // A rebuild (the first update after `invalidate`), then a refresh of the near list
        // (moved past its skin, within the Verlet list's).
        list.update(&bodies, &geom, 0.0);
        offer(&mut list);
        list.update(&bodies, &geom, 0.0);
        assert!(
            list.take_measured(&bodies.kin, 7, &geom).is_some(),
            "nothing changed"
        );
        offer(&mut list);
        let near_builds = list.builds;
        list.update(&bodies, &geom, 0.02);
        assert_eq!(list.builds, near_builds, "no rebuild");
        assert!(
            list.take_measured(&bodies.kin, 7, &geom).is_none(),
            "refreshed"
        );
        offer(&mut list);
        list.update(&bodies, &geom, 1.0);
        assert!(list.builds > near_builds, "rebuilt");
        assert!(
            list.take_measured(&bodies.kin, 7, &geom).is_none(),
            "rebuilt"
        );
    }

    /// Rods (half length 2, radius 0.5: alpha = 4) that only turn, each at a rate of its own,
    /// in a still box: no center moves, so only the turn measure can tell the near list that a
    /// pair has come into contact. After every check each pair in contact (brute force over
    /// all pairs, the narrowphase's distance) is a near pair, and the near list keeps fewer
    /// pairs than the bounding circles would.
    #[test]
    fn near_list_by_spines_keeps_every_pair_a_turn_brings_into_contact() {
        use crate::narrowphase::spine::closest_points;
        use crate::sim_box::{Deformation, SimBox};
        use crate::space::{Angle2, Space2};
        use glam::DVec2;
        use std::collections::BTreeSet;
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut unif = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let (n, side, spine) = (
            60,
            30.0,
            Spine {
                radius: 0.5,
                half_length: 2.0,
            },
        );
        let mut bodies = Bodies::<Space2>::default();
        let mut rates = Vec::new();
        for _ in 0..n {
            let p = DVec2::new(side * unif() - 0.5 * side, side * unif() - 0.5 * side);
            bodies.kin.pos.push(p);
            bodies.kin.orient.push(Angle2::new(7.0 * unif()));
            bodies.kin.vel.push(DVec2::ZERO);
            bodies.kin.omega.push(0.0);
            bodies.reach.push(spine.radius + spine.half_length);
            bodies.spines.push(spine);
            rates.push(0.004 * unif() - 0.002);
        }
        let sim_box = SimBox::<Space2> {
            sides: DVec2::splat(side),
            deformation: Deformation::Still,
        };
        let geom = sim_box.geometry(0.0);
        let mut list = NeighborList::<Space2>::new(0.3);
        let (mut touching, mut refreshes, mut epoch) = (0, 0, 0);
        for step in 0..400 {
            list.update(&bodies, &geom, 0.0);
            assert!(list.near_by_spines(), "step {step}");
            if list.reference_epoch() != epoch {
                (epoch, refreshes) = (list.reference_epoch(), refreshes + 1);
            }
            let near: BTreeSet<(u32, u32)> = list.near_pairs().iter().copied().collect();
            let kin = &bodies.kin;
            let mut circles = 0;
            for i in 0..n {
                for j in i + 1..n {
                    let (d, _) = geom.min_image(kin.pos[i] - kin.pos[j]);
                    let (ui, uj) = (kin.orient[i].axis, kin.orient[j].axis);
                    let h = spine.half_length;
                    let gap2 = closest_points(d, ui, h, DVec2::ZERO, uj, h).dist2;
                    if gap2 < 1.0 {
                        touching += 1;
                        let pair = (i as u32, j as u32);
                        assert!(near.contains(&pair), "step {step}: {pair:?} missed");
                    }
                    circles += usize::from(d.length() < 2.0 * 2.5 + list.near.skin);
                }
            }
            assert!(
                near.len() < circles,
                "{} near pairs, {circles} by circles",
                near.len()
            );
            for (q, w) in bodies.kin.orient.iter_mut().zip(&rates) {
                *q = Space2::rotate(q, *w);
            }
        }
        assert!(touching > 400, "only {touching} contacts seen");
        assert!(refreshes > 5, "{refreshes} refreshes");
    }
}
