//! The registry: every system, observer, box kind and particle kind a scene may name, each
//! one entry.
//!
//! An entry is a parameter struct (serde, defaults documented, its own `validate`) in its own
//! file under [`system`] or [`observer`], implementing [`SystemParams`] or
//! [`ObserverParams`]: its [`Info`] (scene name, role, what it requires, a one-line help and
//! an example) and how it builds, generically over the dimension. The lists below are the
//! registry: the scene enums [`SystemSpec`] and [`ObserverSpec`] are generated from them
//! (by the `registry_enum!` macro of `table.rs`), and so are `tumble systems`, the role checks ([`checks`]), the observer
//! tables a run writes and the assembly of a simulation ([`crate::model`]).
//!
//! Adding a force law or an observer is one new file here and one line in a list below (the
//! README's "Adding a system" walks through `HertzianRepulsion`).

pub mod checks;
pub mod help;
pub mod kinds;
pub mod observer;
pub mod system;
pub(crate) mod table;

use crate::dimension::Dimension;
use crate::scene::{Checker, Resolved, Scene, ShapeSpec};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::any::Any;
use std::fmt::Debug;
use tumble_systems::forces::{ForcePipeline, Mobility, Narrowphase, PairLaw};
use tumble_systems::observe::Observer;
use tumble_systems::space::Space;
use tumble_systems::system::{Integrator, System};

table::registry_enum! {
    /// The dynamics systems a scene lists in `dynamics`, in the order they run (see
    /// [`checks`] for the order accepted).
    #[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
    pub enum SystemSpec: DynSystem, SystemParams, SystemVisitor, SystemVisitorMut {
        /// Broadphase: cell list with a Verlet skin.
        CellList(system::cell_list::CellList),
        /// Narrowphase for 2D spherocylinders (shortest spine-spine distance).
        SpineContacts = system::spine_contacts::SpineContacts,
        /// Elastic one-sided harmonic repulsion.
        HarmonicRepulsion(system::harmonic::HarmonicRepulsion),
        /// Overdamped mean-field drag against the host flow, with its dissipative torque.
        MeanFieldDrag(system::mean_field_drag::MeanFieldDrag),
        /// Heun (explicit trapezoid) integrator for overdamped dynamics.
        Heun(system::heun::Heun),
        /// Narrowphase for 3D ellipsoids (Perram-Wertheim scale factor `delta_ij`).
        PerramWertheim = system::perram_wertheim::PerramWertheim,
        /// Collisional dissipation: viscous damping of the contact-point relative velocity.
        ContactDamping(system::contact_damping::ContactDamping),
        /// Velocity Verlet for inertial rigid bodies, modified for velocity-dependent forces.
        VelocityVerlet(system::velocity_verlet::VelocityVerlet),
        /// Elastic one-sided Hertzian repulsion (the README's worked example).
        HertzianRepulsion(system::hertzian::HertzianRepulsion),
    }
}

table::registry_enum! {
    /// The observers a scene lists in `observers`.
    #[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
    pub enum ObserverSpec: DynObserver, ObserverParams, ObserverVisitor, ObserverVisitorMut {
        /// Nematic order `S2` and director angle `theta_2`.
        Nematic = observer::Nematic,
        /// Rotation rate `-<omega_z>/gammadot`.
        Rotation = observer::Rotation,
        /// Virial stress: pressure, shear stress, normal-stress difference, stress axis.
        Stress = observer::Stress,
        /// Elastic energy and contacts per particle.
        Energy = observer::Energy,
        /// Where contacts sit on the surface: `P(vartheta)` per unit surface.
        ContactAngles(observer::contact_angles::ContactAngles),
        /// Fourier spectra of `S2(gamma)` and `theta_2(gamma)` over the steady state.
        Spectrum = observer::Spectrum,
        /// Transverse density correlation `C(y)`.
        DensityCorrelation(observer::density::DensityCorrelation),
    }
}

/// What a system does in the step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Role {
    /// Keeps the candidate pairs valid (runs before the integrator).
    Broadphase,
    /// Turns candidate pairs into contacts.
    Narrowphase,
    /// A force law on contacts.
    PairLaw,
    /// Turns total forces into velocities (overdamped dynamics).
    Mobility,
    /// Moves the state by one step; owns the force pipeline.
    Integrator,
    /// Measures the state at each sample.
    Observer,
}

