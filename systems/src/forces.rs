//! The force pipeline: narrowphase, then pair and body force laws, then (for overdamped
//! dynamics) a mobility that turns forces into velocities.
//!
//! Each stage is a trait object chosen by the scene. Forces are summed per particle in the
//! fixed order of the contact list, so results do not depend on how many threads computed the
//! contacts.

use crate::bodies::{Bodies, Kinematics};
use crate::broadphase::Candidates;
use crate::contact::{Contact, ContactList};
use crate::error::SimError;
use crate::persist::{Persist, RestoreError};
use crate::sim_box::Geometry;
use crate::space::{Angular, Space, Vector};
use crate::system::{Deepest, State, Totals};
use hecs::World;
use serde::{Deserialize, Serialize};

pub(crate) mod lanes3;

/// A configuration to evaluate: kinematics (possibly a predicted one), the static particle
/// data and the box at the configuration's strain.
#[derive(Clone, Copy)]
pub struct Configuration<'a, S: Space> {
    /// Positions, orientations and velocities.
    pub kin: &'a Kinematics<S>,
    /// Static data (species, reach, measure); its kinematics are not read.
    pub bodies: &'a Bodies<S>,
    /// The box.
    pub geometry: &'a Geometry<S>,
}

/// Turns candidate pairs into contacts.
///
/// A narrowphase that warm-starts each call from the last (Perram-Wertheim) saves those starts
/// as its [`Persist`] state, so that a resumed run continues bit for bit; one that starts every
/// call afresh saves `None`.
pub trait Narrowphase<S: Space>: Send + Persist<State = Option<WarmStartState>> {
    /// The name the scene uses for it.
    fn name(&self) -> &'static str;
    /// Reads the static per-particle data it needs (shapes) from the world.
    fn init(&mut self, world: &World) -> Result<(), SimError>;
    /// Whether every contact's force acts along the line through both centers (disks),
    /// so that its torques are zero: they are then not summed (the cross product of the
    /// arm and the force would give roundings of zero instead).
    fn central(&self) -> bool {
        false
    }
    /// Appends the contacts among `pairs` in configuration `cfg` to `out`, in pair order.
    fn contacts(
        &mut self,
        cfg: &Configuration<S>,
        pairs: &[(u32, u32)],
        out: &mut ContactList<S>,
    ) -> Result<(), SimError>;
    /// The fused pass of the common pipeline, this narrowphase followed by one
    /// [`HarmonicRepulsion`] of stiffness `stiffness`: contacts, pair forces and the
    /// per-particle sums in one sweep over `pairs`, with no contact list built and re-read.
    ///
    /// `acc` comes sized for every particle, holding what an earlier evaluation left: the
    /// pass zeroes every sum, in a sweep over the particles it makes anyway, and adds to it
    /// exactly what [`ForcePipeline::evaluate_general`] would (same values, same order of
    /// summation, so the same bits); it fills `out` (empty on entry) only if
    /// `outputs.contacts`, and energy and virial only if `outputs.totals`. A pass that sums
    /// into per-particle records may leave the sums there instead, if `acc` asks for them
    /// ([`Records`]). `None`: this narrowphase has no fused pass, and
    /// the pipeline runs the general one.
    fn contacts_with_harmonic(
        &mut self,
        _cfg: &Configuration<S>,
        _pairs: Candidates<'_>,
        _stiffness: f64,
        _acc: &mut Accumulators<S>,
        _out: &mut ContactList<S>,
        _outputs: Outputs,
    ) -> Option<Result<(), SimError>> {
        None
    }
}

/// What a force evaluation must produce beside each particle's total force and torque.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Outputs {
    /// The contact list (observers and health checks read it).
    pub contacts: bool,
    /// Energy and virial.
    pub totals: bool,
    /// The deepest contact (the health checks read it at every step). Without it a pass
    /// may leave it `None`.
    pub deepest: bool,
}

