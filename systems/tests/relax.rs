//! The FIRE minimiser and the compression of `tumble_systems::relax` against known minima:
//! a pair pushed apart, a rod pushed off another, a compressed crystal's energy, and packings
//! of disks compressed below and above their jamming density.
use glam::{DQuat, DVec2, DVec3};
use tumble_systems::bodies::{Bodies, Kinematics};
use tumble_systems::components::{Ellipsoid, ParticleIndex, Species, Spherocylinder};
use tumble_systems::forces::ForcePipeline;
use tumble_systems::forces::HarmonicRepulsion;
use tumble_systems::narrowphase::ellipsoid_contacts::PerramWertheim;
use tumble_systems::narrowphase::spherocylinder::SpineContacts;
use tumble_systems::relax::{Compression, Fire, Relaxer};
use tumble_systems::shapes::Shape;
use tumble_systems::space::{Angle2, Space2, Space3};

/// A relaxer and bodies for spherocylinders `(diameter, alpha, position, angle)`.
fn rods(list: &[(f64, f64, DVec2, f64)]) -> (Relaxer<Space2>, Bodies<Space2>) {
    let shapes: Vec<Spherocylinder> = list
        .iter()
        .map(|&(d, a, _, _)| Spherocylinder::from_alpha(d, a))
        .collect();
    let mut world = hecs::World::new();
    for (k, s) in shapes.iter().enumerate() {
        world.spawn((ParticleIndex(k as u32), *s));
    }
    let mut pipeline = ForcePipeline::<Space2> {
        narrowphase: Box::new(SpineContacts::new()),
        laws: vec![Box::new(HarmonicRepulsion { stiffness: 1.0 })],
    };
    pipeline.init(&world).unwrap();
    let n = list.len();
    let bodies = Bodies {
        kin: Kinematics {
            pos: list.iter().map(|p| p.2).collect(),
            orient: list.iter().map(|p| Angle2::new(p.3)).collect(),
            vel: vec![DVec2::ZERO; n],
            omega: vec![0.0; n],
        },
        species: vec![Species::Small; n],
        reach: shapes.iter().map(|s| s.reach()).collect(),
        measure: shapes.iter().map(|s| s.measure()).collect(),
        spines: shapes.iter().map(|s| s.spine().unwrap()).collect(),
    };
    (Relaxer::new(pipeline, 0.3), bodies)
}

fn tight(max_iterations: usize) -> Fire {
    Fire {
        force_tolerance: 1e-11,
        max_iterations,
        ..Fire::for_particles(1.0, std::f64::consts::FRAC_PI_4)
    }
}

/// Mass-weighted center (masses are the areas): pair forces are equal and opposite and
/// FIRE's moves keep the total momentum zero, so it stays put.
fn center(b: &Bodies<Space2>) -> DVec2 {
    let m: f64 = b.measure.iter().sum();
    b.kin
        .pos
        .iter()
        .zip(&b.measure)
        .fold(DVec2::ZERO, |a, (p, w)| a + *p * *w)
        / m
}

/// FIRE's inertia carries a pair somewhat past contact once its force vanishes: any
/// separation at or beyond contact is a minimum.
#[test]
fn overlapping_disks_end_apart_about_their_center() {
    let dir = DVec2::new(0.6, 0.8);
    let (mut relaxer, mut bodies) = rods(&[
        (1.0, 0.0, DVec2::new(0.3, -0.2), 0.0),
        (1.4, 0.0, DVec2::new(0.3, -0.2) + dir * 0.5, 0.0),
    ]);
    let sides = DVec2::splat(10.0);
    relaxer.evaluate(&bodies, sides).unwrap();
    let before = relaxer.energy();
    // d_ij = 1.2, r = 0.5: U = (1/2)(1 - 0.5/1.2)^2.
    assert!((before - 0.5 * (0.7f64 / 1.2).powi(2)).abs() < 1e-14);
    let c0 = center(&bodies);
    let m = relaxer
        .minimise(&mut bodies, sides, &tight(10_000))
        .unwrap();
    assert!(m.converged, "{m:?}");
    let r = bodies.kin.pos[1] - bodies.kin.pos[0];
    assert!(r.length() >= 1.2 && r.length() < 1.4, "{}", r.length());
    assert!(
        r.normalize().dot(dir) > 1.0 - 1e-12,
        "moved along the normal"
    );
    assert!((center(&bodies) - c0).length() < 1e-12);
    assert!(m.energy < 1e-20 && m.max_overlap < 1e-9);
}

