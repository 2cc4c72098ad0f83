//! Contacts of 2D spherocylinders: spine-spine distance (Pournin et al.), contact point on
//! the line joining the closest points, at `D_i/(D_i+D_j) r_ij` from spine i.
//!
//! Two passes share one pair routine (`SpineContacts::pair`): the general one writes the contact list for
//! whatever force laws follow, and the fused one (module `fused`) also applies the harmonic
//! law and sums forces as it goes, for the common pipeline.

use super::spine::closest_points;
use crate::broadphase::Candidates;
use crate::components::Spherocylinder;
use crate::contact::{Contact, ContactList};
use crate::error::SimError;
use crate::forces::{
    restore_no_warm_starts, Accumulators, Configuration, Narrowphase, Outputs, WarmStartState,
};
use crate::par::{each, members, shared_out, split_mut};
use crate::persist::{Persist, RestoreError};
use crate::shapes::shapes_in_order;
use crate::space::{Angle2, Space2};
use glam::DVec2;
use hecs::World;

mod fused;
pub(crate) use fused::SumRecord;
mod pair_lanes;
mod parallel;

/// Below this spine distance (relative to `d_ij`) the normal is taken as undefined.
const CROSSING: f64 = 1e-12;

/// At most this many distinct diameters get a table of pair constants; beyond, every pair
/// computes its own (same values, one division more).
const MAX_TABLE_SIZES: usize = 16;

/// Narrowphase for spherocylinders: `xi = r_ij / d_ij`.
#[derive(Clone, Debug, Default)]
pub struct SpineContacts {
    half_length: Vec<f64>,
    diameter: Vec<f64>,
    /// Each particle's size class: an index into `sizes`.
    class: Vec<u32>,
    /// The distinct diameters.
    sizes: Vec<f64>,
    /// Constants of every pair of size classes, row-major (empty if there are too many), for
    /// the scalar routine (the lane kernel forms them from the two diameters, one packed
    /// division for all lanes, which takes fewer instructions than gathering them).
    table: Vec<PairConstants>,
    /// Whether every spine has zero length (disks).
    disks: bool,
    /// What the kernels read of each particle beside its position and axis, side by side.
    packed: Vec<Packed>,
    /// Scratch of the parallel fused pass: each member's pairs and the cross pairs' shares.
    shares: parallel::Scratch,
    /// The one-thread fused pass's per-particle sums, force and torque side by side; zero
    /// between sweeps when `records_zero`.
    records: Vec<fused::SumRecord>,
    records_zero: bool,
    /// The one-thread fused pass's pair constants, for the list of version
    /// `consts_version` ([`Candidates::version`]) and these particles (forgotten at
    /// [`Narrowphase::init`]).
    consts: pair_lanes::PairTable,
    consts_version: Option<u64>,
}

/// Where the constants of size classes `ci` and `cj` sit in the table (a fixed stride, so
/// that the kernels shift rather than multiply).
#[inline(always)]
fn table_index(ci: u32, cj: u32) -> usize {
    (ci as usize) * MAX_TABLE_SIZES + cj as usize
}

/// What the lane kernel reads of one particle beside its position and axis, side by side:
/// one load of both numbers per particle. It does not change from one configuration to the
/// next, so it is packed once ([`Narrowphase::init`]); positions and axes are read where the
/// configuration holds them (packing them for every evaluation cost about 28 instructions
/// per particle-step, as much as the one load each saved).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C)]
struct Packed {
    diameter: f64,
    half_length: f64,
}

/// What a pair's contact needs of the two diameters, computed once per pair of sizes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct PairConstants {
    /// `d_ij = (D_i + D_j) / 2`.
    dij: f64,
    /// `d_ij^2`: the contact test.
    dij2: f64,
    /// `1 / d_ij`.
    inv_dij: f64,
    /// `D_i / (D_i + D_j)`: where the contact point sits on the closest-point line.
    ratio_i: f64,
    /// Spine distance below which the normal is undefined.
    crossing: f64,
}

impl PairConstants {
    #[inline(always)]
    fn new(di: f64, dj: f64) -> Self {
        // One division for the three ratios.
        let inv_sum = 1.0 / (di + dj);
        let dij = 0.5 * (di + dj);
        PairConstants {
            dij,
            dij2: dij * dij,
            inv_dij: 2.0 * inv_sum,
            ratio_i: di * inv_sum,
            crossing: CROSSING * dij,
        }
    }
}

