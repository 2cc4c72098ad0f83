//! Physics checks of the inertial model: 3D prolate ellipsoids with collisional damping and
//! velocity Verlet, and the same systems swapped into 2D.
//!
//! Every check compares with something the code does not compute itself: conservation laws,
//! closed forms (damped-oscillator restitution, torque-free precession), finite differences of
//! the energy, and symmetries (Lees-Edwards images, Galilean boosts). Each tolerance is far
//! below the change a wrong sign, factor or frame would make.

use glam::{DQuat, DVec2, DVec3};
use std::path::Path;
use tumble::model::{build_2d, build_3d, Simulation};
use tumble_systems::components::{BodyInertia, Mass, ParticleIndex};
use tumble_systems::space::{Space, Space2, Space3};

// ---------------------------------------------------------------------------------------------
// Helpers.

fn sim3(text: &str) -> Simulation<Space3> {
    let resolved = tumble::scene::parse(text, Path::new("test.ron")).expect("valid scene");
    build_3d(&resolved).expect("builds")
}

fn sim2(text: &str) -> Simulation<Space2> {
    let resolved = tumble::scene::parse(text, Path::new("test.ron")).expect("valid scene");
    build_2d(&resolved).expect("builds")
}

/// Masses and body-frame inertias, in particle order.
fn inertias<S: Space>(sim: &Simulation<S>) -> (Vec<f64>, Vec<S::Inertia>) {
    let mut rows: Vec<(u32, f64, S::Inertia)> = sim
        .state
        .world
        .query::<(&ParticleIndex, &Mass, &BodyInertia<S>)>()
        .iter()
        .map(|(i, m, inertia)| (i.0, m.0, inertia.0))
        .collect();
    rows.sort_by_key(|r| r.0);
    (
        rows.iter().map(|r| r.1).collect(),
        rows.iter().map(|r| r.2).collect(),
    )
}

/// Linear momentum, angular momentum about the origin (orbital plus spin) and kinetic energy
/// (translational plus rotational) of a 3D state whose positions have not been wrapped.
fn mechanics3(sim: &Simulation<Space3>) -> (DVec3, DVec3, f64) {
    let (m, inertia) = inertias(sim);
    let kin = &sim.state.bodies.kin;
    let (mut p, mut l, mut ke) = (DVec3::ZERO, DVec3::ZERO, 0.0);
    for k in 0..kin.pos.len() {
        let spin = Space3::angular_momentum(&inertia[k], &kin.orient[k], kin.omega[k]);
        p += kin.vel[k] * m[k];
        l += kin.pos[k].cross(kin.vel[k] * m[k]) + spin;
        ke += 0.5 * m[k] * kin.vel[k].length_squared() + 0.5 * kin.omega[k].dot(spin);
    }
    (p, l, ke)
}

/// The same in 2D (angular momentum is its z component).
fn mechanics2(sim: &Simulation<Space2>) -> (DVec2, f64, f64) {
    let (m, inertia) = inertias(sim);
    let kin = &sim.state.bodies.kin;
    let (mut p, mut l, mut ke) = (DVec2::ZERO, 0.0, 0.0);
    for k in 0..kin.pos.len() {
        p += kin.vel[k] * m[k];
        l += m[k] * kin.pos[k].perp_dot(kin.vel[k]) + inertia[k] * kin.omega[k];
        ke += 0.5 * m[k] * kin.vel[k].length_squared()
            + 0.5 * inertia[k] * kin.omega[k] * kin.omega[k];
    }
    (p, l, ke)
}

/// A two-ellipsoid scene in a still box large enough that nothing crosses a boundary.
fn pair3(alpha: f64, sizes: [&str; 2], damping: &str, dt: f64) -> String {
    format!(
        "(particles: Explicit(shape: Ellipsoid(alpha: {alpha}), box_size: [30.0, 30.0, 30.0],
            particles: [(size: {}, position: [-1.0, 0.0, 0.0]), (size: {}, position: [1.0, 0.0, 0.0])]),
          box: Still,
          dynamics: [CellList(skin: 0.3), PerramWertheim, HarmonicRepulsion(k_e: 1.0), {damping},
                     VelocityVerlet(dt: {dt})],
          run: (duration: Steps(10)))",
        sizes[0], sizes[1]
    )
}

/// An off-center collision of a small and a big ellipsoid, both spinning.
fn oblique_collision(damping: &str, dt: f64) -> Simulation<Space3> {
    let mut sim = sim3(&pair3(0.5, ["Small", "Big"], damping, dt));
    let kin = &mut sim.state.bodies.kin;
    kin.pos[0] = DVec3::new(-1.1, 0.25, 0.1);
    kin.pos[1] = DVec3::new(0.9, -0.1, -0.05);
    kin.orient[0] = DQuat::from_euler(glam::EulerRot::ZYX, 0.4, -0.3, 1.0);
    kin.orient[1] = DQuat::from_euler(glam::EulerRot::ZYX, -1.2, 0.7, 0.2);
    kin.vel[0] = DVec3::new(0.3, 0.0, 0.05);
    kin.vel[1] = DVec3::new(-0.2, 0.02, 0.0);
    kin.omega[0] = DVec3::new(0.1, -0.2, 0.3);
    kin.omega[1] = DVec3::new(0.0, 0.1, -0.15);
    sim
}

/// Runs `steps` steps; returns how many of them ended with the pair in contact.
fn run_counting_contacts<S: Space>(sim: &mut Simulation<S>, steps: usize) -> usize {
    let mut touching = 0;
    for _ in 0..steps {
        sim.step().expect("step");
        touching += usize::from(!sim.state.contacts.is_empty());
    }
    touching
}

// ---------------------------------------------------------------------------------------------
// Two-body collisions.

#[test]
fn oblique_collision_conserves_momentum_and_angular_momentum() {
    for damping in ["ContactDamping(k_d: 0.5)", "ContactDamping(k_d: 0.0)"] {
        let mut sim = oblique_collision(damping, 0.05);
        let (p0, l0, ke0) = mechanics3(&sim);
        let touching = run_counting_contacts(&mut sim, 300);
        let (p1, l1, ke1) = mechanics3(&sim);
        assert!(
            touching > 20,
            "{damping}: the bodies must collide ({touching} steps)"
        );
        assert!(sim.state.contacts.is_empty(), "{damping}: and separate");
        // The collision exchanged momentum and spin for real...
        let v0 = sim.state.bodies.kin.vel[0];
        assert!((v0 - DVec3::new(0.3, 0.0, 0.05)).length() > 0.05);
        // ...and conserved the totals to rounding.
        assert!(
            (p1 - p0).length() < 1e-14,
            "{damping}: momentum {p0} -> {p1}"
        );
        assert!(
            (l1 - l0).length() < 1e-13,
            "{damping}: angular momentum {l0} -> {l1}"
        );
        if damping.contains("0.5") {
            assert!(ke1 < 0.9 * ke0, "damping must dissipate: {ke0} -> {ke1}");
        }
    }
}

