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

use crate::scene::{BoxSpec, Particles, Placed, Resolved, SceneError, Size, Start};
use glam::{DQuat, DVec2, DVec3};
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use std::time::{Duration, Instant};
use tumble_systems::bodies::{Bodies, Kinematics};
use tumble_systems::components::{
    AngularVelocity, BodyInertia, Ellipsoid, Force, Mass, Orientation, ParticleIndex, Position,
    Species, Spherocylinder, Torque, Velocity,
};
use tumble_systems::forces::{ForcePipeline, HarmonicRepulsion, Narrowphase};
use tumble_systems::narrowphase::ellipsoid::{inverse_shape_matrix, perram_wertheim};
use tumble_systems::narrowphase::ellipsoid_contacts::PerramWertheim;
use tumble_systems::narrowphase::spherocylinder::SpineContacts;
use tumble_systems::narrowphase::spine::closest_points;
use tumble_systems::relax::{Compressed, Compression, Fire, Relaxer};
use tumble_systems::shapes::Shape;
use tumble_systems::sim_box::{Deformation, Geometry, SimBox};
use tumble_systems::space::{Angle2, Angular, Space, Space2, Space3, Vector};

/// A uniform double in `[0, 1)` from the top 53 bits.
fn uniform(rng: &mut Xoshiro256PlusPlus) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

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
    fill::<Spherocylinder>(resolved)
}

/// A 3D world of prolate ellipsoids and its box, from a resolved scene.
pub fn ellipsoids(resolved: &Resolved) -> Result<(hecs::World, SimBox<Space3>), SceneError> {
    fill::<Ellipsoid>(resolved)
}

/// A particle shape of one dimension: what the fill needs to draw, test and spawn it.
pub trait Body: Shape + Send + Sync {
    /// The dimension it lives in.
    type S: Space;
    /// The shape at size `diameter` (cap diameter in 2D, equal-volume sphere diameter in 3D)
    /// and asphericity `alpha`.
    fn sized(diameter: f64, alpha: f64) -> Self;
    /// Moment(s) of inertia at mass `mass`.
    fn inertia(&self, mass: f64) -> <Self::S as Space>::Inertia;
    /// Smallest width.
    fn thickness(&self) -> f64;
    /// Side of a cube (square) of volume (area) `volume`.
    fn side_of(volume: f64) -> f64;
    /// A uniformly random orientation (axis uniform on the circle or sphere).
    fn random_orientation(rng: &mut Xoshiro256PlusPlus) -> <Self::S as Space>::Orientation;
    /// The orientation of an explicitly placed particle.
    fn placed_orientation(p: &Placed) -> <Self::S as Space>::Orientation;
    /// Overlap coordinate `xi` (contact below 1) of `a` at the origin and `b` at `-d`.
    fn xi(
        a: (&Self, &<Self::S as Space>::Orientation),
        b: (&Self, &<Self::S as Space>::Orientation),
        d: <Self::S as Space>::Vector,
    ) -> f64;
    /// The engine's narrowphase for this shape.
    fn narrowphase() -> Box<dyn Narrowphase<Self::S>>;
    /// Whether the overlapping start draws the orientation with every trial position (its
    /// rejection test needs it) or once the position is accepted.
    const ORIENTATION_PER_TRIAL: bool;
    /// The overlapping start's rejection test: a pair without a contact normal.
    fn degenerate(
        a: (&Self, &<Self::S as Space>::Orientation),
        b: (&Self, &<Self::S as Space>::Orientation),
        d: <Self::S as Space>::Vector,
    ) -> bool;
}

/// Spines closer than this at insertion are redrawn: exactly crossing spines have no normal.
const MIN_SPINE_DISTANCE: f64 = 1e-6;

/// Centers closer than this at insertion are redrawn: coincident ellipsoid centers have no
/// contact normal.
const MIN_CENTER_DISTANCE: f64 = 1e-6;

