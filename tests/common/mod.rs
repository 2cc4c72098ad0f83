//! Shared helpers of the integration tests: scene text, simulation building, and independent
//! re-implementations of the model's formulas (written from MODEL.md, not from the engine).

#![allow(dead_code)]

use glam::DVec2;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::process::Command;
use tumble::model::{build_2d, Simulation};
use tumble_systems::space::{Angle2, Space2};

/// One explicitly placed particle: `("Small" | "Big" | "Diameter(d)", position, angle)`.
#[derive(Clone, Debug)]
pub struct Particle {
    pub size: String,
    pub pos: DVec2,
    pub angle: f64,
}

pub fn small(pos: DVec2, angle: f64) -> Particle {
    Particle {
        size: "Small".into(),
        pos,
        angle,
    }
}

pub fn big(pos: DVec2, angle: f64) -> Particle {
    Particle {
        size: "Big".into(),
        pos,
        angle,
    }
}

/// Diameter of the species named in a [`Particle`] (size ratio 1.4).
pub fn diameter_of(p: &Particle) -> f64 {
    match p.size.as_str() {
        "Small" => 1.0,
        "Big" => 1.4,
        other => panic!("unknown size {other}"),
    }
}

/// The default dynamics written out, with the given stiffness, drag and time step.
pub fn dynamics(k_e: f64, k_d: f64, dt: f64) -> String {
    format!(
        "[CellList(skin: 0.3), SpineContacts, HarmonicRepulsion(k_e: {k_e:?}), \
         MeanFieldDrag(k_d: {k_d:?}), Heun(dt: {dt:?})]"
    )
}

/// Scene text with explicitly placed particles.
pub fn explicit_scene(
    alpha: f64,
    box_size: [f64; 2],
    box_spec: &str,
    particles: &[Particle],
    dynamics: &str,
    steps: u64,
) -> String {
    let list: Vec<String> = particles
        .iter()
        .map(|p| {
            format!(
                "(size: {}, position: [{:?}, {:?}], angle: {:?})",
                p.size, p.pos.x, p.pos.y, p.angle
            )
        })
        .collect();
    format!(
        "(\n  name: \"test\",\n  particles: Explicit(\n    shape: Spherocylinder(alpha: {alpha:?}),\n    \
         box_size: [{:?}, {:?}],\n    particles: [{}],\n  ),\n  box: {box_spec},\n  \
         dynamics: {dynamics},\n  run: (duration: Steps({steps})),\n)\n",
        box_size[0],
        box_size[1],
        list.join(", ")
    )
}

/// Scene text of a random bidisperse packing.
pub fn bidisperse_scene(
    alpha: f64,
    count: usize,
    phi: f64,
    box_spec: &str,
    seed: u64,
    steps: u64,
) -> String {
    format!(
        "(name: \"test\", seed: {seed}, particles: Bidisperse(shape: Spherocylinder(alpha: {alpha:?}), \
         count: {count}, phi: {phi:?}), box: {box_spec}, run: (duration: Steps({steps})))"
    )
}

/// Parses and builds a scene, panicking with the engine's message on failure.
pub fn build(text: &str) -> Simulation<Space2> {
    let resolved = tumble::scene::parse(text, Path::new("x.ron"))
        .unwrap_or_else(|e| panic!("scene rejected: {e}\n{text}"));
    build_2d(&resolved).unwrap_or_else(|e| panic!("scene not built: {e}\n{text}"))
}

/// Overwrites the position and orientation of particle `k` (and forgets the neighbor list).
pub fn place(sim: &mut Simulation<Space2>, k: usize, pos: DVec2, angle: f64) {
    sim.state.bodies.kin.pos[k] = pos;
    sim.state.bodies.kin.orient[k] = Angle2::new(angle);
    sim.state.neighbors.invalidate();
}

/// Total elastic energy of the current configuration, recomputed by the engine.
pub fn energy_of(sim: &mut Simulation<Space2>) -> f64 {
    sim.prepare().unwrap();
    sim.state.totals.energy
}