/// Largest deviation of the total energy (kinetic, rotational, elastic) from its start.
fn elastic_energy_error(dt: f64) -> f64 {
    let mut sim = oblique_collision("ContactDamping(k_d: 0.0)", dt);
    sim.prepare().expect("prepare");
    let total = |sim: &Simulation<Space3>| mechanics3(sim).2 + sim.state.totals.energy;
    let e0 = total(&sim);
    let steps = (15.0 / dt).round() as usize;
    let mut worst: f64 = 0.0;
    let mut touching = 0;
    for _ in 0..steps {
        sim.step().expect("step");
        touching += usize::from(!sim.state.contacts.is_empty());
        worst = worst.max((total(&sim) - e0).abs());
    }
    assert!(touching as f64 * dt > 1.0, "the bodies must collide");
    worst / e0
}

#[test]
fn elastic_collision_conserves_energy_to_second_order_in_dt() {
    let errors: Vec<f64> = [0.04, 0.02, 0.01]
        .iter()
        .map(|&dt| elastic_energy_error(dt))
        .collect();
    eprintln!("relative energy errors at dt = 0.04, 0.02, 0.01: {errors:?}");
    assert!(errors[0] < 1e-3, "energy error at dt = 0.04: {errors:?}");
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (3.5..4.6).contains(&ratio),
            "halving dt must divide the energy error by 4: {errors:?}"
        );
    }
}

/// Final state of a simple-cubic crystal of 27 compressed spheres (every nearest-neighbor
/// pair overlapping, delta = 0.9) vibrating and spinning about its equilibrium with collisional
/// damping, after time 5 with step `dt`. No contact opens or closes, so the dynamics is smooth
/// and the error of the scheme is not masked by the jump of the damping force at a contact's
/// end.
fn damped_crystal(dt: f64) -> Vec<f64> {
    let mut placed = Vec::new();
    for a in 0..3 {
        for b in 0..3 {
            for c in 0..3 {
                let r = [a, b, c].map(|k| 0.9 * k as f64 - 0.9);
                placed.push(format!(
                    "(size: Small, position: [{}, {}, {}])",
                    r[0], r[1], r[2]
                ));
            }
        }
    }
    let text = format!(
        "(particles: Explicit(shape: Ellipsoid(alpha: 0.0), box_size: [2.7, 2.7, 2.7],
            particles: [{}]),
          box: Still,
          dynamics: [CellList(skin: 0.3), PerramWertheim, HarmonicRepulsion(k_e: 1.0),
                     ContactDamping(k_d: 0.5), VelocityVerlet(dt: {dt})],
          run: (duration: Steps(10)))",
        placed.join(", ")
    );
    let mut sim = sim3(&text);
    // Deterministic small kicks: translations and spins of amplitude 0.02.
    for (k, (v, w)) in sim
        .state
        .bodies
        .kin
        .vel
        .iter_mut()
        .zip(sim.state.bodies.kin.omega.iter_mut())
        .enumerate()
    {
        let f = |m: usize| 0.02 * ((k * 7 + m * 3) as f64 * 1.3).sin();
        *v = DVec3::new(f(0), f(1), f(2));
        *w = DVec3::new(f(3), f(4), f(5));
    }
    let steps = (5.0 / dt).round() as usize;
    for _ in 0..steps {
        sim.step().expect("step");
        assert_eq!(
            sim.state.contacts.len(),
            81,
            "the contact network must not change"
        );
    }
    let kin = &sim.state.bodies.kin;
    (0..27)
        .flat_map(|k| {
            [kin.pos[k], kin.vel[k], kin.omega[k]]
                .into_iter()
                .flat_map(|v| v.to_array())
        })
        .collect()
}

