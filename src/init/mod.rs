//! Initial configurations: the seeded bidisperse fill and explicit placement, one generic
//! implementation for 2D spherocylinders and 3D ellipsoids.
//!
//! The generator is Xoshiro256++ (rand_xoshiro) seeded from the scene's `seed` through
//! SplitMix64 (`seed_from_u64`), so a seed names one configuration on every machine.
//!
//! A bidisperse fill starts in one of two ways (the scene's `start`):
//! - `Compressed` (the default): random sequential placement without any overlap in a box
//!   large enough for a low packing fraction, then compression to the scene's `phi` in small
//!   affine steps with a FIRE energy minimisation after each
//!   ([`tumble_systems::relax`]), using the engine's own narrowphase and harmonic force. Pairs
//!   never pass through each other, so the start holds no crossed spines and no overlap
//!   beyond the one the packing needs at that density.
//! - `Overlapping`: random positions and orientations directly at `phi` (only exactly crossing
//!   spines, or coincident 3D centers, are redrawn), for the dynamics to relax.

mod body;
mod place;

pub use body::Body;

use crate::scene::{BoxSpec, Particles, Resolved, SceneError, Size, Start};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use tumble_systems::components::{
    AngularVelocity, BodyInertia, Mass, Orientation, ParticleIndex, Position, Species, Velocity,
};
use tumble_systems::sim_box::{Deformation, Geometry, SimBox};
use tumble_systems::space::{Angular, Space, Vector};

/// The box deformation a scene asks for.
pub fn deformation(spec: &BoxSpec) -> Deformation {
    match *spec {
        BoxSpec::LeesEdwards { strain_rate } => Deformation::SimpleShear { strain_rate },
        BoxSpec::PureShear { strain_rate, .. } => Deformation::PureShear { strain_rate },
        BoxSpec::Still => Deformation::Still,
    }
}

/// One particle before it becomes an entity.
struct Drawn<B: Body> {
    pos: <B::S as Space>::Vector,
    orient: <B::S as Space>::Orientation,
    shape: B,
    species: Species,
}

/// A vector from the first `DIM` numbers of a slice (validated scenes give exactly `DIM`).
fn vector<S: Space>(xs: &[f64]) -> S::Vector {
    let mut v = S::Vector::ZERO;
    for (k, x) in xs.iter().take(S::DIM).enumerate() {
        v.set(k, *x);
    }
    v
}

/// The world of `B` particles a resolved scene places, and its box: explicit particles as
/// given, a bidisperse fill by its `start`. Unless `quiet`, a compression that takes long
/// says so on stderr.
pub fn fill<B: Body>(
    resolved: &Resolved,
    quiet: bool,
) -> Result<(hecs::World, SimBox<B::S>), SceneError> {
    let scene = &resolved.scene;
    let deform = deformation(&scene.sim_box);
    match &scene.particles {
        Particles::Bidisperse { .. } => bidisperse::<B>(resolved, quiet),
        Particles::Explicit {
            shape,
            box_size,
            particles,
            size_ratio,
        } => {
            let alpha = shape.alpha();
            let sim_box = SimBox::<B::S> {
                sides: vector::<B::S>(box_size),
                deformation: deform,
            };
            let geom = sim_box.geometry(0.0);
            let unit = B::sized(1.0, alpha).measure();
            let drawn: Vec<Drawn<B>> = particles
                .iter()
                .map(|p| {
                    let (species, diameter) = species_and_diameter(p.size, *size_ratio);
                    Drawn {
                        pos: geom.wrap(vector::<B::S>(&p.position)).0,
                        orient: B::placed_orientation(p),
                        shape: B::sized(diameter, alpha),
                        species,
                    }
                })
                .collect();
            let mut world = hecs::World::new();
            spawn_all(&mut world, &geom, &drawn, unit, None);
            Ok((world, sim_box))
        }
    }
}

/// The sides of a bidisperse fill's box: volume (area) for packing fraction `phi`, cubic or
/// square, or `aspect` times taller than wide.
fn fill_sides<B: Body>(
    alpha: f64,
    count: usize,
    phi: f64,
    size_ratio: f64,
    aspect: f64,
) -> <B::S as Space>::Vector {
    let (small, big) = (B::sized(1.0, alpha), B::sized(size_ratio, alpha));
    let volume = (count / 2) as f64 * (small.measure() + big.measure());
    let side = B::side_of(volume / phi / aspect);
    let mut sides = <B::S as Space>::splat(side);
    sides.set(1, aspect * side);
    sides
}