/// One candidate pair worked out: everything a contact, the harmonic law and the sums need.
#[derive(Clone, Copy, Debug)]
struct PairGeometry {
    /// Whether the pair is in contact.
    touching: bool,
    /// In contact with spines closer than [`CROSSING`] `d_ij`: the normal is undefined.
    crossed: bool,
    /// `xi = r_ij / d_ij`.
    xi: f64,
    /// `d xi / d r_i`.
    grad: DVec2,
    /// Unit normal, from j toward i.
    normal: DVec2,
    /// Contact point relative to the center of i.
    arm_i: DVec2,
    /// Contact point relative to the center of j's image.
    arm_j: DVec2,
    /// Lattice shift of j's image.
    shift: DVec2,
    /// `d_ij`.
    dij: f64,
}

impl SpineContacts {
    /// A narrowphase with no shapes yet; [`Narrowphase::init`] reads them.
    pub fn new() -> Self {
        Self::default()
    }

    /// Checks that configuration `cfg` holds the particles this narrowphase was initialised
    /// for, as the kernels' unchecked reads of positions, axes and [`Packed`] assume.
    fn pack(&mut self, cfg: &Configuration<Space2>) {
        self.pack_zeroing(cfg, None)
    }

    /// [`pack`](Self::pack), zeroing the force and torque sums `sums` of every particle when
    /// given.
    fn pack_zeroing(
        &mut self,
        cfg: &Configuration<Space2>,
        sums: Option<(&mut [DVec2], &mut [f64])>,
    ) {
        let n = cfg.kin.pos.len();
        assert!(
            self.packed.len() == n && cfg.kin.orient.len() == n,
            "a configuration of {n} particles for a narrowphase of {}",
            self.packed.len()
        );
        // Zero as a value the compiler cannot see: a known zero makes the loops `memset`,
        // whose `rep stosb` callgrind counts byte by byte (48 of its instructions per
        // particle-step for what takes a fraction of one), which would drown the profile;
        // the plain vector stores are about as fast.
        let zero = std::hint::black_box(0.0);
        let fill = |force: &mut [DVec2], torque: &mut [f64]| {
            force.fill(DVec2::splat(zero));
            torque.fill(zero);
        };
        let m = members();
        match sums {
            Some((force, torque)) if shared_out(n) => {
                let parts = split_mut(&mut force[..n], m)
                    .into_iter()
                    .zip(split_mut(&mut torque[..n], m))
                    .collect();
                each(parts, |_, (f, t)| fill(f, t));
            }
            Some((force, torque)) => fill(&mut force[..n], &mut torque[..n]),
            None => {}
        }
    }

    /// The constants of a pair of size classes.
    #[inline(always)]
    fn constants(&self, ci: u32, cj: u32) -> PairConstants {
        match self.table.get(table_index(ci, cj)) {
            Some(c) => *c,
            None => PairConstants::new(self.sizes[ci as usize], self.sizes[cj as usize]),
        }
    }

    /// The contact geometry of pair `(i, j)` (`DISKS`: both spines are known to be empty,
    /// which gives the same numbers without the segment search).
    #[inline(always)]
    fn pair<const DISKS: bool>(&self, cfg: &Configuration<Space2>, i: u32, j: u32) -> PairGeometry {
        let (iu, ju) = (i as usize, j as usize);
        let (pos, orient) = (&cfg.kin.pos, &cfg.kin.orient);
        let (a, b) = (
            Particle::of(self, pos, orient, iu),
            Particle::of(self, pos, orient, ju),
        );
        let (d, shift) = cfg.geometry.min_image(a.pos - b.pos);
        let pc = self.constants(self.class[iu], self.class[ju]);
        // Work relative to the center of i: j's image sits at -d. With empty spines the
        // closest points are the centers (the segment search returns exactly `d`, up to the
        // sign of zero components, which no later operation turns into a different value).
        let (closest, dist2, si) = if DISKS {
            (d, d.dot(d), 0.0)
        } else {
            let c = closest_points(
                DVec2::ZERO,
                a.axis,
                a.half_length,
                -d,
                b.axis,
                b.half_length,
            );
            (c.d, c.dist2, c.si)
        };
        let touching = dist2 < pc.dij2;
        let r = dist2.sqrt();
        let normal = closest * (1.0 / r);
        let on_i = if DISKS { DVec2::ZERO } else { a.axis * si };
        let point = on_i - normal * (pc.ratio_i * r);
        PairGeometry {
            touching,
            crossed: touching && r < pc.crossing,
            xi: r * pc.inv_dij,
            grad: normal * pc.inv_dij,
            normal,
            arm_i: point,
            arm_j: point + d,
            shift,
            dij: pc.dij,
        }
    }

    /// Writes a candidate contact for every pair into `slots`; returns how many leading slots
    /// are real contacts, and a crossing if one was met.
    fn kernel<const DISKS: bool>(
        &self,
        cfg: &Configuration<Space2>,
        pairs: &[(u32, u32)],
        slots: &mut [Contact<Space2>],
    ) -> (usize, Option<SimError>) {
        let mut found = 0usize;
        let mut crossed = None;
        for &(i, j) in pairs {
            let p = self.pair::<DISKS>(cfg, i, j);
            if p.crossed {
                crossed.get_or_insert((i as usize, j as usize));
            }
            // Every pair is written to the next slot and kept only if in contact: a dense
            // packing makes that test a coin flip, too costly as a branch.
            slots[found] = p.contact(i, j, DVec2::ZERO);
            found += p.touching as usize;
        }
        let failure = crossed.map(|pair| SimError::SpinesCrossed { step: 0, pair });
        (found, failure)
    }
}

