//! Sweeps: expansion of the `sweep` section into points, refusal of bad sweeps before
//! anything runs, the results table against isolated-particle closed forms, stopping and
//! resuming (bit-identical tables), failing points, and the sweep's figures.

mod common;

use common::anisotropy;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_tumble");

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn tumble(dir: &Path, args: &[&str]) -> Output {
    Command::new(BIN)
        .current_dir(dir)
        .args(args)
        .output()
        .expect("the tumble binary runs")
}

#[track_caller]
fn assert_status(out: &Output, code: i32, what: &str) {
    assert_eq!(
        out.status.code(),
        Some(code),
        "{what}:\nstdout:\n{}\nstderr:\n{}",
        text(&out.stdout),
        text(&out.stderr)
    );
}

/// A scene file in a fresh folder; returns (folder, scene path).
fn setup(name: &str, scene: &str) -> (PathBuf, PathBuf) {
    let dir = common::out_dir(&format!("sweep-{name}"));
    let path = dir.join(format!("{name}.ron"));
    fs::write(&path, scene).unwrap();
    (dir, path)
}

/// A CSV as a header and rows of text cells (no quoted commas in the columns read here).
fn csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let t = fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = t.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

fn cell<'a>(header: &[String], row: &'a [String], name: &str) -> &'a str {
    let k = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"));
    &row[k]
}

fn num(header: &[String], row: &[String], name: &str) -> f64 {
    cell(header, row, name)
        .parse()
        .unwrap_or_else(|_| panic!("{name} = {:?} is not a number", cell(header, row, name)))
}

// ---------------------------------------------------------------------------------------
// Expansion

const BASE: &str = r#"(
    name: "grid",
    particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 64, phi: 0.8),
    box: LeesEdwards(strain_rate: 1e-3),
    run: (duration: Strain(1.0)),
    output: (dir: "out/grid"),
    sweep: (
        over: (phi: Linspace(0.80, 0.84, 3), seed: Range(1, 2)),
        zip: [(alpha: [0.5, 1.0], strain_rate: [4e-5, 1e-5], duration: [Strain(2.0), Strain(3.0)])],
    ),
)"#;