impl Body for Spherocylinder {
    type S = Space2;
    fn sized(diameter: f64, alpha: f64) -> Self {
        Spherocylinder::from_alpha(diameter, alpha)
    }
    fn inertia(&self, mass: f64) -> f64 {
        self.moment_of_inertia(mass)
    }
    fn thickness(&self) -> f64 {
        self.diameter
    }
    fn side_of(volume: f64) -> f64 {
        volume.sqrt()
    }
    fn random_orientation(rng: &mut Xoshiro256PlusPlus) -> Angle2 {
        Angle2::new(std::f64::consts::PI * uniform(rng))
    }
    fn placed_orientation(p: &Placed) -> Angle2 {
        Angle2::new(p.angle)
    }
    fn xi(a: (&Self, &Angle2), b: (&Self, &Angle2), d: DVec2) -> f64 {
        let c = closest_points(
            DVec2::ZERO,
            a.1.axis,
            0.5 * a.0.spine_length,
            -d,
            b.1.axis,
            0.5 * b.0.spine_length,
        );
        c.dist2.sqrt() / (0.5 * (a.0.diameter + b.0.diameter))
    }
    fn narrowphase() -> Box<dyn Narrowphase<Space2>> {
        Box::new(SpineContacts::new())
    }
    const ORIENTATION_PER_TRIAL: bool = true;
    fn degenerate(a: (&Self, &Angle2), b: (&Self, &Angle2), d: DVec2) -> bool {
        let reach = a.0.reach() + b.0.reach();
        d.length_squared() < reach * reach
            && closest_points(
                DVec2::ZERO,
                a.1.axis,
                0.5 * a.0.spine_length,
                -d,
                b.1.axis,
                0.5 * b.0.spine_length,
            )
            .dist2
                < MIN_SPINE_DISTANCE * MIN_SPINE_DISTANCE
    }
}

