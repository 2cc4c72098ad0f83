//! Physics of the 2D spherocylinder model against closed forms, conservation laws and
//! independent computations (see /work/shared/MODEL.md, 2D section).
//!
//! Conventions checked here: the contact normal points from j toward i, `Contact::force` is
//! the force on i, theta is counter-clockwise from +x, clockwise rotation is omega < 0 and the
//! rotation observer reports `-<omega>/gammadot`.

mod common;

use common::*;
use glam::DVec2;
use std::collections::BTreeSet;
use std::f64::consts::PI;
use tumble::model::Simulation;
use tumble_systems::narrowphase::spine::closest_points;
use tumble_systems::observe::nematic::Nematic;
use tumble_systems::observe::rotation::Rotation;
use tumble_systems::observe::Observer;
use tumble_systems::space::Space2;

const K_E: f64 = 1.0;

fn v(x: f64, y: f64) -> DVec2 {
    DVec2::new(x, y)
}

// =======================================================================================
// 1. Two-particle contacts
// =======================================================================================

/// (a) Two disks: harmonic force along the center line, equal and opposite, no torque.
#[test]
fn disk_pair_force_is_harmonic_along_the_center_line() {
    let k_e = 2.5;
    // (i is big, direction of r_i - r_j, center distance)
    for (i_big, dir, r) in [(false, 0.7, 0.9), (true, -2.2, 1.05), (false, 3.0, 0.3)] {
        let n = v(f64::cos(dir), f64::sin(dir));
        let rj = v(-1.3, 0.4);
        let ri = rj + n * r;
        let (pi, pj) = if i_big {
            (big(ri, 0.3), small(rj, -1.1))
        } else {
            (small(ri, 0.3), big(rj, -1.1))
        };
        let (di, dj) = (diameter_of(&pi), diameter_of(&pj));
        let text = explicit_scene(
            0.0,
            [20.0, 20.0],
            "Still",
            &[pi, pj],
            &dynamics(k_e, 1.0, 0.02),
            10,
        );
        let mut sim = build(&text);
        sim.prepare().unwrap();
        let st = &sim.state;
        assert_eq!(st.contacts.len(), 1, "one contact expected");
        let c = st.contacts.as_slice()[0];
        assert_eq!((c.i, c.j), (0, 1));
        let dij = 0.5 * (di + dj);
        let overlap = 1.0 - r / dij;
        let f = n * (k_e / dij * overlap);
        close_v(c.force, f, 1e-14, "force on i");
        close_v(c.normal, n, 1e-14, "normal (from j toward i)");
        close(c.xi, r / dij, 1e-14, "xi = r_ij/d_ij");
        close(c.aux, dij, 1e-15, "d_ij");
        assert_eq!(st.force[0], c.force, "total force on i");
        assert_eq!(st.force[1], -c.force, "Newton's third law");
        assert!(st.torque[0].abs() < 1e-15 && st.torque[1].abs() < 1e-15);
        close(
            st.totals.energy,
            0.5 * k_e * overlap * overlap,
            1e-15,
            "energy",
        );
        // Contact point at D_i/(D_i+D_j) r_ij from i's center, toward j.
        close_v(c.arm_i, -n * (di / (di + dj) * r), 1e-14, "arm of i");
        close_v(c.arm_j, n * (dj / (di + dj) * r), 1e-14, "arm of j");
        close_v(c.separation(), ri - rj, 1e-14, "separation");
    }
    // Just out of reach: no contact, no force.
    let n = v(0.6, 0.8);
    let text = explicit_scene(
        0.0,
        [20.0, 20.0],
        "Still",
        &[small(v(0.0, 0.0), 0.0), big(n * 1.2000001, 0.0)],
        &dynamics(1.0, 1.0, 0.02),
        10,
    );
    let mut sim = build(&text);
    sim.prepare().unwrap();
    assert!(sim.state.contacts.is_empty());
    assert_eq!(sim.state.totals.energy, 0.0);
}

/// Contact of spine i (horizontal, at the origin) with the end `e = (a, -g)` of spine j,
/// which extends from `e` along `w = (cos beta, sin beta)` (downwards), computed by hand.
struct HandContact {
    cj: DVec2,
    theta_j: f64,
    r: f64,
    normal: DVec2,
    force: DVec2,
    arm_i: DVec2,
    arm_j: DVec2,
    torque_i: f64,
    torque_j: f64,
}

fn hand_end_on_contact(a: f64, g: f64, beta: f64, di: f64, dj: f64) -> HandContact {
    let hj = 0.5 * dj; // alpha = 1: spine length D
    let w = v(beta.cos(), beta.sin());
    assert!(w.y < 0.0, "j must extend away from i");
    let e = v(a, -g);
    let cj = e + w * hj;
    let dij = 0.5 * (di + dj);
    let normal = v(0.0, 1.0); // i is above j's end
    let fmag = K_E / dij * (1.0 - g / dij);
    let force = normal * fmag;
    let point = v(a, -g * di / (di + dj));
    let arm_i = point;
    let arm_j = point - cj;
    HandContact {
        cj,
        theta_j: beta,
        r: g,
        normal,
        force,
        arm_i,
        arm_j,
        // Push (0, F) at x = a from the center of i: torque a F.
        torque_i: a * fmag,
        torque_j: cross(arm_j, -force),
    }
}

