//! Assembly: a world and a box, and the registry's parts in the order the scene lists them,
//! made into a [`Simulation`].
//!
//! The schedule is what the scene says: the broadphase systems run first at every step, then
//! the integrator, whose force pipeline is the narrowphase and the pair laws in the order
//! written, closed by the mobility of overdamped dynamics ([`crate::registry::checks`]
//! refuses any other order).

use crate::dimension::Dimension;
use crate::model::{shape_of, Simulation};
use crate::registry::{BuildContext, IntegratorBuilder, ObserverSpec, Part};
use crate::scene::{Particles, Resolved, SceneError, SceneErrors};
use tumble_systems::bodies::Bodies;
use tumble_systems::broadphase::NeighborList;
use tumble_systems::forces::{ForcePipeline, Mobility, Narrowphase, PairLaw};
use tumble_systems::observe::Observer;
use tumble_systems::sim_box::SimBox;
use tumble_systems::space::{Angular, Space};
use tumble_systems::system::{Clock, State, System, Totals};

/// The parts of a simulation, in the order the scene lists them.
struct Parts<S: Space> {
    systems: Vec<Box<dyn System<S>>>,
    skin: f64,
    narrowphase: Option<Box<dyn Narrowphase<S>>>,
    laws: Vec<Box<dyn PairLaw<S>>>,
    mobility: Option<Box<dyn Mobility<S>>>,
    integrator: Option<IntegratorBuilder<S>>,
}

/// Builds every system of the scene's dynamics, in the order written.
fn parts<S: Dimension>(ctx: &BuildContext) -> Result<Parts<S>, String> {
    let mut parts = Parts {
        systems: Vec::new(),
        skin: crate::registry::system::cell_list::DEFAULT_SKIN,
        narrowphase: None,
        laws: Vec::new(),
        mobility: None,
        integrator: None,
    };
    for spec in ctx.resolved.scene.dynamics.iter().flatten() {
        match spec.build::<S>(ctx)? {
            Part::Broadphase(system, skin) => {
                parts.skin = skin;
                parts.systems.push(system);
            }
            Part::Narrowphase(n) => parts.narrowphase = Some(n),
            Part::PairLaw(law) => parts.laws.push(law),
            Part::Mobility(m) => parts.mobility = Some(m),
            Part::Integrator(make) => parts.integrator = Some(make),
        }
    }
    Ok(parts)
}

/// The simulation of `resolved` on the particles of `world` in `sim_box`.
pub fn assemble<S: Dimension>(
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
    let ctx = BuildContext {
        resolved,
        shape: shape_of(scene),
    };
    let mut world = world;
    let bodies = Bodies::<S>::from_world::<S::Body>(&world).map_err(|m| err("particles", m))?;
    // From here the arrays are the state of record of the motion; the world keeps what each
    // particle is (see the README's Design section for why).
    tumble_systems::bodies::take_dynamics::<S>(&mut world);
    let parts = parts::<S>(&ctx).map_err(|m| err("dynamics", m))?;
    let skin = parts.skin;
    // Validation guarantees a narrowphase of the right dimension and an integrator; a missing
    // one here is a bug in the registry.
    let (Some(narrowphase), Some(make_integrator)) = (parts.narrowphase, parts.integrator) else {
        return Err(err(
            "dynamics",
            "incomplete dynamics (validation should have caught this)".into(),
        ));
    };
    let dt = resolved.dt();
    check_width(resolved, &bodies, &sim_box, skin, dt).map_err(|(f, m)| err(f, m))?;
    let pipeline = ForcePipeline {
        narrowphase,
        laws: parts.laws,
    };
    let integrator =
        make_integrator(pipeline, parts.mobility, &world).map_err(|m| err("dynamics", m))?;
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
        systems: parts.systems,
        integrator,
        observers: observers::<S>(scene.observers.as_deref().unwrap_or(&[]), &ctx),
    })
}

/// The minimum image must be unique for every pair in reach, at every strain of the run.
fn check_width<S: Space>(
    resolved: &Resolved,
    bodies: &Bodies<S>,
    sim_box: &SimBox<S>,
    skin: f64,
    dt: f64,
) -> Result<(), (&'static str, String)> {
    let scene = &resolved.scene;
    let max_reach = bodies.reach.iter().cloned().fold(0.0, f64::max);
    let needed = 2.0 * (2.0 * max_reach + skin);
    let end_strain = scene.sim_box.strain_rate() * dt * resolved.steps as f64;
    let narrowest = sim_box
        .geometry(0.0)
        .min_width()
        .min(sim_box.geometry(end_strain).min_width());
    if narrowest > needed {
        return Ok(());
    }
    let field = match scene.particles {
        Particles::Bidisperse { .. } => "particles.count",
        Particles::Explicit { .. } => "particles.box_size",
    };
    Err((
        field,
        format!(
            "the box is too narrow ({narrowest:.3}) for particles reaching {max_reach:.3} from their center with skin {skin}: \
             every side must exceed {needed:.3} throughout the run; use more particles, a larger box or a shorter pure-shear run"
        ),
    ))
}

/// Fresh observers (no samples) for the observer specs of a scene.
pub fn observers<S: Dimension>(
    specs: &[ObserverSpec],
    ctx: &BuildContext,
) -> Vec<Box<dyn Observer<S>>> {
    specs.iter().map(|o| o.build::<S>(ctx)).collect()
}
