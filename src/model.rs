//! The simulation a scene describes: its state and the schedule that advances and observes
//! it, built in the dimension the scene's particle shape picks ([`build`]: the one dispatch
//! on the dimension) from the registry's entries ([`crate::assemble`]).

use crate::dimension::{dispatch, Dimension, WithDimension};
use crate::scene::{Particles, Resolved, SceneError, SceneErrors, ShapeSpec};
pub use crate::simulation::AnySimulation;
use tumble_systems::error::SimError;
use tumble_systems::observe::Observer;
use tumble_systems::space::{Space, Space2, Space3};
use tumble_systems::system::{Integrator, State, System};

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

/// Builds the simulation a resolved scene describes, in the dimension its shape picks; a
/// start whose compression takes long says so on stderr.
pub fn build(resolved: &Resolved) -> Result<Box<dyn AnySimulation>, SceneErrors> {
    build_with(resolved, false)
}

/// [`build`], saying nothing on the way if `quiet` (`--quiet`, the API); warnings are
/// still printed.
pub fn build_with(resolved: &Resolved, quiet: bool) -> Result<Box<dyn AnySimulation>, SceneErrors> {
    check_memory(resolved)?;
    struct Build<'a>(&'a Resolved, bool);
    impl WithDimension for Build<'_> {
        type Output = Result<Box<dyn AnySimulation>, SceneErrors>;
        fn call<D: Dimension>(self) -> Self::Output {
            Ok(Box::new(build_as_with::<D>(self.0, self.1)?))
        }
    }
    dispatch(&shape_of(&resolved.scene), Build(resolved, quiet))
}

/// Builds the simulation of a resolved scene in dimension `S` (refused for a scene of the
/// other dimension): the typed builder, for code that knows the dimension.
pub fn build_as<S: Dimension>(resolved: &Resolved) -> Result<Simulation<S>, SceneErrors> {
    build_as_with::<S>(resolved, false)
}

/// [`build_as`], saying nothing on the way if `quiet`.
pub fn build_as_with<S: Dimension>(
    resolved: &Resolved,
    quiet: bool,
) -> Result<Simulation<S>, SceneErrors> {
    expect_dimension(resolved, S::DIM)?;
    let (world, sim_box) =
        crate::init::fill::<S::Body>(resolved, quiet).map_err(|e| SceneErrors(vec![e]))?;
    crate::assemble::assemble::<S>(resolved, world, sim_box)
}

/// Builds a 2D spherocylinder simulation ([`build_as`] in 2D).
pub fn build_2d(resolved: &Resolved) -> Result<Simulation<Space2>, SceneErrors> {
    build_as::<Space2>(resolved)
}

/// Builds a 3D ellipsoid simulation ([`build_as`] in 3D).
pub fn build_3d(resolved: &Resolved) -> Result<Simulation<Space3>, SceneErrors> {
    build_as::<Space3>(resolved)
}

/// Rejects a scene whose particle shape is not of dimension `dim`.
fn expect_dimension(resolved: &Resolved, dim: usize) -> Result<(), SceneErrors> {
    let shape = shape_of(&resolved.scene);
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