impl Outputs {
    /// Everything: contacts, energy and virial (a configuration that will be observed).
    pub const ALL: Outputs = Outputs {
        contacts: true,
        totals: true,
        deepest: true,
    };
    /// Forces and torques, and the deepest contact (a state the health checks see).
    pub const FORCES: Outputs = Outputs {
        contacts: false,
        totals: false,
        deepest: true,
    };
    /// Forces and torques only: an intermediate stage of an integrator, whose totals
    /// nothing reads.
    pub const SUMS: Outputs = Outputs {
        contacts: false,
        totals: false,
        deepest: false,
    };
}

/// Warm starts of an iterative narrowphase: sorted candidate pairs and a value each (pairs
/// without a start are left out).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WarmStarts {
    /// Pairs `(i, j)`, `i < j`, sorted.
    pub pairs: Vec<(u32, u32)>,
    /// The start of each pair.
    pub values: Vec<f64>,
}

/// The [`Persist`] state of a warm-started narrowphase.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WarmStartState {
    /// The starts its last call began from: an integrator that evaluates that configuration
    /// again on resuming (velocity Verlet) saves these.
    pub began: WarmStarts,
    /// The starts its next call begins from (those the last call left).
    pub next: WarmStarts,
}

impl WarmStartState {
    /// The state of a narrowphase whose next call begins from `starts`.
    pub fn next_from(starts: WarmStarts) -> Self {
        WarmStartState {
            began: starts.clone(),
            next: starts,
        }
    }
}

/// [`Persist::restore`] of a narrowphase that keeps no warm starts (`name`): accepts only a
/// state with none.
pub fn restore_no_warm_starts(
    name: &str,
    state: Option<WarmStartState>,
) -> Result<(), RestoreError> {
    match state {
        Some(s) if !(s.began.pairs.is_empty() && s.next.pairs.is_empty()) => {
            Err(RestoreError::invalid(format!(
                "{name} keeps no warm starts, yet the checkpoint holds some"
            )))
        }
        _ => Ok(()),
    }
}

/// Per-particle sums a force law adds to.
#[derive(Clone, Debug, Default)]
pub struct Accumulators<S: Space> {
    /// Total force on each particle.
    pub force: Vec<S::Vector>,
    /// Total torque on each particle.
    pub torque: Vec<S::Angular>,
    /// Energy and virial.
    pub totals: Totals<S>,
    /// The per-particle sums as the fused 2D pass leaves them for a pass that reads them
    /// there, if one asked ([`Records`]).
    pub(crate) records: Records,
    /// Whether energy and virial were left out of `totals` (zero) by an evaluation that did
    /// not ask for them, though the contacts it listed hold all they need
    /// ([`ForcePipeline::complete_totals`] makes them).
    pub totals_pending: bool,
}

/// Per-particle sum records `[f_x, f_y, tau, ·]` of the fused 2D pair pass, handed to the
/// pass that consumes them (Heun's corrector under mean-field drag) instead of copied out
/// into [`Accumulators::force`] and [`Accumulators::torque`] first: that copy, and the
/// consumer's reload of the arrays, took a pass of their own (10.5 instructions per
/// particle-step for the disks' two evaluations). Opaque outside the crate.
#[derive(Clone, Debug, Default)]
pub struct Records {
    /// One per particle (or none yet).
    pub(crate) rows: Vec<crate::narrowphase::spherocylinder::SumRecord>,
    /// The sums of the last evaluation are in `rows`, and `force` and `torque` do not hold
    /// them.
    pub(crate) held: bool,
    /// Every one of `rows` is zero (ready for a sweep).
    pub(crate) zero: bool,
    /// The caller reads the sums from `rows`: the fused pass may leave them there (set by
    /// the caller before each evaluation; the pass does not clear it).
    pub(crate) wanted: bool,
}

