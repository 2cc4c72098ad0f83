//! Initial configurations: the seeded random bidisperse fill and explicit placement.
//!
//! The generator is Xoshiro256++ (rand_xoshiro) seeded from the scene's `seed` through
//! SplitMix64 (`seed_from_u64`), so a seed names one configuration on every machine.

use crate::scene::{BoxSpec, Particles, Resolved, SceneError, Size};
use glam::{DQuat, DVec2, DVec3};
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use tumble_systems::components::{
    AngularVelocity, BodyInertia, Ellipsoid, Force, Mass, Orientation, ParticleIndex, Position,
    Species, Spherocylinder, Torque, Velocity,
};
use tumble_systems::narrowphase::spine::closest_points;
use tumble_systems::shapes::Shape;
use tumble_systems::sim_box::{Deformation, Geometry, SimBox};
use tumble_systems::space::{Angle2, Angular, Space, Space2, Space3, Vector};

/// Index order for particles drawn at `positions` (box centred, sides `sides`): slabs of
/// thickness `slab` in y, then in z, then x. Neighbors then sit close in memory, which keeps
/// the contact kernels in cache at large N; under shear the slabs persist (the flow moves
/// particles along x) and only diffusion slowly mixes them.
fn locality_order(positions: &[DVec3], slab: f64, sides: DVec3) -> Vec<usize> {
    let key = |p: DVec3| {
        (
            ((p.y + 0.5 * sides.y) / slab).floor() as i64,
            ((p.z + 0.5 * sides.z) / slab).floor() as i64,
        )
    };
    let mut order: Vec<usize> = (0..positions.len()).collect();
    order.sort_by(|&a, &b| {
        let (pa, pb) = (positions[a], positions[b]);
        key(pa)
            .cmp(&key(pb))
            .then(pa.x.total_cmp(&pb.x))
            .then(a.cmp(&b))
    });
    order
}

/// A uniform double in `[0, 1)` from the top 53 bits.
fn uniform(rng: &mut Xoshiro256PlusPlus) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Spines closer than this at insertion are redrawn: exactly crossing spines have no normal.
const MIN_SPINE_DISTANCE: f64 = 1e-6;

/// The box deformation a scene asks for.
pub fn deformation(spec: &BoxSpec) -> Deformation {
    match *spec {
        BoxSpec::LeesEdwards { strain_rate } => Deformation::SimpleShear { strain_rate },
        BoxSpec::PureShear { strain_rate, .. } => Deformation::PureShear { strain_rate },
        BoxSpec::Still => Deformation::Still,
    }
}