#[test]
fn damped_smooth_motion_converges_at_second_order() {
    // With velocities predicted for the dissipative force the scheme is second order; using the
    // old velocities instead would make it first order.
    let reference = damped_crystal(0.0025);
    let error = |dt: f64| {
        damped_crystal(dt)
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    let (coarse, fine) = (error(0.04), error(0.02));
    eprintln!("damped crystal errors: {coarse} (dt 0.04), {fine} (dt 0.02)");
    assert!(coarse > 1e-9, "the test must resolve the scheme's error");
    let ratio = coarse / fine;
    assert!(
        (3.3..4.8).contains(&ratio),
        "halving dt must divide the error by 4: {coarse} {fine}"
    );
}

/// Coefficient of restitution of a head-on collision, measured and predicted.
///
/// For spheres `delta = r / d` with `d = R_i + R_j`, so `U = (k_e/2)(1 - r/d)^2` is a spring
/// of stiffness `k_e / d^2` on the separation. The dissipative force on i is `-k_d (v_i - v_j)`
/// (no spin: head-on), so the compression `x = d - r` obeys `mu x'' + k_d x' + (k_e/d^2) x = 0`
/// with `mu` the reduced mass. The contact ends when `x` returns to 0, half a damped period
/// later: `e = exp(-zeta pi / sqrt(1 - zeta^2))` with `zeta = k_d / (2 sqrt(mu k_e) / d)`.
fn restitution(v_rel: f64, r: [f64; 2], m: [f64; 2], k_d: f64) -> f64 {
    let d = r[0] + r[1];
    let mu = m[0] * m[1] / (m[0] + m[1]);
    let stiffness = 1.0 / (d * d);
    let zeta = k_d / (2.0 * (stiffness * mu).sqrt());
    let _ = v_rel;
    (-zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp()
}

fn head_on(sim: &mut Simulation<Space3>, v: [DVec3; 2], dt: f64) -> f64 {
    sim.state.bodies.kin.vel[0] = v[0];
    sim.state.bodies.kin.vel[1] = v[1];
    let before = v[0].x - v[1].x;
    let steps = (6.0 / dt).round() as usize;
    let touching = run_counting_contacts(sim, steps);
    assert!(touching > 100 && sim.state.contacts.is_empty());
    let kin = &sim.state.bodies.kin;
    let after = kin.vel[0].x - kin.vel[1].x;
    -after / before
}

#[test]
fn head_on_restitution_of_spheres_matches_the_damped_oscillator() {
    // The damping force drops to zero at the step where the contact ends, a discontinuity
    // that any fixed-step scheme resolves to first order: e is off by about k_d dt / mu.
    let dt = 0.0005;
    for (sizes, radii, masses) in [
        (["Small", "Small"], [0.5, 0.5], [1.0, 1.0]),
        (["Small", "Big"], [0.5, 0.7], [1.0, 1.4f64.powi(3)]),
    ] {
        for damping in ["ContactDamping(k_d: 0.5)", "ContactDamping(Q: 2.0)"] {
            let mut sim = sim3(&pair3(0.0, sizes, damping, dt));
            let gap = radii[0] + radii[1] + 0.01;
            sim.state.bodies.kin.pos[0] = DVec3::new(-0.5 * gap, 0.0, 0.0);
            sim.state.bodies.kin.pos[1] = DVec3::new(0.5 * gap, 0.0, 0.0);
            let e = head_on(
                &mut sim,
                [DVec3::new(0.06, 0.0, 0.0), DVec3::new(-0.04, 0.0, 0.0)],
                dt,
            );
            let expected = restitution(0.1, radii, masses, 0.5);
            eprintln!("{sizes:?} {damping}: e = {e}, damped oscillator {expected}");
            assert!(
                (e - expected).abs() < 1.5e-3 * expected,
                "{sizes:?} {damping}: e = {e}, damped oscillator {expected}"
            );
            // Head-on between spheres: no torque, no spin.
            for w in &sim.state.bodies.kin.omega {
                assert!(w.length() < 1e-15);
            }
        }
    }
    // The tolerance resolves the stiffness: for the unequal pair, a spring k_e / d instead of
    // k_e / d^2 (a force missing one 1/d) would change e by a tenth.
    let wrong = restitution(0.1, [0.5, 0.7], [1.0, 2.744], 0.5 / 1.2f64.sqrt());
    let right = restitution(0.1, [0.5, 0.7], [1.0, 2.744], 0.5);
    assert!((wrong - right).abs() > 0.05 * right);
}

#[test]
fn masses_scale_with_volume_and_inertias_are_those_of_solid_ellipsoids() {
    let mut sim = sim3(&pair3(
        0.3,
        ["Small", "Big"],
        "ContactDamping(k_d: 0.5)",
        0.05,
    ));
    let (m, inertia) = inertias(&sim);
    assert!((m[0] - 1.0).abs() < 1e-15);
    assert!((m[1] - 1.4f64.powi(3)).abs() < 1e-12);
    let shape = tumble_systems::components::Ellipsoid::from_alpha(1.4, 0.3);
    let b = shape.semi_axes;
    let expected = DVec3::new(
        b.y * b.y + b.z * b.z,
        b.x * b.x + b.z * b.z,
        b.x * b.x + b.y * b.y,
    ) * (m[1] / 5.0);
    assert!((inertia[1] - expected).length() < 1e-14);
    // A free spinning body keeps L = I w with this inertia (the integrator reads the same
    // components): spin the big one alone, far from the small one.
    sim.state.bodies.kin.pos[0] = DVec3::new(-10.0, 0.0, 0.0);
    sim.state.bodies.kin.omega[1] = DVec3::new(0.2, 0.1, -0.3);
    let q0 = sim.state.bodies.kin.orient[1];
    let l0 = Space3::angular_momentum(&expected, &q0, DVec3::new(0.2, 0.1, -0.3));
    for _ in 0..100 {
        sim.step().unwrap();
    }
    let kin = &sim.state.bodies.kin;
    let l = Space3::angular_momentum(&expected, &kin.orient[1], kin.omega[1]);
    assert!((l - l0).length() < 1e-12 * l0.length(), "{l} vs {l0}");
}

// ---------------------------------------------------------------------------------------------
// Free rigid-body rotation.

/// A torque-free symmetric top: returns (angle error of the axis against the analytic
/// precession after time `t`, worst |q| - 1, worst relative change of L, relative energy change).
fn free_top(dt: f64, t: f64) -> (f64, f64, f64, f64) {
    let text = format!(
        "(particles: Explicit(shape: Ellipsoid(alpha: 0.7), box_size: [10.0, 10.0, 10.0],
            particles: [(size: Small, position: [0.0, 0.0, 0.0], axis: [1.0, 0.4, -0.3])]),
          box: Still,
          dynamics: [CellList(skin: 0.3), PerramWertheim, HarmonicRepulsion(k_e: 1.0),
                     ContactDamping(k_d: 0.5), VelocityVerlet(dt: {dt})],
          run: (duration: Steps(10)))"
    );
    let mut sim = sim3(&text);
    let (_, inertia) = inertias(&sim);
    let inertia = inertia[0];
    // Not along a principal axis: the top precesses and spins.
    sim.state.bodies.kin.omega[0] = DVec3::new(0.3, 0.5, -0.2);
    let q0 = sim.state.bodies.kin.orient[0];
    let a0 = q0 * DVec3::X;
    let l0 = Space3::angular_momentum(&inertia, &q0, DVec3::new(0.3, 0.5, -0.2));
    let e0 = 0.5 * DVec3::new(0.3, 0.5, -0.2).dot(l0);
    let steps = (t / dt).round() as usize;
    let (mut worst_norm, mut worst_l): (f64, f64) = (0.0, 0.0);
    for _ in 0..steps {
        sim.step().expect("step");
        let q = sim.state.bodies.kin.orient[0];
        worst_norm = worst_norm.max((q.length() - 1.0).abs());
        let l = Space3::angular_momentum(&inertia, &q, sim.state.bodies.kin.omega[0]);
        worst_l = worst_l.max((l - l0).length() / l0.length());
    }
    // The axis of a symmetric top turns about L at the rate |L| / I_transverse.
    assert!((inertia.y - inertia.z).abs() < 1e-15 && inertia.x < inertia.y);
    let rate = l0.length() / inertia.y;
    let exact = DQuat::from_axis_angle(l0.normalize(), rate * steps as f64 * dt) * a0;
    let q = sim.state.bodies.kin.orient[0];
    let axis = q * DVec3::X;
    let w = sim.state.bodies.kin.omega[0];
    let e = 0.5 * w.dot(Space3::angular_momentum(&inertia, &q, w));
    (
        axis.angle_between(exact),
        worst_norm,
        worst_l,
        (e - e0).abs() / e0,
    )
}

