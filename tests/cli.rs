//! The `tumble` command line: help, run outputs, overwrite protection, thread determinism,
//! the contacts command, and how bad scenes are reported.

use serde_json::Value;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

const BIN: &str = env!("CARGO_BIN_EXE_tumble");

fn scene_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/scenes")
        .join(name)
}

/// A fresh, empty folder under the system temp dir, unique to this process and call.
fn temp_dir(tag: &str) -> PathBuf {
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    let k = COUNTER.fetch_add(1, Ordering::SeqCst);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let dir = std::env::temp_dir().join(format!(
        "tumble-cli-{tag}-{}-{k}-{nanos}",
        std::process::id()
    ));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

fn tumble(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .output()
        .expect("the tumble binary runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[track_caller]
fn assert_success(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what} failed ({:?}):\nstdout:\n{}\nstderr:\n{}",
        out.status,
        text(&out.stdout),
        text(&out.stderr)
    );
}

// ---------------------------------------------------------------------------------------
// Help

#[test]
fn help_texts_describe_the_commands() {
    let cases: [(&[&str], &[&str]); 3] = [
        (
            &["--help"],
            &["run", "contacts", "check", "systems", "scene"],
        ),
        (
            &["run", "--help"],
            &[
                "summary.json",
                "timeseries.csv",
                "scene.resolved.ron",
                "--output",
                "--overwrite",
                "--threads",
                "Exit status",
            ],
        ),
        (
            &["contacts", "--help"],
            &["JSON", "r_ij", "d_ij", "normal", "force", "torque"],
        ),
    ];
    for (args, words) in cases {
        let out = tumble(args);
        assert_success(&out, &format!("tumble {}", args.join(" ")));
        let help = text(&out.stdout);
        for w in words {
            assert!(
                help.contains(w),
                "`tumble {}` does not mention {w}:\n{help}",
                args.join(" ")
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// Run outputs

/// Rows a run writes: every `every` steps from 0, plus the last step.
fn expected_rows(steps: u64, every: u64) -> usize {
    (0..=steps)
        .filter(|s| s % every == 0 || *s == steps)
        .count()
}

#[test]
fn run_writes_summary_timeseries_and_resolved_scene() {
    let dir = temp_dir("run");
    let out_dir = dir.join("out");
    let scene = scene_path("tiny.ron");
    let out = tumble(&[
        "run",
        scene.to_str().unwrap(),
        "--output",
        out_dir.to_str().unwrap(),
        "--quiet",
    ]);
    assert_success(&out, "tumble run tiny.ron");

    // summary.json: valid JSON with the steady-state nematic order.
    let summary: Value =
        serde_json::from_str(&fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .expect("summary.json is JSON");
    let s2 = summary["steady_state"]["estimates"]["S2"]["mean"]
        .as_f64()
        .expect("steady_state.estimates.S2.mean is a number");
    assert!((0.0..=1.0).contains(&s2), "S2 = {s2}");
    assert_eq!(summary["steps"].as_u64(), Some(50));
    assert_eq!(summary["particles"].as_u64(), Some(16));

    // timeseries.csv: the documented columns, one row per sample (every 7 steps + the last).
    let csv = fs::read_to_string(out_dir.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    for col in [
        "step", "time", "strain", "S2", "theta2", "rotation", "pressure", "energy",
    ] {
        assert!(header.contains(&col), "column {col} missing: {header:?}");
    }
    assert_eq!(&header[..3], &["step", "time", "strain"]);
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse::<f64>().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), expected_rows(50, 7));
    assert_eq!(summary["samples"].as_u64(), Some(rows.len() as u64));
    let (dt, rate) = (0.02, 0.01);
    for r in &rows {
        assert_eq!(r.len(), header.len());
        let step = r[0];
        assert!(step == 50.0 || step % 7.0 == 0.0);
        assert!((r[1] - step * dt).abs() < 1e-12, "time column");
        assert!((r[2] - step * dt * rate).abs() < 1e-12, "strain column");
    }
    assert_eq!(rows.last().unwrap()[0], 50.0);

    // scene.resolved.ron: parses, and `tumble check` accepts it.
    let resolved = out_dir.join("scene.resolved.ron");
    let text_resolved = fs::read_to_string(&resolved).unwrap();
    tumble::scene::parse(&text_resolved, &resolved).expect("resolved scene parses");
    let out = tumble(&["check", resolved.to_str().unwrap()]);
    assert_success(&out, "tumble check scene.resolved.ron");
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn run_refuses_to_overwrite_without_the_flag() {
    let dir = temp_dir("overwrite");
    let out_dir = dir.join("out");
    let scene = scene_path("tiny.ron");
    let args = [
        "run",
        scene.to_str().unwrap(),
        "--output",
        out_dir.to_str().unwrap(),
        "--quiet",
    ];
    assert_success(&tumble(&args), "first run");
    let before = fs::read(out_dir.join("summary.json")).unwrap();
    let out = tumble(&args);
    assert!(!out.status.success(), "second run must refuse");
    let err = text(&out.stderr);
    assert!(err.contains("--overwrite"), "message: {err}");
    assert_eq!(fs::read(out_dir.join("summary.json")).unwrap(), before);
    let mut with_flag = args.to_vec();
    with_flag.push("--overwrite");
    assert_success(&tumble(&with_flag), "run with --overwrite");
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn run_refuses_an_earlier_runs_folder_before_building_the_start() {
    let dir = temp_dir("refused-early");
    let out_dir = dir.join("out");
    fs::create_dir_all(&out_dir).unwrap();
    fs::write(out_dir.join("summary.json"), "{}").unwrap();
    // A start that takes seconds to compress in a debug build, long enough to say so.
    let large = fs::read_to_string(scene_path("tiny.ron"))
        .unwrap()
        .replace("count: 16, phi: 0.5", "count: 16384, phi: 0.84");
    let scene = dir.join("large.ron");
    fs::write(&scene, large).unwrap();
    let args = [
        "run",
        scene.to_str().unwrap(),
        "--output",
        out_dir.to_str().unwrap(),
    ];
    let out = tumble(&args);
    assert!(!out.status.success(), "the run must refuse");
    let err = text(&out.stderr);
    assert!(err.contains("--overwrite"), "message: {err}");
    assert!(!err.contains("compressing"), "built the start first: {err}");
    assert_eq!(fs::read(out_dir.join("summary.json")).unwrap(), b"{}");
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn results_are_the_same_for_one_and_two_threads() {
    let dir = temp_dir("threads");
    let scene = scene_path("sheared_800.ron");
    let mut series = Vec::new();
    for threads in ["1", "2"] {
        let out_dir = dir.join(format!("t{threads}"));
        let out = tumble(&[
            "run",
            scene.to_str().unwrap(),
            "--threads",
            threads,
            "--output",
            out_dir.to_str().unwrap(),
            "--quiet",
        ]);
        assert_success(&out, &format!("run with {threads} threads"));
        let summary: Value =
            serde_json::from_str(&fs::read_to_string(out_dir.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(
            summary["performance"]["threads"].as_u64(),
            Some(threads.parse().unwrap())
        );
        // Enough candidate pairs that the narrowphase works in several chunks.
        let perf = &summary["performance"];
        let pairs = perf["neighbor_pairs"].as_u64().unwrap();
        assert!(pairs > 2048, "only {pairs} candidate pairs");
        // The near list the kernels read: a subset of the Verlet list, holding every contact.
        let near = perf["near_pairs"].as_u64().unwrap();
        let contacts = perf["contacts"].as_u64().unwrap();
        assert!(
            contacts <= near && near <= pairs,
            "{contacts} contacts, {near} near pairs, {pairs} pairs"
        );
        series.push(fs::read(out_dir.join("timeseries.csv")).unwrap());
    }
    assert!(
        series[0] == series[1],
        "timeseries.csv differs between 1 and 2 threads"
    );
    let _ = fs::remove_dir_all(&dir);
}

/// Every file of a run's output folder but its summary (which holds timings) and figures, by
/// name, for bitwise comparisons of two runs.
fn outputs_of(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<_> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && p.file_name().unwrap() != "summary.json")
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, fs::read(&p).unwrap())
        })
        .collect();
    files.sort();
    files
}

#[test]
fn two_lanes_give_the_bits_of_four() {
    // Disks, the paper's spherocylinders and ellipsoids: the 2D fused pass, the Heun passes
    // and the 3D solve, sums and Verlet passes all have a four-lane AVX path and a two-lane
    // one, which must agree bit for bit (the trajectory holds every particle's full state).
    let dir = temp_dir("lanes");
    let scenes = [
        ("disks", "Spherocylinder(alpha: 0.0)", 0.84, "SpineContacts, HarmonicRepulsion(k_e: 1.0), MeanFieldDrag(k_d: 1.0), Heun(dt: 0.02)"),
        ("rods", "Spherocylinder(alpha: 0.001)", 0.84, "SpineContacts, HarmonicRepulsion(k_e: 1.0), MeanFieldDrag(k_d: 1.0), Heun(dt: 0.02)"),
        ("ellipsoids", "Ellipsoid(alpha: 0.2)", 0.65, "PerramWertheim, HarmonicRepulsion(k_e: 1.0), ContactDamping(k_d: 0.5), VelocityVerlet(dt: 0.05)"),
    ];
    for (name, shape, phi, dynamics) in scenes {
        let scene = dir.join(format!("{name}.ron"));
        fs::write(
            &scene,
            format!(
                "(name: \"{name}\", seed: 3, \
                 particles: Bidisperse(shape: {shape}, count: 202, phi: {phi}), \
                 box: LeesEdwards(strain_rate: 1e-3), \
                 dynamics: [CellList(skin: 0.3), {dynamics}], \
                 run: (duration: Steps(400), sample_every: Steps(20)), \
                 output: (trajectory: (every: Steps(100))))"
            ),
        )
        .unwrap();
        let mut runs = Vec::new();
        for lanes in [None, Some("--two-lanes")] {
            let out_dir = dir.join(format!("{name}-{}", lanes.is_some()));
            let mut args = vec![
                "run",
                scene.to_str().unwrap(),
                "--threads",
                "1",
                "--quiet",
                "--output",
                out_dir.to_str().unwrap(),
            ];
            args.extend(lanes);
            assert_success(&tumble(&args), &format!("{name} with {lanes:?}"));
            runs.push(outputs_of(&out_dir));
        }
        let names: Vec<_> = runs[0].iter().map(|(n, _)| n.as_str()).collect();
        assert!(names.contains(&"trajectory.mcap"), "{name}: {names:?}");
        assert!(names.contains(&"timeseries.csv"), "{name}: {names:?}");
        for ((file, four), (_, two)) in runs[0].iter().zip(&runs[1]) {
            assert!(
                four == two,
                "{name}: {file} differs between four and two lanes"
            );
        }
        assert_eq!(runs[0].len(), runs[1].len(), "{name}: other files");
    }
    let _ = fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------------------------------
// Contacts

fn vec2(v: &Value) -> [f64; 2] {
    [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()]
}

#[test]
fn contacts_of_a_two_particle_scene_match_a_hand_computation() {
    let scene = scene_path("two_particles.ron");
    let out = tumble(&["contacts", scene.to_str().unwrap()]);
    assert_success(&out, "tumble contacts");
    let v: Value = serde_json::from_str(&text(&out.stdout)).expect("JSON on stdout");
    let contacts = v["contacts"].as_array().unwrap();
    assert_eq!(contacts.len(), 1);
    let c = &contacts[0];
    // i: small (D = 1), horizontal spine x in [-0.5, 0.5] at y = 0. j: big (D = 1.4), vertical
    // spine of length 1.4 centred at (0.3, -1.7): its upper end is (0.3, -1.0), the closest
    // point of i is (0.3, 0).
    let (di, dj) = (1.0, 1.4);
    let dij = 0.5 * (di + dj);
    let r = 1.0;
    let fmag = (1.0 / dij) * (1.0 - r / dij);
    let point = [0.3, -r * di / (di + dj)];
    let tol = 1e-12;
    let near = |a: [f64; 2], b: [f64; 2], what: &str| {
        assert!(
            (a[0] - b[0]).abs() < tol && (a[1] - b[1]).abs() < tol,
            "{what}: {a:?} vs {b:?}"
        );
    };
    assert_eq!((c["i"].as_u64(), c["j"].as_u64()), (Some(0), Some(1)));
    assert!((c["r_ij"].as_f64().unwrap() - r).abs() < tol, "r_ij");
    assert!((c["d_ij"].as_f64().unwrap() - dij).abs() < tol, "d_ij");
    assert!((c["xi"].as_f64().unwrap() - r / dij).abs() < tol, "xi");
    near(vec2(&c["normal"]), [0.0, 1.0], "normal from j toward i");
    near(vec2(&c["force_on_i"]), [0.0, fmag], "force on i");
    near(vec2(&c["force_on_j"]), [0.0, -fmag], "force on j");
    near(vec2(&c["contact_point"]), point, "contact point");
    near(vec2(&c["arm_i"]), point, "arm of i");
    near(vec2(&c["arm_j"]), [0.0, point[1] + 1.7], "arm of j");
    // The push up at x = 0.3 turns i counter-clockwise; j's arm is parallel to the force.
    assert!((c["torque_on_i"].as_f64().unwrap() - 0.3 * fmag).abs() < tol);
    assert!(c["torque_on_j"].as_f64().unwrap().abs() < tol);
    let energy = 0.5 * (1.0 - r / dij) * (1.0 - r / dij);
    assert!((v["energy"].as_f64().unwrap() - energy).abs() < tol);
}

// ---------------------------------------------------------------------------------------
// Bad scenes

/// A scene rejected with exit status 2; stderr names `file:line:column` and the field.
struct Bad {
    what: &'static str,
    from: &'static str,
    to: &'static str,
    /// The text the reported line:column must point at (None: no position to check).
    at: Option<&'static str>,
    /// Words the message must contain: the field and what is accepted.
    says: &'static [&'static str],
}

const BAD: &[Bad] = &[
    Bad {
        what: "phi = 0",
        from: "phi: 0.5",
        to: "phi: 0.0",
        at: Some("phi"),
        says: &["particles.phi", "between 0 and 1"],
    },
    Bad {
        what: "phi < 0",
        from: "phi: 0.5",
        to: "phi: -0.2",
        at: Some("phi"),
        says: &["particles.phi", "between 0 and 1"],
    },
    Bad {
        what: "phi = 1",
        from: "phi: 0.5",
        to: "phi: 1.0",
        at: Some("phi"),
        says: &["particles.phi", "between 0 and 1"],
    },
    Bad {
        what: "alpha < 0",
        from: "alpha: 1.0",
        to: "alpha: -0.5",
        at: Some("alpha"),
        says: &["alpha", ">= 0"],
    },
    Bad {
        what: "dt = 0",
        from: "Heun(dt: 0.02)",
        to: "Heun(dt: 0.0)",
        at: Some("dt"),
        says: &["dt", "> 0"],
    },
    Bad {
        what: "dt < 0",
        from: "Heun(dt: 0.02)",
        to: "Heun(dt: -0.01)",
        at: Some("dt"),
        says: &["dt", "> 0"],
    },
    Bad {
        what: "odd count",
        from: "count: 16",
        to: "count: 15",
        at: Some("count"),
        says: &["particles.count", "even"],
    },
    Bad {
        what: "unknown field",
        from: "seed: 3,",
        to: "seed: 3, colour: 2,",
        at: Some("colour"),
        says: &["colour", "particles", "dynamics"],
    },
    Bad {
        what: "unknown system",
        from: "Heun(dt: 0.02)",
        to: "Verlet(dt: 0.02)",
        at: Some("Verlet"),
        says: &[
            "Verlet",
            "CellList",
            "SpineContacts",
            "MeanFieldDrag",
            "Heun",
        ],
    },
    Bad {
        what: "no integrator",
        from: "        Heun(dt: 0.02),\n",
        to: "",
        at: Some("dynamics"),
        says: &["dynamics", "Heun("],
    },
    Bad {
        what: "no mobility",
        from: "        MeanFieldDrag(k_d: 1.0),\n",
        to: "",
        at: Some("dynamics"),
        says: &["dynamics", "MeanFieldDrag("],
    },
    Bad {
        what: "malformed RON",
        from: "count: 16,",
        to: "count: 16",
        at: Some("phi"),
        says: &["comma"],
    },
];

/// `(line, column)` after `file:` in an error message.
fn position_after(message: &str, file: &str) -> Option<(usize, usize)> {
    let at = message.find(&format!("{file}:"))? + file.len() + 1;
    let mut parts = message[at..].splitn(3, ':');
    let line = parts.next()?.trim().parse().ok()?;
    let col = parts.next()?.trim().parse().ok()?;
    Some((line, col))
}

#[test]
fn bad_scenes_are_refused_with_their_location_and_what_is_accepted() {
    let dir = temp_dir("bad");
    let good = fs::read_to_string(scene_path("tiny.ron")).unwrap();
    for (k, bad) in BAD.iter().enumerate() {
        assert!(good.contains(bad.from), "{}: base scene changed", bad.what);
        let scene_text = good.replacen(bad.from, bad.to, 1);
        let file = dir.join(format!("bad{k}.ron"));
        fs::write(&file, &scene_text).unwrap();
        let out_dir = dir.join(format!("out{k}"));
        let file_name = file.to_str().unwrap();
        let out = tumble(&[
            "run",
            file_name,
            "--output",
            out_dir.to_str().unwrap(),
            "--quiet",
        ]);
        let err = text(&out.stderr);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{}: status; stderr {err}",
            bad.what
        );
        for word in bad.says {
            assert!(
                err.contains(word),
                "{}: message lacks {word:?}: {err}",
                bad.what
            );
        }
        let (line, col) = position_after(&err, file_name)
            .unwrap_or_else(|| panic!("{}: no file:line:column in {err}", bad.what));
        if let Some(token) = bad.at {
            let src_line = scene_text.lines().nth(line - 1).unwrap_or("");
            let here = src_line.get(col - 1..).unwrap_or("");
            assert!(
                here.starts_with(token),
                "{}: {line}:{col} points at {here:?}, not {token:?}",
                bad.what
            );
        }
        assert!(
            !out_dir.join("summary.json").exists(),
            "{}: a summary was written",
            bad.what
        );
        // The same scene through `tumble check` is refused the same way.
        let out = tumble(&["check", file_name]);
        assert_eq!(out.status.code(), Some(2), "{}: check status", bad.what);
    }
    // A missing file.
    let missing = dir.join("no_such_scene.ron");
    let out_dir = dir.join("out_missing");
    let out = tumble(&[
        "run",
        missing.to_str().unwrap(),
        "--output",
        out_dir.to_str().unwrap(),
        "--quiet",
    ]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "missing file: {err}");
    assert!(
        err.contains(missing.to_str().unwrap()),
        "names the file: {err}"
    );
    assert!(!out_dir.join("summary.json").exists());
    let _ = fs::remove_dir_all(&dir);
}

/// A run that cannot go on (two spines crossing exactly: the contact normal is undefined)
/// stops with status 3, says where, keeps the particles before the failing step and leaves
/// no summary that could pass for a finished run.
#[test]
fn a_failing_run_keeps_its_last_good_state_and_writes_no_summary() {
    let dir = temp_dir("fail");
    let good = fs::read_to_string(scene_path("two_particles.ron")).unwrap();
    // Same center, perpendicular axes: the spines cross at the center.
    let from = "(size: Big, position: [0.3, -1.7], angle: 1.5707963267948966)";
    assert!(good.contains(from));
    let scene_text = good.replacen(
        from,
        "(size: Big, position: [0.0, 0.0], angle: 1.5707963267948966)",
        1,
    );
    let file = dir.join("crossing.ron");
    fs::write(&file, scene_text).unwrap();
    let out_dir = dir.join("out");
    let out = tumble(&[
        "run",
        file.to_str().unwrap(),
        "--output",
        out_dir.to_str().unwrap(),
        "--quiet",
    ]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "status; stderr {err}");
    assert!(
        err.contains("particles 0 and 1") && err.contains("step 0"),
        "{err}"
    );
    assert!(!out_dir.join("summary.json").exists());
    let reason = fs::read_to_string(out_dir.join("error.txt")).unwrap();
    assert!(reason.contains("cross"), "{reason}");
    let state = fs::read_to_string(out_dir.join("last_good_state.csv")).unwrap();
    let rows: Vec<&str> = state.lines().collect();
    assert_eq!(rows[0], "index,species,x,y,axis_x,axis_y");
    assert_eq!(rows.len(), 3, "{state}");
    let big: Vec<f64> = rows[2]
        .split(',')
        .skip(2)
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(big[0], 0.0);
    assert_eq!(big[1], 0.0);
    assert!(
        big[2].abs() < 1e-15 && (big[3] - 1.0).abs() < 1e-15,
        "{big:?}"
    );
    let _ = fs::remove_dir_all(&dir);
}

/// `aspect` sizes a bidisperse fill's box; for explicit particles it would be ignored, so it
/// is refused rather than silently dropped.
#[test]
fn pure_shear_aspect_is_refused_for_explicit_particles() {
    let good = fs::read_to_string(scene_path("two_particles.ron")).unwrap();
    let bad = good.replacen(
        "box: Still",
        "box: PureShear(strain_rate: 1e-3, aspect: 2.0)",
        1,
    );
    let err = tumble::scene::parse(&bad, std::path::Path::new("x.ron")).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("box.aspect") && msg.contains("box_size"),
        "{msg}"
    );
    let fine = good.replacen("box: Still", "box: PureShear(strain_rate: 1e-3)", 1);
    assert!(tumble::scene::parse(&fine, std::path::Path::new("x.ron")).is_ok());
}

/// `tumble contacts big.ron | head` closes the pipe early: the program ends quietly, it does
/// not panic.
#[test]
fn a_closed_output_pipe_ends_the_program_quietly() {
    use std::io::Read;
    use std::process::{Command, Stdio};
    let dir = temp_dir("pipe");
    let file = dir.join("many.ron");
    fs::write(
        &file,
        "(particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 512, phi: 0.85),
          box: Still, run: (duration: Steps(1)))",
    )
    .unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_tumble"))
        .args(["contacts", file.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = [0u8; 16];
    child.stdout.take().unwrap().read_exact(&mut first).unwrap();
    // The read end is dropped here, with far more than a pipe buffer still to come.
    let out = child.wait_with_output().unwrap();
    let err = text(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(out.status.code(), Some(0), "{err}");
    let _ = fs::remove_dir_all(&dir);
}

/// A finished run draws its figures; `tumble plot` redraws them from the files alone.
#[test]
fn runs_leave_figures_and_plot_redraws_them() {
    let dir = temp_dir("plot");
    let scene = dir.join("plot.ron");
    fs::write(
        &scene,
        "(particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 64, phi: 0.8),
          box: LeesEdwards(strain_rate: 1e-2), run: (duration: Steps(400), sample_every: Steps(10)),
          observers: [Nematic, Rotation, Stress, Energy, ContactAngles(bins: 36), Spectrum,
                      DensityCorrelation(layer: 0.1)])",
    )
    .unwrap();
    let out_dir = dir.join("out");
    let out = tumble(&[
        "run",
        scene.to_str().unwrap(),
        "--output",
        out_dir.to_str().unwrap(),
        "--quiet",
    ]);
    assert_success(&out, "run");
    let names = [
        "timeseries",
        "contact_angles",
        "spectrum",
        "density_correlation",
    ];
    for name in names {
        let svg = fs::read_to_string(out_dir.join("figures").join(format!("{name}.svg")))
            .unwrap_or_else(|e| panic!("{name}.svg: {e}"));
        assert!(
            svg.starts_with("<svg") && svg.contains("<polyline"),
            "{name}.svg"
        );
    }
    fs::remove_dir_all(out_dir.join("figures")).unwrap();
    let out = tumble(&["plot", out_dir.to_str().unwrap()]);
    assert_success(&out, "plot");
    // Each figure as SVG and PNG.
    let listed = text(&out.stdout);
    assert_eq!(
        listed.lines().filter(|l| l.ends_with(".svg")).count(),
        names.len()
    );
    assert_eq!(
        listed.lines().filter(|l| l.ends_with(".png")).count(),
        names.len()
    );
    assert!(out_dir.join("figures/timeseries.svg").exists());
    // Nothing to plot: a clear error, not a panic.
    let out = tumble(&["plot", dir.join("nowhere").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(4));
    assert!(text(&out.stderr).contains("timeseries.csv"));
    let _ = fs::remove_dir_all(&dir);
}

/// `--quiet` says nothing on stderr about a slow start's compression (it said "compressing
/// the start ..." before); without it the notice comes once the compression has taken a second.
#[test]
fn quiet_runs_say_nothing_of_the_compression() {
    let dir = temp_dir("quiet-compression");
    let scene = dir.join("s.ron");
    fs::write(
        &scene,
        "(name: \"q\", seed: 3, particles: Bidisperse(shape: Spherocylinder(alpha: 4.0), \
         count: 1024, phi: 0.84, start: Compressed), box: LeesEdwards(strain_rate: 1e-3), \
         run: (duration: Steps(2)))",
    )
    .unwrap();
    let run = |quiet: bool| {
        let out = dir.join(if quiet { "quiet" } else { "told" });
        let mut args = vec![
            "run",
            scene.to_str().unwrap(),
            "--output",
            out.to_str().unwrap(),
        ];
        if quiet {
            args.push("--quiet");
        }
        let began = std::time::Instant::now();
        let o = tumble(&args);
        assert_success(&o, "the run");
        (text(&o.stderr), began.elapsed())
    };
    let (stderr, _) = run(true);
    assert!(!stderr.contains("compress"), "{stderr}");
    let (stderr, took) = run(false);
    // The notice is due only after a second of compressing: a fast machine may not give it.
    if took.as_secs_f64() > 2.0 {
        assert!(stderr.contains("compressing the start"), "{stderr}");
    }
    fs::remove_dir_all(&dir).ok();
}
