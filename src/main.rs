//! The `tumble` command line.

use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use tumble::model::build;
use tumble::run::{RunError, RunOptions};
use tumble::scene::{self, Resolved, SceneErrors};

/// Exit status of a command line that could not be understood (sysexits `EX_USAGE`).
const EXIT_USAGE: u8 = tumble::exit::USAGE;
/// Exit status of a scene (or an input file) that could not be accepted.
const EXIT_BAD_SCENE: u8 = tumble::exit::BAD_SCENE;
/// Exit status of a run that failed part way (its last good state was kept).
const EXIT_RUN_FAILED: u8 = tumble::exit::RUN_FAILED;
/// Exit status of an output folder or file that could not be used.
const EXIT_OUTPUT: u8 = tumble::exit::OUTPUT;
/// Exit status of a run stopped by a signal with a checkpoint written: `--resume` continues it.
const EXIT_STOPPED: u8 = tumble::exit::STOPPED;
/// Exit status of a `--resume` that found nothing it could continue from.
const EXIT_CANNOT_RESUME: u8 = tumble::exit::CANNOT_RESUME;
/// Exit status of a run refused because another run is writing to its output folder.
const EXIT_IN_USE: u8 = tumble::exit::IN_USE;

/// Writes to standard output; a closed pipe (`tumble contacts x.ron | head`) ends the program
/// quietly instead of panicking, any other write error is reported.
fn write_stdout(text: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        eprintln!("error: cannot write to standard output: {e}");
        std::process::exit(EXIT_OUTPUT as i32);
    }
}

macro_rules! out {
    ($($t:tt)*) => { write_stdout(&format!($($t)*)) };
}

macro_rules! outln {
    ($($t:tt)*) => { write_stdout(&format!("{}\n", format_args!($($t)*))) };
}

#[derive(Parser)]
#[command(
    name = "tumble",
    version,
    about = "Athermal shear of frictionless, soft-core, aspherical particles",
    long_about = "Athermal shear of frictionless, soft-core, aspherical particles.\n\n\
        A scene (a RON file) names the particles, the box and its deformation, the systems that \
        make up the dynamics, the observers and how long to run. `tumble run SCENE.ron` runs it \
        and writes summary.json, timeseries.csv and scene.resolved.ron to its output folder; \
        `tumble run` alone runs the built-in quickstart. See scenes/ for examples and \
        `tumble systems` for every system and observer a scene can name."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene (or, with no scene, the built-in quickstart) and write its results.
    #[command(long_about = run_about())]
    Run {
        /// Scene file; without it the built-in quickstart runs (about a minute) and replaces
        /// the results of an earlier quickstart in out/quickstart.
        #[arg(conflicts_with = "resume")]
        scene: Option<PathBuf>,
        /// Continue the stopped run in this output folder from its newest good checkpoint.
        #[arg(long, value_name = "OUTDIR", conflicts_with_all = ["output", "overwrite"])]
        resume: Option<PathBuf>,
        /// Testing aid: stop as a SIGTERM would (checkpoint, exit status 5) once this many
        /// steps have been run.
        #[arg(long, value_name = "N", hide = true)]
        stop_after_steps: Option<u64>,
        /// Worker threads (default: all cores). Results are bitwise the same for any count.
        #[arg(long, short = 'j')]
        threads: Option<usize>,
        /// Output folder, overriding the scene's `output.dir`.
        #[arg(long, short = 'o')]
        output: Option<PathBuf>,
        /// Replace the results of an earlier run in the output folder.
        #[arg(long)]
        overwrite: bool,
        /// No progress output.
        #[arg(long, short = 'q')]
        quiet: bool,
        /// Seconds between plain progress lines when standard error is not a terminal
        /// (a batch job's log).
        #[arg(long, value_name = "SECONDS", default_value_t = 60.0, value_parser = positive_seconds)]
        progress_every: f64,
    },
    /// Print every contact of a scene's initial configuration as JSON.
    #[command(
        long_about = "Print, as JSON, every contact of the scene's initial configuration: the pair (i, j), \
        r_ij and d_ij (spherocylinders) or delta_ij and lambda* (ellipsoids), the overlap coordinate xi, \
        the unit normal (from j toward i), the contact point, the moment arms, and the force and torque \
        on each particle."
    )]
    Contacts {
        /// Scene file.
        scene: PathBuf,
    },
    /// Run a sweep scene: every point as an independent run, N at a time; resumable.
    #[command(long_about = tumble::sweep::cli::LONG_ABOUT)]
    Sweep(tumble::sweep::cli::SweepArgs),
    /// Check a scene and print it with every default filled in.
    Check {
        /// Scene file.
        scene: PathBuf,
    },
    /// List the systems and observers a scene can name, with their parameters.
    Systems,
    /// Draw a run's or a sweep's figures (SVG and PNG, in OUTDIR/figures).
    #[command(
        long_about = plot_about()
    )]
    Plot {
        /// The run's (or the sweep's) output folder.
        outdir: PathBuf,
    },
    /// Report what a trajectory (MCAP) holds; reads a truncated file as far as it goes.
    #[command(
        long_about = "Report what a trajectory file holds: whether it is complete, its channels and message \
        counts, the scene, the step and strain range and how the run ended. The file is read from its start, \
        so one whose writer was killed is read up to its last whole chunk; --recover writes what was read \
        to a new, complete and indexed file.\n\n\
        A run's output folder is read as one trajectory over its segments, with the frames and samples \
        missing from it (by step) and the segments that had to be closed after their writer was killed.\n\n\
        Exit status: 0 read (complete or recovered), 2 the file is not an MCAP file, 4 the file cannot \
        be read or written, 64 bad command line."
    )]
    Inspect {
        /// The MCAP file (`trajectory.mcap` in a run's output folder), or the output folder
        /// itself: then every trajectory segment of a resumed run, in order.
        file: PathBuf,
        /// Print the report as JSON.
        #[arg(long)]
        json: bool,
        /// Write every recovered record to this new file, with summary and index.
        #[arg(long, value_name = "OUT.mcap")]
        recover: Option<PathBuf>,
    },
}