#[test]
fn torque_free_symmetric_top_precesses_at_the_analytic_rate() {
    let (coarse, _, _, _) = free_top(0.05, 200.0);
    let (fine, _, _, _) = free_top(0.025, 200.0);
    eprintln!("precession error after t = 200: {coarse} (dt 0.05), {fine} (dt 0.025)");
    // About 100 rad of precession: the phase error is second order in dt.
    assert!(coarse < 2e-2, "precession error {coarse}");
    let ratio = coarse / fine;
    assert!(
        (3.5..4.6).contains(&ratio),
        "halving dt must divide the precession error by 4: {coarse} {fine}"
    );
    // A long run: unit quaternion, angular momentum and energy kept.
    let (_, norm, l, e) = free_top(0.05, 2000.0);
    eprintln!("t = 2000: |q| - 1 up to {norm}, L drift {l}, energy drift {e}");
    assert!(norm < 1e-14, "|q| drifted by {norm}");
    assert!(l < 1e-10, "angular momentum drifted by {l}");
    assert!(e < 1e-3, "energy drifted by {e}");
}

// ---------------------------------------------------------------------------------------------
// Forces from the energy.

#[test]
fn force_and_torque_are_minus_the_energy_gradient() {
    let text = "(particles: Explicit(shape: Ellipsoid(alpha: 0.3), box_size: [8.0, 8.0, 8.0],
            particles: [(size: Small, position: [0.0, 0.0, 0.0], axis: [1.0, 0.2, 0.3]),
                        (size: Big, position: [1.0, 0.2, 0.1], axis: [0.1, 1.0, -0.5]),
                        (size: Small, position: [0.3, 0.75, -0.2], axis: [-0.3, 0.4, 1.0])]),
          box: Still,
          dynamics: [CellList(skin: 0.3), PerramWertheim, HarmonicRepulsion(k_e: 1.0),
                     ContactDamping(k_d: 0.5), VelocityVerlet(dt: 0.05)],
          run: (duration: Steps(10)))";
    let mut sim = sim3(text);
    sim.prepare().expect("prepare");
    assert_eq!(
        sim.state.contacts.len(),
        3,
        "every pair overlaps: {:?}",
        sim.state.contacts
    );
    let force = sim.state.force.clone();
    let torque = sim.state.torque.clone();
    let total: DVec3 = force.iter().copied().sum();
    assert!(total.length() < 1e-15, "forces sum to {total}");
    let energy = |sim: &mut Simulation<Space3>| {
        sim.prepare().expect("prepare");
        sim.state.totals.energy
    };
    let h = 1e-5;
    for k in 0..3 {
        let (r0, q0) = (sim.state.bodies.kin.pos[k], sim.state.bodies.kin.orient[k]);
        for m in 0..3 {
            let mut e = DVec3::ZERO;
            e[m] = h;
            sim.state.bodies.kin.pos[k] = r0 + e;
            let up = energy(&mut sim);
            sim.state.bodies.kin.pos[k] = r0 - e;
            let down = energy(&mut sim);
            sim.state.bodies.kin.pos[k] = r0;
            let fd = -(up - down) / (2.0 * h);
            assert!(
                (fd - force[k][m]).abs() < 1e-8,
                "force on {k}, component {m}: {} vs finite difference {fd}",
                force[k][m]
            );
            sim.state.bodies.kin.orient[k] = DQuat::from_scaled_axis(e) * q0;
            let up = energy(&mut sim);
            sim.state.bodies.kin.orient[k] = DQuat::from_scaled_axis(-e) * q0;
            let down = energy(&mut sim);
            sim.state.bodies.kin.orient[k] = q0;
            let fd = -(up - down) / (2.0 * h);
            assert!(
                (fd - torque[k][m]).abs() < 1e-8,
                "torque on {k}, component {m}: {} vs finite difference {fd}",
                torque[k][m]
            );
        }
    }
    // The torques are not trivially zero.
    assert!(torque.iter().all(|t| t.length() > 1e-3));
}

// ---------------------------------------------------------------------------------------------
// Lees-Edwards in 3D.

const STRAIN_RATE: f64 = 0.1;

/// Two small ellipsoids in a sheared 8^3 box, at step `step` (strain `0.005 step`).
fn sheared_pair(k_d: f64, step: u64) -> Simulation<Space3> {
    let text = format!(
        "(particles: Explicit(shape: Ellipsoid(alpha: 0.2), box_size: [8.0, 8.0, 8.0],
            particles: [(size: Small, position: [0.0, 0.0, 0.0]), (size: Small, position: [1.5, 0.0, 0.0])]),
          box: LeesEdwards(strain_rate: {STRAIN_RATE}),
          dynamics: [CellList(skin: 0.3), PerramWertheim, HarmonicRepulsion(k_e: 1.0),
                     ContactDamping(k_d: {k_d}), VelocityVerlet(dt: 0.05)],
          run: (duration: Steps(100000)))"
    );
    let mut sim = sim3(&text);
    sim.state.clock.step = step;
    sim.state.bodies.kin.orient[0] = DQuat::from_euler(glam::EulerRot::ZYX, 0.4, -0.3, 1.0);
    sim.state.bodies.kin.orient[1] = DQuat::from_euler(glam::EulerRot::ZYX, -1.2, 0.7, 0.2);
    sim
}

/// Places the pair at `r0`, `r0 + sep` (wrapped), moving with the host flow plus `u`.
fn place(sim: &mut Simulation<Space3>, r0: DVec3, sep: DVec3, u: [DVec3; 2], w: [DVec3; 2]) {
    let geom = sim.state.geometry();
    for (k, r) in [r0, r0 + sep].into_iter().enumerate() {
        let (r, _) = geom.wrap(r);
        sim.state.bodies.kin.pos[k] = r;
        // The flow field is consistent with the images: v = G r at the wrapped position.
        sim.state.bodies.kin.vel[k] = geom.flow_velocity(r) + u[k];
        sim.state.bodies.kin.omega[k] = w[k];
    }
    sim.state.neighbors.invalidate();
}

