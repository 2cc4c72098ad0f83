//! The registry: from a resolved scene's names to systems, and the schedule they make.

use crate::init;
use crate::scene::{
    ObserverSpec, Particles, Resolved, SceneError, SceneErrors, ShapeSpec, SystemSpec,
};
use tumble_systems::bodies::Bodies;
use tumble_systems::broadphase::{CellList, NeighborList};
use tumble_systems::components::{Ellipsoid, Spherocylinder};
use tumble_systems::damping::ContactDamping;
use tumble_systems::drag::MeanFieldDrag;
use tumble_systems::error::SimError;
use tumble_systems::forces::{ForcePipeline, HarmonicRepulsion, Mobility, Narrowphase, PairLaw};
use tumble_systems::integrate::heun::Heun;
use tumble_systems::integrate::verlet::VelocityVerlet;
use tumble_systems::narrowphase::ellipsoid_contacts::PerramWertheim;
use tumble_systems::narrowphase::spherocylinder::SpineContacts;
use tumble_systems::observe::contact_angles::ContactAngles;
use tumble_systems::observe::density::DensityCorrelation;
use tumble_systems::observe::energy::Energy;
use tumble_systems::observe::nematic::Nematic;
use tumble_systems::observe::rotation::Rotation;
use tumble_systems::observe::spectrum::Spectrum;
use tumble_systems::observe::stress::Stress;
use tumble_systems::observe::Observer;
use tumble_systems::shapes::Shape;
use tumble_systems::sim_box::SimBox;
use tumble_systems::space::{Angular, Space, Space2, Space3};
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
    /// 2D spherocylinders.
    Two(Simulation<Space2>),
    /// 3D ellipsoids.
    Three(Simulation<Space3>),
}

/// Fresh observers (no samples) for the observer specs of a scene whose particles have `shape`.
pub fn observers<S: Space>(specs: &[ObserverSpec], shape: &ShapeSpec) -> Vec<Box<dyn Observer<S>>> {
    specs
        .iter()
        .map(|o| -> Box<dyn Observer<S>> {
            match *o {
                ObserverSpec::Nematic => Box::new(Nematic::<S>::new()),
                ObserverSpec::Rotation => Box::new(Rotation::new()),
                ObserverSpec::Stress => Box::new(Stress::new()),
                ObserverSpec::Energy => Box::new(Energy::new()),
                ObserverSpec::ContactAngles { bins } => {
                    // Big and small share the shape up to scale, so one surface serves both.
                    let (surface, range) = match *shape {
                        ShapeSpec::Spherocylinder { alpha } => (
                            Spherocylinder::from_alpha(1.0, alpha).surface_by_polar_angle(bins),
                            std::f64::consts::TAU,
                        ),
                        ShapeSpec::Ellipsoid { alpha } => (
                            Ellipsoid::from_alpha(1.0, alpha).surface_by_polar_angle(bins),
                            std::f64::consts::PI,
                        ),
                    };
                    Box::new(ContactAngles::<S>::new(surface, range))
                }
                ObserverSpec::Spectrum => Box::new(Spectrum::<S>::new()),
                ObserverSpec::DensityCorrelation { layer } => {
                    Box::new(DensityCorrelation::<S>::new(layer))
                }
            }
        })
        .collect()
}

/// A generous estimate of the memory one particle costs while running: the world's
/// components, the working arrays and the integrator's copies of them (about 1 kB), plus
/// neighbor pairs and contacts (tens per particle, up to 200 bytes each).
pub const BYTES_PER_PARTICLE: u64 = 8 << 10;

/// Bytes the operating system says are available (`MemAvailable` in /proc/meminfo), if known.
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb.saturating_mul(1024))
}