impl Role {
    /// The role as the help and the errors call it.
    pub fn noun(self) -> &'static str {
        match self {
            Role::Broadphase => "broadphase",
            Role::Narrowphase => "narrowphase",
            Role::PairLaw => "force law",
            Role::Mobility => "mobility",
            Role::Integrator => "integrator",
            Role::Observer => "observer",
        }
    }
}

/// The kind of dynamics an integrator integrates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dynamics {
    /// First order: velocities from forces through a mobility.
    Overdamped,
    /// Newton's equations: masses, velocities carried from step to step.
    Inertial,
}

/// A condition an entry puts on the rest of the dynamics, with the message that explains a
/// violation (`{found}` is replaced by the count found).
#[derive(Clone, Copy, Debug)]
pub struct Requirement {
    /// What must hold.
    pub need: Need,
    /// The error when it does not.
    pub message: &'static str,
}

/// What a [`Requirement`] asks of the dynamics.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Need {
    /// Exactly one system of this role.
    One(Role),
    /// No system of this role.
    No(Role),
    /// An integrator of this kind.
    Integrator(Dynamics),
}

/// An entry's description: everything but how it builds.
#[derive(Clone, Copy, Debug)]
pub struct Info {
    /// The name a scene writes.
    pub name: &'static str,
    /// Its role.
    pub role: Role,
    /// One line of help.
    pub help: &'static str,
    /// More help lines, if any.
    pub more: &'static [&'static str],
    /// How a scene writes it, defaults shown.
    pub example: &'static str,
    /// The particle shape it works on (the shape's scene name), and the error otherwise.
    pub shape: Option<(&'static str, &'static str)>,
    /// For an integrator: the dynamics it integrates.
    pub dynamics: Option<Dynamics>,
    /// What it requires of the rest of the dynamics.
    pub requires: &'static [Requirement],
    /// Whether a scene may list it at most once.
    pub at_most_one: bool,
    /// For a force law: whether it is elastic (has an energy); a scene needs one.
    pub elastic: bool,
    /// For an observer: the tables it writes (`<name>.csv` in the output folder), each with
    /// how its figure is drawn.
    pub tables: &'static [Table],
}

impl Info {
    /// An entry of `role` with no requirements (fill in the rest with struct update syntax).
    pub const fn new(name: &'static str, role: Role, help: &'static str) -> Info {
        Info {
            name,
            role,
            help,
            more: &[],
            example: name,
            shape: None,
            dynamics: None,
            requires: &[],
            at_most_one: false,
            elastic: false,
            tables: &[],
        }
    }
}

/// A table an observer writes at the end of a run (`<name>.csv`) and how `tumble plot` draws
/// it (a run's figure shows every `ys` column; a sweep's figure the first, one curve per
/// point).
#[derive(Clone, Copy, Debug)]
pub struct Table {
    /// The file's stem.
    pub name: &'static str,
    /// The column of the abscissa.
    pub x: &'static str,
    /// Its axis label.
    pub x_label: &'static str,
    /// The columns drawn, each with its curve label.
    pub ys: &'static [(&'static str, &'static str)],
    /// The ordinate's axis label.
    pub y_label: &'static str,
    /// The figure's title.
    pub title: &'static str,
    /// Title and ordinate label of a figure of the first column alone (a sweep's).
    pub first: (&'static str, &'static str),
    /// Log-log axes.
    pub log: bool,
    /// The value of a uniform distribution, drawn as a reference line.
    pub uniform: Option<f64>,
}

/// What building a system or observer reads: the resolved scene.
#[derive(Clone, Copy)]
pub struct BuildContext<'a> {
    /// The scene, defaults filled in.
    pub resolved: &'a Resolved,
    /// Its particle shape.
    pub shape: ShapeSpec,
}

/// Makes an integrator once the force pipeline is assembled: the pipeline (narrowphase and
/// pair laws in the order written), the mobility if the scene has one, and the world to read
/// static particle data from.
pub type IntegratorBuilder<S> = Box<
    dyn FnOnce(
        ForcePipeline<S>,
        Option<Box<dyn Mobility<S>>>,
        &hecs::World,
    ) -> Result<Box<dyn Integrator<S>>, String>,
>;