const SEP: DVec3 = DVec3::new(0.9, 0.35, -0.2);
const MIDDLE: DVec3 = DVec3::new(0.2, 0.1, 0.3);
const ACROSS: DVec3 = DVec3::new(1.5, 3.8, -0.1);
const U: [DVec3; 2] = [DVec3::new(0.05, -0.02, 0.03), DVec3::new(-0.04, 0.01, 0.0)];
const W: [DVec3; 2] = [DVec3::new(0.02, 0.0, -0.05), DVec3::new(0.0, 0.03, 0.01)];

#[test]
fn pair_across_the_sheared_boundary_feels_the_same_forces_as_in_the_middle() {
    let step = 74; // strain 0.37: a Lees-Edwards offset of 2.96
    let mut middle = sheared_pair(0.5, step);
    place(&mut middle, MIDDLE, SEP, U, W);
    middle.prepare().unwrap();
    let mut across = sheared_pair(0.5, step);
    place(&mut across, ACROSS, SEP, U, W);
    let geom = across.state.geometry();
    assert!(geom.le_offset.abs() > 1.0);
    // Particle 1 sits at the bottom of the box, its image above the top touches particle 0.
    assert!(across.state.bodies.kin.pos[1].y < -3.0);
    across.prepare().unwrap();
    assert_eq!(middle.state.contacts.len(), 1);
    assert_eq!(across.state.contacts.len(), 1);
    let c = across.state.contacts[0];
    assert!(
        c.shift.y.abs() > 7.0,
        "the contact goes through the boundary"
    );
    for k in 0..2 {
        let (fm, fa) = (middle.state.force[k], across.state.force[k]);
        let (tm, ta) = (middle.state.torque[k], across.state.torque[k]);
        assert!((fm - fa).length() < 1e-12, "force on {k}: {fm} vs {fa}");
        assert!((tm - ta).length() < 1e-12, "torque on {k}: {tm} vs {ta}");
    }
    // The damping really saw the image's velocity: without the flow offset the relative
    // velocity would include gammadot L = 0.8 and the forces would differ at order k_d 0.8.
    let mut elastic = sheared_pair(0.0, step);
    place(&mut elastic, ACROSS, SEP, U, W);
    elastic.prepare().unwrap();
    let dissipative = across.state.force[0] - elastic.state.force[0];
    assert!(dissipative.length() > 1e-3 && dissipative.length() < 0.1);
}

#[test]
fn pair_moving_rigidly_across_the_boundary_feels_no_dissipation() {
    // Translating and turning together as one rigid body, in the frame of the image of 1
    // that touches 0: the contact points have the same velocity, so there is no dissipation,
    // although in the lab particle 1 moves gammadot L faster than its image.
    let step = 74;
    let mut damped = sheared_pair(0.5, step);
    let mut elastic = sheared_pair(0.0, step);
    for sim in [&mut damped, &mut elastic] {
        place(sim, ACROSS, SEP, [DVec3::ZERO; 2], [DVec3::ZERO; 2]);
        let geom = sim.state.geometry();
        let kin = &mut sim.state.bodies.kin;
        // The image of 1 next to 0 sits at r_1 - shift and moves at v_1 - G.shift.
        let (d, shift) = geom.min_image(kin.pos[0] - kin.pos[1]);
        let (u, spin) = (DVec3::new(0.07, -0.03, 0.02), DVec3::new(0.3, -0.2, 0.25));
        let center = kin.pos[0] - 0.5 * d;
        kin.vel[0] = u + spin.cross(kin.pos[0] - center);
        kin.vel[1] = u + spin.cross(kin.pos[0] - d - center) + geom.shift_velocity(shift);
        kin.omega = vec![spin; 2];
        assert!((kin.vel[1] - kin.vel[0]).length() > 0.7);
        sim.prepare().unwrap();
    }
    assert_eq!(damped.state.contacts.len(), 1);
    for k in 0..2 {
        let (fd, fe) = (damped.state.force[k], elastic.state.force[k]);
        assert!(
            (fd - fe).length() < 1e-15,
            "force on {k}: {fd} vs elastic {fe}"
        );
        let (td, te) = (damped.state.torque[k], elastic.state.torque[k]);
        assert!((td - te).length() < 1e-15);
    }
}

#[test]
fn trajectories_are_continuous_across_the_sheared_boundary() {
    // The same colliding pair in the middle of the box and straddling the sheared boundary,
    // moving with the flow: by the Lees-Edwards symmetry the second is the first translated by
    // `delta` and boosted by `G delta`, at every step.
    let step0 = 74;
    let approach = [
        DVec3::new(0.06, 0.03, -0.01),
        DVec3::new(-0.06, -0.03, 0.01),
    ];
    let sep = DVec3::new(1.2, 0.5, -0.2);
    let mut middle = sheared_pair(0.5, step0);
    place(&mut middle, MIDDLE, sep, approach, W);
    let mut across = sheared_pair(0.5, step0);
    let start = DVec3::new(1.5, 3.75, -0.1);
    place(&mut across, start, sep, approach, W);
    let delta = start - MIDDLE;
    let mut crossings = 0;
    let mut touching = 0;
    for n in 1..=400 {
        let before = across.state.bodies.kin.pos.clone();
        middle.step().unwrap();
        across.step().unwrap();
        touching += usize::from(!across.state.contacts.is_empty());
        let geom = across.state.geometry();
        let t = n as f64 * 0.05;
        for (k, previous) in before.iter().enumerate() {
            let now = across.state.bodies.kin.pos[k];
            // Continuous: one step moves a particle by a short distance, up to a lattice vector.
            let (step_move, jump) = geom.min_image(now - *previous);
            crossings += usize::from(jump.y != 0.0);
            assert!(
                step_move.length() < 0.05,
                "a jump of {step_move} at step {n}"
            );
            // The particle is an image of the translated and boosted middle one...
            let boost = DVec3::new(STRAIN_RATE * delta.y, 0.0, 0.0);
            let expected = middle.state.bodies.kin.pos[k] + delta + boost * t;
            let (deviation, shift) = geom.min_image(now - expected);
            assert!(
                deviation.length() < 1e-9,
                "particle {k} at step {n}: {now} is not an image of {expected}"
            );
            // ...and moves with that image's velocity, which carries the flow offset.
            let expected_v = middle.state.bodies.kin.vel[k] + boost - geom.shift_velocity(shift);
            let v = across.state.bodies.kin.vel[k];
            assert!(
                (v - expected_v).length() < 1e-10,
                "velocity of {k} at step {n}: {v} vs {expected_v}"
            );
            let (wa, wm) = (
                across.state.bodies.kin.omega[k],
                middle.state.bodies.kin.omega[k],
            );
            assert!((wa - wm).length() < 1e-10);
        }
    }
    assert!(
        touching > 20,
        "the pair must collide ({touching} steps in contact)"
    );
    assert!(crossings >= 1, "a particle must cross the sheared boundary");
}