#[test]
fn a_rod_resting_on_another_is_pushed_off_without_passing_through() {
    // A T: the lower end of the vertical rod 0.3 above the horizontal one's spine.
    let (mut relaxer, mut bodies) = rods(&[
        (1.0, 4.0, DVec2::ZERO, 0.0),
        (
            1.0,
            2.0,
            DVec2::new(0.5, 1.3),
            std::f64::consts::FRAC_PI_2 + 0.1,
        ),
    ]);
    let sides = DVec2::splat(20.0);
    let m = relaxer
        .minimise(&mut bodies, sides, &tight(20_000))
        .unwrap();
    assert!(m.converged, "{m:?}");
    assert!(m.energy < 1e-20, "{m:?}");
    let (lower, upper) = (&bodies.kin, 1);
    let axis = lower.orient[upper].axis;
    let ends = [lower.pos[upper] + axis * 1.0, lower.pos[upper] - axis * 1.0];
    // The standing rod ends above the lying one, both ends, at no less than contact.
    for e in ends {
        assert!(e.y - lower.pos[0].y > 1.0 - 1e-6, "{e:?}");
    }
}

/// Equal disks on a triangular lattice of spacing `a`, `cols` by `rows`, each moved by up to
/// `jitter` in x and y, in the periodic box that fits the lattice.
fn lattice(a: f64, cols: usize, rows: usize, jitter: f64) -> (Vec<(f64, f64, DVec2, f64)>, DVec2) {
    let h = a * 3f64.sqrt() / 2.0;
    let sides = DVec2::new(a * cols as f64, h * rows as f64);
    let mut x: u64 = 0x2545_f491_4f6c_dd1d;
    let mut unif = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut list = Vec::new();
    for r in 0..rows {
        for c in 0..cols {
            let p = DVec2::new(
                (c as f64 + 0.5 * (r % 2) as f64) * a - 0.5 * sides.x,
                r as f64 * h - 0.5 * sides.y,
            );
            list.push((
                1.0,
                0.0,
                p + DVec2::new(unif(), unif()) * (2.0 * jitter),
                0.0,
            ));
        }
    }
    (list, sides)
}

#[test]
fn a_compressed_crystal_relaxes_to_its_known_energy() {
    // Every disk of a triangular lattice at spacing a < D touches six neighbors, three
    // pairs per disk, each at U = (1/2)(1 - a)^2: a jammed state with known energy.
    let a = 0.95;
    let (list, sides) = lattice(a, 8, 8, 0.02);
    let (mut relaxer, mut bodies) = rods(&list);
    relaxer.evaluate(&bodies, sides).unwrap();
    let exact = 64.0 * 3.0 * 0.5 * (1.0 - a) * (1.0 - a);
    assert!(relaxer.energy() > exact * 1.05, "the jitter costs energy");
    let m = relaxer
        .minimise(&mut bodies, sides, &tight(20_000))
        .unwrap();
    assert!(m.converged, "{m:?}");
    assert!(
        (m.energy - exact).abs() < 1e-9 * exact,
        "{} vs {exact}",
        m.energy
    );
    assert_eq!(relaxer.contacts.len(), 64 * 3);
}

#[test]
fn compression_below_and_above_jamming() {
    // Bidisperse disks placed apart on a loose lattice, compressed. Below the jamming
    // density (0.84 for these disks) the minimum has no overlap; above it, it has.
    for (phi, jammed) in [(0.78, false), (0.9, true)] {
        let (mut list, sides) = lattice(2.0, 12, 12, 0.1);
        for (k, p) in list.iter_mut().enumerate() {
            p.0 = if (k * 7) % 2 == 0 { 1.0 } else { 1.4 };
        }
        let (mut relaxer, mut bodies) = rods(&list);
        let area: f64 = bodies.measure.iter().sum();
        let to = sides * (area / (phi * sides.x * sides.y)).sqrt();
        let fire = Fire::for_particles(1.0, std::f64::consts::FRAC_PI_4);
        let plan = Compression {
            max_step: 0.02,
            max_shift: 0.2,
            between: Fire {
                overlap_tolerance: 0.02,
                max_iterations: 300,
                ..fire
            },
            last: Fire {
                force_tolerance: 1e-9,
                max_iterations: 20_000,
                ..fire
            },
            guard: 0.25,
        };
        let mut scales = Vec::new();
        let done = relaxer
            .compress(&mut bodies, sides, to, &plan, &mut |s| scales.push(s))
            .unwrap();
        assert_eq!(done.steps, scales.len());
        assert!(scales.windows(2).all(|w| w[1] < w[0]) && *scales.last().unwrap() == 1.0);
        let per_particle = done.last.energy / 144.0;
        if jammed {
            assert!(per_particle > 1e-4, "phi {phi}: {:?}", done.last);
            assert!(done.last.max_overlap < 0.2, "phi {phi}: {:?}", done.last);
        } else {
            assert!(per_particle < 1e-15, "phi {phi}: {:?}", done.last);
        }
        assert!(done.last.converged, "phi {phi}: {:?}", done.last);
    }
}

