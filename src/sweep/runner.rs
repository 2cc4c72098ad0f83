//! Running a sweep: every point as a child process (`tumble sweep SCENE --point I`, the same
//! command an array task runs), N at a time, with one progress display, and signals passed
//! on so that stopped points keep checkpoints and the same command resumes them.

use super::status::{self, State};
use super::{Point, Sweep};
use crate::exit;
use crate::run::{RunError, RunOptions};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::collections::VecDeque;
use std::fs;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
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

/// Writes `error.txt` for a point that could not run, so that its folder says it failed.
fn record_failure(dir: &Path, message: &str) {
    let _ = fs::create_dir_all(dir);
    let _ = fs::write(dir.join("error.txt"), format!("{message}\n"));
}

/// Runs (or resumes) one point in this process, in its folder; returns the exit status of
/// `tumble run` (0 done, 3 failed, 5 stopped, ...). A finished point is not run again; a
/// failed one only with `retry_failed` (from the start).
pub fn run_point(
    sweep: &Sweep,
    index: usize,
    retry_failed: bool,
    options: RunOptions,
) -> Result<serde_json::Value, (u8, String)> {
    let Some(point) = sweep.points.get(index) else {
        return Err((
            exit::BAD_SCENE,
            format!(
                "the sweep has {} points (0 to {}): there is no point {index}",
                sweep.points.len(),
                sweep.points.len().saturating_sub(1)
            ),
        ));
    };
    let dir = sweep.point_dir(point);
    let resume = match status::state(point, &dir) {
        State::Done => {
            let text = fs::read_to_string(dir.join("summary.json")).unwrap_or_default();
            return Ok(serde_json::from_str(&text).unwrap_or(serde_json::Value::Null));
        }
        State::Changed => {
            return Err((exit::OUTPUT, changed_message(&dir)));
        }
        State::Failed(m) if !retry_failed => {
            return Err((
                exit::RUN_FAILED,
                format!("point {index} ({}) failed earlier: {m}\n(`--retry-failed` runs it again from the start)", point.key),
            ));
        }
        State::Running { holder, .. } => {
            return Err((exit::IN_USE, running_message(index, point, &holder)));
        }
        State::Stopped { .. } => true,
        State::Failed(_) | State::Started { .. } | State::NotStarted => false,
    };
    if let Err(e) = fs::create_dir_all(&dir) {
        return Err((
            exit::OUTPUT,
            format!("cannot create {}: {e}", dir.display()),
        ));
    }
    let result = if resume {
        crate::run::resume(&dir, &options)
    } else {
        let options = RunOptions {
            overwrite: true,
            ..options
        };
        match crate::model::build(&point.resolved) {
            Ok(sim) => sim.run(&point.resolved, &options),
            Err(e) => {
                record_failure(&dir, &e.to_string());
                return Err((exit::BAD_SCENE, e.to_string()));
            }
        }
    };
    match result {
        Ok(summary) => {
            if let Err(e) = crate::plot::figures(&dir) {
                eprintln!("warning: no figures for point {index}: {e}");
            }
            Ok(summary)
        }
        Err(e @ RunError::Stopped { .. }) => Err((exit::STOPPED, e.to_string())),
        Err(e @ RunError::Simulation(..)) => Err((exit::RUN_FAILED, e.to_string())),
        // Another process is running this point: not a failure of the point.
        Err(e @ RunError::InUse(..)) => Err((exit::IN_USE, e.to_string())),
        Err(e @ RunError::Resume(..)) => {
            record_failure(&dir, &e.to_string());
            Err((exit::CANNOT_RESUME, e.to_string()))
        }
        Err(e @ RunError::Output(..)) => {
            record_failure(&dir, &e.to_string());
            Err((exit::OUTPUT, e.to_string()))
        }
    }
}

fn running_message(index: usize, point: &Point, holder: &crate::lock::Holder) -> String {
    format!(
        "point {index} ({}) is being run by another tumble (pid {} on {}, since {}): left to it",
        point.key, holder.pid, holder.host, holder.started
    )
}

fn changed_message(dir: &Path) -> String {
    format!(
        "{} holds a run of another scene (the sweep scene was edited after it ran): move or remove that folder, or give the sweep another output folder with --output",
        dir.display()
    )
}