/// (b) Spherocylinders (alpha = 1) end-on (T and oblique): geometry, torque sign, Newton's
/// third law and angular momentum balance, in rotated frames and across the periodic images.
#[test]
fn spherocylinder_end_on_contact_matches_hand_computation() {
    let cases = [
        (0.3, 1.0, -PI / 2.0),   // T: j vertical below the right half of i
        (-0.35, 0.9, -PI / 3.0), // oblique, left half
        (0.2, 0.5, -2.5),        // oblique the other way, deep overlap
    ];
    let sizes = [(1.0, 1.4), (1.4, 1.0), (1.4, 1.4)];
    let frames = [
        (0.0, v(0.0, 0.0)),
        (0.9, v(3.1, -2.0)),
        (-2.3, v(9.7, -9.6)), // near the corner: j's center lies across the boundary
    ];
    let lbox = 20.0;
    for &(a, g, beta) in &cases {
        for &(di, dj) in &sizes {
            let h = hand_end_on_contact(a, g, beta, di, dj);
            // The physical sign: a push up at x = a > 0 turns i counter-clockwise.
            assert_eq!(h.torque_i > 0.0, a > 0.0);
            for &(psi, t0) in &frames {
                let ri = t0;
                let rj = t0 + rot(h.cj, psi);
                let mk = |d: f64, p: DVec2, ang: f64| {
                    if d > 1.2 {
                        big(p, ang)
                    } else {
                        small(p, ang)
                    }
                };
                // Positions as given, wrapped into the box by hand.
                let wrap = |p: DVec2| p - (p / lbox).round() * lbox;
                let parts = [mk(di, wrap(ri), psi), mk(dj, wrap(rj), h.theta_j + psi)];
                let text = explicit_scene(
                    1.0,
                    [lbox, lbox],
                    "Still",
                    &parts,
                    &dynamics(K_E, 1.0, 0.02),
                    10,
                );
                let mut sim = build(&text);
                sim.prepare().unwrap();
                let st = &sim.state;
                let tag = format!("a={a} g={g} beta={beta} D=({di},{dj}) psi={psi}");
                assert_eq!(st.contacts.len(), 1, "{tag}");
                let c = st.contacts.as_slice()[0];
                assert_eq!((c.i, c.j), (0, 1));
                let dij = 0.5 * (di + dj);
                close(c.xi * dij, h.r, 1e-12, &format!("r_ij {tag}"));
                close_v(
                    c.normal,
                    rot(h.normal, psi),
                    1e-12,
                    &format!("normal {tag}"),
                );
                close_v(c.force, rot(h.force, psi), 1e-12, &format!("force {tag}"));
                close_v(c.arm_i, rot(h.arm_i, psi), 1e-12, &format!("arm i {tag}"));
                close_v(c.arm_j, rot(h.arm_j, psi), 1e-12, &format!("arm j {tag}"));
                close(st.torque[0], h.torque_i, 1e-12, &format!("torque i {tag}"));
                close(st.torque[1], h.torque_j, 1e-12, &format!("torque j {tag}"));
                assert_eq!(st.force[1], -st.force[0], "Newton's third law {tag}");
                // Angular momentum about a common origin, with j's image next to i.
                let pos = &st.bodies.kin.pos;
                let j_image = pos[0] + rot(h.cj, psi);
                let lattice = (pos[1] - j_image) / lbox;
                close_v(
                    lattice,
                    lattice.round(),
                    1e-12,
                    "image is a lattice translate",
                );
                close_v(
                    pos[1] - c.shift,
                    j_image,
                    1e-12,
                    &format!("image used {tag}"),
                );
                let balance = st.torque[0]
                    + st.torque[1]
                    + cross(pos[0], st.force[0])
                    + cross(j_image, st.force[1]);
                assert!(balance.abs() < 1e-12, "angular momentum {balance:e} {tag}");
            }
        }
    }
}

/// The overdamped balance: `r_dot = gammadot y xhat + F / (k_d v_i)` and
/// `theta_dot = -gammadot f(theta) + tau / (k_d v_i I_i)`, with the area and polar moment of
/// MODEL.md, for a contacting pair away from the flow's zero line (k_e, k_d not 1).
#[test]
fn velocities_follow_the_overdamped_force_and_torque_balance() {
    let (gd, k_e, k_d) = (0.05, 1.5, 2.0);
    for alpha in [1.0, 0.5, 0.0] {
        let parts = [small(v(0.4, 3.2), 0.35), big(v(1.3, 2.5), -1.1)];
        let text = explicit_scene(
            alpha,
            [20.0, 20.0],
            &format!("LeesEdwards(strain_rate: {gd:?})"),
            &parts,
            &dynamics(k_e, k_d, 0.02),
            10,
        );
        let mut sim = build(&text);
        sim.prepare().unwrap();
        let st = &sim.state;
        assert_eq!(st.contacts.len(), 1, "alpha {alpha}");
        let c = anisotropy(alpha);
        for (k, p) in parts.iter().enumerate() {
            let d = diameter_of(p);
            let drag = k_d * area(d, alpha);
            let r = st.bodies.kin.pos[k];
            let th = st.bodies.kin.orient[k].theta;
            let vel = v(gd * r.y, 0.0) + st.force[k] / drag;
            let omega = -0.5 * gd * (1.0 - c * (2.0 * th).cos())
                + st.torque[k] / (drag * polar_moment(d, alpha));
            let tag = format!("alpha {alpha} particle {k}");
            close_v(st.bodies.kin.vel[k], vel, 1e-14, &format!("velocity {tag}"));
            close(
                st.bodies.kin.omega[k],
                omega,
                1e-14,
                &format!("omega {tag}"),
            );
            assert!(st.force[k].length() > 1e-3, "{tag}: the contact pushes");
            if alpha > 0.0 {
                assert!(st.torque[k].abs() > 1e-4, "{tag}: and turns");
            }
        }
    }
}

/// Parallel spines side by side: the model takes the contact at the middle of the
/// overlapping range (MODEL.md, implementation notes), so the torque is the same for exactly
/// parallel spines and for spines tilted by far less than any tolerance.
#[test]
fn parallel_spines_touch_at_the_middle_of_their_overlap() {
    // i: small at the origin along x, spine x in [-0.5, 0.5]; j: small at (s, -g).
    let (s, g) = (-0.5, 0.9);
    let overlap_mid = 0.5 * ((-0.5f64).max(s - 0.5) + 0.5f64.min(s + 0.5));
    let fmag = K_E / 1.0 * (1.0 - g / 1.0);
    let point = v(overlap_mid, -0.5 * g);
    let torque_i = cross(point, v(0.0, fmag)); // = overlap_mid * F < 0: clockwise
    let torque_j = cross(point - v(s, -g), v(0.0, -fmag));
    assert!(torque_i < 0.0);
    for theta_j in [0.0, PI, 1e-10, -1e-10, PI + 1e-10] {
        let text = explicit_scene(
            1.0,
            [20.0, 20.0],
            "Still",
            &[small(v(0.0, 0.0), 0.0), small(v(s, -g), theta_j)],
            &dynamics(K_E, 1.0, 0.02),
            10,
        );
        let mut sim = build(&text);
        sim.prepare().unwrap();
        let st = &sim.state;
        assert_eq!(st.contacts.len(), 1);
        let c = st.contacts.as_slice()[0];
        close(c.xi, g, 1e-9, "r_ij of parallel spines");
        close_v(c.force, v(0.0, fmag), 1e-9, "force");
        close_v(
            c.arm_i,
            point,
            1e-6,
            &format!("contact point (theta_j = {theta_j:e})"),
        );
        close(st.torque[0], torque_i, 1e-6, "torque on i");
        close(st.torque[1], torque_j, 1e-6, "torque on j");
    }
}