/// Refuses a scene whose particles would not fit in the memory the machine has, before
/// anything is allocated for them.
fn check_memory(resolved: &Resolved) -> Result<(), SceneErrors> {
    let n = match &resolved.scene.particles {
        Particles::Bidisperse { count, .. } => *count,
        Particles::Explicit { particles, .. } => particles.len(),
    } as u64;
    let need = n.saturating_mul(BYTES_PER_PARTICLE);
    if let Some(have) = available_memory() {
        if need > have {
            return Err(SceneErrors(vec![SceneError {
                file: resolved.source.display().to_string(),
                position: None,
                field: "particles.count".into(),
                message: format!(
                    "{n} particles need about {} MB, more than the {} MB this machine has available: use fewer particles",
                    need >> 20,
                    have >> 20
                ),
            }]));
        }
    }
    Ok(())
}

/// The particle shape of a scene.
pub fn shape_of(scene: &crate::scene::Scene) -> ShapeSpec {
    match &scene.particles {
        Particles::Bidisperse { shape, .. } | Particles::Explicit { shape, .. } => *shape,
    }
}

/// Builds the simulation a resolved scene describes.
pub fn build(resolved: &Resolved) -> Result<Model, SceneErrors> {
    check_memory(resolved)?;
    let shape = match &resolved.scene.particles {
        Particles::Bidisperse { shape, .. } | Particles::Explicit { shape, .. } => *shape,
    };
    match shape.dim() {
        2 => build_2d(resolved).map(Model::Two),
        _ => build_3d(resolved).map(Model::Three),
    }
}

/// The systems that exist in one dimension only; the registry asks the dimension for them.
trait DimensionSystems: Space {
    /// The narrowphase a spec names, if it is one of this dimension's.
    fn narrowphase(spec: &SystemSpec) -> Option<Box<dyn Narrowphase<Self>>>;
    /// The mobility a spec names, if it is one of this dimension's.
    fn mobility(spec: &SystemSpec) -> Option<Box<dyn Mobility<Self>>>;
}

impl DimensionSystems for Space2 {
    fn narrowphase(spec: &SystemSpec) -> Option<Box<dyn Narrowphase<Space2>>> {
        match spec {
            SystemSpec::SpineContacts => Some(Box::new(SpineContacts::new())),
            _ => None,
        }
    }
    fn mobility(spec: &SystemSpec) -> Option<Box<dyn Mobility<Space2>>> {
        match *spec {
            SystemSpec::MeanFieldDrag { k_d } => Some(Box::new(MeanFieldDrag::new(k_d))),
            _ => None,
        }
    }
}

impl DimensionSystems for Space3 {
    fn narrowphase(spec: &SystemSpec) -> Option<Box<dyn Narrowphase<Space3>>> {
        match spec {
            SystemSpec::PerramWertheim => Some(Box::new(PerramWertheim::new())),
            _ => None,
        }
    }
    fn mobility(_spec: &SystemSpec) -> Option<Box<dyn Mobility<Space3>>> {
        None
    }
}

/// Rejects a scene whose particle shape is not of dimension `dim`.
fn expect_dimension(resolved: &Resolved, dim: usize) -> Result<(), SceneErrors> {
    let shape = match &resolved.scene.particles {
        Particles::Bidisperse { shape, .. } | Particles::Explicit { shape, .. } => *shape,
    };
    if shape.dim() == dim {
        return Ok(());
    }
    Err(SceneErrors(vec![SceneError {
        file: resolved.source.display().to_string(),
        position: None,
        field: "particles.shape".into(),
        message: format!(
            "a {dim}D simulation was asked for, but the scene's shape is {}D: use `build`, which picks the dimension",
            shape.dim()
        ),
    }]))
}

/// Builds a 2D spherocylinder simulation.
pub fn build_2d(resolved: &Resolved) -> Result<Simulation<Space2>, SceneErrors> {
    expect_dimension(resolved, 2)?;
    let (world, sim_box) = init::spherocylinders(resolved).map_err(|e| SceneErrors(vec![e]))?;
    assemble::<Space2, Spherocylinder>(resolved, world, sim_box)
}