impl<S: Space> Accumulators<S> {
    /// Sizes the per-particle sums for `n` particles without zeroing what they hold.
    pub fn size(&mut self, n: usize) {
        self.force.resize(n, S::Vector::ZERO);
        self.torque.resize(n, S::Angular::ZERO);
    }

    /// Zeroes everything for `n` particles.
    pub fn reset(&mut self, n: usize) {
        // The sums go to the arrays: records left from an earlier pass no longer count.
        if self.records.held {
            self.records.held = false;
            self.records.zero = false;
        }
        self.force.clear();
        self.force.resize(n, S::Vector::ZERO);
        self.torque.clear();
        self.torque.resize(n, S::Angular::ZERO);
        self.totals = Totals {
            energy: 0.0,
            virial: S::tensor_scale(S::identity(), 0.0),
            deepest: None,
        };
    }
}

/// A force law acting on contacts: sets or adds to each contact's pair force.
pub trait PairLaw<S: Space>: Send {
    /// The name the scene uses for it.
    fn name(&self) -> &'static str;
    /// Adds this law's pair force on i to `contact.force`; returns its energy.
    fn apply(&self, cfg: &Configuration<S>, contacts: &mut [Contact<S>]) -> f64;
    /// The stiffness `k_e` if this law is the one-sided harmonic repulsion
    /// [`HarmonicRepulsion`], which a narrowphase may fuse into its pass
    /// ([`Narrowphase::contacts_with_harmonic`]).
    fn harmonic_stiffness(&self) -> Option<f64> {
        None
    }
    /// The coefficient `k_d` if this law is the contact damping
    /// [`ContactDamping`](crate::damping::ContactDamping), which a dimension may fuse with a
    /// harmonic repulsion before it and the sums ([`Space::harmonic_damping_sums`]).
    fn damping_coefficient(&self) -> Option<f64> {
        None
    }
}

/// Closes overdamped dynamics: velocities from the total forces and torques.
pub trait Mobility<S: Space>: Send {
    /// The name the scene uses for it.
    fn name(&self) -> &'static str;
    /// Reads the static per-particle data it needs from the world.
    fn init(&mut self, world: &World) -> Result<(), SimError>;
    /// Velocities and angular velocities of configuration `cfg` under forces `acc`.
    fn velocities(
        &self,
        cfg: &Configuration<S>,
        acc: &Accumulators<S>,
        vel: &mut [S::Vector],
        omega: &mut [S::Angular],
    );
    /// The sweeps of a [`Heun`](crate::integrate::heun::Heun) step fused with these
    /// velocities, if this mobility has them (bitwise the general path's results).
    fn heun_sweeps(&self) -> Option<&dyn crate::integrate::heun::HeunSweeps<S>> {
        None
    }
}

/// Narrowphase followed by pair laws, summed per particle.
pub struct ForcePipeline<S: Space> {
    /// Contact detection.
    pub narrowphase: Box<dyn Narrowphase<S>>,
    /// Pair force laws, applied in order.
    pub laws: Vec<Box<dyn PairLaw<S>>>,
}

impl<S: Space> ForcePipeline<S> {
    /// Reads static data for every stage.
    pub fn init(&mut self, world: &World) -> Result<(), SimError> {
        self.narrowphase.init(world)
    }

    /// Evaluates the state's current configuration: its contacts into `state.contacts`, the
    /// sums into `acc`. Errors, and any force that is not finite, are attributed to the
    /// current step.
    pub fn evaluate_current(
        &mut self,
        state: &mut State<S>,
        acc: &mut Accumulators<S>,
        outputs: Outputs,
    ) -> Result<(), SimError> {
        let step = state.clock.step;
        let geom = state.geometry();
        let State {
            bodies,
            neighbors,
            contacts,
            ..
        } = state;
        let cfg = Configuration {
            kin: &bodies.kin,
            bodies,
            geometry: &geom,
        };
        self.evaluate_at_step(&cfg, neighbors.near(), contacts, acc, step, outputs)
    }