#[test]
fn a_sweep_expands_into_the_product_of_its_lists_with_zip_groups_varying_together() {
    let sweep = tumble::sweep::parse(BASE, Path::new("grid.ron"), None).unwrap();
    // 2 zipped values x 3 phi x 2 seeds; zip groups vary slowest, the last list fastest.
    assert_eq!(sweep.points.len(), 12);
    let keys: Vec<&str> = sweep.points.iter().map(|p| p.key.as_str()).collect();
    assert_eq!(
        keys[..4],
        [
            "alpha=0.5_gammadot=4e-5_duration=2_phi=0.8_seed=1",
            "alpha=0.5_gammadot=4e-5_duration=2_phi=0.8_seed=2",
            "alpha=0.5_gammadot=4e-5_duration=2_phi=0.82_seed=1",
            "alpha=0.5_gammadot=4e-5_duration=2_phi=0.82_seed=2",
        ]
    );
    assert_eq!(keys[11], "alpha=1_gammadot=1e-5_duration=3_phi=0.84_seed=2");
    let p = &sweep.points[9];
    assert_eq!(p.index, 9);
    let sc = &p.resolved.scene;
    match &sc.particles {
        tumble::scene::Particles::Bidisperse { shape, phi, .. } => {
            assert_eq!(shape.alpha(), 1.0);
            assert_eq!(*phi, 0.82);
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(sc.sim_box.strain_rate(), 1e-5);
    assert_eq!(sc.seed, 2);
    assert!(sc.sweep.is_none());
    // Strain 3 at 1e-5 per unit time, dt 0.02: 15e6 steps.
    assert_eq!(p.resolved.steps, 15_000_000);
    assert_eq!(
        p.resolved.output_dir(),
        Path::new("out/grid/points").join(&p.key)
    );
    // A point's resolved scene is an ordinary scene: it parses and runs on its own.
    let again = tumble::scene::parse(&p.resolved.to_ron(), Path::new("point.ron")).unwrap();
    assert_eq!(again.scene, p.resolved.scene);
    // `--output` moves the whole sweep.
    let moved =
        tumble::sweep::parse(BASE, Path::new("grid.ron"), Some(Path::new("elsewhere"))).unwrap();
    assert_eq!(
        moved.points[0].resolved.output_dir(),
        Path::new("elsewhere/points").join(keys[0])
    );
}

#[test]
fn box_kind_count_and_dt_are_swept_and_named_in_keys() {
    let scene = r#"(
        particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 64, phi: 0.8),
        box: LeesEdwards(strain_rate: 1e-3),
        run: (duration: Steps(100)),
        observers: [Nematic, Rotation],
        sweep: (over: (box: [LeesEdwards, PureShear], count: [64, 128], dt: [0.01, 0.02])),
    )"#;
    let sweep = tumble::sweep::parse(scene, Path::new("kinds.ron"), None).unwrap();
    assert_eq!(sweep.name, "kinds");
    assert_eq!(sweep.points.len(), 8);
    let last = &sweep.points[7];
    assert_eq!(last.key, "box=PureShear_N=128_dt=0.02");
    let sc = &last.resolved.scene;
    assert!(matches!(
        sc.sim_box,
        tumble::scene::BoxSpec::PureShear { strain_rate, .. } if strain_rate == 1e-3
    ));
    assert_eq!(last.resolved.dt(), 0.02);
    assert_eq!(sweep.points[0].resolved.dt(), 0.01);
    assert_eq!(sweep.dir, Path::new("out/kinds"));
}

/// Runs `tumble sweep` on a bad sweep: refused with status 2, the messages naming what is
/// asked, and nothing written.
#[track_caller]
fn refused(name: &str, sweep: &str, expect: &[&str]) {
    let scene = format!(
        "(\n  name: \"{name}\",\n  particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 64, phi: 0.8),\n  box: LeesEdwards(strain_rate: 1e-3),\n  run: (duration: Strain(1.0)),\n  sweep: {sweep},\n)\n"
    );
    let (dir, path) = setup(name, &scene);
    let out = tumble(&dir, &["sweep", path.to_str().unwrap()]);
    assert_status(&out, 2, name);
    let err = text(&out.stderr);
    for e in expect {
        assert!(err.contains(e), "{name}: {e:?} not in:\n{err}");
    }
    assert!(!dir.join("out").exists(), "{name}: something was written");
}

