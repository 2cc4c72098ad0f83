//! What a user meets at the command line besides running: exit statuses, messages of
//! `check` and `inspect`, progress in a batch log, and what the README promises about them.

mod common;

use common::{out_dir, tumble};
use std::fs;
use std::path::Path;
use std::process::Output;

fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn usage_errors_exit_64_and_help_exits_0() {
    for args in [
        vec!["run", "--bogus"],
        vec!["frobnicate"],
        vec![],
        vec!["run", "--threads", "many"],
        vec!["run", "--threads", "0", "x.ron"],
        vec!["run", "--progress-every", "0"],
        vec!["check"],
    ] {
        let o = tumble().args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(64), "{args:?}: {}", text(&o));
        // A bare `tumble` prints the usage; every other case names the error.
        let expected = if args.is_empty() { "Usage" } else { "error" };
        assert!(stderr(&o).contains(expected), "{args:?}: {}", text(&o));
    }
    for args in [vec!["--help"], vec!["run", "--help"], vec!["--version"]] {
        let o = tumble().args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(0), "{args:?}: {}", text(&o));
        assert!(!o.stdout.is_empty());
    }
    // A bad scene keeps its own status.
    let dir = out_dir("usage-scene");
    let bad = dir.join("bad.ron");
    fs::write(&bad, "(particles: 3)").unwrap();
    let o = tumble().arg("check").arg(&bad).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let help = tumble().args(["run", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(
        help.contains("7 output folder in use") && help.contains("64 bad command line"),
        "{help}"
    );
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn inspect_refuses_what_is_not_mcap() {
    let dir = out_dir("usage-inspect");
    let scene = dir.join("scene.ron");
    fs::write(&scene, "(particles: 3)").unwrap();
    let empty = dir.join("empty.mcap");
    fs::write(&empty, "").unwrap();
    for file in [&scene, &empty] {
        let o = tumble().arg("inspect").arg(file).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        let err = stderr(&o);
        assert!(err.contains("is not an MCAP file"), "{err}");
        assert!(
            !String::from_utf8_lossy(&o.stdout).contains("recovered"),
            "{}",
            text(&o)
        );
        let o = tumble()
            .arg("inspect")
            .arg(file)
            .arg("--recover")
            .arg(dir.join("out.mcap"))
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    }
    // A run folder whose trajectory is not MCAP.
    let run = dir.join("run");
    fs::create_dir_all(&run).unwrap();
    fs::write(run.join("trajectory.mcap"), "not a trajectory").unwrap();
    let o = tumble().arg("inspect").arg(&run).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    // A file that is not there is an I/O problem.
    let o = tumble()
        .arg("inspect")
        .arg(dir.join("nowhere.mcap"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(4), "{}", text(&o));
    let _ = fs::remove_dir_all(&dir);
}

/// `tumble check` on `scene`, from a file in `dir`.
fn check(dir: &Path, scene: &str) -> Output {
    let file = dir.join("scene.ron");
    fs::write(&file, scene).unwrap();
    tumble().arg("check").arg(&file).output().unwrap()
}

#[test]
fn check_reports_only_the_real_problem_of_dt_and_strain_rate() {
    let dir = out_dir("usage-check");
    let base = "(particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 16, phi: 0.5), \
                box: LeesEdwards(strain_rate: RATE), dynamics: [CellList(skin: 0.3), SpineContacts, \
                HarmonicRepulsion(k_e: 1.0), MeanFieldDrag(k_d: 1.0), Heun(dt: DT)], \
                run: (duration: Strain(1.0), sample_every: Strain(0.1), discard: Strain(0.2)))";
    for (rate, dt, field) in [
        ("0.01", "0.0", "dt"),
        ("inf", "0.02", "box.strain_rate"),
        ("NaN", "0.02", "box.strain_rate"),
    ] {
        let o = check(&dir, &base.replace("RATE", rate).replace("DT", dt));
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        let err = stderr(&o);
        assert_eq!(
            err.matches("error:").count(),
            1,
            "rate {rate}, dt {dt}: {err}"
        );
        assert!(err.contains(field), "{err}");
        assert!(!err.contains("strain rate: use Steps"), "{err}");
    }
    // A still box with a span in strain is the case that message is for.
    let o = check(
        &dir,
        &base
            .replace("LeesEdwards(strain_rate: RATE)", "Still")
            .replace("DT", "0.02"),
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(stderr(&o).contains("non-zero strain rate"), "{}", text(&o));
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn check_estimates_the_wall_time_of_a_long_run() {
    let dir = out_dir("usage-estimate");
    // 1.5e18 steps: strain 3e13 at 1e-3 per step... kept below the 1e9 strain bound by a
    // slow strain rate: 1.5e18 steps of 2e-12 strain each reach 3e6.
    let o = check(
        &dir,
        "(particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 256, phi: 0.84), \
         box: LeesEdwards(strain_rate: 1e-10), run: (duration: Steps(1500000000000000000)))",
    );
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let err = stderr(&o);
    assert!(err.contains("1.500e18"), "{err}");
    assert!(
        err.contains("estimated wall time") && err.contains("years"),
        "{err}"
    );
    assert!(err.contains("particle-steps/s"), "{err}");
    // A short one: seconds.
    let o = check(
        &dir,
        "(particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 64, phi: 0.8), \
         box: LeesEdwards(strain_rate: 1e-2), run: (duration: Steps(100)))",
    );
    let err = stderr(&o);
    assert!(
        err.contains("estimated wall time under 1 s") || err.contains("estimated wall time 1 s"),
        "{err}"
    );
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn a_batch_log_gets_plain_progress_lines_with_units() {
    let dir = out_dir("usage-progress");
    let scene = dir.join("scene.ron");
    fs::write(
        &scene,
        "(particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 64, phi: 0.8), \
         box: LeesEdwards(strain_rate: 1e-3), run: (duration: Steps(60000), sample_every: Steps(100)))",
    )
    .unwrap();
    // Standard error is a pipe here, not a terminal.
    let o = tumble()
        .args(["run", "-j", "1", "--progress-every", "0.2", "-o"])
        .arg(dir.join("out"))
        .arg(&scene)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let err = stderr(&o);
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("step ")).collect();
    assert!(!lines.is_empty(), "no progress line: {err}");
    for l in &lines {
        for part in [
            "/60000 (",
            "%)",
            "strain ",
            "S2 ",
            " steps/s (",
            " particle-steps/s)",
            "ETA ",
        ] {
            assert!(l.contains(part), "{part:?} missing from {l:?}");
        }
        // Three significant digits and a unit, no thousands separators.
        assert!(!l.contains(','), "{l}");
    }
    // The default cadence is a minute: a run of a second prints none.
    let o = tumble()
        .args(["run", "-j", "1", "-o"])
        .arg(dir.join("out2"))
        .arg(&scene)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        !stderr(&o).lines().any(|l| l.starts_with("step ")),
        "{}",
        text(&o)
    );
    let _ = fs::remove_dir_all(&dir);
}

/// The RON blocks of the README that hold `needle`.
fn readme_blocks(needle: &str) -> Vec<String> {
    let readme =
        fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    readme
        .split("```ron")
        .skip(1)
        .filter_map(|b| b.split("```").next())
        .filter(|b| b.contains(needle))
        .map(String::from)
        .collect()
}

#[test]
fn the_readmes_explicit_particles_parse_in_2d_and_3d() {
    let blocks = readme_blocks("Explicit(");
    assert!(blocks.len() >= 2, "{blocks:?}");
    let mut dims = Vec::new();
    for b in &blocks {
        let r =
            tumble::scene::parse(b, Path::new("README.md")).unwrap_or_else(|e| panic!("{e}\n{b}"));
        let model = tumble::model::build(&r).unwrap_or_else(|e| panic!("{e}\n{b}"));
        dims.push(match model {
            tumble::model::Model::Two(_) => 2,
            tumble::model::Model::Three(_) => 3,
        });
    }
    assert!(dims.contains(&2) && dims.contains(&3), "{dims:?}");
    let three = blocks.iter().find(|b| b.contains("axis")).unwrap();
    assert!(three.contains("Diameter("), "{three}");
}

#[test]
fn the_readme_says_what_the_test_command_installs() {
    let readme =
        fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let setup = readme
        .split("## Set up and run")
        .nth(1)
        .unwrap()
        .split("\n## ")
        .next()
        .unwrap();
    let setup = setup.to_lowercase();
    for needle in [".venv", "pip", "mcap", "offline", "tumble_require_python"] {
        assert!(
            setup.contains(needle),
            "{needle:?} missing from the set-up section"
        );
    }
}