/// A 2D world of spherocylinders and its box, from a resolved scene.
pub fn spherocylinders(resolved: &Resolved) -> Result<(hecs::World, SimBox<Space2>), SceneError> {
    let scene = &resolved.scene;
    let fail = |field: &str, message: String| SceneError {
        file: resolved.source.display().to_string(),
        position: None,
        field: field.into(),
        message,
    };
    let mut world = hecs::World::new();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(scene.seed);
    let deform = deformation(&scene.sim_box);
    match &scene.particles {
        Particles::Bidisperse {
            shape,
            count,
            phi,
            size_ratio,
        } => {
            let alpha = shape.alpha();
            let small = Spherocylinder::from_alpha(1.0, alpha);
            let big = Spherocylinder::from_alpha(*size_ratio, alpha);
            let n = *count;
            let area = (n / 2) as f64 * (small.measure() + big.measure());
            let box_area = area / phi;
            let aspect = match scene.sim_box {
                BoxSpec::PureShear { aspect, .. } => aspect.unwrap_or(crate::scene::DEFAULT_ASPECT),
                _ => 1.0,
            };
            let lx = (box_area / aspect).sqrt();
            let sides = DVec2::new(lx, aspect * lx);
            let mut placed: Vec<(DVec2, DVec2, Spherocylinder)> = Vec::with_capacity(n);
            let mut drawn: Vec<(DVec2, Angle2, Spherocylinder, usize)> = Vec::with_capacity(n);
            let unit = small.measure();
            let sim_box = SimBox::<Space2> {
                sides,
                deformation: deform,
            };
            let geom = sim_box.geometry(0.0);
            for k in 0..n {
                let shape = if k % 2 == 0 { small } else { big };
                let mut tries = 0;
                let (pos, theta) = loop {
                    let pos = DVec2::new(
                        (uniform(&mut rng) - 0.5) * sides.x,
                        (uniform(&mut rng) - 0.5) * sides.y,
                    );
                    let theta = std::f64::consts::PI * uniform(&mut rng);
                    let axis = Angle2::new(theta).axis;
                    let crossing = placed.iter().any(|(p, a, s)| {
                        let (d, _) = geom.min_image(pos - *p);
                        let reach = shape.reach() + s.reach();
                        d.length_squared() < reach * reach
                            && closest_points(
                                DVec2::ZERO,
                                axis,
                                0.5 * shape.spine_length,
                                -d,
                                *a,
                                0.5 * s.spine_length,
                            )
                            .dist2
                                < MIN_SPINE_DISTANCE * MIN_SPINE_DISTANCE
                    });
                    if !crossing {
                        break (pos, theta);
                    }
                    tries += 1;
                    if tries > 1000 {
                        return Err(fail(
                            "particles.phi",
                            format!("could not place particle {k} without crossing spines after 1000 tries: lower phi"),
                        ));
                    }
                };
                let orient = Angle2::new(theta);
                placed.push((pos, orient.axis, shape));
                drawn.push((pos, orient, shape, k));
            }
            for (rank, &at) in locality_order(
                &drawn.iter().map(|d| d.0.extend(0.0)).collect::<Vec<_>>(),
                2.0 * big.reach(),
                sides.extend(0.0),
            )
            .iter()
            .enumerate()
            {
                let (pos, orient, shape, k) = drawn[at];
                let mass = shape.measure() / unit;
                spawn::<Space2, _>(
                    &mut world,
                    &geom,
                    rank,
                    if k % 2 == 0 {
                        Species::Small
                    } else {
                        Species::Big
                    },
                    (shape, mass, shape.moment_of_inertia(mass)),
                    pos,
                    orient,
                );
            }
            Ok((world, sim_box))
        }
        Particles::Explicit {
            shape,
            box_size,
            particles,
            size_ratio,
        } => {
            let alpha = shape.alpha();
            let sides = DVec2::new(box_size[0], box_size[1]);
            let sim_box = SimBox::<Space2> {
                sides,
                deformation: deform,
            };
            let geom = sim_box.geometry(0.0);
            let unit = Spherocylinder::from_alpha(1.0, alpha).measure();
            for (k, p) in particles.iter().enumerate() {
                let (species, diameter) = species_and_diameter(p.size, *size_ratio);
                let (pos, _) = geom.wrap(DVec2::new(p.position[0], p.position[1]));
                let shape = Spherocylinder::from_alpha(diameter, alpha);
                let mass = shape.measure() / unit;
                spawn::<Space2, _>(
                    &mut world,
                    &geom,
                    k,
                    species,
                    (shape, mass, shape.moment_of_inertia(mass)),
                    pos,
                    Angle2::new(p.angle),
                );
            }
            Ok((world, sim_box))
        }
    }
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

/// Spawns one particle entity. Masses are proportional to the area (volume), the small
/// species having mass 1; every particle carries its mass and inertia so that any integrator
/// can be registered. The initial velocity is that of the host flow at the particle's center
/// (no spin): inertial dynamics then starts from the affine profile instead of having to
/// build it up from the boundaries; overdamped dynamics recomputes velocities anyway.
fn spawn<S: Space, Sh: Shape>(
    world: &mut hecs::World,
    geom: &Geometry<S>,
    index: usize,
    species: Species,
    (shape, mass, inertia): (Sh, f64, S::Inertia),
    pos: S::Vector,
    orient: S::Orientation,
) {
    world.spawn((
        ParticleIndex(index as u32),
        species,
        shape,
        Mass(mass),
        BodyInertia::<S>(inertia),
        Position::<S>(pos),
        Orientation::<S>(orient),
        Velocity::<S>(geom.flow_velocity(pos)),
        AngularVelocity::<S>(S::Angular::ZERO),
        Force::<S>(S::Vector::ZERO),
        Torque::<S>(S::Angular::ZERO),
    ));
}

/// A uniformly random rotation (Shoemake's method): uniform on SO(3), so the symmetry axis is
/// uniform on the sphere.
fn random_rotation(rng: &mut Xoshiro256PlusPlus) -> DQuat {
    let (u1, u2, u3) = (uniform(rng), uniform(rng), uniform(rng));
    let tau = std::f64::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    DQuat::from_xyzw(
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
        b * (tau * u3).cos(),
    )
    .normalize()
}

/// Centers closer than this at insertion are redrawn: coincident ellipsoid centers have no
/// contact normal.
const MIN_CENTER_DISTANCE: f64 = 1e-6;

/// A 3D world of prolate ellipsoids and its cubic box, from a resolved scene.
pub fn ellipsoids(resolved: &Resolved) -> Result<(hecs::World, SimBox<Space3>), SceneError> {
    let scene = &resolved.scene;
    let fail = |field: &str, message: String| SceneError {
        file: resolved.source.display().to_string(),
        position: None,
        field: field.into(),
        message,
    };
    let mut world = hecs::World::new();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(scene.seed);
    let deform = deformation(&scene.sim_box);
    match &scene.particles {
        Particles::Bidisperse {
            shape,
            count,
            phi,
            size_ratio,
        } => {
            let alpha = shape.alpha();
            let small = Ellipsoid::from_alpha(1.0, alpha);
            let big = Ellipsoid::from_alpha(*size_ratio, alpha);
            let n = *count;
            let volume = (n / 2) as f64 * (small.measure() + big.measure());
            let side = (volume / phi).cbrt();
            let sim_box = SimBox::<Space3> {
                sides: DVec3::splat(side),
                deformation: deform,
            };
            let geom = sim_box.geometry(0.0);
            let unit = small.measure();
            let mut placed: Vec<DVec3> = Vec::with_capacity(n);
            let mut drawn: Vec<(DVec3, DQuat, Ellipsoid, usize)> = Vec::with_capacity(n);
            for k in 0..n {
                let shape = if k % 2 == 0 { small } else { big };
                let mut tries = 0;
                let pos = loop {
                    let pos = DVec3::new(
                        (uniform(&mut rng) - 0.5) * side,
                        (uniform(&mut rng) - 0.5) * side,
                        (uniform(&mut rng) - 0.5) * side,
                    );
                    let clash = placed.iter().any(|p| {
                        geom.min_image(pos - *p).0.length_squared()
                            < MIN_CENTER_DISTANCE * MIN_CENTER_DISTANCE
                    });
                    if !clash {
                        break pos;
                    }
                    tries += 1;
                    if tries > 1000 {
                        return Err(fail(
                            "particles.phi",
                            format!("could not place particle {k} away from the others after 1000 tries: lower phi"),
                        ));
                    }
                };
                let orient = random_rotation(&mut rng);
                placed.push(pos);
                drawn.push((pos, orient, shape, k));
            }
            for (rank, &at) in locality_order(&placed, 2.0 * big.reach(), DVec3::splat(side))
                .iter()
                .enumerate()
            {
                let (pos, orient, shape, k) = drawn[at];
                let mass = shape.measure() / unit;
                spawn::<Space3, _>(
                    &mut world,
                    &geom,
                    rank,
                    if k % 2 == 0 {
                        Species::Small
                    } else {
                        Species::Big
                    },
                    (shape, mass, shape.principal_inertia(mass)),
                    pos,
                    orient,
                );
            }
            Ok((world, sim_box))
        }
        Particles::Explicit {
            shape,
            box_size,
            particles,
            size_ratio,
        } => {
            let alpha = shape.alpha();
            let sim_box = SimBox::<Space3> {
                sides: DVec3::new(box_size[0], box_size[1], box_size[2]),
                deformation: deform,
            };
            let geom = sim_box.geometry(0.0);
            let unit = Ellipsoid::from_alpha(1.0, alpha).measure();
            for (k, p) in particles.iter().enumerate() {
                let (species, diameter) = species_and_diameter(p.size, *size_ratio);
                let (pos, _) = geom.wrap(DVec3::new(p.position[0], p.position[1], p.position[2]));
                let axis = p
                    .axis
                    .as_ref()
                    .map(|a| DVec3::new(a[0], a[1], a[2]).normalize())
                    .unwrap_or(DVec3::X);
                let shape = Ellipsoid::from_alpha(diameter, alpha);
                let mass = shape.measure() / unit;
                spawn::<Space3, _>(
                    &mut world,
                    &geom,
                    k,
                    species,
                    (shape, mass, shape.principal_inertia(mass)),
                    pos,
                    DQuat::from_rotation_arc(DVec3::X, axis),
                );
            }
            Ok((world, sim_box))
        }
    }
}
