//! `tumble sweep`: its options and what each mode does.

use super::runner::{self, SweepOptions};
use crate::exit;
use crate::run::RunOptions;
use std::path::PathBuf;

/// The long help of `tumble sweep`.
pub const LONG_ABOUT: &str = "Run every point of a sweep scene (a scene with a `sweep` section) as an independent run \
    into <out>/points/<key>/, N at a time (each on one thread), with one progress display. The sweep's \
    output folder is the scene's `output.dir` (default out/<name>).\n\n\
    Stopping (Ctrl-C, SIGTERM) stops the running points with checkpoints; the same command resumes: \
    finished points are skipped, stopped ones continue from their checkpoints, failed ones are reported \
    and run again only with --retry-failed. A failing point never stops the others.\n\n\
    Results: results.csv and results.json (one row per point: its parameters, every steady-state \
    estimate with its error, P(pi/2), whether it was stationary, run facts), results-combined.csv \
    (mean and standard error over seeds) and figures/ (S2, rotation, theta2, stresses against phi, \
    S2max and phi_J - phi_max against alpha, P(vartheta), C(y), spectra, as SVG and PNG).\n\n\
    Exit status: 0 all points done, 2 bad scene, 3 some points failed, 4 output folder unusable, \
    5 stopped by a signal (run the same command to resume).";

/// Options of `tumble sweep`.
#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// The sweep scene.
    pub scene: PathBuf,
    /// Points run at once (default: the number of cores).
    #[arg(long, short = 'j', value_name = "N")]
    pub jobs: Option<usize>,
    /// Run the points that failed again, from the start.
    #[arg(long)]
    pub retry_failed: bool,
    /// Print each point's state (done, stopped with the strain reached, failed with the
    /// error, not started) from the output folders, and run nothing.
    #[arg(long, conflicts_with_all = ["collect", "point", "list"])]
    pub status: bool,
    /// Gather the finished points into results.csv, results.json, results-combined.csv and
    /// the figures, and run nothing.
    #[arg(long, conflicts_with_all = ["point", "list"])]
    pub collect: bool,
    /// List the points (index, key, folder) after checking every one, and run nothing.
    #[arg(long, conflicts_with = "point")]
    pub list: bool,
    /// Run only point I (from 0), in this process: what one array task of a batch job runs.
    #[arg(long, value_name = "I")]
    pub point: Option<usize>,
    /// Threads of a point run with --point (default 1).
    #[arg(long, value_name = "N", requires = "point")]
    pub threads: Option<usize>,
    /// With --point: also write a checkpoint every S seconds of wall time, whatever the
    /// scene's cadence (what the tasks of a job array ask for).
    #[arg(long, value_name = "S", requires = "point")]
    pub checkpoint_seconds: Option<f64>,
    /// Submit the points not yet done to Slurm as a job array (script in
    /// `<out>/slurm/<name>.sbatch`, job ids in `<out>/slurm/jobs.txt`), or with --dry-run only
    /// write the script; see the options below.
    #[arg(long, conflicts_with_all = ["status", "collect", "list", "point", "jobs"])]
    pub slurm: bool,
    /// Options of --slurm.
    #[command(flatten)]
    pub slurm_options: super::slurm::SlurmArgs,
    /// The sweep's output folder, overriding the scene's `output.dir`.
    #[arg(long, short = 'o', value_name = "DIR")]
    pub output: Option<PathBuf>,
    /// No progress display.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

/// Runs `tumble sweep` and returns its exit status.
pub fn main(args: SweepArgs) -> u8 {
    let sweep = match super::load(&args.scene, args.output.as_deref()) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            return exit::BAD_SCENE;
        }
    };
    if args.list {
        for p in &sweep.points {
            println!(
                "{:>4}  {}  {}",
                p.index,
                p.key,
                sweep.point_dir(p).display()
            );
        }
        eprintln!(
            "ok: {} points, every one checked; output in {}",
            sweep.points.len(),
            sweep.dir.display()
        );
        return exit::OK;
    }
    if args.status {
        print!("{}", super::status::report(&sweep));
        return exit::OK;
    }
    if args.collect {
        return match super::table::collect(&sweep) {
            Ok(report) => {
                for w in report.warnings {
                    eprintln!("warning: {w}");
                }
                draw(&sweep.dir);
                println!("results in {}", sweep.dir.join("results.csv").display());
                exit::OK
            }
            Err(m) => {
                eprintln!("error: {m}");
                exit::OUTPUT
            }
        };
    }
    if args.slurm {
        return super::slurm::main(
            &sweep,
            &args.slurm_options,
            args.output.as_deref(),
            args.retry_failed,
        );
    }
    if let Some(index) = args.point {
        return point(&sweep, index, &args);
    }
    let jobs = match args.jobs {
        Some(0) => {
            eprintln!("error: --jobs must be at least 1");
            return exit::USAGE;
        }
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let options = SweepOptions {
        jobs,
        retry_failed: args.retry_failed,
        quiet: args.quiet,
        output: args.output.clone(),
    };
    let status = runner::run_all(&sweep, &options);
    if status != exit::OUTPUT {
        draw(&sweep.dir);
    }
    status
}

/// Draws the sweep's figures, saying where; a failure to draw is a warning.
fn draw(dir: &std::path::Path) {
    match crate::plot_sweep::figures(dir) {
        Ok(files) if !files.is_empty() => {
            for line in crate::plot_sweep::fit_lines(dir) {
                println!("{line}");
            }
            println!("figures in {}", dir.join("figures").display())
        }
        Ok(_) => {}
        Err(e) => eprintln!("warning: no sweep figures: {e}"),
    }
}

fn point(sweep: &super::Sweep, index: usize, args: &SweepArgs) -> u8 {
    let threads = args.threads.unwrap_or(1);
    if threads == 0 {
        eprintln!("error: --threads must be at least 1");
        return exit::USAGE;
    }
    if let Err(e) = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
    {
        eprintln!("error: cannot start {threads} threads: {e}");
        return exit::BAD_SCENE;
    }
    let stop = match crate::run::stop_on_signals() {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: cannot install the signal handlers: {e}");
            return exit::OUTPUT;
        }
    };
    if let Some(t) = args.checkpoint_seconds {
        if !(t.is_finite() && t > 0.0) {
            eprintln!("error: --checkpoint-seconds {t} is not accepted: give a wall time in seconds, > 0, e.g. 600");
            return exit::USAGE;
        }
    }
    let options = RunOptions {
        quiet: args.quiet,
        stop: Some(stop),
        checkpoint_seconds: args.checkpoint_seconds,
        ..Default::default()
    };
    match crate::run::on_the_pool(|| runner::run_point(sweep, index, args.retry_failed, options)) {
        Ok(summary) => {
            let p = &sweep.points[index];
            println!(
                "point {index} ({}) done: {} steps to strain {:.4}; results in {}",
                p.key,
                summary["steps"],
                summary["strain"].as_f64().unwrap_or(0.0),
                sweep.point_dir(p).display()
            );
            exit::OK
        }
        Err((code, message)) => {
            eprintln!("{message}");
            code
        }
    }
}
