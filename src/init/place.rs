//! Where a bidisperse fill puts its particles: drawn overlapping at the target density, or
//! placed apart at a low density and compressed.

use super::body::{uniform, Body};
use super::Drawn;
use rand_xoshiro::Xoshiro256PlusPlus;
use std::time::{Duration, Instant};
use tumble_systems::bodies::{Bodies, Kinematics};
use tumble_systems::components::{ParticleIndex, Species};
use tumble_systems::forces::{ForcePipeline, HarmonicRepulsion};
use tumble_systems::relax::{Compressed, Compression, Fire, Relaxer};
use tumble_systems::sim_box::{Deformation, Geometry, SimBox};
use tumble_systems::space::{Angular, Space, Vector};

/// A position drawn uniformly in the box (one draw per dimension, x first).
fn random_position<S: Space>(rng: &mut Xoshiro256PlusPlus, sides: S::Vector) -> S::Vector {
    let mut pos = S::Vector::ZERO;
    for k in 0..S::DIM {
        pos.set(k, (uniform(rng) - 0.5) * sides.get(k));
    }
    pos
}

fn alternating_species(k: usize) -> Species {
    if k % 2 == 0 {
        Species::Small
    } else {
        Species::Big
    }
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
/// only pairs without a contact normal. The order of its draws is part of the configuration a
/// seed names: keep it.
pub(super) fn overlapping<B: Body>(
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
pub(super) fn compressed<B: Body>(
    rng: &mut Xoshiro256PlusPlus,
    shapes: &[B; 2],
    n: usize,
    phi: f64,
    sim_box: &SimBox<B::S>,
    quiet: bool,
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
    let report = relax_to(&mut drawn, from, sim_box.sides, phi, quiet).map_err(|e| {
        format!("the compression of the start to phi = {phi} failed: {e}; use `start: Overlapping`")
    })?;
    let worst = report.last.max_overlap;
    if worst > MAX_START_OVERLAP {
        return Err(format!(
            "the compressed start still overlaps by {worst:.3} (1 - xi) at phi = {phi}, more than the \
             {MAX_START_OVERLAP} a relaxed packing keeps: these particles do not pack that densely; lower phi"
        ));
    }
    if worst > DEEP_START_OVERLAP {
        eprintln!(
            "warning: the compressed start overlaps by up to {worst:.3} (1 - xi) at phi = {phi}, \
             deeper than the {DEEP_START_OVERLAP} of a sheared packing: these particles pack that densely only with deep overlaps"
        );
    }
    Ok(drawn)
}

/// Largest overlap `1 - xi` a compressed start may keep: the run's own limit for a relaxed
/// packing.
const MAX_START_OVERLAP: f64 = 0.5;

/// Overlap `1 - xi` beyond that of a sheared packing: a start deeper than this is warned of.
const DEEP_START_OVERLAP: f64 = 0.3;

/// The compression schedule for particles of smallest width `thickness` and smallest mass
/// (area or volume) `mass`.
///
/// Steps shrink pair separations by at most a fifth of the thickness; after each, FIRE runs
/// until no overlap exceeds 2% (or 300 iterations: a jammed packing never gets there), and
/// again while overlaps above a quarter remain. At the target it runs until the overlaps are
/// below 2% or the forces below 1e-6, for at most 2000 iterations. Tuned on rods of alpha = 4
/// and 10 at phi = 0.84: slower schedules lower the largest overlap of a jammed start by a
/// tenth or so, at several times the cost.
fn schedule(thickness: f64, mass: f64) -> Compression {
    let fire = Fire::for_particles(thickness, mass);
    Compression {
        guard: 0.25,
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
    }
}

/// Compresses the placed particles from a still box of sides `from` to one of sides `to`.
/// Every force evaluation goes through the engine's narrowphase, which refuses crossed
/// spines: a compression that returns holds none.
fn relax_to<B: Body>(
    drawn: &mut [Drawn<B>],
    from: <B::S as Space>::Vector,
    to: <B::S as Space>::Vector,
    phi: f64,
    quiet: bool,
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
        spines: drawn
            .iter()
            .map(|d| d.shape.spine())
            .collect::<Option<_>>()
            .unwrap_or_default(),
    };
    let thickness = drawn
        .iter()
        .map(|d| d.shape.thickness())
        .fold(f64::INFINITY, f64::min);
    let mass = drawn
        .iter()
        .map(|d| d.shape.measure())
        .fold(f64::INFINITY, f64::min);
    let plan = schedule(thickness, mass);
    let mut relaxer = Relaxer::new(pipeline, 0.5 * thickness);
    let began = Instant::now();
    let mut told = false;
    let mut progress = |_scale: f64| {
        if !quiet && !told && began.elapsed() > Duration::from_secs(1) {
            told = true;
            eprintln!("compressing the start to phi = {phi} ({n} particles) ...");
        }
    };
    let report = relaxer.compress(&mut bodies, from, to, &plan, &mut progress)?;
    if told {
        eprintln!("start compressed in {:.1} s", began.elapsed().as_secs_f64());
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