/// The spine-distance kernel agrees with an independent computation (endpoint-to-segment
/// distances; the segments never cross here) on many random pairs, including near-parallel
/// ones and zero-length spines.
#[test]
fn spine_distance_matches_independent_computation() {
    let mut rng = Mix(0x5eed);
    let mut worst: f64 = 0.0;
    for k in 0..200_000 {
        let hi = if k % 7 == 0 {
            0.0
        } else {
            rng.uniform(0.0, 2.0)
        };
        let hj = if k % 11 == 0 {
            0.0
        } else {
            rng.uniform(0.0, 2.0)
        };
        let ti = rng.uniform(-PI, PI);
        let tj = if k % 3 == 0 {
            // Near parallel or antiparallel, on both sides of the kernel's parallel band.
            let tilt = 10f64.powf(rng.uniform(-9.0, -3.0)) * if k % 2 == 0 { 1.0 } else { -1.0 };
            ti + tilt + if k % 4 == 0 { PI } else { 0.0 }
        } else {
            rng.uniform(-PI, PI)
        };
        let ui = v(ti.cos(), ti.sin());
        let uj = v(tj.cos(), tj.sin());
        let cj = v(rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0));
        let indep = segment_distance(DVec2::ZERO, ui, hi, cj, uj, hj);
        if indep < 1e-3 {
            continue; // crossing or touching: excluded by construction in the engine
        }
        let got = closest_points(DVec2::ZERO, ui, hi, cj, uj, hj);
        // The returned points lie on the spines and realise the distance.
        assert!(got.si.abs() <= hi + 1e-12 && got.sj.abs() <= hj + 1e-12);
        let d = ui * got.si - (cj + uj * got.sj);
        close_v(got.d, d, 1e-12, "d is the closest-point difference");
        // Within 1e-5 rad of parallel the kernel takes the middle of the overlap by design
        // (spine.rs): the distance may then exceed the minimum by sin(angle) * overlap / 2.
        let sin = ui.perp_dot(uj).abs();
        let allowance = if sin < 1e-5 { sin * hi.min(hj) } else { 0.0 };
        let err = got.dist2.sqrt() - indep;
        worst = worst.max(err.abs() - allowance);
        assert!(
            err > -1e-12 && err < 1e-12 + allowance,
            "pair {k}: kernel {} vs independent {indep} (hi {hi} hj {hj} ui {ui:?} uj {uj:?} cj {cj:?})",
            got.dist2.sqrt()
        );
    }
    assert!(worst < 1e-12);
}

/// (c) Force and torque are minus the gradient of the elastic energy (central differences in
/// x, y and theta of every particle of a small cluster).
#[test]
fn forces_and_torques_are_minus_the_energy_gradient() {
    for alpha in [1.0, 0.4] {
        let parts = [
            small(v(0.0, 0.0), 0.3),
            big(v(1.1, 0.5), -0.8),
            small(v(-0.3, 0.9), 1.7),
            big(v(0.6, -1.0), 2.6),
        ];
        let text = explicit_scene(
            alpha,
            [20.0, 20.0],
            "Still",
            &parts,
            &dynamics(K_E, 1.0, 0.02),
            10,
        );
        let mut sim = build(&text);
        sim.prepare().unwrap();
        let contacts = sim.state.contacts.clone();
        assert!(contacts.len() >= 3, "cluster must have several contacts");
        for c in contacts.iter() {
            assert!(c.xi < 0.999, "no contact at the edge of range (non-smooth)");
        }
        assert_forces_are_minus_energy_gradient(&mut sim, &format!("alpha {alpha}"));
    }
}

// =======================================================================================
// 2. Relaxation without flow
// =======================================================================================

/// Runs a still-box relaxation; checks at every step that forces are pairwise (sum zero),
/// that the drag-weighted center stays put, and that the energy never rises by more than
/// `kink(...)` allows; returns the energy at every step.
///
/// With no flow the overdamped dynamics is the gradient flow `k_d v_i r_dot_i = -dU/dr_i`,
/// `k_d v_i I_i theta_dot_i = -dU/dtheta_i`, so `dU/dt <= 0`; Heun at small dt follows it
/// wherever `U` is smooth.
fn relax(alpha: f64, phi: f64, steps: usize, kink_allowance: bool) -> Vec<f64> {
    // The overlapping start: these tests follow the relaxation of its overlaps.
    let text = bidisperse_scene(alpha, 64, phi, "Still", 11, 100_000).replace(
        &format!("phi: {phi:?})"),
        &format!("phi: {phi:?}, start: Overlapping)"),
    );
    assert!(text.contains("start: Overlapping"));
    let mut sim = build(&text);
    let mut energies = Vec::with_capacity(steps);
    let mut before: Option<(Vec<f64>, Vec<tumble_systems::contact::Contact<Space2>>)> = None;
    for step in 0..steps {
        sim.prepare().unwrap();
        let st = &sim.state;
        // Energy from the contacts: (k_e/2)(1 - xi)^2 each.
        let e: f64 = st
            .contacts
            .iter()
            .map(|c| 0.5 * K_E * (1.0 - c.xi).powi(2))
            .sum();
        close(st.totals.energy, e, 1e-12 * e.max(1e-300), "energy sum");
        let fsum = st.force.iter().fold(DVec2::ZERO, |a, f| a + *f);
        let fscale = st.force.iter().map(|f| f.length()).sum::<f64>().max(1e-300);
        assert!(
            fsum.length() < 1e-12 * fscale,
            "step {step}: sum of forces {fsum:?}"
        );
        // sum_i k_d v_i rdot_i = sum_i F_i = 0 (no flow).
        let momentum = st
            .bodies
            .kin
            .vel
            .iter()
            .zip(&st.bodies.measure)
            .fold(DVec2::ZERO, |a, (u, m)| a + *u * *m);
        assert!(momentum.length() < 1e-12 * fscale, "step {step}");
        let theta: Vec<f64> = st.bodies.kin.orient.iter().map(|q| q.theta).collect();
        if let (Some((theta0, contacts0)), Some(&e0)) = (&before, energies.last()) {
            // Spherocylinders side by side have U(relative angle) with a V-shaped minimum at
            // parallel (either tilt brings an end closer), so an explicit step across it may
            // raise U by up to the slope, |F| (h_i + h_j), times the change of relative angle.
            let mut allowance = 0.0;
            if kink_allowance {
                for c in contacts0 {
                    let (i, j) = (c.i as usize, c.j as usize);
                    let (ui, uj) = (st.bodies.kin.orient[i].axis, st.bodies.kin.orient[j].axis);
                    if ui.perp_dot(uj).abs() < 0.05 {
                        let turn = (theta[i] - theta0[i]) - (theta[j] - theta0[j]);
                        let halves =
                            0.5 * alpha * (diameter_of_species(st, i) + diameter_of_species(st, j));
                        allowance += c.force.length() * halves * turn.abs();
                    }
                }
            }
            assert!(
                e <= e0 * (1.0 + 1e-12) + allowance,
                "alpha {alpha} phi {phi}: energy went up at step {step}: {e0} -> {e} (allowed {allowance:e})"
            );
        }
        energies.push(e);
        before = Some((theta, st.contacts.iter().copied().collect()));
        sim.advance().unwrap();
    }
    energies
}

