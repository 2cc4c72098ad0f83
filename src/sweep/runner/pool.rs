//! The points being run at once: starting them up to the number of jobs, collecting those
//! that ended, counting how they ended, and the progress display.

use super::super::status::{self, State};
use super::super::{Point, Sweep};
use super::child::{outcome, spawn};
use super::point::record_failure;
use super::{SweepOptions, Tally};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::collections::VecDeque;
use std::io::IsTerminal;
use std::process::Child;
use std::time::Instant;

/// A point being run by a child process.
pub(super) struct Running {
    /// The point's index.
    pub(super) index: usize,
    /// Its process.
    pub(super) child: Child,
    /// When it was started.
    pub(super) started: Instant,
}

/// The progress bar of a sweep of `total` steps: on a terminal only, and not when quiet.
pub(super) fn progress_bar(total: u64, quiet: bool) -> ProgressBar {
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

/// The points being run, and what those that ended told.
pub(super) struct Pool<'a> {
    /// The sweep.
    pub(super) sweep: &'a Sweep,
    /// How it is run.
    pub(super) options: &'a SweepOptions,
    /// The points running now.
    pub(super) running: Vec<Running>,
    /// How the points ended so far.
    pub(super) tally: Tally,
    /// The progress display.
    pub(super) bar: ProgressBar,
}

impl Pool<'_> {
    /// A line for the user: above the progress bar, or plainly when there is none.
    pub(super) fn say(&self, line: String) {
        if self.bar.is_hidden() {
            println!("{line}");
        } else {
            self.bar.println(line);
        }
    }

    /// Starts points from the queue until `jobs` run.
    pub(super) fn fill(&mut self, queue: &mut VecDeque<usize>) {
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
                Err(e) => {
                    let m = e.to_string();
                    record_failure(&self.sweep.point_dir(point), &m);
                    self.tally.failed.push((index, m));
                }
            }
        }
    }

    /// Collects the points whose process ended; `signalled`: the sweep passed a signal on.
    pub(super) fn reap(&mut self, signalled: bool) {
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
    pub(super) fn update(&self) {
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