#[test]
fn bad_sweeps_are_refused_before_anything_runs_with_the_point_and_field_named() {
    refused(
        "empty",
        "(over: (phi: []))",
        &["empty.ron:6:", "phi: the list is empty"],
    );
    refused("unknown", "(over: (phii: [0.8]))", &["phii", "strain_rate"]);
    refused(
        "refused-value",
        "(over: (phi: [0.80, 1.2, 0.84]))",
        &[
            "refused-value.ron:6:",
            "particles.phi",
            "point 1 (phi=1.2)",
            "set by sweep.over.phi",
            "strictly between 0 and 1",
        ],
    );
    refused(
        "odd-count",
        "(over: (seed: [1, 2]), zip: [(count: [63, 64], alpha: [1.0, 2.0])])",
        &[
            "particles.count",
            "point 0 (N=63_alpha=1_seed=1)",
            "point 1",
            "even number",
        ],
    );
    refused(
        "zip-lengths",
        "(zip: [(alpha: [0.5, 1.0], strain_rate: [1e-5])])",
        &[
            "sweep.zip[0]",
            "equal lengths",
            "alpha has 2",
            "strain_rate has 1",
        ],
    );
    refused(
        "twice",
        "(over: (alpha: [1.0]), zip: [(alpha: [0.5], seed: [1])])",
        &["alpha is swept twice"],
    );
    refused("nothing", "()", &["varies nothing"]);
    // `tumble run` on a sweep scene says to use `tumble sweep`.
    let (dir, path) = setup("as-run", BASE);
    let out = tumble(&dir, &["run", path.to_str().unwrap()]);
    assert_status(&out, 2, "run on a sweep");
    assert!(
        text(&out.stderr).contains("tumble sweep"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn sweeping_a_field_the_scene_does_not_have_is_refused() {
    let scene = r#"(
        name: "explicit",
        particles: Explicit(shape: Spherocylinder(alpha: 1.0), box_size: [20.0, 20.0],
            particles: [(size: Small, position: [0.0, 0.0])]),
        box: Still,
        run: (duration: Steps(10)),
        sweep: (over: (phi: [0.5, 0.6], strain_rate: [1e-3])),
    )"#;
    let e = tumble::sweep::parse(scene, Path::new("explicit.ron"), None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("sweep.over.phi") && e.contains("Explicit"),
        "{e}"
    );
    assert!(
        e.contains("sweep.over.strain_rate") && e.contains("Still"),
        "{e}"
    );
    assert!(e.contains("point 0") && e.contains("point 1"), "{e}");
}

// ---------------------------------------------------------------------------------------
// Isolated particles: the table against the closed forms

/// Four particles on the line y = 0, far apart: the flow does not move them relative to
/// each other, so they never touch and each follows the isolated orbit
/// `theta_dot = -(gammadot/2)(1 - C cos 2 theta)`. Over whole periods its time averages are
/// `-<omega>/gammadot = sqrt(1 - C^2)/2` and `S2 = (1 - sqrt(1 - C^2))/C` along x.
#[test]
fn a_dilute_sweep_matches_the_isolated_particle_closed_forms() {
    let periods = 2.0;
    let strain = |alpha: f64| {
        let c = anisotropy(alpha);
        periods * 2.0 * std::f64::consts::PI / (1.0 - c * c).sqrt()
    };
    let scene = format!(
        r#"(
    name: "dilute",
    particles: Explicit(shape: Spherocylinder(alpha: 1.0), box_size: [90.0, 90.0], particles: [
        (size: Small, position: [-33.0, 0.0], angle: 0.3),
        (size: Big, position: [-11.0, 0.0], angle: 1.9),
        (size: Small, position: [11.0, 0.0], angle: -1.0),
        (size: Big, position: [33.0, 0.0], angle: 2.6),
    ]),
    box: LeesEdwards(strain_rate: 0.05),
    observers: [Nematic, Rotation, Stress],
    run: (duration: Strain(1.0), sample_every: Steps(1), discard: Steps(0), blocks: 2),
    sweep: (
        zip: [(alpha: [1.0, 4.0], duration: [Strain({:?}), Strain({:?})])],
        over: (strain_rate: [0.02, 0.05]),
    ),
)"#,
        strain(1.0),
        strain(4.0)
    );
    let (dir, path) = setup("dilute", &scene);
    let out = tumble(&dir, &["sweep", path.to_str().unwrap(), "--jobs", "2"]);
    assert_status(&out, 0, "dilute sweep");
    let (h, rows) = csv(&dir.join("out/dilute/results.csv"));
    assert_eq!(rows.len(), 4);
    for r in &rows {
        assert_eq!(cell(&h, r, "status"), "done");
        let alpha = num(&h, r, "alpha");
        let c = anisotropy(alpha);
        let root = (1.0 - c * c).sqrt();
        let tag = format!("alpha {alpha}, gammadot {}", cell(&h, r, "strain_rate"));
        for (name, exact) in [
            ("S2", (1.0 - root) / c),
            ("rotation", 0.5 * root),
            ("theta2", 0.0),
        ] {
            let (mean, error) = (num(&h, r, name), num(&h, r, &format!("{name}_error")));
            // The error bars are real (two blocks of one period each), and small.
            assert!(
                error.is_finite() && error < 1e-3,
                "{tag}: {name} error {error}"
            );
            // Within errors; the floor covers the sampling of whole periods (1/samples).
            let tol = (3.0 * error).max(1e-4);
            assert!(
                (mean - exact).abs() <= tol,
                "{tag}: {name} = {mean} ± {error}, closed form {exact}"
            );
        }
        // No contacts, no stress.
        assert_eq!(num(&h, r, "pressure"), 0.0, "{tag}");
        assert_eq!(cell(&h, r, "stationary"), "true", "{tag}");
    }
}

// ---------------------------------------------------------------------------------------
// Stopping and resuming

const STOPPABLE: &str = r#"(
    name: "stoppable",
    particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 32, phi: 0.8),
    box: LeesEdwards(strain_rate: 1e-2),
    observers: [Nematic, Rotation, Stress, Energy, ContactAngles(bins: 36)],
    run: (duration: Steps(40000), sample_every: Steps(100)),
    sweep: (over: (phi: [0.78, 0.82], seed: [1, 2])),
)"#;