// ---------------------------------------------------------------------------------------------
// Determinism.

#[test]
fn runs_are_bitwise_identical() {
    let text =
        "(seed: 11, particles: Bidisperse(shape: Ellipsoid(alpha: 0.2), count: 256, phi: 0.65),
          box: LeesEdwards(strain_rate: 1e-3), run: (duration: Steps(1000)))";
    let run = || {
        let mut sim = sim3(text);
        for _ in 0..150 {
            sim.step().expect("step");
        }
        sim.prepare().expect("prepare");
        sim
    };
    let (a, b) = (run(), run());
    assert_eq!(a.state.bodies.kin, b.state.bodies.kin);
    assert_eq!(a.state.force, b.state.force);
    assert_eq!(a.state.torque, b.state.torque);
    assert_eq!(
        a.state.totals.energy.to_bits(),
        b.state.totals.energy.to_bits()
    );
    assert!(!a.state.contacts.is_empty());
}

#[test]
fn random_start_fills_the_cube_with_isotropic_axes() {
    let text = |seed: u64| {
        format!(
            "(seed: {seed}, particles: Bidisperse(shape: Ellipsoid(alpha: 0.2), count: 4096, phi: 0.65),
              box: LeesEdwards(strain_rate: 1e-4), run: (duration: Steps(10)))"
        )
    };
    let sim = sim3(&text(3));
    let kin = &sim.state.bodies.kin;
    let n = kin.pos.len() as f64;
    // Packing fraction as asked, in a cube.
    let geom = sim.state.geometry();
    let volume: f64 = sim.state.bodies.measure.iter().sum();
    assert!((volume / geom.volume() - 0.65).abs() < 1e-12);
    assert!(geom.sides.x == geom.sides.y && geom.sides.y == geom.sides.z);
    // Axes uniform on the sphere: <a_k^2> = 1/3, <a_x a_y> = 0, and so no nematic order
    // beyond the finite-N bias.
    let mut second = DVec3::ZERO;
    let mut xy = 0.0;
    for q in &kin.orient {
        let a = *q * DVec3::X;
        second += a * a;
        xy += a.x * a.y;
    }
    let second = second / n;
    for k in 0..3 {
        assert!((second[k] - 1.0 / 3.0).abs() < 0.02, "{second}");
    }
    assert!((xy / n).abs() < 0.02);
    // Positions fill the box evenly (each half holds about half the particles).
    for k in 0..3 {
        let upper = kin.pos.iter().filter(|r| r[k] > 0.0).count() as f64;
        assert!((upper / n - 0.5).abs() < 0.03);
    }
    // Seeded: the same seed gives the same start, another seed another one.
    assert_eq!(sim3(&text(3)).state.bodies.kin, sim.state.bodies.kin);
    assert_ne!(
        sim3(&text(4)).state.bodies.kin.pos,
        sim.state.bodies.kin.pos
    );
    // The start moves with the host flow (the affine profile), without spin.
    for (r, v) in kin.pos.iter().zip(&kin.vel) {
        assert!((*v - DVec3::new(1e-4 * r.y, 0.0, 0.0)).length() < 1e-18);
    }
}

// ---------------------------------------------------------------------------------------------
// Observers and the contacts report on a 3D state.

#[test]
fn observers_measure_3d_states() {
    // Two overlapping spheres along x in a still box, all spinning at -0.5 about z, axes along
    // x; elastic only (with damping the spins would add a tangential force).
    let text = "(particles: Explicit(shape: Ellipsoid(alpha: 0.0), box_size: [6.0, 6.0, 6.0],
            particles: [(size: Small, position: [0.0, 0.0, 0.0]), (size: Small, position: [0.8, 0.0, 0.0])]),
          box: Still, run: (duration: Steps(10)),
          dynamics: [CellList(skin: 0.3), PerramWertheim, HarmonicRepulsion(k_e: 1.0), VelocityVerlet(dt: 0.05)])";
    let mut sim = sim3(text);
    for w in sim.state.bodies.kin.omega.iter_mut() {
        *w = DVec3::new(0.0, 0.0, -0.5);
    }
    sim.prepare().unwrap();
    let mut row = Vec::new();
    for o in sim.observers.iter_mut() {
        o.sample(&sim.state, true, &mut row);
    }
    let columns = sim.columns();
    let get = |name: &str| row[columns.iter().position(|c| *c == name).unwrap()];
    // Aligned axes: S2 = 1 along x.
    assert!((get("S2") - 1.0).abs() < 1e-14);
    assert!(get("theta2").abs() < 1e-14);
    // No strain rate: the column holds -<omega_z>.
    assert!((get("rotation") - 0.5).abs() < 1e-15);
    // delta = 0.8: U = (1/2)(0.2)^2 per pair, one pair, two particles.
    assert!((get("energy") - 0.01).abs() < 1e-14);
    assert!((get("contacts_per_particle") - 1.0).abs() < 1e-15);
    // Virial: r_ij F_ij along x, |F| = k_e (1 - delta) / d = 0.2, |r| = 0.8, volume 216.
    assert!((get("pressure") - 0.8 * 0.2 / 3.0 / 216.0).abs() < 1e-15);
    assert!((get("normal_stress_difference") - 0.8 * 0.2 / 216.0).abs() < 1e-15);
    assert!(get("shear_stress").abs() < 1e-15);

    let report = tumble::contacts::initial_contacts(&mut sim).unwrap();
    let c = &report["contacts"][0];
    assert!((c["delta_ij"].as_f64().unwrap() - 0.8).abs() < 1e-14);
    assert!((c["lambda"].as_f64().unwrap() - 0.5).abs() < 1e-12);
    assert!((c["force_on_i"][0].as_f64().unwrap() + 0.2).abs() < 1e-14);
    assert_eq!(c["torque_on_i"].as_array().unwrap().len(), 3);
}