fn positive_seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= 1e7 => Ok(v),
        _ => Err(format!(
            "{text:?} is not a number of seconds > 0 (at most 1e7)"
        )),
    }
}

fn load(path: Option<&Path>) -> Result<Resolved, SceneErrors> {
    match path {
        Some(p) => scene::load(p),
        None => scene::parse(tumble::QUICKSTART, Path::new("<built-in quickstart>")),
    }
}

fn scene_failure(e: SceneErrors) -> ExitCode {
    eprintln!("{e}");
    ExitCode::from(EXIT_BAD_SCENE)
}

fn set_threads(threads: Option<usize>) -> Result<(), String> {
    if let Some(n) = threads {
        if n == 0 {
            return Err("--threads must be at least 1".into());
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| format!("cannot start {n} threads: {e}"))?;
    }
    Ok(())
}

/// `tumble run --help`: the files a run writes, the observers' tables from the registry.
fn run_about() -> String {
    let tables = tumble::registry::help::tables_help();
    format!(
        "Run a scene and write its results to the output folder (the scene's `output.dir`, \
        default out/<scene name>):\n  summary.json        steady-state averages with block-average errors\n  \
        timeseries.csv      strain, S2, theta2, rotation rate, stress, energy per sample\n  \
        scene.resolved.ron  the scene with every default filled in\n  \
        trajectory.mcap     Foxglove scene, observables and full state, if `output.trajectory` asks\n  \
        {tables}\
        A run that fails leaves error.txt and last_good_state.csv instead of summary.json.\n\
        Progress (strain, S2, pressure, steps/s, ETA) is shown on a terminal.\n\n\
        Checkpoints (checkpoint-<step>.tmbck, the last two kept) are written at the scene's \
        `output.checkpoint` cadence and when the run is stopped by SIGINT or SIGTERM (at the next \
        step boundary; a second SIGINT stops at once). `tumble run --resume OUTDIR` continues a \
        stopped run; the results are bitwise those of a run straight through.\n\n\
        A run holds a lock on its output folder (run.lock, with its pid and host) for as long as it \
        runs: a second run or a --resume on a folder in use is refused; the lock of a killed run is \
        taken over.\n\n\
        Without a terminal, a plain progress line (step, %, strain, rate, ETA) is printed every \
        --progress-every seconds.\n\n\
        Exit status: 0 done, 2 bad scene, 3 the run failed (last checkpoint kept), 4 output folder \
        unusable, 5 stopped with a checkpoint (resumable), 6 nothing to resume from, 7 output \
        folder in use by another run, 64 bad command line (an unknown flag, a missing value)."
    )
}