/// Counts SIGINT and SIGTERM; the first asks the points to stop with checkpoints, a second
/// stops them at once.
fn count_signals() -> std::io::Result<Arc<AtomicUsize>> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let count = Arc::new(AtomicUsize::new(0));
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])?;
    let c = Arc::clone(&count);
    std::thread::spawn(move || {
        for _ in signals.forever() {
            c.fetch_add(1, Ordering::SeqCst);
        }
    });
    Ok(count)
}

fn terminate(child: &Child) {
    // SAFETY: kill(2) on the id of a child we have not yet waited for (so not reused).
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
}

/// A point being run by a child process.
struct Running {
    index: usize,
    child: Child,
    started: Instant,
}

/// The binary to run points with: this very one. On Linux `/proc/self/exe` names it even
/// after the file was replaced (a rebuild while the sweep runs), so every point runs the
/// same code; elsewhere, its path.
fn own_binary() -> Result<PathBuf, String> {
    let proc_exe = Path::new("/proc/self/exe");
    if cfg!(target_os = "linux") && proc_exe.exists() {
        return Ok(proc_exe.to_path_buf());
    }
    std::env::current_exe().map_err(|e| format!("cannot find the tumble binary: {e}"))
}

fn spawn(sweep: &Sweep, point: &Point, options: &SweepOptions) -> Result<Child, String> {
    let dir = sweep.point_dir(point);
    fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let log_path = dir.join("log.txt");
    let mut log = fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .map_err(|e| format!("cannot open {}: {e}", log_path.display()))?;
    let _ = writeln!(log, "== tumble sweep --point {}", point.index);
    let mut cmd = Command::new(own_binary()?);
    cmd.arg("sweep")
        .arg(&sweep.source)
        .arg("--point")
        .arg(point.index.to_string())
        .args(["--threads", "1", "--quiet"]);
    if let Some(o) = &options.output {
        cmd.arg("--output").arg(o);
    }
    if options.retry_failed {
        cmd.arg("--retry-failed");
    }
    let err = log
        .try_clone()
        .map_err(|e| format!("cannot open {}: {e}", log_path.display()))?;
    cmd.stdin(Stdio::null()).stdout(log).stderr(err);
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        // Its own process group: a Ctrl-C at the terminal reaches the sweep only, which
        // passes one SIGTERM on (two signals would stop the point without a checkpoint).
        cmd.process_group(0);
        #[cfg(target_os = "linux")]
        // SAFETY: prctl is async-signal-safe; it only sets the signal the child gets when
        // the sweep dies, so that an orphaned point stops with a checkpoint.
        unsafe {
            cmd.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                Ok(())
            });
        }
    }
    cmd.spawn()
        .map_err(|e| format!("cannot start point {}: {e}", point.index))
}

/// How a point's process ended, from its exit status and its folder.
fn outcome(sweep: &Sweep, point: &Point, code: Option<i32>, signalled: bool) -> State {
    let dir = sweep.point_dir(point);
    let st = status::state(point, &dir);
    match (&st, code) {
        (State::Done | State::Failed(_) | State::Stopped { .. } | State::Running { .. }, _) => st,
        (_, Some(c)) if !signalled => {
            let m = format!(
                "the point's process exited with status {c} without a result; see {}",
                dir.join("log.txt").display()
            );
            record_failure(&dir, &m);
            State::Failed(m)
        }
        (_, None) if !signalled => {
            let m = format!(
                "the point's process was killed by a signal; see {}",
                dir.join("log.txt").display()
            );
            record_failure(&dir, &m);
            State::Failed(m)
        }
        _ => st,
    }
}

fn progress_bar(total: u64, quiet: bool) -> ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr_with_hz(4));
    bar.set_style(
        ProgressStyle::with_template("{bar:28.cyan/blue} {percent:>3}%  {msg}  ETA {eta}")
            .expect("valid template"),
    );
    bar
}