impl Body for Ellipsoid {
    type S = Space3;
    fn sized(diameter: f64, alpha: f64) -> Self {
        Ellipsoid::from_alpha(diameter, alpha)
    }
    fn inertia(&self, mass: f64) -> DVec3 {
        self.principal_inertia(mass)
    }
    fn thickness(&self) -> f64 {
        2.0 * self.semi_axes.min_element()
    }
    fn side_of(volume: f64) -> f64 {
        volume.cbrt()
    }
    fn random_orientation(rng: &mut Xoshiro256PlusPlus) -> DQuat {
        random_rotation(rng)
    }
    fn placed_orientation(p: &Placed) -> DQuat {
        let axis = p
            .axis
            .as_ref()
            .map(|a| DVec3::new(a[0], a[1], a[2]).normalize())
            .unwrap_or(DVec3::X);
        DQuat::from_rotation_arc(DVec3::X, axis)
    }
    fn xi(a: (&Self, &DQuat), b: (&Self, &DQuat), d: DVec3) -> f64 {
        let ai = inverse_shape_matrix(*a.1, a.0.semi_axes);
        let bi = inverse_shape_matrix(*b.1, b.0.semi_axes);
        perram_wertheim(DVec3::ZERO, ai, -d, bi).delta
    }
    fn narrowphase() -> Box<dyn Narrowphase<Space3>> {
        Box::new(PerramWertheim::new())
    }
    const ORIENTATION_PER_TRIAL: bool = false;
    fn degenerate(_a: (&Self, &DQuat), _b: (&Self, &DQuat), d: DVec3) -> bool {
        d.length_squared() < MIN_CENTER_DISTANCE * MIN_CENTER_DISTANCE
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

fn fill<B: Body>(resolved: &Resolved) -> Result<(hecs::World, SimBox<B::S>), SceneError> {
    let scene = &resolved.scene;
    let deform = deformation(&scene.sim_box);
    let mut world = hecs::World::new();
    match &scene.particles {
        Particles::Bidisperse {
            shape,
            count,
            phi,
            size_ratio,
            start,
        } => {
            let alpha = shape.alpha();
            let (small, big) = (B::sized(1.0, alpha), B::sized(*size_ratio, alpha));
            let n = *count;
            let volume = (n / 2) as f64 * (small.measure() + big.measure());
            let aspect = match scene.sim_box {
                BoxSpec::PureShear { aspect, .. } => aspect.unwrap_or(crate::scene::DEFAULT_ASPECT),
                _ => 1.0,
            };
            let side = B::side_of(volume / phi / aspect);
            let mut sides = <B::S as Space>::splat(side);
            sides.set(1, aspect * side);
            let sim_box = SimBox::<B::S> {
                sides,
                deformation: deform,
            };
            let fail = |message: String| SceneError {
                file: resolved.source.display().to_string(),
                position: None,
                field: "particles.phi".into(),
                message,
            };
            fits_in_box(resolved, &big, &sim_box, n)?;
            let shapes = [small, big];
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(scene.seed);
            let drawn = match start {
                Start::Overlapping => overlapping(&mut rng, &shapes, n, &sim_box).map_err(fail)?,
                Start::Compressed => {
                    compressed(&mut rng, &shapes, n, *phi, &sim_box).map_err(fail)?
                }
            };
            let geom = sim_box.geometry(0.0);
            spawn_all(
                &mut world,
                &geom,
                &drawn,
                small.measure(),
                Some(2.0 * big.reach()),
            );
            Ok((world, sim_box))
        }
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
            spawn_all(&mut world, &geom, &drawn, unit, None);
            Ok((world, sim_box))
        }
    }
}

/// Refuses particles longer than the box allows: a pair in contact must have one nearest
/// image, so every side must exceed twice the largest contact distance `4 reach`.
fn fits_in_box<B: Body>(
    resolved: &Resolved,
    big: &B,
    sim_box: &SimBox<B::S>,
    n: usize,
) -> Result<(), SceneError> {
    let geom = sim_box.geometry(0.0);
    let width = geom.min_width();
    let length = 2.0 * big.reach();
    if 2.0 * length < width {
        return Ok(());
    }
    // Sides grow as N^(1/d): this many particles give a box twice the length, plus a margin
    // for the neighbor-list skin.
    let dim = <B::S as Space>::DIM as i32;
    let needed = (n as f64 * (2.0 * length * 1.1 / width).powi(dim)).ceil();
    let needed = (needed as usize).div_ceil(2) * 2;
    Err(SceneError {
        file: resolved.source.display().to_string(),
        position: None,
        field: "particles.count".into(),
        message: format!(
            "the big particles are {length:.4e} long, but the box is only {width:.4e} wide at this count and phi: \
             a particle must be shorter than half the box; use more particles (about {needed} or more) or a smaller alpha"
        ),
    })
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

fn alternating_species(k: usize) -> Species {
    if k % 2 == 0 {
        Species::Small
    } else {
        Species::Big
    }
}

/// A position drawn uniformly in the box (one draw per dimension, x first).
fn random_position<S: Space>(rng: &mut Xoshiro256PlusPlus, sides: S::Vector) -> S::Vector {
    let mut pos = S::Vector::ZERO;
    for k in 0..S::DIM {
        pos.set(k, (uniform(rng) - 0.5) * sides.get(k));
    }
    pos
}

/// Cells of side at least `cell` over the box, for finding the placed particles near a
/// trial one without looking at all of them.
struct Grid<S: Space> {
    geom: Geometry<S>,
    dims: [usize; 3],
    cells: Vec<Vec<u32>>,
}

impl<S: Space> Grid<S> {
    fn new(geom: Geometry<S>, cell: f64) -> Self {
        let mut dims = [1usize; 3];
        for (k, dim) in dims.iter_mut().enumerate().take(S::DIM) {
            let c = (geom.sides.get(k) / cell).floor();
            // Fewer than three cells: neighbors on both sides would be the same cell.
            *dim = if c >= 3.0 { c.min(1024.0) as usize } else { 1 };
        }
        let total = dims.iter().product();
        Grid {
            geom,
            dims,
            cells: vec![Vec::new(); total],
        }
    }

    fn coords(&self, r: S::Vector) -> [usize; 3] {
        let mut c = [0usize; 3];
        for (k, ck) in c.iter_mut().enumerate().take(S::DIM) {
            let s = r.get(k) * self.geom.inv_sides.get(k) + 0.5;
            let s = s - s.floor();
            *ck = ((s * self.dims[k] as f64) as usize).min(self.dims[k] - 1);
        }
        c
    }

    fn flat(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }

    fn insert(&mut self, r: S::Vector, k: u32) {
        let at = self.flat(self.coords(r));
        self.cells[at].push(k);
    }

    /// Whether `test` holds for any particle in the cells around `r`.
    fn any(&self, r: S::Vector, mut test: impl FnMut(u32) -> bool) -> bool {
        let c = self.coords(r);
        let span = |k: usize| -> std::ops::RangeInclusive<isize> {
            if self.dims[k] >= 3 {
                -1..=1
            } else {
                0..=0
            }
        };
        for dz in span(2) {
            for dy in span(1) {
                for dx in span(0) {
                    let mut at = [0usize; 3];
                    for (k, d) in [dx, dy, dz].into_iter().enumerate() {
                        at[k] = (c[k] as isize + d).rem_euclid(self.dims[k] as isize) as usize;
                    }
                    if self.cells[self.flat(at)].iter().any(|&j| test(j)) {
                        return true;
                    }
                }
            }
        }
        false
    }
}

/// Tries per particle before a fill gives up.
const TRIES: usize = 1000;

/// The overlapping start: random positions and orientations at the target density, redrawing
/// only pairs without a contact normal. Draws exactly as it always has, so a seed keeps its
/// configuration.
fn overlapping<B: Body>(
    rng: &mut Xoshiro256PlusPlus,
    shapes: &[B; 2],
    n: usize,
    sim_box: &SimBox<B::S>,
) -> Result<Vec<Drawn<B>>, String> {
    let geom = sim_box.geometry(0.0);
    let mut grid = Grid::new(geom, 2.0 * shapes[1].reach());
    let mut drawn: Vec<Drawn<B>> = Vec::with_capacity(n);
    for k in 0..n {
        let shape = shapes[k % 2];
        let mut tries = 0;
        let (pos, orient) = loop {
            let pos = random_position::<B::S>(rng, geom.sides);
            let trial = B::ORIENTATION_PER_TRIAL.then(|| B::random_orientation(rng));
            let probe = trial.unwrap_or_default();
            let clash = grid.any(pos, |j| {
                let other = &drawn[j as usize];
                let (d, _) = geom.min_image(pos - other.pos);
                B::degenerate((&shape, &probe), (&other.shape, &other.orient), d)
            });
            if !clash {
                break (pos, trial);
            }
            tries += 1;
            if tries > TRIES {
                return Err(format!(
                    "could not place particle {k} away from the others after {TRIES} tries: lower phi, or use `start: Compressed`"
                ));
            }
        };
        let orient = orient.unwrap_or_else(|| B::random_orientation(rng));
        grid.insert(pos, k as u32);
        drawn.push(Drawn {
            pos,
            orient,
            shape,
            species: alternating_species(k),
        });
    }
    Ok(drawn)
}

/// Packing fraction of the random sequential placement a compressed start begins from:
/// well below the jamming limit of random sequential placement (0.547 for disks, 0.38 for
/// spheres, lower for long particles), so that placement rarely needs many tries.
fn placement_fraction(dim: usize) -> f64 {
    if dim == 2 {
        0.35
    } else {
        0.25
    }
}

/// Random sequential placement without overlap in a box of `sides`; `None` if some particle
/// found no free spot.
fn place_apart<B: Body>(
    rng: &mut Xoshiro256PlusPlus,
    shapes: &[B; 2],
    n: usize,
    sides: <B::S as Space>::Vector,
) -> Option<Vec<Drawn<B>>> {
    let geom = SimBox::<B::S> {
        sides,
        deformation: Deformation::Still,
    }
    .geometry(0.0);
    let mut grid = Grid::new(geom, 2.0 * shapes[1].reach());
    let mut drawn: Vec<Drawn<B>> = Vec::with_capacity(n);
    for k in 0..n {
        let shape = shapes[k % 2];
        let mut placed = false;
        for _ in 0..TRIES {
            let pos = random_position::<B::S>(rng, sides);
            let orient = B::random_orientation(rng);
            let clash = grid.any(pos, |j| {
                let other = &drawn[j as usize];
                let (d, _) = geom.min_image(pos - other.pos);
                let reach = shape.reach() + other.shape.reach();
                d.length_squared() < reach * reach
                    && B::xi((&shape, &orient), (&other.shape, &other.orient), d) < 1.0
            });
            if !clash {
                grid.insert(pos, k as u32);
                drawn.push(Drawn {
                    pos,
                    orient,
                    shape,
                    species: alternating_species(k),
                });
                placed = true;
                break;
            }
        }
        if !placed {
            return None;
        }
    }
    Some(drawn)
}

/// The compressed start: placement without overlap at a low packing fraction, then
/// compression to `phi` with minimisations in between.
fn compressed<B: Body>(
    rng: &mut Xoshiro256PlusPlus,
    shapes: &[B; 2],
    n: usize,
    phi: f64,
    sim_box: &SimBox<B::S>,
) -> Result<Vec<Drawn<B>>, String> {
    let dim = <B::S as Space>::DIM;
    let mut dilute = placement_fraction(dim).min(phi);
    let mut drawn = loop {
        let scale = (phi / dilute).powf(1.0 / dim as f64);
        if let Some(d) = place_apart(rng, shapes, n, sim_box.sides * scale) {
            break d;
        }
        // Long particles jam early in random placement: begin more dilute.
        dilute *= 0.7;
        if dilute < 1e-3 {
            return Err(format!(
                "could not place {n} particles without overlap even at packing fraction {:.1e}: \
                 use `start: Overlapping`, or fewer or shorter particles",
                dilute / 0.7
            ));
        }
    };
    let from = sim_box.sides * (phi / dilute).powf(1.0 / dim as f64);
    let report = relax_to(&mut drawn, from, sim_box.sides, phi).map_err(|e| {
        format!("the compression of the start to phi = {phi} failed: {e}; use `start: Overlapping`")
    })?;
    if report.last.max_overlap > MAX_START_OVERLAP {
        return Err(format!(
            "the compressed start still overlaps by {:.3} (1 - xi) at phi = {phi}, more than the {MAX_START_OVERLAP} \
             a sheared packing has: this shape does not pack that densely; lower phi",
            report.last.max_overlap
        ));
    }
    Ok(drawn)
}

/// Largest overlap `1 - xi` a compressed start may keep.
const MAX_START_OVERLAP: f64 = 0.3;

/// Compresses the placed particles from a still box of sides `from` to one of sides `to`.
fn relax_to<B: Body>(
    drawn: &mut [Drawn<B>],
    from: <B::S as Space>::Vector,
    to: <B::S as Space>::Vector,
    phi: f64,
) -> Result<Compressed, tumble_systems::SimError> {
    let mut shapes = hecs::World::new();
    for (k, d) in drawn.iter().enumerate() {
        shapes.spawn((ParticleIndex(k as u32), d.shape));
    }
    let mut pipeline = ForcePipeline {
        narrowphase: B::narrowphase(),
        laws: vec![Box::new(HarmonicRepulsion { stiffness: 1.0 })],
    };
    pipeline.init(&shapes)?;
    let n = drawn.len();
    let mut bodies = Bodies::<B::S> {
        kin: Kinematics {
            pos: drawn.iter().map(|d| d.pos).collect(),
            orient: drawn.iter().map(|d| d.orient).collect(),
            vel: vec![<B::S as Space>::Vector::ZERO; n],
            omega: vec![<<B::S as Space>::Angular as Angular>::ZERO; n],
        },
        species: drawn.iter().map(|d| d.species).collect(),
        reach: drawn.iter().map(|d| d.shape.reach()).collect(),
        measure: drawn.iter().map(|d| d.shape.measure()).collect(),
    };
    let thickness = drawn
        .iter()
        .map(|d| d.shape.thickness())
        .fold(f64::INFINITY, f64::min);
    let mass = drawn
        .iter()
        .map(|d| d.shape.measure())
        .fold(f64::INFINITY, f64::min);
    let fire = Fire::for_particles(thickness, mass);
    let plan = Compression {
        max_step: 0.02,
        max_shift: 0.2 * thickness,
        between: Fire {
            force_tolerance: 1e-4,
            overlap_tolerance: 0.02,
            stall: 1e-2,
            max_iterations: 300,
            ..fire
        },
        last: Fire {
            force_tolerance: 1e-6,
            overlap_tolerance: 0.02,
            stall: 1e-3,
            max_iterations: 2000,
            ..fire
        },
    };
    let mut relaxer = Relaxer::new(pipeline, 0.5 * thickness);
    let began = Instant::now();
    let mut told = false;
    let mut progress = |_scale: f64| {
        if !told && began.elapsed() > Duration::from_secs(1) {
            told = true;
            eprintln!("compressing the start to phi = {phi} ({n} particles) ...");
        }
    };
    let report = relaxer.compress(&mut bodies, from, to, &plan, &mut progress)?;
    if std::env::var_os("TUMBLE_START_DEBUG").is_some() {
        eprintln!(
            "start: {} steps, {} iterations, last {:?}, {:.2} s",
            report.steps,
            report.iterations,
            report.last,
            began.elapsed().as_secs_f64()
        );
    }
    for (d, (pos, orient)) in drawn
        .iter_mut()
        .zip(bodies.kin.pos.iter().zip(&bodies.kin.orient))
    {
        d.pos = *pos;
        d.orient = *orient;
    }
    Ok(report)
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