#[test]
fn overlapping_ellipsoids_end_apart() {
    let shape = Ellipsoid::from_alpha(1.0, 1.0);
    let mut world = hecs::World::new();
    for k in 0..2 {
        world.spawn((ParticleIndex(k), shape));
    }
    let mut pipeline = ForcePipeline::<Space3> {
        narrowphase: Box::new(PerramWertheim::new()),
        laws: vec![Box::new(HarmonicRepulsion { stiffness: 1.0 })],
    };
    pipeline.init(&world).unwrap();
    let mut bodies = Bodies::<Space3> {
        kin: Kinematics {
            pos: vec![DVec3::ZERO, DVec3::new(0.5, 0.3, -0.1)],
            orient: vec![DQuat::from_rotation_z(0.4), DQuat::from_rotation_y(1.1)],
            vel: vec![DVec3::ZERO; 2],
            omega: vec![DVec3::ZERO; 2],
        },
        species: vec![Species::Small; 2],
        reach: vec![shape.reach(); 2],
        measure: vec![shape.measure(); 2],
        spines: Vec::new(),
    };
    let mut relaxer = Relaxer::new(pipeline, 0.3);
    let sides = DVec3::splat(10.0);
    relaxer.evaluate(&bodies, sides).unwrap();
    assert!(relaxer.energy() > 0.01);
    let fire = Fire {
        force_tolerance: 1e-11,
        max_iterations: 20_000,
        ..Fire::for_particles(2.0 * shape.semi_axes.y, shape.measure())
    };
    let m = relaxer.minimise(&mut bodies, sides, &fire).unwrap();
    assert!(m.converged && m.energy < 1e-18, "{m:?}");
    // At contact or a little beyond: the Perram-Wertheim factor of the pair.
    let ai = tumble_systems::narrowphase::ellipsoid::inverse_shape_matrix(
        bodies.kin.orient[0],
        shape.semi_axes,
    );
    let aj = tumble_systems::narrowphase::ellipsoid::inverse_shape_matrix(
        bodies.kin.orient[1],
        shape.semi_axes,
    );
    let pw = tumble_systems::narrowphase::ellipsoid::perram_wertheim(
        bodies.kin.pos[0],
        ai,
        bodies.kin.pos[1],
        aj,
    );
    assert!(pw.delta >= 1.0 && pw.delta < 1.2, "{}", pw.delta);
}

/// Long rods placed apart at random angles and compressed to phi = 0.8 (near their jamming
/// density) settle with small overlaps only by turning along their torques: translations
/// alone leave overlaps of about half a diameter, as does a turn of the wrong sign.
#[test]
fn compressed_rods_turn_into_place() {
    let (mut list, sides) = lattice(7.0, 8, 8, 0.1);
    for (k, p) in list.iter_mut().enumerate() {
        p.0 = if k % 2 == 0 { 1.0 } else { 1.4 };
        p.1 = 4.0;
        p.3 = 2.4 * k as f64;
    }
    let (mut relaxer, mut bodies) = rods(&list);
    relaxer.evaluate(&bodies, sides).unwrap();
    assert_eq!(relaxer.energy(), 0.0, "placed apart");
    let area: f64 = bodies.measure.iter().sum();
    let to = sides * (area / (0.8 * sides.x * sides.y)).sqrt();
    let fire = Fire::for_particles(1.0, std::f64::consts::FRAC_PI_4 + 4.0);
    let plan = Compression {
        max_step: 0.02,
        max_shift: 0.2,
        between: Fire {
            overlap_tolerance: 0.02,
            max_iterations: 300,
            ..fire
        },
        last: Fire {
            overlap_tolerance: 0.02,
            max_iterations: 2000,
            ..fire
        },
        guard: 0.25,
    };
    let done = relaxer
        .compress(&mut bodies, sides, to, &plan, &mut |_| {})
        .unwrap();
    assert!(done.last.max_overlap < 0.1, "{done:?}");
}
