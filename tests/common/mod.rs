//! Helpers shared by the MCAP integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// A fresh folder under the system temp dir for one test.
pub fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tumble-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// The Python of the project's venv (`.venv/bin/python`, with `mcap`, `jsonschema` and
/// `numpy`), or `None` with a printed reason; set TUMBLE_REQUIRE_PYTHON=1 to fail instead.
pub fn python() -> Option<PathBuf> {
    let py = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
    if py.exists() {
        return Some(py);
    }
    let msg = format!(
        "skipping the Python reader check: {} does not exist; create it with \
         `python3 -m venv .venv && .venv/bin/pip install -q mcap jsonschema numpy`",
        py.display()
    );
    if std::env::var_os("TUMBLE_REQUIRE_PYTHON").is_some() {
        panic!("{msg}");
    }
    println!("{msg}");
    eprintln!("{msg}");
    None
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
            Force::<Space3>(DVec3::ZERO),
            Torque::<Space3>(DVec3::ZERO),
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
        contacts: Vec::new(),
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