/// Builds a 3D ellipsoid simulation.
pub fn build_3d(resolved: &Resolved) -> Result<Simulation<Space3>, SceneErrors> {
    expect_dimension(resolved, 3)?;
    let (world, sim_box) = init::ellipsoids(resolved).map_err(|e| SceneErrors(vec![e]))?;
    assemble::<Space3, Ellipsoid>(resolved, world, sim_box)
}

/// The integrator a scene names, before its pipeline is attached.
enum Scheme {
    Heun(f64),
    Verlet(f64),
}

fn assemble<S: DimensionSystems, Sh: Shape>(
    resolved: &Resolved,
    world: hecs::World,
    sim_box: SimBox<S>,
) -> Result<Simulation<S>, SceneErrors> {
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
    let bodies = Bodies::<S>::from_world::<Sh>(&world).map_err(|m| err("particles", m))?;
    let dynamics = scene.dynamics.clone().unwrap_or_default();

    let mut skin = 0.3;
    let mut systems: Vec<Box<dyn System<S>>> = Vec::new();
    let mut narrowphase: Option<Box<dyn Narrowphase<S>>> = None;
    let mut laws: Vec<Box<dyn PairLaw<S>>> = Vec::new();
    let mut mobility: Option<Box<dyn Mobility<S>>> = None;
    let mut scheme = None;
    for spec in &dynamics {
        match *spec {
            SystemSpec::CellList { skin: s } => {
                skin = s;
                systems.push(Box::new(CellList));
            }
            SystemSpec::SpineContacts | SystemSpec::PerramWertheim => {
                narrowphase = S::narrowphase(spec);
            }
            SystemSpec::MeanFieldDrag { .. } => mobility = S::mobility(spec),
            SystemSpec::HarmonicRepulsion { k_e } => {
                laws.push(Box::new(HarmonicRepulsion { stiffness: k_e }))
            }
            SystemSpec::ContactDamping { k_d, .. } => laws.push(Box::new(ContactDamping {
                k_d: k_d.unwrap_or(f64::NAN),
            })),
            SystemSpec::Heun { dt } => scheme = Some(Scheme::Heun(dt)),
            SystemSpec::VelocityVerlet { dt } => scheme = Some(Scheme::Verlet(dt)),
        }
    }
    // Validation guarantees a narrowphase of the right dimension and an integrator; a missing
    // one here is a bug in the registry.
    let (Some(narrowphase), Some(scheme)) = (narrowphase, scheme) else {
        return Err(err(
            "dynamics",
            "incomplete dynamics (validation should have caught this)".into(),
        ));
    };
    let dt = match scheme {
        Scheme::Heun(dt) | Scheme::Verlet(dt) => dt,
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
    let integrator: Box<dyn Integrator<S>> = match scheme {
        Scheme::Heun(dt) => {
            let Some(mobility) = mobility else {
                return Err(err(
                    "dynamics",
                    "Heun needs a mobility (validation should have caught this)".into(),
                ));
            };
            let mut heun = Heun::new(dt, pipeline, mobility);
            heun.init(&world)
                .map_err(|e| err("dynamics", e.to_string()))?;
            Box::new(heun)
        }
        Scheme::Verlet(dt) => {
            let mut verlet = VelocityVerlet::new(dt, pipeline);
            verlet
                .init(&world)
                .map_err(|e| err("dynamics", e.to_string()))?;
            Box::new(verlet)
        }
    };
    let n = bodies.len();
    let state = State {
        world,
        bodies,
        sim_box,
        clock: Clock { step: 0, dt },
        neighbors: NeighborList::new(skin),
        contacts: tumble_systems::contact::ContactList::new(),
        force: vec![Default::default(); n],
        torque: vec![S::Angular::ZERO; n],
        totals: Totals::default(),
    };
    Ok(Simulation {
        state,
        systems,
        integrator,
        observers: observers::<S>(scene.observers.as_deref().unwrap_or(&[]), &shape_of(scene)),
    })
}