/// Equal numbers of small and big particles in a box sized for `phi`, started as the scene's
/// `start` asks.
fn bidisperse<B: Body>(
    resolved: &Resolved,
    quiet: bool,
) -> Result<(hecs::World, SimBox<B::S>), SceneError> {
    let scene = &resolved.scene;
    let Particles::Bidisperse {
        shape,
        count,
        phi,
        size_ratio,
        start,
    } = &scene.particles
    else {
        unreachable!("called for bidisperse fills only")
    };
    let (alpha, n, phi) = (shape.alpha(), *count, *phi);
    let aspect = match scene.sim_box {
        BoxSpec::PureShear { aspect, .. } => aspect.unwrap_or(crate::scene::DEFAULT_ASPECT),
        _ => 1.0,
    };
    let sim_box = SimBox::<B::S> {
        sides: fill_sides::<B>(alpha, n, phi, *size_ratio, aspect),
        deformation: deformation(&scene.sim_box),
    };
    let file = resolved.source.display().to_string();
    let fail = |field: &str, message: String| SceneError {
        file: file.clone(),
        position: None,
        field: field.into(),
        message,
    };
    let fits = |alpha: f64| {
        let sides = fill_sides::<B>(alpha, n, phi, *size_ratio, aspect);
        let width = (0..<B::S as Space>::DIM).fold(f64::INFINITY, |w, k| w.min(sides.get(k)));
        (width, 2.0 * B::sized(*size_ratio, alpha).reach())
    };
    too_long::<B>(fits, alpha, n, phi).map_err(|m| fail("particles.count", m))?;
    let (small, big) = (B::sized(1.0, alpha), B::sized(*size_ratio, alpha));
    let shapes = [small, big];
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(scene.seed);
    let drawn = match start {
        Start::Overlapping => place::overlapping(&mut rng, &shapes, n, &sim_box),
        Start::Compressed => place::compressed(&mut rng, &shapes, n, phi, &sim_box, quiet),
    }
    .map_err(|m| fail("particles.phi", m))?;
    let mut world = hecs::World::new();
    let geom = sim_box.geometry(0.0);
    let slab = 2.0 * big.reach();
    spawn_all(&mut world, &geom, &drawn, small.measure(), Some(slab));
    Ok((world, sim_box))
}

/// Refuses particles too long for their box: a pair in contact must have one nearest image,
/// so the box must be wider than twice the longest contact distance, twice the length of a
/// big particle. `box_at(alpha)` gives the box's narrowest side and that length.
fn too_long<B: Body>(
    box_at: impl Fn(f64) -> (f64, f64),
    alpha: f64,
    n: usize,
    phi: f64,
) -> Result<(), String> {
    let (width, length) = box_at(alpha);
    let fit = |a: f64| {
        let (w, l) = box_at(a);
        2.0 * l < w
    };
    if fit(alpha) {
        return Ok(());
    }
    let noun = B::NOUN;
    let relation = if length >= width {
        "longer than the box"
    } else {
        "longer than half the box"
    };
    // Sides grow as N^(1/d): this many particles give a box a tenth wider than needed, room
    // for the neighbor list's skin.
    let dim = <B::S as Space>::DIM as i32;
    let needed = (n as f64 * (2.2 * length / width).powi(dim)).ceil() as usize;
    let needed = needed.saturating_add(1) / 2 * 2;
    let mut fix = format!("use about {needed} particles or more");
    if fit(0.0) {
        // Largest alpha that fits, by bisection: the length grows faster than the box.
        let (mut lo, mut hi) = (0.0, alpha);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if fit(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        fix += &format!(", or an alpha of at most {:.3}", 0.9 * lo);
    }
    Err(format!(
        "the big {noun} are {length:.4e} long, {relation}: it is {width:.4e} wide with {n} particles at phi = {phi}, \
         and a particle must be shorter than half of it; {fix}"
    ))
}

/// Species and size (cap diameter in 2D, equal-volume sphere diameter in 3D) of a placed
/// particle.
fn species_and_diameter(size: Size, size_ratio: f64) -> (Species, f64) {
    match size {
        Size::Small => (Species::Small, 1.0),
        Size::Big => (Species::Big, size_ratio),
        Size::Diameter(d) => (
            if d > 1.0 {
                Species::Big
            } else {
                Species::Small
            },
            d,
        ),
    }
}

/// Spawns the particles as entities. Masses are proportional to the area (volume), with mass
/// `unit` mapping to 1 (the small species); every particle carries its mass and inertia so
/// that any integrator can be registered. The initial velocity is that of the host flow at
/// the particle's center (no spin): inertial dynamics then starts from the affine profile
/// instead of having to build it up from the boundaries; overdamped dynamics recomputes
/// velocities anyway.
///
/// With `slab`, indices follow space (slabs of that thickness in y, then z, then x): neighbors
/// then sit close in memory, which keeps the contact kernels in cache at large N; under shear
/// the slabs persist (the flow moves particles along x) and only diffusion slowly mixes them.
/// Without it, indices follow the list (explicit placement keeps the user's order).
fn spawn_all<B: Body>(
    world: &mut hecs::World,
    geom: &Geometry<B::S>,
    drawn: &[Drawn<B>],
    unit: f64,
    slab: Option<f64>,
) {
    let mut order: Vec<usize> = (0..drawn.len()).collect();
    if let Some(slab) = slab {
        let sides = geom.sides;
        let layer = |p: <B::S as Space>::Vector, k: usize| -> i64 {
            if k < <B::S as Space>::DIM {
                ((p.get(k) + 0.5 * sides.get(k)) / slab).floor() as i64
            } else {
                0
            }
        };
        order.sort_by(|&a, &b| {
            let (pa, pb) = (drawn[a].pos, drawn[b].pos);
            (layer(pa, 1), layer(pa, 2))
                .cmp(&(layer(pb, 1), layer(pb, 2)))
                .then(pa.get(0).total_cmp(&pb.get(0)))
                .then(a.cmp(&b))
        });
    }
    for (index, &at) in order.iter().enumerate() {
        let d = &drawn[at];
        let mass = d.shape.measure() / unit;
        world.spawn((
            ParticleIndex(index as u32),
            d.species,
            d.shape,
            Mass(mass),
            BodyInertia::<B::S>(d.shape.inertia(mass)),
            Position::<B::S>(d.pos),
            Orientation::<B::S>(d.orient),
            Velocity::<B::S>(geom.flow_velocity(d.pos)),
            AngularVelocity::<B::S>(<<B::S as Space>::Angular as Angular>::ZERO),
        ));
    }
}