/// `tumble plot --help`: the figures, the observers' from the registry.
fn plot_about() -> String {
    let figures = tumble::registry::help::figures_help();
    format!(
        "Draw the figures of a run from the files in its output folder, as SVG and PNG in OUTDIR/figures:\n  \
        timeseries           S2 and theta2, rotation, pressure and shear stress, energy against strain{figures}\n\
        `tumble run` draws them at the end of every finished run; this redraws them at any time, also for \
        a run still going or stopped.\n\n\
        Given a sweep's output folder (one holding results.csv), it draws the sweep's figures from its \
        tables instead: S2, -<omega_z>/gammadot, theta2, pressure and shear stress against phi, \
        S2max with the fit S0 + c alpha^beta and phi_J - phi_max against alpha, P(vartheta), C(y) and \
        spectra per alpha (whichever the sweep's axes allow); figures/fits.json holds the fits."
    )
}

/// The line a finished run ends with: steps, strain, wall time and speed of this segment,
/// and the whole run's wall time when it took several segments.
fn done_line(summary: &serde_json::Value) -> String {
    let perf = &summary["performance"];
    let f = |v: &serde_json::Value| v.as_f64().unwrap_or(0.0);
    let speed = tumble::progress::rate(f(&perf["particle_steps_per_second"]), "particle-steps");
    let mut line = format!(
        "done: {} steps to strain {:.4}",
        summary["steps"],
        f(&summary["strain"])
    );
    let segments = perf["segments"].as_u64().unwrap_or(1);
    if segments > 1 {
        line.push_str(&format!(
            "; this segment ran steps {} to {} in {:.1} s ({speed}), the whole run {:.1} s over {segments} segments",
            perf["segment_first_step"],
            summary["steps"],
            f(&perf["wall_seconds"]),
            f(&perf["total_wall_seconds"])
        ));
    } else {
        line.push_str(&format!(" in {:.1} s ({speed})", f(&perf["wall_seconds"])));
    }
    line
}