/// One particle as the scalar pair routine reads it.
struct Particle {
    pos: DVec2,
    axis: DVec2,
    half_length: f64,
}

impl Particle {
    #[inline(always)]
    fn of(sc: &SpineContacts, pos: &[DVec2], orient: &[Angle2], k: usize) -> Particle {
        Particle {
            pos: pos[k],
            axis: orient[k].axis,
            half_length: sc.packed[k].half_length,
        }
    }
}

impl PairGeometry {
    /// The contact of pair `(i, j)` with pair force `force`.
    #[inline(always)]
    fn contact(&self, i: u32, j: u32, force: DVec2) -> Contact<Space2> {
        Contact {
            i,
            j,
            xi: self.xi,
            grad: self.grad,
            normal: self.normal,
            arm_i: self.arm_i,
            arm_j: self.arm_j,
            shift: self.shift,
            aux: self.dij,
            force,
        }
    }
}

// Every call starts afresh: nothing to carry across a checkpoint.
impl Persist for SpineContacts {
    type State = Option<WarmStartState>;
    fn save(&self) -> Self::State {
        None
    }
    fn restore(&mut self, state: Self::State) -> Result<(), RestoreError> {
        restore_no_warm_starts("SpineContacts", state)
    }
}

impl Narrowphase<Space2> for SpineContacts {
    fn name(&self) -> &'static str {
        "SpineContacts"
    }

    /// Disks: every contact force is along the line of centers, and their torques are
    /// exactly zero (the fused pass neither forms the arms nor sums torques for them).
    fn central(&self) -> bool {
        self.disks
    }

    fn init(&mut self, world: &World) -> Result<(), SimError> {
        let shapes = shapes_in_order::<Spherocylinder>(world);
        if shapes.is_empty() {
            return Err(SimError::Config(
                "SpineContacts needs spherocylinder particles".into(),
            ));
        }
        self.half_length = shapes.iter().map(|s| 0.5 * s.spine_length).collect();
        self.diameter = shapes.iter().map(|s| s.diameter).collect();
        self.disks = self.half_length.iter().all(|&h| h == 0.0);
        // What was derived from the old particles' diameters for a list.
        self.consts.clear();
        self.consts_version = None;
        self.shares = parallel::Scratch::default();
        self.packed = self
            .diameter
            .iter()
            .zip(&self.half_length)
            .map(|(&diameter, &half_length)| Packed {
                diameter,
                half_length,
            })
            .collect();
        self.sizes.clear();
        self.class = self
            .diameter
            .iter()
            .map(|&d| {
                let k = match self.sizes.iter().position(|&s| s.to_bits() == d.to_bits()) {
                    Some(k) => k,
                    None => {
                        self.sizes.push(d);
                        self.sizes.len() - 1
                    }
                };
                k as u32
            })
            .collect();
        self.table.clear();
        if self.sizes.len() <= MAX_TABLE_SIZES {
            self.table
                .resize(MAX_TABLE_SIZES * MAX_TABLE_SIZES, PairConstants::default());
            for (ci, &di) in self.sizes.iter().enumerate() {
                for (cj, &dj) in self.sizes.iter().enumerate() {
                    self.table[table_index(ci as u32, cj as u32)] = PairConstants::new(di, dj);
                }
            }
        }
        Ok(())
    }

    fn contacts(
        &mut self,
        cfg: &Configuration<Space2>,
        pairs: &[(u32, u32)],
        out: &mut ContactList<Space2>,
    ) -> Result<(), SimError> {
        self.pack(cfg);
        if self.disks {
            out.fill_in_chunks(pairs, |chunk, slots| self.kernel::<true>(cfg, chunk, slots))
        } else {
            out.fill_in_chunks(pairs, |chunk, slots| {
                self.kernel::<false>(cfg, chunk, slots)
            })
        }
    }

    fn contacts_with_harmonic(
        &mut self,
        cfg: &Configuration<Space2>,
        pairs: Candidates<'_>,
        stiffness: f64,
        acc: &mut Accumulators<Space2>,
        out: &mut ContactList<Space2>,
        outputs: Outputs,
    ) -> Option<Result<(), SimError>> {
        // The sums are zeroed by the pass (`fused`), as its path needs.
        self.pack(cfg);
        Some(self.fused(cfg, pairs, stiffness, acc, out, outputs))
    }
}
