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
            let mut drawn: Vec<Drawn<Spherocylinder>> = Vec::with_capacity(n);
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
                drawn.push(Drawn {
                    pos,
                    orient,
                    shape,
                    species: alternating_species(k),
                });
            }
            spawn_all(&mut world, &geom, &drawn, unit, Some(2.0 * big.reach()));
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
            let drawn: Vec<Drawn<Spherocylinder>> = particles
                .iter()
                .map(|p| {
                    let (species, diameter) = species_and_diameter(p.size, *size_ratio);
                    Drawn {
                        pos: geom.wrap(DVec2::new(p.position[0], p.position[1])).0,
                        orient: Angle2::new(p.angle),
                        shape: Spherocylinder::from_alpha(diameter, alpha),
                        species,
                    }
                })
                .collect();
            spawn_all(&mut world, &geom, &drawn, unit, None);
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

/// A particle shape with the inertia of its dimension's rigid body.
trait Body: Shape {
    /// The dimension it lives in.
    type S: Space;
    /// Moment(s) of inertia at mass `mass`.
    fn inertia(&self, mass: f64) -> <Self::S as Space>::Inertia;
}

impl Body for Spherocylinder {
    type S = Space2;
    fn inertia(&self, mass: f64) -> f64 {
        self.moment_of_inertia(mass)
    }
}

impl Body for Ellipsoid {
    type S = Space3;
    fn inertia(&self, mass: f64) -> DVec3 {
        self.principal_inertia(mass)
    }
}

/// One particle before it becomes an entity.
struct Drawn<B: Body> {
    pos: <B::S as Space>::Vector,
    orient: <B::S as Space>::Orientation,
    shape: B,
    species: Species,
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
            Force::<B::S>(<<B::S as Space>::Vector as Vector>::ZERO),
            Torque::<B::S>(<<B::S as Space>::Angular as Angular>::ZERO),
        ));
    }
}

fn alternating_species(k: usize) -> Species {
    if k % 2 == 0 {
        Species::Small
    } else {
        Species::Big
    }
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
            let mut drawn: Vec<Drawn<Ellipsoid>> = Vec::with_capacity(n);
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
                drawn.push(Drawn {
                    pos,
                    orient,
                    shape,
                    species: alternating_species(k),
                });
            }
            spawn_all(&mut world, &geom, &drawn, unit, Some(2.0 * big.reach()));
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
            let drawn: Vec<Drawn<Ellipsoid>> = particles
                .iter()
                .map(|p| {
                    let (species, diameter) = species_and_diameter(p.size, *size_ratio);
                    let axis = p
                        .axis
                        .as_ref()
                        .map(|a| DVec3::new(a[0], a[1], a[2]).normalize())
                        .unwrap_or(DVec3::X);
                    Drawn {
                        pos: geom
                            .wrap(DVec3::new(p.position[0], p.position[1], p.position[2]))
                            .0,
                        orient: DQuat::from_rotation_arc(DVec3::X, axis),
                        shape: Ellipsoid::from_alpha(diameter, alpha),
                        species,
                    }
                })
                .collect();
            spawn_all(&mut world, &geom, &drawn, unit, None);
            Ok((world, sim_box))
        }
    }
}