/// A built system, by role.
pub enum Part<S: Space> {
    /// A broadphase and the skin of the neighbor list it keeps.
    Broadphase(Box<dyn System<S>>, f64),
    /// A narrowphase.
    Narrowphase(Box<dyn Narrowphase<S>>),
    /// A pair force law.
    PairLaw(Box<dyn PairLaw<S>>),
    /// A mobility.
    Mobility(Box<dyn Mobility<S>>),
    /// An integrator, made once the rest is assembled.
    Integrator(IntegratorBuilder<S>),
}

/// Parameters of a dynamics system: one registry entry.
pub trait SystemParams: Copy + Debug + PartialEq + Serialize + DeserializeOwned + 'static {
    /// Its description.
    const INFO: Info;
    /// Checks its own values (positions of errors come from the field names).
    fn validate(&self, _c: &mut Checker) {}
    /// Fills in values derived from the rest of the scene's dynamics (see `ContactDamping`).
    fn resolve(&mut self, _dynamics: &[SystemSpec], _c: &mut Checker) {}
    /// Builds the system for dimension `S`; a system of one dimension only refuses the
    /// other with [`only_in`].
    fn build<S: Dimension>(&self, ctx: &BuildContext) -> Result<Part<S>, String>;
    /// For an integrator: its time step, the one home of `dt`.
    fn time_step(&self) -> Option<f64> {
        None
    }
    /// For an integrator: sets its time step (a sweep over `dt`); false for other systems.
    fn set_time_step(&mut self, _dt: f64) -> bool {
        false
    }
    /// For a force law linear in the overlap: its stiffness `k_e` (the time-step bound and
    /// the quality factor of a collision are computed from it).
    fn linear_stiffness(&self) -> Option<f64> {
        None
    }
}

/// Parameters of an observer: one registry entry.
pub trait ObserverParams:
    Copy + Debug + PartialEq + Serialize + DeserializeOwned + 'static
{
    /// Its description.
    const INFO: Info;
    /// Checks its own values and whether it fits the scene.
    fn validate(&self, _scene: &Scene, _c: &mut Checker) {}
    /// Builds the observer for dimension `S`.
    fn build<S: Dimension>(&self, ctx: &BuildContext) -> Box<dyn Observer<S>>;
}

/// A system's parameters, object-safe: what checks and listings read.
pub trait DynSystem: Debug {
    /// Its description.
    fn info(&self) -> &'static Info;
    /// See [`SystemParams::validate`].
    fn validate(&self, c: &mut Checker);
    /// See [`SystemParams::time_step`].
    fn time_step(&self) -> Option<f64>;
    /// See [`SystemParams::linear_stiffness`].
    fn linear_stiffness(&self) -> Option<f64>;
    /// The concrete parameters, to downcast (see [`SystemSpec::find`]).
    fn as_any(&self) -> &dyn Any;
}

impl<P: SystemParams> DynSystem for P {
    fn info(&self) -> &'static Info {
        &P::INFO
    }
    fn validate(&self, c: &mut Checker) {
        SystemParams::validate(self, c)
    }
    fn time_step(&self) -> Option<f64> {
        SystemParams::time_step(self)
    }
    fn linear_stiffness(&self) -> Option<f64> {
        SystemParams::linear_stiffness(self)
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// An observer's parameters, object-safe.
pub trait DynObserver: Debug {
    /// Its description.
    fn info(&self) -> &'static Info;
    /// See [`ObserverParams::validate`].
    fn validate(&self, scene: &Scene, c: &mut Checker);
}

impl<P: ObserverParams> DynObserver for P {
    fn info(&self) -> &'static Info {
        &P::INFO
    }
    fn validate(&self, scene: &Scene, c: &mut Checker) {
        ObserverParams::validate(self, scene, c)
    }
}

/// Generic code over every system's concrete parameters (see [`SystemSpec::visit`]).
pub trait SystemVisitor {
    /// What the visit returns.
    type Output;
    /// Visits one entry.
    fn visit<P: SystemParams>(self, p: &P) -> Self::Output;
}

/// [`SystemVisitor`] with mutable access.
pub trait SystemVisitorMut {
    /// What the visit returns.
    type Output;
    /// Visits one entry.
    fn visit<P: SystemParams>(self, p: &mut P) -> Self::Output;
}

/// Generic code over every observer's concrete parameters.
pub trait ObserverVisitor {
    /// What the visit returns.
    type Output;
    /// Visits one entry.
    fn visit<P: ObserverParams>(self, p: &P) -> Self::Output;
}