/// Asserts that the engine's force and torque on every particle are minus the gradient of the
/// elastic energy (central differences of step 1e-6 in x, y and theta; tolerance 1e-8).
/// `tag` names the case in a failure.
pub fn assert_forces_are_minus_energy_gradient(sim: &mut Simulation<Space2>, tag: &str) {
    sim.prepare().unwrap();
    let (force, torque) = (sim.state.force.clone(), sim.state.torque.clone());
    let h = 1e-6;
    for k in 0..force.len() {
        let (p0, t0) = (
            sim.state.bodies.kin.pos[k],
            sim.state.bodies.kin.orient[k].theta,
        );
        let mut grad = [0.0; 3];
        for (axis, g) in grad.iter_mut().enumerate() {
            let mut e = [0.0; 2];
            for (s, sign) in [1.0, -1.0].into_iter().enumerate() {
                let (mut p, mut t) = (p0, t0);
                match axis {
                    0 => p.x += sign * h,
                    1 => p.y += sign * h,
                    _ => t += sign * h,
                }
                place(sim, k, p, t);
                e[s] = energy_of(sim);
            }
            *g = (e[0] - e[1]) / (2.0 * h);
            place(sim, k, p0, t0);
        }
        let tag = format!("{tag}, particle {k}");
        close(force[k].x, -grad[0], 1e-8, &format!("F_x = -dU/dx {tag}"));
        close(force[k].y, -grad[1], 1e-8, &format!("F_y = -dU/dy {tag}"));
        close(
            torque[k],
            -grad[2],
            1e-8,
            &format!("tau = -dU/dtheta {tag}"),
        );
    }
}

// ---------------------------------------------------------------------------------------
// The model's formulas (MODEL.md, 2D section), written independently of the engine.

/// Area `D^2 (pi/4 + alpha)` of a spherocylinder.
pub fn area(d: f64, alpha: f64) -> f64 {
    d * d * (PI / 4.0 + alpha)
}

/// Polar moment per unit area `I_i` (paper's formula).
pub fn polar_moment(d: f64, alpha: f64) -> f64 {
    let a = alpha;
    (d / 2.0).powi(2) * (3.0 * PI + 24.0 * a + 6.0 * PI * a.powi(2) + 8.0 * a.powi(3))
        / (6.0 * PI + 24.0 * a)
}

/// `C = DeltaI / I`.
pub fn anisotropy(alpha: f64) -> f64 {
    let a = alpha;
    (8.0 * a + 6.0 * PI * a * a + 8.0 * a.powi(3))
        / (3.0 * PI + 24.0 * a + 6.0 * PI * a * a + 8.0 * a.powi(3))
}

