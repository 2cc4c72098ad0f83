//! Running a sweep: every point as a child process (`tumble sweep SCENE --point I`, the same
//! command an array task runs), N at a time, with one progress display, and signals passed
//! on so that stopped points keep checkpoints and the same command resumes them.

mod child;
mod point;
mod pool;

pub use point::run_point;

use super::status::{self, State};
use super::Sweep;
use crate::exit;
use crate::sweep::SweepError;
use child::{count_signals, terminate};
use point::{changed_message, running_message};
use pool::{progress_bar, Pool};
use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// How to run a sweep.
#[derive(Clone, Debug, Default)]
pub struct SweepOptions {
    /// Points run at once (each on one thread).
    pub jobs: usize,
    /// Run failed points again (from the start).
    pub retry_failed: bool,
    /// No progress display.
    pub quiet: bool,
    /// The `--output` the sweep was given, passed on to every point.
    pub output: Option<PathBuf>,
}

/// What a finished sweep run tells: counts and the points that need attention.
#[derive(Debug, Default)]
pub struct Tally {
    /// Points done.
    pub done: usize,
    /// Points failed, with their errors.
    pub failed: Vec<(usize, String)>,
    /// Points stopped or not run because of a signal.
    pub unfinished: usize,
}

/// Refuses a sweep whose folders hold runs of another scene; the message lists them.
pub(crate) fn refuse_changed(sweep: &Sweep) -> Result<(), SweepError> {
    let changed: Vec<String> = sweep
        .points
        .iter()
        .filter(|p| status::state(p, &sweep.point_dir(p)) == State::Changed)
        .map(|p| changed_message(&sweep.point_dir(p)))
        .collect();
    if changed.is_empty() {
        return Ok(());
    }
    Err(SweepError::Changed(changed))
}

/// Runs every point that is not done, `options.jobs` at a time; returns the exit status
/// (0 all done, 3 some failed, 5 stopped by a signal: the same command resumes).
pub fn run_all(sweep: &Sweep, options: &SweepOptions) -> u8 {
    if let Err(m) = refuse_changed(sweep).and_then(|_| super::table::write_sweep_json(sweep)) {
        eprintln!("error: {m}");
        return exit::OUTPUT;
    }
    let signals = match count_signals() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: cannot install the signal handlers: {e}");
            return exit::OUTPUT;
        }
    };
    let total_steps: u64 = sweep.points.iter().map(|p| p.resolved.steps).sum();
    let mut pool = Pool {
        sweep,
        options,
        running: Vec::new(),
        tally: Tally::default(),
        bar: progress_bar(total_steps, options.quiet),
    };
    let mut queue: VecDeque<usize> = VecDeque::new();
    for p in &sweep.points {
        match status::state(p, &sweep.point_dir(p)) {
            State::Done => pool.tally.done += 1,
            State::Failed(m) if !options.retry_failed => pool.tally.failed.push((p.index, m)),
            State::Running { holder, .. } => {
                pool.tally.unfinished += 1;
                pool.say(running_message(p.index, p, &holder));
            }
            _ => queue.push_back(p.index),
        }
    }
    if !queue.is_empty() {
        pool.say(format!(
            "sweep {}: {} points, {} to run, {} at a time, into {}",
            sweep.name,
            sweep.points.len(),
            queue.len(),
            options.jobs,
            sweep.dir.display()
        ));
    }
    let started = Instant::now();
    pool.update();
    pool.bar.reset_eta();
    let mut forwarded = 0usize;
    let mut last_update = Instant::now();
    loop {
        let signalled = signals.load(Ordering::SeqCst);
        if signalled > forwarded {
            for r in &pool.running {
                terminate(&r.child);
            }
            forwarded = signalled;
            pool.tally.unfinished += queue.len();
            queue.clear();
        }
        if signalled == 0 {
            pool.fill(&mut queue);
        }
        pool.reap(forwarded > 0);
        if last_update.elapsed() > Duration::from_millis(500) {
            last_update = Instant::now();
            pool.update();
        }
        if pool.running.is_empty() && (queue.is_empty() || signalled > 0) {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    pool.bar.finish_and_clear();
    finish(
        sweep,
        &pool.tally,
        forwarded > 0,
        started.elapsed().as_secs_f64(),
    )
}

/// Writes the tables and figures and says how the sweep stands; returns the exit status.
fn finish(sweep: &Sweep, tally: &Tally, stopped: bool, wall: f64) -> u8 {
    let status = match super::table::collect(sweep) {
        Ok(report) => {
            for w in &report.warnings {
                eprintln!("warning: {w}");
            }
            println!(
                "results in {} ({} points done, {} failed, {} not finished; {wall:.1} s)",
                sweep.dir.join("results.csv").display(),
                tally.done,
                tally.failed.len(),
                sweep.points.len() - tally.done - tally.failed.len()
            );
            if stopped {
                exit::STOPPED
            } else if tally.failed.is_empty() {
                exit::OK
            } else {
                exit::RUN_FAILED
            }
        }
        Err(m) => {
            eprintln!("error: {m}");
            exit::OUTPUT
        }
    };
    for (k, m) in &tally.failed {
        eprintln!("failed: point {k} ({}): {m}", sweep.points[*k].key);
    }
    if stopped {
        eprintln!(
            "stopped: run `tumble sweep {}` again to resume (finished points are kept, stopped ones continue from their checkpoints)",
            sweep.source.display()
        );
    }
    status
}