fn wait_for(what: &str, timeout: Duration, mut ready: impl FnMut() -> bool) {
    let start = Instant::now();
    while !ready() {
        assert!(start.elapsed() < timeout, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn rows_of(path: &Path) -> usize {
    fs::read_to_string(path).map_or(0, |t| t.lines().count())
}

/// The table without the two timing columns, which are the only ones a resumed run may
/// change.
fn table_without_timing(path: &Path) -> Vec<Vec<String>> {
    let (h, rows) = csv(path);
    let keep: Vec<usize> = (0..h.len())
        .filter(|k| !["wall_seconds", "particle_steps_per_second"].contains(&h[*k].as_str()))
        .collect();
    std::iter::once(h.clone())
        .chain(rows)
        .map(|r| keep.iter().map(|k| r[*k].clone()).collect())
        .collect()
}

#[test]
fn a_sweep_stopped_by_sigterm_resumes_to_the_table_of_a_run_straight_through() {
    let (dir, path) = setup("stoppable", STOPPABLE);
    let scene = path.to_str().unwrap();
    let out = tumble(&dir, &["sweep", scene, "--output", "straight", "-j", "2"]);
    assert_status(&out, 0, "straight sweep");

    let child = Command::new(BIN)
        .current_dir(&dir)
        .args(["sweep", scene, "--output", "split", "-j", "1"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let sweep = tumble::sweep::parse(STOPPABLE, &path, Some(&dir.join("split"))).unwrap();
    let folder = |k: usize| sweep.point_dir(&sweep.points[k]);
    wait_for(
        "the first point to finish",
        Duration::from_secs(120),
        || folder(0).join("summary.json").exists(),
    );
    // The second point is well under way (a quarter of its rows written), not finished.
    wait_for("the second point to run", Duration::from_secs(60), || {
        rows_of(&folder(1).join("timeseries.csv")) > 100
    });
    let kill = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let stopped = child.wait_with_output().unwrap();
    assert_status(&stopped, 5, "sweep stopped by SIGTERM");
    assert!(
        text(&stopped.stderr).contains("again to resume"),
        "{}",
        text(&stopped.stderr)
    );

    let status = tumble(&dir, &["sweep", scene, "--output", "split", "--status"]);
    assert_status(&status, 0, "--status");
    let report = text(&status.stdout);
    let line = |k: usize| {
        report
            .lines()
            .find(|l| l.contains(&sweep.points[k].key))
            .unwrap_or_else(|| panic!("no line for point {k}:\n{report}"))
            .to_string()
    };
    assert!(line(0).contains(" done "), "{report}");
    assert!(
        line(1).contains(" stopped ") && line(1).contains("resumes from its checkpoint"),
        "{report}"
    );
    assert!(
        line(2).contains("not_started") && line(3).contains("not_started"),
        "{report}"
    );
    assert!(
        report.contains("4 points: 1 done, 1 stopped, 2 not_started"),
        "{report}"
    );
    // The partial table says the same.
    let (h, rows) = csv(&dir.join("split/results.csv"));
    assert_eq!(cell(&h, &rows[1], "status"), "stopped");
    assert!(num(&h, &rows[1], "steps") > 0.0);

    let resumed = tumble(&dir, &["sweep", scene, "--output", "split", "-j", "2"]);
    assert_status(&resumed, 0, "resumed sweep");
    // The finished point was not run again.
    assert!(!text(&resumed.stdout).contains(&format!("point 0 {}", sweep.points[0].key)));
    assert_eq!(
        table_without_timing(&dir.join("split/results.csv")),
        table_without_timing(&dir.join("straight/results.csv"))
    );
    for k in 0..4 {
        let key = &sweep.points[k].key;
        let a = fs::read(dir.join("straight/points").join(key).join("timeseries.csv")).unwrap();
        let b = fs::read(folder(k).join("timeseries.csv")).unwrap();
        assert!(a == b, "point {k}: time series differ");
    }
    assert_eq!(
        fs::read(dir.join("straight/results-combined.csv")).unwrap(),
        fs::read(dir.join("split/results-combined.csv")).unwrap()
    );
}

// ---------------------------------------------------------------------------------------
// A failing point

#[test]
fn a_failing_point_is_reported_by_the_table_and_status_while_the_others_finish() {
    // dt = 0.9 is within the stability limit of one contact (about 1.04 for two small
    // alpha = 1 spherocylinders) but the overlapping start, stiffer by its many contacts per
    // particle, blows up.
    let scene = r#"(
    name: "failing",
    particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 64, phi: 0.9, start: Overlapping),
    box: LeesEdwards(strain_rate: 1e-2),
    observers: [Nematic, Rotation, Stress],
    run: (duration: Steps(3000), sample_every: Steps(100)),
    sweep: (over: (dt: [0.02, 0.9], seed: [1])),
)"#;
    let (dir, path) = setup("failing", scene);
    let scene_path = path.to_str().unwrap();
    let out = tumble(&dir, &["sweep", scene_path, "-j", "2"]);
    assert_status(&out, 3, "sweep with a failing point");
    let err = text(&out.stderr);
    assert!(err.contains("failed: point 1 (dt=0.9_seed=1)"), "{err}");
    let (h, rows) = csv(&dir.join("out/failing/results.csv"));
    assert_eq!(cell(&h, &rows[0], "status"), "done");
    assert!(num(&h, &rows[0], "S2").is_finite());
    assert_eq!(cell(&h, &rows[1], "status"), "failed");
    let error = cell(&h, &rows[1], "error");
    assert!(error.contains("step"), "{error}");
    assert!(cell(&h, &rows[1], "S2").is_empty());

    let status = tumble(&dir, &["sweep", scene_path, "--status"]);
    assert_status(&status, 0, "--status");
    let report = text(&status.stdout);
    let failed = report.lines().find(|l| l.contains("dt=0.9")).unwrap();
    assert!(
        failed.contains("failed") && failed.contains("step"),
        "{report}"
    );
    assert!(report.contains("1 done, 1 failed"), "{report}");

    // Run again: the failed point is reported, not retried; --retry-failed runs it again.
    let again = tumble(&dir, &["sweep", scene_path]);
    assert_status(&again, 3, "second run");
    assert!(
        !text(&again.stdout).contains("to run"),
        "{}",
        text(&again.stdout)
    );
    let retry = tumble(&dir, &["sweep", scene_path, "--retry-failed"]);
    assert_status(&retry, 3, "retry");
    assert!(
        text(&retry.stdout).contains("1 to run"),
        "{}",
        text(&retry.stdout)
    );
    // A single point, as an array task runs it.
    let one = tumble(&dir, &["sweep", scene_path, "--point", "0"]);
    assert_status(&one, 0, "--point 0 (done)");
    let bad = tumble(&dir, &["sweep", scene_path, "--point", "7"]);
    assert_status(&bad, 2, "--point 7");
    assert!(text(&bad.stderr).contains("there is no point 7"));
}

// ---------------------------------------------------------------------------------------
// Figures

/// The text of every `<text>` element of an SVG file.
fn svg_texts(path: &Path) -> Vec<String> {
    let svg = fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let body = &t[t.find('>')? + 1..];
            Some(body[..body.find("</text>")?].trim().to_string())
        })
        .collect()
}

fn png_is_drawn(path: &Path) {
    let bytes = fs::read(path).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let pixels = &buf[..info.buffer_size()];
    let dark = pixels
        .chunks(3)
        .filter(|p| p.iter().all(|c| *c < 100))
        .count();
    let colored = pixels
        .chunks(3)
        .filter(|p| p.iter().max().unwrap() - p.iter().min().unwrap() > 80)
        .count();
    // Text and axes (dark pixels) and colored series.
    assert!(
        dark > 2000 && colored > 200,
        "{}: {dark} dark, {colored} colored pixels",
        path.display()
    );
}

#[test]
fn the_sweep_figures_show_the_series_and_labels_of_a_real_sweep() {
    let scene = r#"(
    name: "figures",
    particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 32, phi: 0.8),
    box: LeesEdwards(strain_rate: 1e-2),
    run: (duration: Steps(4000), sample_every: Steps(50)),
    sweep: (over: (alpha: [0.25, 1.0], phi: [0.70, 0.78, 0.86])),
)"#;
    let (dir, path) = setup("figures", scene);
    let out = tumble(&dir, &["sweep", path.to_str().unwrap(), "-j", "2"]);
    assert_status(&out, 0, "figure sweep");
    let figs = dir.join("out/figures/figures");
    let texts = svg_texts(&figs.join("S2_vs_phi.svg"));
    for want in [
        "Nematic order S₂",
        "packing fraction φ",
        "S₂",
        "α = 0.25",
        "α = 1",
        "φ_J of spheres (0.8433)",
    ] {
        assert!(
            texts.iter().any(|t| t == want),
            "{want:?} not among {texts:?}"
        );
    }
    // One colored polyline per curve joining its markers, in the palette's first two colors.
    let svg = fs::read_to_string(figs.join("S2_vs_phi.svg")).unwrap();
    for color in ["#1F77B4", "#FF7F0E"] {
        assert!(
            svg.contains(&format!("stroke=\"{color}\"")),
            "no series in {color}"
        );
    }
    // The plotted numbers are the table's.
    let (h, rows) = csv(&dir.join("out/figures/results-combined.csv"));
    let data = fs::read_to_string(figs.join("S2_vs_phi.csv")).unwrap();
    assert_eq!(data.lines().count(), 1 + 6);
    for r in &rows {
        let needle = format!(
            "{:?},{:?},{:?}",
            num(&h, r, "phi"),
            num(&h, r, "S2"),
            num(&h, r, "S2_error")
        );
        assert!(data.contains(&needle), "{needle} not in\n{data}");
    }
    for (name, want) in [
        ("rotation_vs_phi", "−⟨ω_z⟩/γ̇"),
        ("theta2_vs_phi", "θ₂ (rad)"),
        ("stress_vs_phi", "Shear stress"),
        ("S2max_vs_alpha", "asphericity α"),
        ("contact_angles", "α = 0.25 (φ = 0.86)"),
        ("spectrum", "ω/γ̇"),
    ] {
        let t = svg_texts(&figs.join(format!("{name}.svg")));
        assert!(
            t.iter().any(|x| x == want),
            "{name}: {want:?} not among {t:?}"
        );
        png_is_drawn(&figs.join(format!("{name}.png")));
    }
    png_is_drawn(&figs.join("S2_vs_phi.png"));
    // Two values of alpha are too few for the S2max fit: said, not faked.
    let fits = fs::read_to_string(figs.join("fits.json")).unwrap();
    assert!(fits.contains("the fit needs at least 4"), "{fits}");
    // A point's own time series figure, with its steady-state lines.
    let point = fs::read_dir(dir.join("out/figures/points"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let t = svg_texts(&point.join("figures/timeseries.svg"));
    for want in ["averaging starts", "S₂ of ⟨T⟩ (steady state)", "strain γ"] {
        assert!(t.iter().any(|x| x == want), "{want:?} not among {t:?}");
    }
    png_is_drawn(&point.join("figures/timeseries.png"));
    // `tumble plot` redraws them from the folder alone.
    fs::remove_dir_all(&figs).unwrap();
    let replot = tumble(&dir, &["plot", "out/figures"]);
    assert_status(&replot, 0, "tumble plot on a sweep");
    assert!(figs.join("S2_vs_phi.svg").exists());
}

// ---------------------------------------------------------------------------------------
// The paper's scenes

/// Every scene of scenes/paper expands and every point passes the single-scene checks; the
/// full ones use the paper's N = 1024, each has a `-quick` variant, and the quick ones stay
/// within what two cores do in well under 15 minutes (at 2.5e6 particle-steps/s per core in
/// 2D and 1e6 in 3D, about half this machine's speeds).
#[test]
fn the_paper_scenes_expand_and_their_quick_variants_fit_a_laptop() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper");
    let mut names: Vec<String> = fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".ron"))
        .collect();
    names.sort();
    assert!(names.len() >= 10, "{names:?}");
    for name in &names {
        let path = dir.join(name);
        let sweep = tumble::sweep::load(&path, None).unwrap_or_else(|e| panic!("{name}: {e}"));
        let cost: f64 = sweep
            .points
            .iter()
            .map(|p| {
                let n = match &p.resolved.scene.particles {
                    tumble::scene::Particles::Bidisperse { count, .. } => *count,
                    tumble::scene::Particles::Explicit { particles, .. } => particles.len(),
                };
                p.resolved.steps as f64 * n as f64
            })
            .sum();
        let dim = match &sweep.points[0].resolved.scene.particles {
            tumble::scene::Particles::Bidisperse { shape, .. } => shape.dim(),
            tumble::scene::Particles::Explicit { shape, .. } => shape.dim(),
        };
        if let Some(full) = name.strip_suffix("-quick.ron") {
            let rate = if dim == 3 { 1e6 } else { 2.5e6 };
            let seconds = cost / (2.0 * rate);
            assert!(
                seconds < 15.0 * 60.0,
                "{name}: {cost:.2e} particle-steps, {seconds:.0} s on two cores"
            );
            assert!(
                names.contains(&format!("{full}.ron")),
                "{name} has no full scene"
            );
            // The first and last points start (the box fits the particles, the start is
            // valid): what the scene checks cannot see.
            for p in [&sweep.points[0], sweep.points.last().unwrap()] {
                if let Err(e) = tumble::model::build(&p.resolved) {
                    panic!("{name}: point {} ({}) does not start: {e}", p.index, p.key);
                }
            }
        } else {
            assert!(
                names.contains(&name.replace(".ron", "-quick.ron")),
                "{name} has no -quick variant"
            );
            let counts: Vec<usize> = sweep
                .points
                .iter()
                .map(|p| match &p.resolved.scene.particles {
                    tumble::scene::Particles::Bidisperse { count, .. } => *count,
                    _ => 0,
                })
                .collect();
            assert!(
                counts.contains(&1024),
                "{name}: the paper's N = 1024 is missing"
            );
        }
    }
}