/// Rotates a vector counter-clockwise by `psi`.
pub fn rot(v: DVec2, psi: f64) -> DVec2 {
    let (s, c) = psi.sin_cos();
    DVec2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// z component of `a x b`.
pub fn cross(a: DVec2, b: DVec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Lees-Edwards offset `gamma L_y` wrapped into `[-L_x/2, L_x/2)`.
pub fn le_offset(strain: f64, lx: f64, ly: f64) -> f64 {
    let raw = strain * ly;
    let mut o = raw - lx * (raw / lx).round();
    if o >= 0.5 * lx {
        o -= lx;
    }
    o
}

/// Nearest image of `d = r_i - r_j` in a sheared periodic box, by search over the
/// neighboring lattice vectors (independent of the engine's rounding rule).
/// Returns the separation to the nearest image of j.
pub fn nearest_image(d: DVec2, lx: f64, ly: f64, offset: f64) -> DVec2 {
    // Bring y roughly into range first, then search the 3x3 neighborhood.
    let ny = (d.y / ly).round();
    let base = DVec2::new(d.x - ny * offset, d.y - ny * ly);
    let nx = (base.x / lx).round();
    let base = DVec2::new(base.x - nx * lx, base.y);
    let mut best = base;
    for a in -2i32..=2 {
        for b in -1i32..=1 {
            let c = DVec2::new(
                base.x - a as f64 * lx - b as f64 * offset,
                base.y - b as f64 * ly,
            );
            if c.length_squared() < best.length_squared() {
                best = c;
            }
        }
    }
    best
}

/// Closest point to `p` on the segment `c + u s`, `|s| <= h`; returns `s`.
fn project(p: DVec2, c: DVec2, u: DVec2, h: f64) -> f64 {
    (p - c).dot(u).clamp(-h, h)
}

/// Whether segments `[a0, a1]` and `[b0, b1]` cross properly.
fn segments_cross(a0: DVec2, a1: DVec2, b0: DVec2, b1: DVec2) -> bool {
    let o1 = cross(a1 - a0, b0 - a0);
    let o2 = cross(a1 - a0, b1 - a0);
    let o3 = cross(b1 - b0, a0 - b0);
    let o4 = cross(b1 - b0, a1 - b0);
    o1 * o2 < 0.0 && o3 * o4 < 0.0
}

/// Distance between two 2D segments `c_i + u_i s`, `|s| <= h_i` (and j): zero if they cross,
/// otherwise the least of the four endpoint-to-segment distances.
pub fn segment_distance(ci: DVec2, ui: DVec2, hi: f64, cj: DVec2, uj: DVec2, hj: f64) -> f64 {
    let (a0, a1) = (ci - ui * hi, ci + ui * hi);
    let (b0, b1) = (cj - uj * hj, cj + uj * hj);
    if hi > 0.0 && hj > 0.0 && segments_cross(a0, a1, b0, b1) {
        return 0.0;
    }
    let mut best = f64::INFINITY;
    for p in [a0, a1] {
        let s = project(p, cj, uj, hj);
        best = best.min((p - (cj + uj * s)).length());
    }
    for p in [b0, b1] {
        let s = project(p, ci, ui, hi);
        best = best.min((p - (ci + ui * s)).length());
    }
    best
}

/// Simple deterministic generator (SplitMix64) for test inputs.
pub struct Mix(pub u64);

impl Mix {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// Asserts `|a - b| <= tol`, with a message.
#[track_caller]
pub fn close(a: f64, b: f64, tol: f64, what: &str) {
    assert!(
        (a - b).abs() <= tol,
        "{what}: {a:e} vs expected {b:e} (difference {:e}, tolerance {tol:e})",
        (a - b).abs()
    );
}

/// Asserts `|a - b| <= tol` for vectors.
#[track_caller]
pub fn close_v(a: DVec2, b: DVec2, tol: f64, what: &str) {
    assert!(
        (a - b).length() <= tol,
        "{what}: {a:?} vs expected {b:?} (difference {:e}, tolerance {tol:e})",
        (a - b).length()
    );
}

// Trajectory (MCAP) helpers.

/// A fresh folder under the system temp dir for one test.
pub fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tumble-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// The Python of the project's venv (`.venv/bin/python`, with `mcap`, `jsonschema` and
/// `numpy`), created on first use; `None` with a printed reason if it cannot be set up (set
/// TUMBLE_REQUIRE_PYTHON=1 to fail instead).
pub fn python() -> Option<PathBuf> {
    static READY: std::sync::OnceLock<Result<PathBuf, String>> = std::sync::OnceLock::new();
    let ready = READY.get_or_init(|| {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let py = root.join(".venv/bin/python");
        // Usable only with its packages: a venv whose pip install failed (offline) is
        // completed on the next try instead of failing the checks that use it.
        let usable = |py: &Path| {
            Command::new(py)
                .args(["-c", "import mcap, jsonschema, numpy"])
                .output()
                .map(|o| o.status.success())
                .unwrap_or(false)
        };
        if !usable(&py) {
            // First use on a fresh machine: make the venv the README's test command relies on.
            let made = (py.exists()
                || Command::new("python3")
                    .args(["-m", "venv"])
                    .arg(root.join(".venv"))
                    .status()
                    .map(|s| s.success())
                    .unwrap_or(false))
                && Command::new(&py)
                    .args(["-m", "pip", "install", "-q", "mcap", "jsonschema", "numpy"])
                    .status()
                    .map(|s| s.success())
                    .unwrap_or(false);
            if !made {
                return Err(format!(
                    "skipping the Python reader check: could not set up {}; create it with \
                     `python3 -m venv .venv && .venv/bin/pip install -q mcap jsonschema numpy`",
                    py.display()
                ));
            }
        }
        Ok(py)
    });
    match ready {
        Ok(py) => Some(py.clone()),
        Err(msg) => {
            if std::env::var_os("TUMBLE_REQUIRE_PYTHON").is_some() {
                panic!("{msg}");
            }
            println!("{msg}");
            eprintln!("{msg}");
            None
        }
    }
}

/// Runs tests/python/read_mcap.py on a trajectory and its CSV; returns its JSON report.
pub fn read_with_python(py: &Path, mcap: &Path, csv: &Path, truncated: bool) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/read_mcap.py");
    let mut cmd = Command::new(py);
    cmd.arg(script).arg(mcap).arg(csv);
    if truncated {
        cmd.arg("--truncated");
    }
    let out = cmd.output().expect("python runs");
    assert!(
        out.status.success(),
        "read_mcap.py failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("read_mcap.py prints a JSON report")
}

/// The `tumble` binary under test.
pub fn tumble() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tumble"))
}

/// A hand-built 3D state of `n` ellipsoids on a lattice in a sheared box at step `step`, for
/// recording checks until the 3D model has a builder of its own.
pub fn ellipsoid_state(
    n: usize,
    step: u64,
) -> tumble_systems::system::State<tumble_systems::space::Space3> {
    use glam::{DQuat, DVec3};
    use tumble_systems::bodies::Bodies;
    use tumble_systems::broadphase::NeighborList;
    use tumble_systems::components::*;
    use tumble_systems::sim_box::{Deformation, SimBox};
    use tumble_systems::space::Space3;
    use tumble_systems::system::{Clock, State, Totals};
    let mut world = hecs::World::new();
    let side = 6.0;
    for k in 0..n {
        let t = k as f64 + 0.1 * step as f64;
        let pos = DVec3::new(
            (k % 3) as f64 * 1.9 - 2.5,
            ((k / 3) % 3) as f64 * 1.9 - 2.5,
            (k / 9) as f64 * 1.9 - 2.5,
        ) + DVec3::splat(0.01 * step as f64);
        let q = DQuat::from_euler(glam::EulerRot::ZYX, 0.3 * t, -0.2 * t, 0.7 * t);
        let (species, d) = if k % 2 == 0 {
            (Species::Small, 1.0)
        } else {
            (Species::Big, 1.4)
        };
        world.spawn((
            ParticleIndex(k as u32),
            Ellipsoid::from_alpha(d, 1.0),
            species,
            Position::<Space3>(pos),
            Orientation::<Space3>(q),
            Velocity::<Space3>(DVec3::new(0.1 * t, -0.2, 0.3)),
            AngularVelocity::<Space3>(DVec3::new(-0.01, 0.02 * t, 0.5)),
        ));
    }
    let bodies = Bodies::<Space3>::from_world::<Ellipsoid>(&world).expect("indices 0..n");
    State {
        world,
        bodies,
        sim_box: SimBox::<Space3> {
            sides: DVec3::splat(side),
            deformation: Deformation::SimpleShear { strain_rate: 1e-2 },
        },
        clock: Clock { step, dt: 0.02 },
        neighbors: NeighborList::new(0.3),
        contacts: tumble_systems::contact::ContactList::new(),
        force: vec![DVec3::ZERO; n],
        torque: vec![DVec3::ZERO; n],
        totals: Totals::default(),
    }
}

/// Records frames of [`ellipsoid_state`] at steps 0, 10, ..., 10 (frames - 1) with the
/// recorder itself, and the matching timeseries.csv (step, time, strain); returns both paths.
pub fn write_3d_trajectory(dir: &Path, n: usize, frames: u64) -> (PathBuf, PathBuf) {
    use std::io::Write;
    use std::time::Duration;
    use tumble::record::{Cadence, Recorder};
    // The recorder reads the scene only for its metadata; the 3D model has no scene builder
    // here yet, so a 2D scene names this one.
    let resolved = tumble::scene::parse(
        r#"(name: "ellipsoids3d",
            particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 8, phi: 0.5),
            box: LeesEdwards(strain_rate: 1e-2), run: (duration: Steps(100)),
            output: (trajectory: (every: Steps(10))))"#,
        Path::new("3d.ron"),
    )
    .expect("valid");
    let mcap = dir.join("trajectory.mcap");
    let csv_path = dir.join("timeseries.csv");
    let header = ["step", "time", "strain"];
    let cadence = Cadence {
        every: 10,
        last_step: 10 * (frames - 1),
        flush_interval: Duration::from_secs(2),
    };
    let first = ellipsoid_state(n, 0);
    let mut rec = Recorder::create(&mcap, &resolved, &first, &header, cadence).expect("creates");
    let mut csv = std::fs::File::create(&csv_path).unwrap();
    writeln!(csv, "step,time,strain").unwrap();
    let mut last = first;
    for f in 0..frames {
        let state = ellipsoid_state(n, 10 * f);
        let row = [state.clock.step as f64, state.clock.time(), state.strain()];
        writeln!(csv, "{},{:?},{:?}", state.clock.step, row[1], row[2]).unwrap();
        rec.on_step(&state, state.clock.step, Some(&row));
        last = state;
    }
    rec.finish(&last, None).expect("finishes");
    (mcap, csv_path)
}