/// Steps done by every point, as far as its folder tells.
fn steps_done(sweep: &Sweep, point: &Point) -> u64 {
    let dir = sweep.point_dir(point);
    if dir.join("summary.json").is_file() {
        return point.resolved.steps;
    }
    status::last_step(&dir.join("timeseries.csv"))
        .unwrap_or(0)
        .min(point.resolved.steps)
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

/// The points being run, and what those that ended told.
struct Pool<'a> {
    sweep: &'a Sweep,
    options: &'a SweepOptions,
    running: Vec<Running>,
    tally: Tally,
    bar: ProgressBar,
}

impl Pool<'_> {
    /// A line for the user: above the progress bar, or plainly when there is none.
    fn say(&self, line: String) {
        if self.bar.is_hidden() {
            println!("{line}");
        } else {
            self.bar.println(line);
        }
    }

    /// Starts points from the queue until `jobs` run.
    fn fill(&mut self, queue: &mut VecDeque<usize>) {
        while self.running.len() < self.options.jobs.max(1) {
            let Some(index) = queue.pop_front() else {
                break;
            };
            let point = &self.sweep.points[index];
            match spawn(self.sweep, point, self.options) {
                Ok(child) => self.running.push(Running {
                    index,
                    child,
                    started: Instant::now(),
                }),
                Err(m) => {
                    record_failure(&self.sweep.point_dir(point), &m);
                    self.tally.failed.push((index, m));
                }
            }
        }
    }

    /// Collects the points whose process ended; `signalled`: the sweep passed a signal on.
    fn reap(&mut self, signalled: bool) {
        let mut k = 0;
        while k < self.running.len() {
            match self.running[k].child.try_wait() {
                Ok(None) => k += 1,
                Ok(Some(status)) => {
                    let r = self.running.swap_remove(k);
                    let point = &self.sweep.points[r.index];
                    let st = outcome(self.sweep, point, status.code(), signalled);
                    let line = self.record(r.index, &st, r.started.elapsed().as_secs_f64());
                    self.say(line);
                }
                Err(e) => {
                    let r = self.running.swap_remove(k);
                    let m = format!("cannot wait for point {}: {e}", r.index);
                    self.tally.failed.push((r.index, m));
                }
            }
        }
    }

    /// Counts how a point ended; returns the line that says so.
    fn record(&mut self, index: usize, st: &State, secs: f64) -> String {
        let point = &self.sweep.points[index];
        let what = match st {
            State::Done => {
                self.tally.done += 1;
                format!("done in {secs:.1} s")
            }
            State::Failed(m) => {
                self.tally.failed.push((index, m.clone()));
                format!("failed: {m}")
            }
            State::Running { holder, .. } => {
                self.tally.unfinished += 1;
                format!(
                    "left to another tumble running it (pid {} on {})",
                    holder.pid, holder.host
                )
            }
            State::Stopped { step } => {
                self.tally.unfinished += 1;
                format!(
                    "stopped at strain {:.4} with a checkpoint",
                    status::strain_at(point, *step)
                )
            }
            other => {
                self.tally.unfinished += 1;
                other.word().to_string()
            }
        };
        format!("point {index} {}: {what}", point.key)
    }

    /// Moves the progress display on: steps done by every point, and the counts.
    fn update(&self) {
        let sweep = self.sweep;
        let pos: u64 = sweep.points.iter().map(|p| steps_done(sweep, p)).sum();
        self.bar.set_position(pos);
        self.bar.set_message(format!(
            "{}/{} done, {} running, {} failed",
            self.tally.done,
            sweep.points.len(),
            self.running.len(),
            self.tally.failed.len()
        ));
    }
}

/// Refuses a sweep whose folders hold runs of another scene; the message lists them.
pub(crate) fn refuse_changed(sweep: &Sweep) -> Result<(), String> {
    let changed: Vec<String> = sweep
        .points
        .iter()
        .filter(|p| status::state(p, &sweep.point_dir(p)) == State::Changed)
        .map(|p| changed_message(&sweep.point_dir(p)))
        .collect();
    if changed.is_empty() {
        return Ok(());
    }
    let mut m: Vec<String> = changed.iter().take(10).cloned().collect();
    if changed.len() > 10 {
        m.push(format!("... and {} more points", changed.len() - 10));
    }
    Err(m.join("\nerror: "))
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
