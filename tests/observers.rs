//! The distribution observers against configurations whose answer is known exactly:
//! contact locations on the surface, and the transverse density correlation.

use std::path::Path;
use tumble::model::build_2d;
use tumble_systems::observe::Table;

/// Runs a scene's sampling loop by hand (every step sampled, all steady) and returns the
/// tables of its observers.
fn tables(scene: &str, steps: u64) -> Vec<Table> {
    let resolved = tumble::scene::parse(scene, Path::new("observers.ron")).expect("valid scene");
    let mut sim = build_2d(&resolved).expect("builds");
    let mut row = Vec::new();
    for step in 0..=steps {
        sim.prepare().unwrap();
        for o in sim.observers.iter_mut() {
            o.sample(&sim.state, true, &mut row);
        }
        if step < steps {
            sim.advance().unwrap();
        }
    }
    sim.observers.iter().flat_map(|o| o.tables()).collect()
}

fn column(table: &Table, name: &str) -> Vec<f64> {
    let k = table.columns.iter().position(|c| *c == name).unwrap();
    table.rows.iter().map(|r| r[k]).collect()
}

/// Two disks touching along x, both axes along +x: the contact sits at polar angle 0 on the
/// left disk and at pi on the right one. With 72 bins each of those bins holds half the
/// contacts on 1/72 of the surface: `P = 36` there and 0 elsewhere.
#[test]
fn contact_angles_put_a_head_on_contact_at_zero_and_pi() {
    let scene = "(particles: Explicit(shape: Spherocylinder(alpha: 0.0), box_size: [20.0, 20.0],
                   particles: [(size: Small, position: [0.0, 0.0], angle: 0.0),
                               (size: Small, position: [0.9, 0.0], angle: 0.0)]),
                  box: Still, observers: [ContactAngles(bins: 72)], run: (duration: Steps(1)))";
    let t = tables(scene, 1);
    assert_eq!(t.len(), 1);
    let p = column(&t[0], "P");
    let count = column(&t[0], "count");
    assert_eq!(p.len(), 72);
    assert_eq!(count[0], 2.0, "one contact on the left disk per sample");
    assert_eq!(count[36], 2.0);
    for (k, v) in p.iter().enumerate() {
        // The surface shares come from quadrature: right to well under 1e-3.
        let expected = if k == 0 || k == 36 { 36.0 } else { 0.0 };
        assert!((v - expected).abs() < 36.0 * 1e-3, "bin {k}: {v}");
    }
}

/// A T: a vertical spherocylinder standing on the middle of a horizontal one's flat side.
/// The contact is at polar angle pi/2 (the waist) of the lower one and at pi (straight behind
/// its axis) of the upper one. With 4 bins each quarter of the surface holds a quarter of the
/// perimeter (by symmetry), so each of the two bins that hold one of the two contacts has
/// `P = (1/2) / (1/4) = 2`.
#[test]
fn contact_angles_weigh_by_surface_length() {
    let scene = "(particles: Explicit(shape: Spherocylinder(alpha: 2.0), box_size: [30.0, 30.0],
                   particles: [(size: Small, position: [0.0, 0.0], angle: 0.0),
                               (size: Small, position: [0.0, 1.95], angle: 1.5707963267948966)]),
                  box: Still, observers: [ContactAngles(bins: 4)], run: (duration: Steps(1)))";
    let t = tables(scene, 0);
    let p = column(&t[0], "P");
    let count = column(&t[0], "count");
    assert_eq!(count, vec![0.0, 1.0, 1.0, 0.0]);
    assert!(
        (p[1] - 2.0).abs() < 2e-3 && (p[2] - 2.0).abs() < 2e-3,
        "{p:?}"
    );
}

/// Disks on a square lattice of spacing 2 in a 40 x 40 box, layers 0.5 thick: every fourth
/// layer holds a row of 20 disks (density 1 per unit area in it), the others none. Then
/// `<n> = 1/4`, `<n(y + y') n(y')>` is 1/4 at lags that are multiples of 2 and 0 otherwise,
/// the mean density is 1/4 and `L_perp = 40`, so `C = 160 (1/4 - 1/16) = 30` at those lags
/// and `160 (0 - 1/16) = -10` at the others.
#[test]
fn density_correlation_of_a_lattice_is_exact() {
    let mut particles = String::new();
    for i in 0..20 {
        for j in 0..20 {
            let (x, y) = (-19.5 + 2.0 * i as f64, -19.75 + 2.0 * j as f64);
            particles.push_str(&format!("(size: Small, position: [{x:?}, {y:?}]),"));
        }
    }
    let scene = format!(
        "(particles: Explicit(shape: Spherocylinder(alpha: 0.0), box_size: [40.0, 40.0],
           particles: [{particles}]),
          box: Still, observers: [DensityCorrelation(layer: 0.5)], run: (duration: Steps(1)))"
    );
    let t = tables(&scene, 0);
    let y = column(&t[0], "y");
    let c = column(&t[0], "C");
    assert_eq!(y.len(), 41, "lags 0 to half the height");
    for (m, (y, c)) in y.iter().zip(&c).enumerate() {
        assert!((y - 0.5 * m as f64).abs() < 1e-12);
        let expected = if m % 4 == 0 { 30.0 } else { -10.0 };
        assert!((c - expected).abs() < 1e-9, "lag {m}: {c}");
    }
}

/// Uncorrelated centers (a dilute random fill): `C(0) = 1/Delta y` from each particle's
/// correlation with itself, and `C(y) ~ 0` beyond.
#[test]
fn density_correlation_of_an_ideal_gas_is_a_spike_at_zero() {
    let scene = "(seed: 4, particles: Bidisperse(shape: Spherocylinder(alpha: 0.0), count: 8192, phi: 0.01),
                  box: Still, observers: [DensityCorrelation(layer: 1.0)], run: (duration: Steps(1)))";
    let t = tables(scene, 0);
    let c = column(&t[0], "C");
    assert!((c[0] - 1.0).abs() < 0.1, "C(0) = {}", c[0]);
    let rest = &c[1..];
    let mean = rest.iter().sum::<f64>() / rest.len() as f64;
    let rms = (rest.iter().map(|v| v * v).sum::<f64>() / rest.len() as f64).sqrt();
    assert!(mean.abs() < 0.01, "mean C beyond 0: {mean}");
    assert!(rms < 0.1, "rms C beyond 0: {rms}");
}