/// Disks: smooth energy, strictly monotone relaxation at dt = 0.02, down by orders of
/// magnitude (phi = 0.9 is above disk jamming: the energy need not go to zero).
#[test]
fn relaxation_of_disks_decreases_energy_at_every_step() {
    let e = relax(0.0, 0.9, 4000, false);
    let (first, last) = (e[0], *e.last().unwrap());
    assert!(
        first > 1.0,
        "a random start at phi 0.9 overlaps a lot: {first}"
    );
    assert!(
        last < 1e-2 * first,
        "energy fell only from {first} to {last}"
    );
}

/// Spherocylinders (alpha = 1): monotone except for the bounded chatter of side-by-side
/// pairs about their parallel (non-smooth) minimum; below jamming the energy falls by orders
/// of magnitude.
#[test]
fn relaxation_of_spherocylinders_decreases_energy_except_at_parallel_kinks() {
    relax(1.0, 0.9, 3000, true);
    let e = relax(1.0, 0.8, 5000, true);
    let (first, last) = (e[0], *e.last().unwrap());
    assert!(first > 1.0, "a random start overlaps a lot: {first}");
    assert!(
        last < 1e-2 * first,
        "energy fell only from {first} to {last}"
    );
}

// =======================================================================================
// 3. Isolated particles in simple shear: the closed-form orbit
// =======================================================================================

/// Continuous phase of the orbit `theta_dot = -(gammadot/2)(1 - C cos 2 theta)`:
/// `psi = atan(sqrt((1+C)/(1-C)) tan theta)` advances uniformly,
/// `psi(t) = psi(0) - (gammadot/2) sqrt(1 - C^2) t`.
fn orbit_phase(theta: f64, c: f64) -> f64 {
    let p = ((1.0 + c).sqrt() * theta.sin()).atan2((1.0 - c).sqrt() * theta.cos());
    let mut d = p - theta;
    d -= 2.0 * PI * (d / (2.0 * PI)).round();
    theta + d
}

/// Time at which `series` (decreasing, sampled every `dt`) first reaches `level`.
fn crossing_time(series: &[f64], level: f64, dt: f64) -> f64 {
    for k in 1..series.len() {
        if series[k] <= level && series[k - 1] > level {
            let f = (series[k - 1] - level) / (series[k - 1] - series[k]);
            return (k as f64 - 1.0 + f) * dt;
        }
    }
    panic!("level {level} never reached");
}

#[test]
fn isolated_particles_follow_the_closed_form_orbit() {
    let (gd, dt) = (0.05, 0.02);
    for alpha in [1.0, 4.0] {
        let c = anisotropy(alpha);
        let root = (1.0 - c * c).sqrt();
        let period = 2.0 * PI / (gd * root); // time for theta to decrease by pi
        let theta0 = [0.3, 1.9, -1.0];
        let parts = [
            small(v(-15.0, 0.0), theta0[0]),
            big(v(0.0, 0.0), theta0[1]),
            small(v(15.0, 0.0), theta0[2]),
        ];
        let text = explicit_scene(
            alpha,
            [45.0, 45.0],
            &format!("LeesEdwards(strain_rate: {gd:?})"),
            &parts,
            &dynamics(K_E, 1.0, dt),
            1,
        );
        let mut sim = build(&text);
        let window = (2.0 * period / dt).round() as usize; // two periods
        let total = window + (0.3 * period / dt) as usize;
        let mut rotation = Rotation::new();
        let mut nematic = Nematic::<Space2>::new();
        let mut row = Vec::new();
        let mut thetas: Vec<Vec<f64>> = (0..3).map(|_| Vec::with_capacity(total)).collect();
        let (mut cos2, mut sin2) = (0.0, 0.0);
        let mut worst_phase: f64 = 0.0;
        for step in 0..total {
            sim.prepare().unwrap();
            let st = &sim.state;
            assert!(st.contacts.is_empty());
            let t = step as f64 * dt;
            for k in 0..3 {
                let th = st.bodies.kin.orient[k].theta;
                thetas[k].push(th);
                let expected = orbit_phase(theta0[k], c) - 0.5 * gd * root * t;
                worst_phase = worst_phase.max((orbit_phase(th, c) - expected).abs());
                // The instantaneous rate is the closed form's.
                close(
                    st.bodies.kin.omega[k],
                    -0.5 * gd * (1.0 - c * (2.0 * th).cos()),
                    1e-14,
                    "theta_dot = -gammadot f(theta)",
                );
                if step < window {
                    cos2 += (2.0 * th).cos();
                    sin2 += (2.0 * th).sin();
                }
            }
            if step < window {
                rotation.sample(st, true, &mut row);
                nematic.sample(st, true, &mut row);
            }
            sim.advance().unwrap();
        }
        let tag = format!("alpha {alpha}");
        assert!(
            worst_phase < 1e-5,
            "{tag}: orbit phase off by {worst_phase:e}"
        );
        for (k, series) in thetas.iter().enumerate() {
            let t1 = crossing_time(series, theta0[k] - PI, dt);
            let t2 = crossing_time(series, theta0[k] - 2.0 * PI, dt);
            // Heun's global error is O((gammadot dt)^2) = O(1e-6) relative.
            close(t1, period, 1e-6 * period, &format!("{tag}: first period"));
            close(
                t2 - t1,
                period,
                1e-6 * period,
                &format!("{tag}: second period"),
            );
        }
        let est = |list: Vec<tumble_systems::observe::Estimate>, name: &str| {
            list.into_iter().find(|e| e.name == name).unwrap().mean
        };
        let rate = est(Observer::<Space2>::summary(&rotation, 1), "rotation");
        // The window is two periods to within half a step: relative error <~ dt / (4 T).
        close(
            rate,
            0.5 * root,
            1e-4 * root,
            &format!("{tag}: -<omega>/gammadot"),
        );
        let s2_expected = (1.0 - root) / c;
        let summary = nematic.summary(1);
        let s2 = est(summary.clone(), "S2");
        let theta2 = est(summary, "theta2");
        close(s2, s2_expected, 1e-4, &format!("{tag}: S2 of <T>"));
        assert!(theta2.abs() < 1e-4, "{tag}: theta2 {theta2}");
        let n = (3 * window) as f64;
        let s2_own = ((cos2 / n).powi(2) + (sin2 / n).powi(2)).sqrt();
        close(s2_own, s2_expected, 1e-4, &format!("{tag}: S2 from angles"));
    }
}