// ---------------------------------------------------------------------------------------------
// The same systems in 2D.

#[test]
fn inertial_spherocylinder_scene_runs() {
    let mut resolved =
        tumble::scene::load(Path::new("scenes/spherocylinders-inertial.ron")).expect("scene");
    resolved.steps = 600;
    resolved.sample_steps = 50;
    resolved.discard_steps = 100;
    let dir = std::env::temp_dir().join(format!("tumble-inertial-2d-{}", std::process::id()));
    let sim = build_2d(&resolved).expect("builds");
    assert_eq!(sim.integrator.name(), "VelocityVerlet");
    let options = tumble::run::RunOptions {
        overwrite: true,
        quiet: true,
        output: Some(dir.clone()),
        ..Default::default()
    };
    let summary = tumble::run::run(&resolved, sim, &options).expect("runs");
    let est = &summary["steady_state"]["estimates"];
    for k in ["S2", "rotation", "pressure", "energy"] {
        assert!(est[k]["mean"].as_f64().is_some_and(f64::is_finite), "{k}");
    }
    assert!(est["contacts_per_particle"]["mean"].as_f64().unwrap() > 1.0);
    let _ = std::fs::remove_dir_all(dir);
}

fn pair2(alpha: f64, damping: &str, dt: f64) -> String {
    format!(
        "(particles: Explicit(shape: Spherocylinder(alpha: {alpha}), box_size: [30.0, 30.0],
            particles: [(size: Small, position: [-1.0, 0.0]), (size: Small, position: [1.0, 0.0])]),
          box: Still,
          dynamics: [CellList(skin: 0.3), SpineContacts, HarmonicRepulsion(k_e: 1.0), {damping},
                     VelocityVerlet(dt: {dt})],
          run: (duration: Steps(10)))"
    )
}

#[test]
fn two_dimensional_collisions_conserve_momentum() {
    // Off-center collision of spinning spherocylinders.
    let mut sim = sim2(&pair2(1.0, "ContactDamping(k_d: 0.5)", 0.05));
    let kin = &mut sim.state.bodies.kin;
    kin.pos[0] = DVec2::new(-1.4, 0.3);
    kin.pos[1] = DVec2::new(1.2, -0.2);
    kin.orient[0] = tumble_systems::space::Angle2::new(0.7);
    kin.orient[1] = tumble_systems::space::Angle2::new(-0.4);
    kin.vel[0] = DVec2::new(0.3, -0.02);
    kin.vel[1] = DVec2::new(-0.25, 0.05);
    kin.omega[0] = 0.2;
    kin.omega[1] = -0.1;
    let (p0, l0, ke0) = mechanics2(&sim);
    let touching = run_counting_contacts(&mut sim, 300);
    let (p1, l1, ke1) = mechanics2(&sim);
    assert!(touching > 10 && sim.state.contacts.is_empty());
    assert!((p1 - p0).length() < 1e-14, "momentum {p0} -> {p1}");
    assert!((l1 - l0).abs() < 1e-14, "angular momentum {l0} -> {l1}");
    assert!(ke1 < 0.9 * ke0);
    assert!(
        (sim.state.bodies.kin.omega[0] - 0.2).abs() > 1e-3,
        "the collision exerts torque"
    );

    // Head-on disks: the same damped oscillator as spheres (mass 1, d = 1).
    let dt = 0.0005;
    let mut sim = sim2(&pair2(0.0, "ContactDamping(Q: 2.0)", dt));
    sim.state.bodies.kin.pos[0] = DVec2::new(-0.505, 0.0);
    sim.state.bodies.kin.pos[1] = DVec2::new(0.505, 0.0);
    sim.state.bodies.kin.vel[0] = DVec2::new(0.06, 0.0);
    sim.state.bodies.kin.vel[1] = DVec2::new(-0.04, 0.0);
    let touching = run_counting_contacts(&mut sim, 12000);
    assert!(touching > 100 && sim.state.contacts.is_empty());
    let v = sim.state.bodies.kin.vel[0].x - sim.state.bodies.kin.vel[1].x;
    let e = -v / 0.1;
    let expected = restitution(0.1, [0.5, 0.5], [1.0, 1.0], 0.5);
    assert!(
        (e - expected).abs() < 1.5e-3 * expected,
        "e = {e} vs {expected}"
    );
}

// ---------------------------------------------------------------------------------------------
// Scenes.

#[test]
fn shipped_3d_scenes_build() {
    for file in [
        "scenes/ellipsoids-3d.ron",
        "scenes/ellipsoids-3d-quick.ron",
        "scenes/spherocylinders-inertial.ron",
    ] {
        let resolved = tumble::scene::load(Path::new(file)).expect(file);
        tumble::model::build(&resolved)
            .map_err(|e| e.to_string())
            .expect(file);
        // The resolved scene is itself a valid scene that resolves to the same thing.
        let again = tumble::scene::parse(&resolved.to_ron(), Path::new(file)).expect(file);
        assert_eq!(again.scene, resolved.scene, "{file}");
    }
}