/// [`ObserverVisitor`] with mutable access.
pub trait ObserverVisitorMut {
    /// What the visit returns.
    type Output;
    /// Visits one entry.
    fn visit<P: ObserverParams>(self, p: &mut P) -> Self::Output;
}

impl SystemSpec {
    /// The name a scene writes.
    pub fn name(&self) -> &'static str {
        self.params().info().name
    }
    /// The parameters of the first system of type `P` in `systems`, if any.
    pub fn find<P: SystemParams>(systems: &[SystemSpec]) -> Option<&P> {
        systems
            .iter()
            .find_map(|s| s.params().as_any().downcast_ref::<P>())
    }
    /// The time step of the integrator among `systems`: the one home of `dt`.
    pub fn time_step_of(systems: &[SystemSpec]) -> Option<f64> {
        systems.iter().find_map(|s| s.params().time_step())
    }
    /// Builds this system for dimension `S`.
    pub fn build<S: Dimension>(&self, ctx: &BuildContext) -> Result<Part<S>, String> {
        struct Build<'a, 'b, S>(&'a BuildContext<'b>, std::marker::PhantomData<S>);
        impl<S: Dimension> SystemVisitor for Build<'_, '_, S> {
            type Output = Result<Part<S>, String>;
            fn visit<P: SystemParams>(self, p: &P) -> Self::Output {
                p.build::<S>(self.0)
            }
        }
        self.visit(Build::<S>(ctx, std::marker::PhantomData))
    }
    /// Sets the time step if this is an integrator; false otherwise.
    pub fn set_time_step(&mut self, dt: f64) -> bool {
        struct Set(f64);
        impl SystemVisitorMut for Set {
            type Output = bool;
            fn visit<P: SystemParams>(self, p: &mut P) -> bool {
                p.set_time_step(self.0)
            }
        }
        self.visit_mut(Set(dt))
    }
    /// Fills in values derived from the rest of the scene's dynamics.
    pub fn resolve(&mut self, dynamics: &[SystemSpec], c: &mut Checker) {
        struct Resolve<'a, 'b, 'c>(&'a [SystemSpec], &'b mut Checker<'c>);
        impl SystemVisitorMut for Resolve<'_, '_, '_> {
            type Output = ();
            fn visit<P: SystemParams>(self, p: &mut P) {
                p.resolve(self.0, self.1)
            }
        }
        self.visit_mut(Resolve(dynamics, c))
    }
}

impl ObserverSpec {
    /// The name a scene writes.
    pub fn name(&self) -> &'static str {
        self.params().info().name
    }
    /// Builds this observer for dimension `S`.
    pub fn build<S: Dimension>(&self, ctx: &BuildContext) -> Box<dyn Observer<S>> {
        struct Build<'a, 'b, S>(&'a BuildContext<'b>, std::marker::PhantomData<S>);
        impl<S: Dimension> ObserverVisitor for Build<'_, '_, S> {
            type Output = Box<dyn Observer<S>>;
            fn visit<P: ObserverParams>(self, p: &P) -> Self::Output {
                p.build::<S>(self.0)
            }
        }
        self.visit(Build::<S>(ctx, std::marker::PhantomData))
    }
    /// Every table any observer writes (`<name>.csv`), in registry order.
    pub fn all_tables() -> impl Iterator<Item = &'static str> {
        Self::tables().map(|t| t.name)
    }
    /// Every table any observer writes, with how it is drawn, in registry order.
    pub fn tables() -> impl Iterator<Item = &'static Table> {
        Self::ENTRIES.iter().flat_map(|e| e.tables.iter())
    }
}

/// A part built for dimension `D`, handed to code generic over `S`: the part itself when
/// `S` is `D`, an error naming both dimensions otherwise. How a system of one dimension (a
/// narrowphase of one shape) is built without a per-system method on the dimension.
pub fn only_in<D: Dimension, S: Dimension>(name: &str, part: Part<D>) -> Result<Part<S>, String> {
    let boxed: Box<dyn Any> = Box::new(part);
    boxed.downcast::<Part<S>>().map(|p| *p).map_err(|_| {
        format!(
            "{name} exists in {}D only, and this is a {}D simulation",
            D::DIM,
            S::DIM
        )
    })
}