/// `tumble inspect` on a run's folder: every trajectory segment in order (a resumed run
/// writes `trajectory.mcap`, then `trajectory-001.mcap`, ...), and their sum.
fn inspect_folder(dir: &Path, json: bool) -> ExitCode {
    let segments = tumble::record::segments(dir);
    if segments.is_empty() {
        eprintln!(
            "error: {} holds no trajectory (trajectory.mcap)",
            dir.display()
        );
        return ExitCode::from(EXIT_OUTPUT);
    }
    let mut reports = Vec::new();
    for (_, path) in &segments {
        match tumble::record::inspect::inspect(path) {
            Ok(r) => reports.push((path.clone(), r)),
            Err(e) => return inspect_failure(e),
        }
    }
    let refs: Vec<&tumble::record::inspect::Inspection> = reports.iter().map(|(_, r)| r).collect();
    let gaps = tumble::record::gaps::gaps(&refs);
    let recovered: Vec<String> = reports
        .iter()
        .filter(|(_, r)| r.recovered)
        .map(|(p, _)| p.display().to_string())
        .collect();
    let last = reports.last().and_then(|(_, r)| r.outcome.as_ref());
    let status = last
        .and_then(|o| o.get("status"))
        .map(String::as_str)
        .unwrap_or("no outcome recorded");
    if json {
        let list: Vec<serde_json::Value> = reports
            .iter()
            .map(|(p, r)| serde_json::json!({ "file": p.display().to_string(), "report": r }))
            .collect();
        let all = serde_json::json!({
            "segments": list,
            "gaps": gaps,
            "recovered": recovered,
            "status": status,
        });
        outln!("{}", serde_json::to_string_pretty(&all).expect("json"));
        return ExitCode::SUCCESS;
    }
    let names: Vec<String> = segments
        .iter()
        .filter_map(|(_, p)| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    outln!(
        "segments: {} ({}), one trajectory in this order",
        segments.len(),
        names.join(", ")
    );
    for (path, r) in &reports {
        outln!("== {}", path.display());
        out!("{r}");
    }
    let steps = reports
        .iter()
        .filter_map(|(_, r)| r.steps)
        .fold(None, |acc: Option<(u64, u64)>, (a, b)| {
            Some(acc.map_or((a, b), |(x, y)| (x.min(a), y.max(b))))
        });
    let frames: u64 = reports
        .iter()
        .map(|(_, r)| r.messages(tumble::record::STATE_TOPIC))
        .sum();
    outln!("== all segments");
    if let Some((a, b)) = steps {
        outln!("steps: {a} to {b}, {frames} frames (a frame written again by a later segment counts twice)");
    }
    if let Some(g) = &gaps {
        out!("{g}");
    }
    if !recovered.is_empty() {
        outln!(
            "recovered: {} (closed after their writer was killed; each keeps what it had flushed)",
            recovered.join(", ")
        );
    }
    outln!("run: {status}");
    ExitCode::SUCCESS
}

/// Reports why a trajectory could not be inspected: a file that is not MCAP is bad input
/// (status 2), one that cannot be read or written an output problem (status 4).
fn inspect_failure(e: tumble::record::inspect::InspectError) -> ExitCode {
    eprintln!("error: {e}");
    match e {
        tumble::record::inspect::InspectError::NotMcap(_) => ExitCode::from(EXIT_BAD_SCENE),
        tumble::record::inspect::InspectError::Io(_) => ExitCode::from(EXIT_OUTPUT),
    }
}

fn inspect(file: &Path, json: bool, recover: Option<&Path>) -> ExitCode {
    if file.is_dir() && recover.is_none() {
        return inspect_folder(file, json);
    }
    let report = match tumble::record::inspect::inspect(file) {
        Ok(r) => r,
        Err(e) => return inspect_failure(e),
    };
    if json {
        outln!("{}", serde_json::to_string_pretty(&report).expect("json"));
    } else {
        out!("{report}");
        if let Some(g) = tumble::record::gaps::gaps(&[&report]) {
            out!("{g}");
        }
    }
    if let Some(out) = recover {
        match tumble::record::inspect::recover(file, out) {
            Ok(_) => eprintln!("recovered records written to {}", out.display()),
            Err(e) => return inspect_failure(e),
        }
    }
    ExitCode::SUCCESS
}

/// Parses the command line; `--help` and `--version` print and end with status 0, a
/// command line that cannot be understood with [`EXIT_USAGE`].
fn parse_command_line() -> Result<Cli, ExitCode> {
    Cli::try_parse().map_err(|e| {
        let _ = e.print();
        if e.use_stderr() {
            ExitCode::from(EXIT_USAGE)
        } else {
            ExitCode::SUCCESS
        }
    })
}

fn main() -> ExitCode {
    let cli = match parse_command_line() {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    match cli.command {
        Command::Run {
            scene,
            resume,
            stop_after_steps,
            threads,
            output,
            overwrite,
            quiet,
            progress_every,
        } => {
            let progress_every = Some(std::time::Duration::from_secs_f64(progress_every));
            if let Err(m) = set_threads(threads) {
                eprintln!("error: {m}");
                return ExitCode::from(EXIT_USAGE);
            }
            let stop = match tumble::run::stop_on_signals() {
                Ok(flag) => flag,
                Err(e) => {
                    eprintln!("error: cannot install the signal handlers: {e}");
                    return ExitCode::from(EXIT_OUTPUT);
                }
            };
            let result = if let Some(dir) = &resume {
                let options = RunOptions {
                    quiet,
                    stop: Some(stop),
                    stop_after_steps,
                    progress_every,
                    ..Default::default()
                };
                tumble::run::resume(dir, &options).map(|s| (s, dir.clone()))
            } else {
                let resolved = match load(scene.as_deref()) {
                    Ok(r) => r,
                    Err(e) => return scene_failure(e),
                };
                let model = match tumble::model::build_with(&resolved, quiet) {
                    Ok(m) => m,
                    Err(e) => return scene_failure(e),
                };
                // The quickstart is a demonstration: running it again replaces its own results.
                let options = RunOptions {
                    overwrite: overwrite || scene.is_none(),
                    quiet,
                    output,
                    stop: Some(stop),
                    stop_after_steps,
                    progress_every,
                    ..Default::default()
                };
                let dir = options
                    .output
                    .clone()
                    .unwrap_or_else(|| resolved.output_dir());
                model.run(&resolved, &options).map(|s| (s, dir))
            };
            match result {
                Ok((summary, dir)) => {
                    let est = &summary["steady_state"]["estimates"];
                    let show = |k: &str| match (est[k]["mean"].as_f64(), est[k]["error"].as_f64()) {
                        (Some(m), Some(e)) => format!("{m:.4} ± {e:.4}"),
                        (Some(m), None) => format!("{m:.4}"),
                        _ => "n/a".into(),
                    };
                    outln!("{}", done_line(&summary));
                    outln!(
                        "steady state: S2 {}  theta2 {}  rotation {}  pressure {}",
                        show("S2"),
                        show("theta2"),
                        show("rotation"),
                        show("pressure")
                    );
                    // Figures are a convenience: a failure to draw them does not fail the run.
                    match tumble::plot::figures(&dir) {
                        Ok(_) => outln!(
                            "results in {} (figures in {})",
                            dir.display(),
                            dir.join("figures").display()
                        ),
                        Err(e) => {
                            eprintln!("warning: no figures: {e}");
                            outln!("results in {}", dir.display());
                        }
                    }
                    ExitCode::SUCCESS
                }
                Err(e @ RunError::Simulation(..)) => {
                    eprintln!("error: {e}");
                    ExitCode::from(EXIT_RUN_FAILED)
                }
                Err(e @ RunError::Stopped { .. }) => {
                    eprintln!("{e}");
                    ExitCode::from(EXIT_STOPPED)
                }
                Err(e @ RunError::Resume(..)) => {
                    eprintln!("error: {e}");
                    ExitCode::from(EXIT_CANNOT_RESUME)
                }
                Err(e @ RunError::InUse(..)) => {
                    eprintln!("error: {e}");
                    ExitCode::from(EXIT_IN_USE)
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(EXIT_OUTPUT)
                }
            }
        }
        Command::Contacts { scene } => {
            let resolved = match load(Some(&scene)) {
                Ok(r) => r,
                Err(e) => return scene_failure(e),
            };
            let mut model = match build(&resolved) {
                Ok(m) => m,
                Err(e) => return scene_failure(e),
            };
            let out = model.contacts();
            match out {
                Ok(v) => {
                    outln!("{}", serde_json::to_string_pretty(&v).expect("json"));
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(EXIT_RUN_FAILED)
                }
            }
        }
        Command::Check { scene } => {
            let (r, mut model) = match load(Some(&scene)).and_then(|r| build(&r).map(|m| (r, m))) {
                Ok(x) => x,
                Err(e) => return scene_failure(e),
            };
            out!("{}", r.to_ron());
            outln!("");
            for w in &r.warnings {
                eprintln!("warning: {w}");
            }
            let budget = std::time::Duration::from_millis(300);
            let (rate, how) = model.estimate_rate(budget);
            let particles = match &r.scene.particles {
                scene::Particles::Bidisperse { count, .. } => *count,
                scene::Particles::Explicit { particles, .. } => particles.len(),
            };
            let seconds = r.steps as f64 * particles as f64 / rate;
            eprintln!(
                "ok: {} steps ({:.3e}), a sample every {} steps, steady state from step {}; estimated wall time {} at {} ({how})",
                r.steps,
                r.steps as f64,
                r.sample_steps,
                r.discard_steps,
                tumble::progress::duration(seconds),
                tumble::progress::rate(rate, "particle-steps")
            );
            ExitCode::SUCCESS
        }
        Command::Systems => {
            out!("{}", tumble::registry::help::systems_help());
            ExitCode::SUCCESS
        }
        Command::Sweep(args) => ExitCode::from(tumble::sweep::cli::main(args)),
        Command::Plot { outdir } => match if tumble::plot_sweep::is_sweep(&outdir) {
            tumble::plot_sweep::figures(&outdir)
        } else {
            tumble::plot::figures(&outdir)
        } {
            Ok(files) => {
                for f in files {
                    outln!("{}", f.display());
                }
                for line in tumble::plot_sweep::fit_lines(&outdir) {
                    outln!("{line}");
                }
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(EXIT_OUTPUT)
            }
        },
        Command::Inspect {
            file,
            json,
            recover,
        } => inspect(&file, json, recover.as_deref()),
    }
}