    /// [`evaluate_for`](Self::evaluate_for) for a configuration reached during step `step`:
    /// errors, and any force that is not finite, are attributed to that step.
    pub fn evaluate_at_step(
        &mut self,
        cfg: &Configuration<S>,
        pairs: Candidates<'_>,
        contacts: &mut ContactList<S>,
        acc: &mut Accumulators<S>,
        step: u64,
        outputs: Outputs,
    ) -> Result<(), SimError> {
        self.evaluate_for(cfg, pairs, contacts, acc, outputs)
            .map_err(|e| e.at_step(step))?;
        check_finite(acc, step)
    }

    /// Contacts, per-particle forces and torques, energy and virial of configuration `cfg`.
    pub fn evaluate(
        &mut self,
        cfg: &Configuration<S>,
        pairs: &[(u32, u32)],
        contacts: &mut ContactList<S>,
        acc: &mut Accumulators<S>,
    ) -> Result<(), SimError> {
        self.evaluate_for(cfg, pairs.into(), contacts, acc, Outputs::ALL)
    }

    /// [`evaluate`](Self::evaluate) producing only what `outputs` asks for beside the
    /// per-particle sums: without `contacts` the list may be left empty (it is scratch), and
    /// without `totals` energy and virial may be left zero. Takes the fused pass of the
    /// narrowphase when the laws are one harmonic repulsion and the narrowphase has one.
    pub fn evaluate_for(
        &mut self,
        cfg: &Configuration<S>,
        pairs: Candidates<'_>,
        contacts: &mut ContactList<S>,
        acc: &mut Accumulators<S>,
        outputs: Outputs,
    ) -> Result<(), SimError> {
        acc.totals_pending = false;
        if let [law] = &self.laws[..] {
            if let Some(stiffness) = law.harmonic_stiffness() {
                contacts.clear();
                acc.size(cfg.bodies.len());
                if let Some(done) = self
                    .narrowphase
                    .contacts_with_harmonic(cfg, pairs, stiffness, acc, contacts, outputs)
                {
                    return done;
                }
            }
        }
        self.evaluate_general_for(cfg, pairs.pairs, contacts, acc, outputs.totals)
    }

    /// The general pipeline, whatever the stages: the narrowphase's contact list, every
    /// law over it in turn, then the sums in contact order. Always produces everything.
    pub fn evaluate_general(
        &mut self,
        cfg: &Configuration<S>,
        pairs: &[(u32, u32)],
        contacts: &mut ContactList<S>,
        acc: &mut Accumulators<S>,
    ) -> Result<(), SimError> {
        self.evaluate_general_for(cfg, pairs, contacts, acc, true)
    }

    /// [`evaluate_general`](Self::evaluate_general), where the dimension's fused laws and
    /// sums may leave energy and virial out unless `totals` (then `acc.totals_pending`).
    fn evaluate_general_for(
        &mut self,
        cfg: &Configuration<S>,
        pairs: &[(u32, u32)],
        contacts: &mut ContactList<S>,
        acc: &mut Accumulators<S>,
        totals: bool,
    ) -> Result<(), SimError> {
        acc.totals_pending = false;
        contacts.clear();
        self.narrowphase.contacts(cfg, pairs, contacts)?;
        acc.reset(cfg.bodies.len());
        // The inertial model's laws, harmonic repulsion then contact damping: a dimension may
        // apply them and sum in one sweep, bitwise this general path.
        if let [first, second] = &self.laws[..] {
            if let (Some(k_e), Some(k_d)) =
                (first.harmonic_stiffness(), second.damping_coefficient())
            {
                if S::harmonic_damping_sums(cfg, k_e, k_d, contacts.as_mut_slice(), acc, totals) {
                    return Ok(());
                }
            }
        }
        let mut energy = 0.0;
        for law in &self.laws {
            energy += law.apply(cfg, contacts.as_mut_slice());
        }
        let mut virial = acc.totals.virial;
        let central = self.narrowphase.central();
        for c in contacts.iter() {
            let (i, j) = (c.i as usize, c.j as usize);
            acc.force[i] += c.force;
            acc.force[j] -= c.force;
            if !central {
                acc.torque[i] += S::cross(c.arm_i, c.force);
                acc.torque[j] -= S::cross(c.arm_j, c.force);
            }
            virial = S::tensor_add(virial, S::outer(c.separation(), c.force));
        }
        acc.totals = Totals {
            energy,
            virial,
            deepest: deepest(contacts.as_slice()),
        };
        Ok(())
    }
}