#[test]
fn invalid_combinations_are_rejected() {
    let scene = |shape: &str, dynamics: &str| {
        format!(
            "(particles: Bidisperse(shape: {shape}, count: 512, phi: 0.6),
              box: LeesEdwards(strain_rate: 1e-4), dynamics: [{dynamics}], run: (duration: Steps(100)))"
        )
    };
    let cases = [
        (
            "Spherocylinder(alpha: 1.0)",
            "CellList(), PerramWertheim, HarmonicRepulsion(), MeanFieldDrag(), Heun()",
            "PerramWertheim works on Ellipsoid",
        ),
        (
            "Ellipsoid(alpha: 0.2)",
            "CellList(), SpineContacts, HarmonicRepulsion(), ContactDamping(), VelocityVerlet()",
            "SpineContacts works on Spherocylinder",
        ),
        (
            "Ellipsoid(alpha: 0.2)",
            "CellList(), PerramWertheim, HarmonicRepulsion(), ContactDamping(), Heun()",
            "needs exactly one mobility",
        ),
        (
            "Ellipsoid(alpha: 0.2)",
            "CellList(), PerramWertheim, HarmonicRepulsion(), MeanFieldDrag(), Heun()",
            "MeanFieldDrag (the 2D mean-field model)",
        ),
        (
            "Spherocylinder(alpha: 1.0)",
            "CellList(), SpineContacts, HarmonicRepulsion(), MeanFieldDrag(), VelocityVerlet()",
            "VelocityVerlet integrates Newton's equations and takes no mobility",
        ),
        (
            "Spherocylinder(alpha: 1.0)",
            "CellList(), SpineContacts, HarmonicRepulsion(), MeanFieldDrag(), ContactDamping(), Heun()",
            "ContactDamping acts on velocities",
        ),
        (
            "Ellipsoid(alpha: 0.2)",
            "CellList(), PerramWertheim, HarmonicRepulsion(), ContactDamping(k_d: 0.3, Q: 2.0), VelocityVerlet()",
            "disagree",
        ),
        (
            "Ellipsoid(alpha: 0.2)",
            "CellList(), PerramWertheim, HarmonicRepulsion(), ContactDamping(), VelocityVerlet(), Heun()",
            "found 2 integrators",
        ),
    ];
    for (shape, dynamics, message) in cases {
        let err = tumble::scene::parse(&scene(shape, dynamics), Path::new("bad.ron"))
            .expect_err(dynamics)
            .to_string();
        assert!(err.contains(message), "{dynamics}: {err}");
    }
    // Q and k_d resolve into each other; Q = 2 is the paper's k_d = 0.5.
    let ok = tumble::scene::parse(
        &scene(
            "Ellipsoid(alpha: 0.2)",
            "CellList(), PerramWertheim, HarmonicRepulsion(k_e: 4.0), ContactDamping(Q: 2.0), VelocityVerlet()",
        ),
        Path::new("ok.ron"),
    )
    .expect("valid");
    let damping = ok.scene.dynamics.unwrap()[3];
    assert_eq!(
        damping,
        tumble::scene::SystemSpec::ContactDamping(
            tumble::registry::system::contact_damping::ContactDamping {
                k_d: Some(1.0),
                quality: Some(2.0)
            }
        )
    );
}

// ---------------------------------------------------------------------------------------------
// Velocity Verlet's checks, taken in the passes of its step.

/// The oblique collision run until the bodies touch, then prepared: the state of the step
/// the checks below break.
fn touching_and_prepared() -> Simulation<Space3> {
    let mut sim = oblique_collision("ContactDamping(k_d: 0.5)", 0.05);
    while sim.state.contacts.is_empty() {
        sim.step().expect("step");
    }
    for _ in 0..3 {
        sim.step().expect("step");
    }
    sim.prepare().expect("prepare");
    assert!(!sim.state.contacts.is_empty());
    sim
}

#[test]
fn verlet_names_a_non_finite_force_before_the_state_it_moves() {
    // A torque that is not finite turns particle 1 into a NaN orientation, so the pair's
    // forces are NaN on both: the sums' check (taken in the pass that checks the new state)
    // names the first, particle 0, as the force, as the pipeline's own check does.
    let mut sim = touching_and_prepared();
    let before = sim.state.bodies.kin.clone();
    let step = sim.state.clock.step;
    sim.state.torque[1].x = f64::NAN;
    match sim.advance() {
        Err(tumble_systems::error::SimError::NonFinite {
            step: s,
            particle,
            what,
        }) => assert_eq!((s, particle, what), (step, 0, "the force")),
        other => panic!("expected the force's error, got {other:?}"),
    }
    // The state is left as it was before the step.
    assert_eq!(sim.state.clock.step, step);
    assert_eq!(sim.state.bodies.kin, before);
}

#[test]
fn verlet_names_a_non_finite_move() {
    // A force that is not finite moves a lone particle (no pair near it) to a NaN position:
    // the sums stay finite, and the new state's check names that particle.
    let mut sim = sim3(
        "(particles: Explicit(shape: Ellipsoid(alpha: 0.5), box_size: [30.0, 30.0, 30.0],
            particles: [(size: Small, position: [-1.0, 0.0, 0.0]), (size: Big, position: [1.0, 0.0, 0.0]),
                        (size: Small, position: [8.0, 8.0, 8.0])]),
          box: Still,
          dynamics: [CellList(skin: 0.3), PerramWertheim, HarmonicRepulsion(k_e: 1.0),
                     ContactDamping(k_d: 0.5), VelocityVerlet(dt: 0.05)],
          run: (duration: Steps(10)))",
    );
    sim.step().expect("step");
    sim.prepare().expect("prepare");
    let before = sim.state.bodies.kin.clone();
    let step = sim.state.clock.step;
    sim.state.force[2].y = f64::NAN;
    match sim.advance() {
        Err(tumble_systems::error::SimError::NonFinite {
            step: s,
            particle,
            what,
        }) => assert_eq!(
            (s, particle, what),
            (step, 2, "the position, orientation or velocity")
        ),
        other => panic!("expected the state's error, got {other:?}"),
    }
    assert_eq!(sim.state.clock.step, step);
    assert_eq!(sim.state.bodies.kin, before);
}

#[test]
fn verlet_measures_the_largest_move_of_the_rule() {
    // The move the integrator measures in its predictor is bitwise `Space::largest_move` of
    // the step (the health check's rule), its particle included.
    let mut sim = touching_and_prepared();
    let sizes = [1.0, 1.4];
    sim.integrator.measure_moves(&sizes);
    for _ in 0..5 {
        sim.step().expect("step");
        let st = &sim.state;
        let step = st.clock.step - 1;
        let previous = sim.integrator.previous().expect("kept");
        let rule = Space3::largest_move(
            &st.geometry(),
            &st.bodies.kin.pos,
            &previous.pos,
            st.strain_at(step),
            &sizes,
        );
        let got = sim.integrator.largest_move().expect("measured");
        assert_eq!((got.0.to_bits(), got.1), (rule.0.to_bits(), rule.1));
        assert!(got.0 > 0.0);
    }
}

#[test]
fn verlet_notices_a_state_changed_between_steps() {
    // The forces kept from the step are those of the state as it was left: a velocity
    // changed since (the damping depends on it) makes `prepare` evaluate afresh.
    let mut sim = touching_and_prepared();
    sim.step().expect("step");
    let kept = sim.state.force.clone();
    sim.prepare().expect("prepare");
    assert_eq!(sim.state.force, kept, "nothing changed: the kept forces");
    sim.state.bodies.kin.vel[0].x += 1e-3;
    sim.prepare().expect("prepare");
    assert_ne!(sim.state.force, kept, "a changed velocity: new forces");
}