/// A disk turns at exactly -gammadot/2, whatever its angle.
#[test]
fn isolated_disk_turns_at_half_the_shear_rate() {
    let (gd, dt) = (0.05, 0.02);
    let theta0 = [0.3, -2.0];
    let text = explicit_scene(
        0.0,
        [20.0, 20.0],
        &format!("LeesEdwards(strain_rate: {gd:?})"),
        &[small(v(0.0, 0.0), theta0[0]), big(v(5.0, 3.0), theta0[1])],
        &dynamics(K_E, 1.0, dt),
        1,
    );
    let mut sim = build(&text);
    let mut rotation = Rotation::new();
    let mut row = Vec::new();
    for step in 0..5000 {
        sim.prepare().unwrap();
        let st = &sim.state;
        let t = step as f64 * dt;
        for (k, th0) in theta0.iter().enumerate() {
            let w = st.bodies.kin.omega[k];
            assert!((w + 0.5 * gd).abs() <= 1e-16, "omega {w} at step {step}");
            let th = st.bodies.kin.orient[k].theta;
            close(th, th0 - 0.5 * gd * t, 1e-10, "theta(t)");
        }
        row.clear();
        rotation.sample(st, true, &mut row);
        close(row[0], 0.5, 1e-14, "rotation observer of a disk");
        sim.advance().unwrap();
    }
}

// =======================================================================================
// 4. Pure shear: relaxation toward the extensional axis
// =======================================================================================

#[test]
fn pure_shear_aligns_isolated_particles_with_the_extensional_axis() {
    let (gd, dt, alpha) = (0.05, 0.02, 1.0);
    let c = anisotropy(alpha);
    let (lx, ly) = (10.0, 300.0);
    // On the line x = 0 the host flow is (0, -gammadot y / 2): particles keep x = 0.
    let theta0 = [0.3, 1.2, -0.7, 2.0, 1.5];
    let y0 = [0.0, 50.0, -50.0, 100.0, -100.0];
    let parts: Vec<_> = (0..5)
        .map(|k| {
            if k % 2 == 0 {
                small(v(0.0, y0[k]), theta0[k])
            } else {
                big(v(0.0, y0[k]), theta0[k])
            }
        })
        .collect();
    let steps = 4000; // strain 4
    let text = explicit_scene(
        alpha,
        [lx, ly],
        &format!("PureShear(strain_rate: {gd:?})"),
        &parts,
        &dynamics(K_E, 1.0, dt),
        steps,
    );
    let mut sim = build(&text);
    for step in 0..=steps {
        sim.prepare().unwrap();
        let st = &sim.state;
        assert!(st.contacts.is_empty());
        let t = step as f64 * dt;
        let strain = gd * t;
        close(st.strain(), strain, 1e-12, "strain");
        let g = st.geometry();
        close(g.sides.x, lx * (0.5 * strain).exp(), 1e-9, "L_x grows");
        close(g.sides.y, ly * (-0.5 * strain).exp(), 1e-9, "L_y shrinks");
        for k in 0..5 {
            // d tan(theta)/dt = theta_dot / cos^2 = -gammadot C tan(theta):
            // tan(theta) = tan(theta0) exp(-C gammadot t), on theta0's branch.
            let branch = (theta0[k] / PI).round();
            let reduced = theta0[k] - branch * PI;
            let expected = branch * PI + (reduced.tan() * (-c * strain).exp()).atan();
            let th = st.bodies.kin.orient[k].theta;
            close(
                th,
                expected,
                1e-6,
                &format!("theta of particle {k} at step {step}"),
            );
            let th_dot = -0.5 * gd * c * (2.0 * th).sin();
            close(st.bodies.kin.omega[k], th_dot, 1e-14, "theta_dot");
            // Affine motion: y(t) = y0 exp(-gammadot t / 2), x stays 0.
            let p = st.bodies.kin.pos[k];
            close(p.x, 0.0, 1e-12, "x");
            close(
                p.y,
                y0[k] * (-0.5 * strain).exp(),
                1e-6 * y0[k].abs().max(1.0),
                "y",
            );
        }
        if step < steps {
            sim.advance().unwrap();
        }
    }
    // Every one has turned toward theta = 0 (mod pi).
    let dist = |x: f64| (x - PI * (x / PI).round()).abs();
    for (k, (q, th0)) in sim.state.bodies.kin.orient.iter().zip(theta0).enumerate() {
        assert!(dist(q.theta) < dist(th0), "particle {k}: {}", q.theta);
    }
}

// =======================================================================================
// 5. Lees-Edwards boundary
// =======================================================================================

/// Builds a sheared box at a given step count (hence strain), with particles placed by hand.
fn sheared_at(
    alpha: f64,
    lbox: f64,
    gd: f64,
    dt: f64,
    parts: &[Particle],
    step: u64,
) -> Simulation<Space2> {
    let text = explicit_scene(
        alpha,
        [lbox, lbox],
        &format!("LeesEdwards(strain_rate: {gd:?})"),
        parts,
        &dynamics(K_E, 1.0, dt),
        1_000_000,
    );
    let mut sim = build(&text);
    sim.state.clock.step = step;
    sim.state.neighbors.invalidate();
    sim
}