impl<S: Space> ForcePipeline<S> {
    /// Makes the energy and virial an evaluation left out (`acc.totals_pending`) from the
    /// contacts it listed, with their pair forces: the general pipeline's sums over them, in
    /// their order, and the harmonic repulsion's energy (the only laws whose fused sums leave
    /// them out are a harmonic repulsion then a contact damping, which has none), so the same
    /// bits as an evaluation that made them. Nothing to do if none are pending.
    pub fn complete_totals(&self, contacts: &ContactList<S>, acc: &mut Accumulators<S>) {
        if !acc.totals_pending {
            return;
        }
        let k_e = self
            .laws
            .first()
            .and_then(|law| law.harmonic_stiffness())
            .expect("only a harmonic repulsion's fused sums leave the totals out");
        let mut harmonic = 0.0;
        let mut virial = S::tensor_scale(S::identity(), 0.0);
        for c in contacts.iter() {
            let overlap = 1.0 - c.xi;
            harmonic += 0.5 * k_e * overlap * overlap;
            virial = S::tensor_add(virial, S::outer(c.separation(), c.force));
        }
        // Each law's energy added to 0 in order, as `evaluate_general` adds them.
        let mut energy = 0.0;
        energy += harmonic;
        energy += 0.0;
        acc.totals.energy = energy;
        acc.totals.virial = virial;
        acc.totals_pending = false;
    }
}

/// The contact of deepest overlap (the last of equals, as `Iterator::max_by` picks).
pub fn deepest<S: Space>(contacts: &[Contact<S>]) -> Option<Deepest> {
    contacts
        .iter()
        .max_by(|a, b| (1.0 - a.xi).total_cmp(&(1.0 - b.xi)))
        .map(|c| Deepest {
            overlap: 1.0 - c.xi,
            i: c.i,
            j: c.j,
        })
}

/// One-sided harmonic repulsion `U = (k_e/2)(1 - xi)^2`: force on i `k_e (1 - xi) grad xi`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HarmonicRepulsion {
    /// Stiffness `k_e`.
    pub stiffness: f64,
}

impl<S: Space> PairLaw<S> for HarmonicRepulsion {
    fn name(&self) -> &'static str {
        "HarmonicRepulsion"
    }

    fn harmonic_stiffness(&self) -> Option<f64> {
        Some(self.stiffness)
    }

    fn apply(&self, _cfg: &Configuration<S>, contacts: &mut [Contact<S>]) -> f64 {
        let mut energy = 0.0;
        for c in contacts.iter_mut() {
            let overlap = 1.0 - c.xi;
            c.force += c.grad * (self.stiffness * overlap);
            energy += 0.5 * self.stiffness * overlap * overlap;
        }
        energy
    }
}

/// Checks that every force and torque is finite; names the first particle that is not.
pub fn check_finite<S: Space>(acc: &Accumulators<S>, step: u64) -> Result<(), SimError> {
    // One branch-free pass tells whether any is not finite; only then is the first one sought.
    if S::all_finite(&acc.force, &acc.torque) {
        return Ok(());
    }
    for (k, (f, t)) in acc.force.iter().zip(&acc.torque).enumerate() {
        if !f.is_finite() || !t.is_finite() {
            return Err(SimError::NonFinite {
                step,
                particle: k,
                what: "the force",
            });
        }
    }
    Ok(())
}
