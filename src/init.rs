//! Initial configurations: the seeded random bidisperse fill and explicit placement.
//!
//! The generator is Xoshiro256++ (rand_xoshiro) seeded from the scene's `seed` through
//! SplitMix64 (`seed_from_u64`), so a seed names one configuration on every machine.

use crate::scene::{BoxSpec, Particles, Resolved, SceneError, Size};
use glam::DVec2;
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use tumble_systems::components::{
    AngularVelocity, Force, Orientation, ParticleIndex, Position, Species, Spherocylinder, Torque,
    Velocity,
};
use tumble_systems::narrowphase::spine::closest_points;
use tumble_systems::shapes::Shape;
use tumble_systems::sim_box::{Deformation, SimBox};
use tumble_systems::space::{Angle2, Space2};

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
                spawn(
                    &mut world,
                    k,
                    if k % 2 == 0 {
                        Species::Small
                    } else {
                        Species::Big
                    },
                    shape,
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
            for (k, p) in particles.iter().enumerate() {
                let (species, diameter) = match p.size {
                    Size::Small => (Species::Small, 1.0),
                    Size::Big => (Species::Big, *size_ratio),
                    Size::Diameter(d) => (
                        if d > 1.0 {
                            Species::Big
                        } else {
                            Species::Small
                        },
                        d,
                    ),
                };
                let (pos, _) = geom.wrap(DVec2::new(p.position[0], p.position[1]));
                spawn(
                    &mut world,
                    k,
                    species,
                    Spherocylinder::from_alpha(diameter, alpha),
                    pos,
                    Angle2::new(p.angle),
                );
            }
            Ok((world, sim_box))
        }
    }
}

fn spawn(
    world: &mut hecs::World,
    index: usize,
    species: Species,
    shape: Spherocylinder,
    pos: DVec2,
    orient: Angle2,
) {
    world.spawn((
        ParticleIndex(index as u32),
        species,
        shape,
        Position::<Space2>(pos),
        Orientation::<Space2>(orient),
        Velocity::<Space2>(DVec2::ZERO),
        AngularVelocity::<Space2>(0.0),
        Force::<Space2>(DVec2::ZERO),
        Torque::<Space2>(0.0),
    ));
}