/// (a) A pair straddling the sheared boundary feels exactly what the same relative
/// configuration feels in the middle of the box.
#[test]
fn pair_across_the_sheared_boundary_matches_the_same_pair_inside() {
    let (lbox, gd, dt) = (20.0, 0.01, 0.02);
    let (th_i, th_j) = (0.4, -0.9);
    for step in [1850u64, 4000, 6100, 31_234] {
        for i_on_top in [true, false] {
            // r_i - (image of r_j): i below the image above j, or above the image below.
            let rel = if i_on_top {
                v(0.45, -1.05)
            } else {
                v(-0.45, 1.05)
            };
            let mut sim_mid = sheared_at(
                1.0,
                lbox,
                gd,
                dt,
                &[big(v(0.3, -0.2) + rel, th_i), small(v(0.3, -0.2), th_j)],
                step,
            );
            sim_mid.prepare().unwrap();
            let strain = sim_mid.state.strain();
            let off = le_offset(strain, lbox, lbox);
            // j near one boundary, i near the other, next to j's image across it.
            let (rj, image) = if i_on_top {
                let rj = v(-3.0, -9.3);
                (rj, v(rj.x + off, rj.y + lbox))
            } else {
                let rj = v(2.0, 9.5);
                (rj, v(rj.x - off, rj.y - lbox))
            };
            let ri = image + rel;
            let ri = v(ri.x - lbox * (ri.x / lbox).round(), ri.y);
            assert!(ri.y.abs() < 0.5 * lbox && (ri.y - rj.y).abs() > 0.5 * lbox);
            let mut sim = sheared_at(1.0, lbox, gd, dt, &[big(ri, th_i), small(rj, th_j)], step);
            sim.prepare().unwrap();
            let tag = format!("step {step} strain {strain} offset {off} top {i_on_top}");
            let (a, b) = (&sim.state, &sim_mid.state);
            assert_eq!(
                b.contacts.len(),
                1,
                "the relative configuration is a contact"
            );
            assert_eq!(a.contacts.len(), 1, "{tag}");
            let (ca, cb) = (a.contacts.as_slice()[0], b.contacts.as_slice()[0]);
            let tol = 1e-12;
            close(ca.xi, cb.xi, tol, &format!("xi {tag}"));
            close_v(ca.normal, cb.normal, tol, &format!("normal {tag}"));
            close_v(ca.force, cb.force, tol, &format!("force {tag}"));
            close_v(ca.arm_i, cb.arm_i, tol, &format!("arm i {tag}"));
            close_v(ca.arm_j, cb.arm_j, tol, &format!("arm j {tag}"));
            close_v(ca.separation(), rel, tol, &format!("separation {tag}"));
            close_v(rj - ca.shift, image, tol, &format!("image of j {tag}"));
            for k in 0..2 {
                close(a.torque[k], b.torque[k], tol, &format!("torque {k} {tag}"));
                // Same motion relative to the host flow, same rotation.
                let na = a.bodies.kin.vel[k] - v(gd * a.bodies.kin.pos[k].y, 0.0);
                let nb = b.bodies.kin.vel[k] - v(gd * b.bodies.kin.pos[k].y, 0.0);
                close_v(na, nb, tol, &format!("non-affine velocity {k} {tag}"));
                close(
                    a.bodies.kin.omega[k],
                    b.bodies.kin.omega[k],
                    tol,
                    &format!("omega {k} {tag}"),
                );
            }
            close(a.totals.energy, b.totals.energy, tol, "energy");
        }
    }
}

/// (a') Over many steps, a straddling pair evolves exactly as the same pair in the middle of
/// the box (this needs Heun's second stage to see the box at the end of the step).
#[test]
fn pair_across_the_sheared_boundary_evolves_like_the_pair_inside() {
    let (lbox, gd, dt) = (20.0, 0.05, 0.02);
    let rel = v(0.3, -1.0);
    let (th_i, th_j) = (0.2, 1.1);
    let start = 7130u64; // strain 7.13: offset 142.6 wrapped to 2.6
    let mut mid = sheared_at(
        1.0,
        lbox,
        gd,
        dt,
        &[big(v(0.0, 0.5) + rel, th_i), small(v(0.0, 0.5), th_j)],
        start,
    );
    let strain = gd * dt * start as f64;
    let off = le_offset(strain, lbox, lbox);
    let rj = v(-4.0, -9.4);
    let image = v(rj.x + off, rj.y + lbox);
    let ri = image + rel;
    let ri = v(ri.x - lbox * (ri.x / lbox).round(), ri.y);
    let mut edge = sheared_at(1.0, lbox, gd, dt, &[big(ri, th_i), small(rj, th_j)], start);
    for step in 0..400 {
        mid.prepare().unwrap();
        edge.prepare().unwrap();
        let (a, b) = (&edge.state, &mid.state);
        assert_eq!(a.contacts.len(), b.contacts.len(), "step {step}");
        let off = le_offset(a.strain(), lbox, lbox);
        let sep_a = nearest_image(a.bodies.kin.pos[0] - a.bodies.kin.pos[1], lbox, lbox, off);
        let sep_b = nearest_image(b.bodies.kin.pos[0] - b.bodies.kin.pos[1], lbox, lbox, off);
        close_v(sep_a, sep_b, 1e-10, &format!("separation at step {step}"));
        for k in 0..2 {
            close(
                a.bodies.kin.orient[k].theta,
                b.bodies.kin.orient[k].theta,
                1e-10,
                &format!("theta {k} at step {step}"),
            );
        }
        edge.advance().unwrap();
        mid.advance().unwrap();
    }
    // The pair did move apart (the test is not trivially static).
    let off = le_offset(mid.state.strain(), lbox, lbox);
    let sep = nearest_image(
        mid.state.bodies.kin.pos[0] - mid.state.bodies.kin.pos[1],
        lbox,
        lbox,
        off,
    );
    assert!((sep - rel).length() > 0.1);
}

