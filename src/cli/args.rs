//! The command line's grammar: the subcommands, their arguments and their long help.
//!
//! The help text is part of the interface (tests and the README quote it), so the wording
//! here is checked verbatim.

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// The whole command line: one subcommand.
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
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands (`tumble help` lists them with the first line of each doc comment).
#[derive(Subcommand)]
pub enum Command {
    /// Run a scene (or, with no scene, the built-in quickstart) and write its results.
    #[command(long_about = run_about())]
    Run(RunArgs),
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

/// Reads `--progress-every`: a number of seconds in (0, 1e7].
fn positive_seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= 1e7 => Ok(v),
        _ => Err(format!(
            "{text:?} is not a number of seconds > 0 (at most 1e7)"
        )),
    }
}

// The arguments of `tumble run`. No doc comment on purpose: clap would take it as the
// subcommand's help, which is the `Run` variant's.
#[derive(Args)]
pub struct RunArgs {
    /// Scene file; without it the built-in quickstart runs (about a minute) and replaces
    /// the results of an earlier quickstart in out/quickstart.
    #[arg(conflicts_with = "resume")]
    pub scene: Option<PathBuf>,
    /// Continue the stopped run in this output folder from its newest good checkpoint.
    #[arg(long, value_name = "OUTDIR", conflicts_with_all = ["output", "overwrite"])]
    pub resume: Option<PathBuf>,
    /// Testing aid: stop as a SIGTERM would (checkpoint, exit status 5) once this many
    /// steps have been run.
    #[arg(long, value_name = "N", hide = true)]
    pub stop_after_steps: Option<u64>,
    /// Worker threads (default: all cores). Results are bitwise the same for any count.
    #[arg(long, short = 'j')]
    pub threads: Option<usize>,
    /// Run the vector kernels on two SSE2 lanes even where the CPU has AVX (four lanes):
    /// slower, bitwise the same results. For checking that a trajectory does not depend on
    /// the machine's vector width.
    #[arg(long)]
    pub two_lanes: bool,
    /// Output folder, overriding the scene's `output.dir`.
    #[arg(long, short = 'o')]
    pub output: Option<PathBuf>,
    /// Replace the results of an earlier run in the output folder.
    #[arg(long)]
    pub overwrite: bool,
    /// No progress output.
    #[arg(long, short = 'q')]
    pub quiet: bool,
    /// Seconds between plain progress lines when standard error is not a terminal
    /// (a batch job's log).
    #[arg(long, value_name = "SECONDS", default_value_t = 60.0, value_parser = positive_seconds)]
    pub progress_every: f64,
}

/// `tumble run --help`: the files a run writes, the observers' tables from the registry.
pub fn run_about() -> String {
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
pub fn plot_about() -> String {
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
