//! The registry: from a resolved scene's names to systems, and the schedule they make.

use crate::init;
use crate::scene::{ObserverSpec, Particles, Resolved, SceneError, SceneErrors, SystemSpec};
use tumble_systems::bodies::Bodies;
use tumble_systems::broadphase::{CellList, NeighborList};
use tumble_systems::components::Spherocylinder;
use tumble_systems::drag::MeanFieldDrag;
use tumble_systems::error::SimError;
use tumble_systems::forces::{ForcePipeline, HarmonicRepulsion, Mobility, Narrowphase, PairLaw};
use tumble_systems::integrate::heun::Heun;
use tumble_systems::narrowphase::spherocylinder::SpineContacts;
use tumble_systems::observe::energy::Energy;
use tumble_systems::observe::nematic::Nematic;
use tumble_systems::observe::rotation::Rotation;
use tumble_systems::observe::stress::Stress;
use tumble_systems::observe::Observer;
use tumble_systems::space::{Space, Space2};
use tumble_systems::system::{Clock, Integrator, State, System, Totals};

/// A state and the schedule that advances and observes it.
pub struct Simulation<S: Space> {
    /// The state.
    pub state: State<S>,
    /// Systems run before the integrator at every step.
    pub systems: Vec<Box<dyn System<S>>>,
    /// The integrator, with its force pipeline.
    pub integrator: Box<dyn Integrator<S>>,
    /// Observers, sampled at the scene's cadence.
    pub observers: Vec<Box<dyn Observer<S>>>,
}

impl<S: Space> Simulation<S> {
    /// Runs the pre-step systems and evaluates forces and velocities of the current state,
    /// so that observers can sample it.
    pub fn prepare(&mut self) -> Result<(), SimError> {
        for s in self.systems.iter_mut() {
            s.run(&mut self.state)?;
        }
        self.integrator.prepare(&mut self.state)
    }

    /// Moves to the next step (after [`prepare`](Self::prepare)).
    pub fn advance(&mut self) -> Result<(), SimError> {
        self.integrator.advance(&mut self.state)
    }

    /// One whole step.
    pub fn step(&mut self) -> Result<(), SimError> {
        self.prepare()?;
        self.advance()
    }

    /// Names of every time-series column the observers write.
    pub fn columns(&self) -> Vec<&'static str> {
        self.observers
            .iter()
            .flat_map(|o| o.columns().iter().copied())
            .collect()
    }
}

/// Any built simulation: the dimension is chosen by the scene's particle shape.
pub enum Model {
    /// 2D.
    Two(Simulation<Space2>),
}

fn observers<S: Space>(specs: &[ObserverSpec]) -> Vec<Box<dyn Observer<S>>> {
    specs
        .iter()
        .map(|o| -> Box<dyn Observer<S>> {
            match o {
                ObserverSpec::Nematic => Box::new(Nematic::<S>::new()),
                ObserverSpec::Rotation => Box::new(Rotation::new()),
                ObserverSpec::Stress => Box::new(Stress::new()),
                ObserverSpec::Energy => Box::new(Energy::new()),
            }
        })
        .collect()
}

/// Builds the simulation a resolved scene describes.
pub fn build(resolved: &Resolved) -> Result<Model, SceneErrors> {
    build_2d(resolved).map(Model::Two)
}

/// Builds a 2D spherocylinder simulation.
pub fn build_2d(resolved: &Resolved) -> Result<Simulation<Space2>, SceneErrors> {
    let scene = &resolved.scene;
    let file = resolved.source.display().to_string();
    let err = |field: &str, message: String| {
        SceneErrors(vec![SceneError {
            file: file.clone(),
            position: None,
            field: field.into(),
            message,
        }])
    };
    let (world, sim_box) = init::spherocylinders(resolved).map_err(|e| SceneErrors(vec![e]))?;
    let bodies =
        Bodies::<Space2>::from_world::<Spherocylinder>(&world).map_err(|m| err("particles", m))?;
    let dynamics = scene.dynamics.clone().unwrap_or_default();

    let mut skin = 0.3;
    let mut systems: Vec<Box<dyn System<Space2>>> = Vec::new();
    let mut narrowphase: Option<Box<dyn Narrowphase<Space2>>> = None;
    let mut laws: Vec<Box<dyn PairLaw<Space2>>> = Vec::new();
    let mut mobility: Option<Box<dyn Mobility<Space2>>> = None;
    let mut dt = None;
    for spec in &dynamics {
        match *spec {
            SystemSpec::CellList { skin: s } => {
                skin = s;
                systems.push(Box::new(CellList));
            }
            SystemSpec::SpineContacts => narrowphase = Some(Box::new(SpineContacts::new())),
            SystemSpec::HarmonicRepulsion { k_e } => {
                laws.push(Box::new(HarmonicRepulsion { stiffness: k_e }))
            }
            SystemSpec::MeanFieldDrag { k_d } => mobility = Some(Box::new(MeanFieldDrag::new(k_d))),
            SystemSpec::Heun { dt: step } => dt = Some(step),
        }
    }
    // Validation guarantees each of these; a missing one here is a bug in the registry.
    let (Some(narrowphase), Some(mobility), Some(dt)) = (narrowphase, mobility, dt) else {
        return Err(err(
            "dynamics",
            "incomplete dynamics (validation should have caught this)".into(),
        ));
    };

    // The minimum image must be unique for every pair in reach, at every strain of the run.
    let max_reach = bodies.reach.iter().cloned().fold(0.0, f64::max);
    let needed = 2.0 * (2.0 * max_reach + skin);
    let end_strain = scene.sim_box.strain_rate() * dt * resolved.steps as f64;
    let narrowest = sim_box
        .geometry(0.0)
        .min_width()
        .min(sim_box.geometry(end_strain).min_width());
    if narrowest <= needed {
        let field = match scene.particles {
            Particles::Bidisperse { .. } => "particles.count",
            Particles::Explicit { .. } => "particles.box_size",
        };
        return Err(err(
            field,
            format!(
                "the box is too narrow ({narrowest:.3}) for particles reaching {max_reach:.3} from their center with skin {skin}: \
                 every side must exceed {needed:.3} throughout the run; use more particles, a larger box or a shorter pure-shear run"
            ),
        ));
    }

    let pipeline = ForcePipeline { narrowphase, laws };
    let mut heun = Heun::new(dt, pipeline, mobility);
    heun.init(&world)
        .map_err(|e| err("dynamics", e.to_string()))?;
    let n = bodies.len();
    let state = State {
        world,
        bodies,
        sim_box,
        clock: Clock { step: 0, dt },
        neighbors: NeighborList::new(skin),
        contacts: tumble_systems::contact::ContactList::new(),
        force: vec![Default::default(); n],
        torque: vec![0.0; n],
        totals: Totals::default(),
    };
    Ok(Simulation {
        state,
        systems,
        integrator: Box::new(heun),
        observers: observers::<Space2>(scene.observers.as_deref().unwrap_or(&[])),
    })
}