/// Unwrapped displacement of one step: undoes the lattice shift of a Lees-Edwards wrap at
/// `strain` (offset `strain L_y` per box crossed in y) and whole periods in x.
fn unwrap_step(d: DVec2, strain: f64, lx: f64, ly: f64) -> (DVec2, i32) {
    let ny = (d.y / ly).round();
    let mut out = v(d.x, d.y - ny * ly);
    out.x -= ny * strain * ly;
    out.x -= lx * (out.x / lx).round();
    (out, ny as i32)
}

/// (b) Trajectories stay continuous through the boundaries: an isolated particle crossing the
/// x boundary moves by exactly its affine velocity times dt; a contacting pair pushed through
/// the sheared (top) boundary keeps a continuous separation, and the member that crosses
/// moves by exactly its velocity times dt.
#[test]
fn trajectories_are_continuous_across_the_boundaries() {
    let (lbox, gd, dt) = (20.0, 0.05, 0.02);
    // Isolated disk high in the box, drifting right through x = L/2.
    let y = 8.0;
    let mut sim = sheared_at(0.0, lbox, gd, dt, &[small(v(9.5, y), 0.0)], 0);
    let mut crossings = 0;
    for _ in 0..400 {
        sim.prepare().unwrap();
        let before = sim.state.bodies.kin.pos[0];
        sim.advance().unwrap();
        let after = sim.state.bodies.kin.pos[0];
        if (after.x - before.x).abs() > 0.5 * lbox {
            crossings += 1;
        }
        let (d, _) = unwrap_step(after - before, sim.state.strain(), lbox, lbox);
        close_v(d, v(gd * y * dt, 0.0), 1e-13, "affine step");
    }
    assert_eq!(crossings, 1, "the disk crossed x = L/2 once");

    // A pair of overlapping disks just below the top: the upper one is pushed through it.
    let start = 6100; // strain 6.1: offset 6.1 L = 122, wrapped to 2.0
    let parts = [small(v(1.0, 9.8), 0.0), big(v(1.1, 9.0), 0.0)];
    let mut sim = sheared_at(0.0, lbox, gd, dt, &parts, start);
    let off = le_offset(sim.state.strain(), lbox, lbox);
    assert!(off.abs() > 1.0, "offset {off} should be non-trivial");
    let mut jumps = 0;
    let mut prev_sep: Option<DVec2> = None;
    for step in 0..300 {
        sim.prepare().unwrap();
        let st = &sim.state;
        let pos = st.bodies.kin.pos.clone();
        let sep = nearest_image(
            pos[0] - pos[1],
            lbox,
            lbox,
            le_offset(st.strain(), lbox, lbox),
        );
        if let Some(p) = prev_sep {
            assert!(
                (sep - p).length() < 0.02,
                "separation jumped at step {step}: {p:?} -> {sep:?}"
            );
        }
        prev_sep = Some(sep);
        assert_eq!(
            st.contacts.len(),
            usize::from(sep.length() < 1.2),
            "step {step}"
        );
        sim.advance().unwrap();
        let after = sim.state.bodies.kin.pos.clone();
        for k in 0..2 {
            let (d, ny) = unwrap_step(after[k] - pos[k], sim.state.strain(), lbox, lbox);
            if ny != 0 {
                jumps += 1;
                assert_eq!((k, ny), (0, -1), "the upper disk leaves through the top");
            }
            close_v(
                d,
                sim.state.bodies.kin.vel[k] * dt,
                1e-12,
                &format!("step of particle {k} at step {step}"),
            );
            assert!(d.length() < 0.02);
        }
    }
    assert_eq!(jumps, 1, "the upper disk crossed the top once");
}

// =======================================================================================
// 6. Broadphase against brute force
// =======================================================================================

/// Every contact, from all pairs by brute force (same kernel, engine's minimum image).
fn brute_force_contacts(sim: &Simulation<Space2>, alpha: f64) -> BTreeSet<(u32, u32)> {
    let st = &sim.state;
    let g = st.geometry();
    let kin = &st.bodies.kin;
    let n = st.len();
    let diam: Vec<f64> = (0..n).map(|k| diameter_of_species(st, k)).collect();
    let mut out = BTreeSet::new();
    for i in 0..n {
        for j in i + 1..n {
            let (d, _) = g.min_image(kin.pos[i] - kin.pos[j]);
            let cp = closest_points(
                DVec2::ZERO,
                kin.orient[i].axis,
                0.5 * alpha * diam[i],
                -d,
                kin.orient[j].axis,
                0.5 * alpha * diam[j],
            );
            let dij = 0.5 * (diam[i] + diam[j]);
            if cp.dist2 < dij * dij {
                out.insert((i as u32, j as u32));
            }
        }
    }
    out
}

/// A set of pairs `(i, j)`, `i < j`.
type PairSet = BTreeSet<(u32, u32)>;

/// Sides and Lees-Edwards offset of the box at the current strain, from the scene's box and
/// the formulas of MODEL.md (not from the engine's geometry).
fn lattice(st: &tumble_systems::system::State<Space2>) -> (f64, f64, f64) {
    use tumble_systems::sim_box::Deformation;
    let (lx, ly) = (st.sim_box.sides.x, st.sim_box.sides.y);
    let strain = st.strain();
    match st.sim_box.deformation {
        Deformation::Still => (lx, ly, 0.0),
        Deformation::SimpleShear { .. } => (lx, ly, le_offset(strain, lx, ly)),
        Deformation::PureShear { .. } => {
            let s = (0.5 * strain).exp();
            (lx * s, ly / s, 0.0)
        }
    }
}

/// Pairs whose bounding circles, grown by `skin`, overlap (and without the skin), by brute
/// force through the engine's minimum image.
fn pairs_in_reach(st: &tumble_systems::system::State<Space2>, skin: f64) -> (PairSet, PairSet) {
    let g = st.geometry();
    let (pos, reach) = (&st.bodies.kin.pos, &st.bodies.reach);
    let (mut grown, mut bare) = (BTreeSet::new(), BTreeSet::new());
    for i in 0..st.len() {
        for j in i + 1..st.len() {
            let d2 = g.min_image(pos[i] - pos[j]).0.length_squared();
            let r = reach[i] + reach[j];
            if d2 < (r + skin) * (r + skin) {
                grown.insert((i as u32, j as u32));
            }
            if d2 < r * r {
                bare.insert((i as u32, j as u32));
            }
        }
    }
    (grown, bare)
}

