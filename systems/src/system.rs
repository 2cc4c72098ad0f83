//! The simulation state and the system traits a schedule is made of.
//!
//! A step is: every pre-step [`System`] (the broadphase), then the [`Integrator`], which owns
//! the [`ForcePipeline`](crate::forces::ForcePipeline) and calls it as often as its scheme
//! needs. Between the integrator's `prepare` (forces and velocities of the current
//! configuration) and `advance` (the move to the next step), observers may sample a state in
//! which positions, contacts, forces and velocities all belong to the same instant.

use crate::bodies::{Bodies, Kinematics};
use crate::broadphase::NeighborList;
use crate::contact::ContactList;
use crate::error::SimError;
use crate::forces::{Narrowphase, WarmStartState, WarmStarts};
use crate::persist::{Persist, RestoreError};
use crate::sim_box::{Geometry, SimBox};
use crate::space::Space;
use hecs::World;
use serde::{Deserialize, Serialize};

/// Step counter and time step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Clock {
    /// Steps completed.
    pub step: u64,
    /// Time step: its one home while a simulation runs (integrators step by it, times and
    /// strains are computed from it).
    pub dt: f64,
}

impl Clock {
    /// Time after `step` steps (computed, not accumulated, so that it does not drift).
    pub fn time_at(&self, step: u64) -> f64 {
        step as f64 * self.dt
    }
    /// Current time.
    pub fn time(&self) -> f64 {
        self.time_at(self.step)
    }
}

/// Totals of the last force evaluation of the current configuration.
///
/// Energy and virial are summed only for an evaluation that is observed (see
/// [`Integrator::observe_next`]); the deepest contact is always found.
#[derive(Clone, Copy, Debug, Default)]
pub struct Totals<S: Space> {
    /// Total elastic energy.
    pub energy: f64,
    /// Sum over contacts of `r_ij (x) F_ij` (the virial; divide by the volume for the stress).
    pub virial: S::Tensor,
    /// The contact of deepest overlap, if there is any contact.
    pub deepest: Option<Deepest>,
}

/// The contact of deepest overlap `1 - xi` of an evaluation: of several equally deep, the
/// last in contact order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Deepest {
    /// `1 - xi`.
    pub overlap: f64,
    /// First particle.
    pub i: u32,
    /// Second particle.
    pub j: u32,
}

/// Everything a step reads and writes: the world (what the particles are), the arrays (where
/// they are and how they move: the state of record of the dynamics), the box, the clock and
/// the resources systems share.
pub struct State<S: Space> {
    /// The ECS world: one entity per particle with its static description (index, species,
    /// shape, mass, inertia), which systems read when they are built.
    pub world: World,
    /// The particles' motion and per-particle constants, gathered from the world when the
    /// simulation was assembled; systems advance these arrays, and nothing writes them back.
    pub bodies: Bodies<S>,
    /// The box.
    pub sim_box: SimBox<S>,
    /// Step and time step.
    pub clock: Clock,
    /// Candidate pairs, kept valid by the broadphase.
    pub neighbors: NeighborList<S>,
    /// Contacts of the current configuration.
    pub contacts: ContactList<S>,
    /// Total force on each particle in the current configuration.
    pub force: Vec<S::Vector>,
    /// Total torque on each particle in the current configuration.
    pub torque: Vec<S::Angular>,
    /// Energy and virial of the current configuration.
    pub totals: Totals<S>,
}

impl<S: Space> State<S> {
    /// Strain of the box after `step` steps.
    pub fn strain_at(&self, step: u64) -> f64 {
        self.sim_box.deformation.strain_rate() * self.clock.time_at(step)
    }
    /// Current strain.
    pub fn strain(&self) -> f64 {
        self.strain_at(self.clock.step)
    }
    /// The box now.
    pub fn geometry(&self) -> Geometry<S> {
        self.sim_box.geometry(self.strain())
    }
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.bodies.len()
    }
    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.bodies.is_empty()
    }
}

/// A unit of work run once per step before the integrator.
pub trait System<S: Space>: Send {
    /// The name the scene uses for it.
    fn name(&self) -> &'static str;
    /// Runs the system on the state.
    fn run(&mut self, state: &mut State<S>) -> Result<(), SimError>;
}

/// A time integrator: owns the force pipeline and moves the state by one step of the
/// clock's time step.
///
/// Its [`Persist`] state is what it carries from one step to the next beyond the state's own
/// kinematics, its narrowphase's warm starts included.
pub trait Integrator<S: Space>: Send + Persist<State = IntegratorState<S>> {
    /// The name the scene uses for it.
    fn name(&self) -> &'static str;
    /// Evaluates forces, torques and velocities of the current configuration into the state.
    fn prepare(&mut self, state: &mut State<S>) -> Result<(), SimError>;
    /// Whether the next [`prepare`](Self::prepare) will be observed. An unobserved one may
    /// leave the contact list empty and energy and virial zero (forces, torques, velocities
    /// and the deepest contact are always there); the flag holds for one `prepare` only, and
    /// without a call every `prepare` is observed. The default ignores it.
    fn observe_next(&mut self, observed: bool) {
        let _ = observed;
    }
    /// Moves the state by one step; `prepare` has run on the current configuration. On error
    /// the state is left as it was before the step.
    fn advance(&mut self, state: &mut State<S>) -> Result<(), SimError>;
    /// The kinematics the state had before the last [`advance`](Self::advance), if that
    /// advance succeeded and the integrator still holds them (it moves the state by swapping
    /// buffers, so the old ones are at hand until its next `advance`). An integrator that
    /// gives them once gives them after every successful `advance`: a caller that needs the
    /// state before a step (to check the move, or to go back) copies it only when this is
    /// `None`. The default keeps nothing.
    fn previous(&self) -> Option<&Kinematics<S>> {
        None
    }
    /// Asks the integrator to measure each step's largest move ([`Space::largest_move`]) with
    /// these sizes, where it can do so in a pass it makes anyway. The default ignores it.
    fn measure_moves(&mut self, size: &[f64]) {
        let _ = size;
    }
    /// [`Space::largest_move`] of the last [`advance`](Self::advance), from the state before
    /// it to the state after it with the sizes of [`measure_moves`](Self::measure_moves),
    /// bitwise: if that advance succeeded and measured it. The default measures nothing.
    fn largest_move(&self) -> Option<(f64, usize)> {
        None
    }
}

/// The [`Persist`] state of an [`Integrator`]. Integrators are interchangeable in a scene, so
/// their states share one layout, which a checkpoint checks against the particles'.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, bound(serialize = "", deserialize = ""))]
pub struct IntegratorState<S: Space> {
    /// The kinematics its cached forces were evaluated at, if it keeps any: velocity Verlet
    /// evaluates them at predicted velocities, which the state does not hold. `None` for a
    /// scheme that recomputes everything from the state.
    pub carried: Option<Kinematics<S>>,
    /// The warm starts its narrowphase's next evaluation must begin from for a resumed run
    /// to continue bit for bit, if the narrowphase keeps any.
    pub warm_starts: Option<WarmStarts>,
}

/// [`Persist::restore`] of an integrator that carries nothing of its own: hands the warm
/// starts to its narrowphase, whose next call begins from them.
pub fn restore_warm_starts<S: Space>(
    narrowphase: &mut dyn Narrowphase<S>,
    starts: Option<WarmStarts>,
) -> Result<(), RestoreError> {
    match starts {
        Some(w) => narrowphase.restore(Some(WarmStartState::next_from(w))),
        None => Ok(()),
    }
}