fn check_broadphase(box_spec: &str, phi: f64, steps: usize, alpha: f64, min_builds: u64) {
    let text = bidisperse_scene(alpha, 200, phi, box_spec, 3, steps as u64);
    let mut sim = build(&text);
    let mut builds = 0;
    for step in 0..steps {
        sim.prepare().unwrap();
        // The candidate list: at a build, exactly the pairs whose bounding circles plus skin
        // overlap; at every step, at least every pair whose bounding circles overlap.
        let st = &sim.state;
        let candidates: BTreeSet<(u32, u32)> = st.neighbors.pairs.iter().copied().collect();
        let (within_skin, within_reach) = pairs_in_reach(st, st.neighbors.skin);
        if st.neighbors.builds != builds {
            builds = st.neighbors.builds;
            assert_eq!(
                candidates,
                within_skin,
                "{box_spec} step {step}: list built with {} pairs missing",
                within_skin.difference(&candidates).count()
            );
        }
        assert!(
            within_reach.is_subset(&candidates),
            "{box_spec} step {step}: stale list misses {:?}",
            within_reach.difference(&candidates).collect::<Vec<_>>()
        );
        let listed: BTreeSet<(u32, u32)> = sim.state.contacts.iter().map(|c| (c.i, c.j)).collect();
        assert_eq!(listed.len(), sim.state.contacts.len(), "duplicate contacts");
        let all = brute_force_contacts(&sim, alpha);
        assert_eq!(
            listed,
            all,
            "{box_spec} step {step}: contacts missed {:?}, extra {:?}",
            all.difference(&listed).collect::<Vec<_>>(),
            listed.difference(&all).collect::<Vec<_>>()
        );
        // The contact distance agrees with an independent segment distance and image search.
        let st = &sim.state;
        let (lx, ly, off) = lattice(st);
        let kin = &st.bodies.kin;
        for c in st.contacts.iter() {
            let (i, j) = (c.i as usize, c.j as usize);
            let d = nearest_image(kin.pos[i] - kin.pos[j], lx, ly, off);
            let hd = |k: usize| 0.5 * alpha * diameter_of_species(st, k);
            let r = segment_distance(
                DVec2::ZERO,
                kin.orient[i].axis,
                hd(i),
                -d,
                kin.orient[j].axis,
                hd(j),
            );
            // Inside the kernel's parallel band (1e-5 rad) the middle of the overlap is taken:
            // the distance may exceed the minimum by sin(angle) * overlap / 2.
            let sin = kin.orient[i].axis.perp_dot(kin.orient[j].axis).abs();
            let allowance = if sin < 1e-5 {
                sin * hd(i).min(hd(j))
            } else {
                0.0
            };
            let err = c.xi * c.aux - r;
            assert!(
                err > -1e-12 && err < 1e-12 + allowance,
                "r_ij {} against independent distance {r} (sin {sin:e})",
                c.xi * c.aux
            );
        }
        sim.advance().unwrap();
    }
    let builds = sim.state.neighbors.builds;
    assert!(
        builds >= min_builds && (builds as usize) < steps / 5,
        "{box_spec}: {builds} neighbor-list builds in {steps} steps"
    );
}

fn diameter_of_species(st: &tumble_systems::system::State<Space2>, k: usize) -> f64 {
    match st.bodies.species[k] {
        tumble_systems::components::Species::Small => 1.0,
        tumble_systems::components::Species::Big => 1.4,
    }
}

#[test]
fn neighbor_list_finds_every_contact_under_simple_shear() {
    // Strain 0.6 over the run: the skin alone forces a rebuild every ~0.1 of strain.
    check_broadphase("LeesEdwards(strain_rate: 0.05)", 0.85, 600, 1.0, 5);
}

#[test]
fn neighbor_list_finds_every_contact_under_pure_shear() {
    check_broadphase(
        "PureShear(strain_rate: 0.05, aspect: 2.0)",
        0.85,
        400,
        1.0,
        3,
    );
}

/// Particles that move exactly with the flow never trigger a rebuild by their own motion:
/// the list must still go stale with the strain, or the flow carries pairs into contact
/// unseen. Two disks on crossing affine paths (simple shear: one passes over the other;
/// pure shear: both on the compressed axis) must meet, exactly when brute force says so.
#[test]
fn neighbor_list_catches_pairs_brought_together_by_the_flow_alone() {
    let cases = [
        (
            "LeesEdwards(strain_rate: 0.05)",
            [30.0, 30.0],
            [small(v(-6.0, 0.5), 0.0), big(v(0.0, -0.5), 0.0)],
            6000,
        ),
        (
            "PureShear(strain_rate: 0.05)",
            [40.0, 40.0],
            [small(v(0.0, 4.0), 0.0), big(v(0.0, -4.0), 0.0)],
            4500,
        ),
    ];
    for (box_spec, size, parts, steps) in cases {
        let text = explicit_scene(
            0.0,
            size,
            box_spec,
            &parts,
            &dynamics(K_E, 1.0, 0.02),
            steps,
        );
        let mut sim = build(&text);
        let mut touching = 0;
        for step in 0..steps {
            sim.prepare().unwrap();
            let listed: BTreeSet<(u32, u32)> =
                sim.state.contacts.iter().map(|c| (c.i, c.j)).collect();
            assert_eq!(
                listed,
                brute_force_contacts(&sim, 0.0),
                "{box_spec} step {step}"
            );
            touching += listed.len();
            sim.advance().unwrap();
        }
        assert!(touching > 0, "{box_spec}: the disks never met");
        assert!(
            sim.state.neighbors.builds > 10,
            "{box_spec}: the strain forces rebuilds"
        );
    }
}

// =======================================================================================
// 7. Determinism
// =======================================================================================

#[test]
fn same_scene_gives_bitwise_identical_runs() {
    let text = bidisperse_scene(1.0, 64, 0.85, "LeesEdwards(strain_rate: 0.01)", 5, 1000);
    let run = || {
        let mut sim = build(&text);
        for _ in 0..300 {
            sim.step().unwrap();
        }
        let kin = sim.state.bodies.kin.clone();
        let bits: Vec<u64> = kin
            .pos
            .iter()
            .flat_map(|p| [p.x.to_bits(), p.y.to_bits()])
            .chain(kin.orient.iter().map(|q| q.theta.to_bits()))
            .collect();
        bits
    };
    let (a, b) = (run(), run());
    assert_eq!(a.len(), 64 * 3);
    assert_eq!(a, b);
}
