//! The run loop: a few dozen lines that step the simulation, sample it, and tell the hooks
//! ([`Hook`]) where it is; checkpoints are taken at step boundaries ([`Checkpoints`]) and the
//! files a run leaves are written when it ends ([`super::finish`]).

use super::checkpoints::Checkpoints;
use super::hook::Hook;
use super::report::Report;
use super::timeseries::Timeseries;
use super::trajectory::Trajectory;
use super::{OutputError, RunError, RunOptions};
use crate::dimension::Dimension;
use crate::health::{Health, OverlapWatch};
use crate::lock::FolderLock;
use crate::model::Simulation;
use crate::progress::Progress;
use crate::scene::Resolved;
use serde_json::Value;
use std::path::PathBuf;
use std::time::Instant;
use tumble_systems::bodies::Kinematics;
use tumble_systems::error::SimError;
use tumble_systems::space::Space;

/// What earlier segments of the run carried over (nothing for a fresh run).
#[derive(Clone, Debug, Default, PartialEq)]
pub(super) struct Earlier {
    /// Their wall time up to the checkpoint this segment starts from (s).
    pub wall_seconds: f64,
    /// Their number.
    pub segments: u32,
    /// The deep overlaps they saw.
    pub overlaps: OverlapWatch,
}

/// Where a run segment starts: a fresh run or a resumed one.
pub(super) struct Start {
    pub dir: PathBuf,
    /// Held for the whole run: one writer per folder.
    pub lock: FolderLock,
    pub scene_text: String,
    pub timeseries: Timeseries,
    pub trajectory: Trajectory,
    pub earlier: Earlier,
}

/// How the step loop ended.
pub enum Ended {
    /// At the scene's last step.
    Finished,
    /// Asked to stop, at a step whose checkpoint was written.
    Stopped(u64, PathBuf),
    /// A fault, and whether it arose while taking a step (not in the state it started from).
    Failed(SimError, bool),
    /// An output could not be written.
    Output(OutputError),
}

/// The running segment: what the loop and the end of the run read besides the hooks.
pub(super) struct Segment<'a> {
    pub resolved: &'a Resolved,
    pub options: &'a RunOptions,
    pub dir: PathBuf,
    pub _lock: FolderLock,
    pub first_step: u64,
    pub started: Instant,
    pub earlier: Earlier,
}

impl Segment<'_> {
    /// Wall time of the run so far, earlier segments included.
    pub fn wall_seconds(&self) -> f64 {
        self.earlier.wall_seconds + self.started.elapsed().as_secs_f64()
    }
}

/// The hooks of a run, told in this order at every moment.
pub(super) struct Hooks {
    pub health: Health,
    pub timeseries: Timeseries,
    pub trajectory: Trajectory,
    pub report: Report,
}

impl Hooks {
    /// Calls `f` on every hook in order, up to the first that ends the run.
    fn each<S: Dimension>(
        &mut self,
        mut f: impl FnMut(&mut dyn Hook<S>) -> Result<(), Ended>,
    ) -> Result<(), Ended> {
        f(&mut self.health)?;
        f(&mut self.timeseries)?;
        f(&mut self.trajectory)?;
        f(&mut self.report)
    }

    /// Lets every hook note its part of a checkpoint's progress.
    pub fn on_checkpoint<S: Dimension>(
        &mut self,
        progress: &mut crate::checkpoint::Progress,
    ) -> Result<(), OutputError> {
        let hooks: [&mut dyn Hook<S>; 4] = [
            &mut self.health,
            &mut self.timeseries,
            &mut self.trajectory,
            &mut self.report,
        ];
        hooks
            .into_iter()
            .try_for_each(|h| h.on_checkpoint(progress))
    }
}

/// Whether a run samples its observers at `step`: at the scene's cadence and at its last step.
pub fn is_sampled(resolved: &Resolved, step: u64) -> bool {
    step % resolved.sample_steps == 0 || step == resolved.steps
}

/// Samples the prepared state of `sim` into `row`: step, time, strain, then every observer's
/// columns, accumulating steady-state samples when `steady`.
pub fn sample_row<S: Space>(sim: &mut Simulation<S>, steady: bool, row: &mut Vec<f64>) {
    row.clear();
    row.push(sim.state.clock.step as f64);
    row.push(sim.state.clock.time());
    row.push(sim.state.strain());
    for o in sim.observers.iter_mut() {
        o.sample(&sim.state, steady, row);
    }
}

/// Runs the segment that `start` begins to the end of the scene, or until it is stopped or
/// fails, then writes what it leaves.
pub(super) fn drive<S: Dimension>(
    resolved: &Resolved,
    sim: &mut Simulation<S>,
    options: &RunOptions,
    start: Start,
) -> Result<Value, RunError> {
    for w in &resolved.warnings {
        eprintln!("warning: {w}");
    }
    let first_step = sim.state.clock.step;
    let every = options
        .progress_every
        .unwrap_or(crate::progress::PLAIN_EVERY);
    let progress = Progress::new(
        resolved.steps,
        first_step,
        sim.state.len(),
        options.quiet,
        every,
    );
    let mut health = Health::new(resolved, sim);
    sim.integrator.measure_moves(health.sizes());
    health.overlaps = start.earlier.overlaps.clone();
    let mut hooks = Hooks {
        health,
        timeseries: start.timeseries,
        trajectory: start.trajectory,
        report: Report::new(
            progress,
            &sim.columns(),
            resolved.steps,
            options.on_progress.clone(),
        ),
    };
    let seg = Segment {
        resolved,
        options,
        dir: start.dir,
        _lock: start.lock,
        first_step,
        started: Instant::now(),
        earlier: start.earlier,
    };
    let mut checkpoints = Checkpoints::new(start.scene_text);
    let ended = match steps(sim, &seg, &mut hooks, &mut checkpoints) {
        Ok(()) => Ended::Finished,
        Err(e) => e,
    };
    hooks.report.finish(sim, matches!(ended, Ended::Finished));
    super::finish::finish(seg, hooks, sim, ended)
}

/// The step loop: `Err` says how it ended early.
fn steps<S: Dimension>(
    sim: &mut Simulation<S>,
    seg: &Segment,
    hooks: &mut Hooks,
    checkpoints: &mut Checkpoints,
) -> Result<(), Ended> {
    let (first, last) = (seg.first_step, seg.resolved.steps);
    let mut row: Vec<f64> = Vec::with_capacity(sim.columns().len() + 3);
    let mut before = Kinematics::<S>::default();
    for step in first..=last {
        if step > first {
            checkpoints.at_boundary(seg, hooks, sim, step)?;
        }
        let sampled = is_sampled(seg.resolved, step);
        // Contacts, energy and virial are listed only for a step that is sampled.
        sim.integrator.observe_next(sampled);
        sim.prepare().map_err(|e| Ended::Failed(e, false))?;
        hooks.each(|h| h.on_prepared(sim, sampled))?;
        if sampled {
            sample_row(sim, step >= seg.resolved.discard_steps, &mut row);
        }
        hooks.each(|h| h.on_step(sim, step, sampled.then_some(&row[..])))?;
        if step == last {
            break;
        }
        // The state before the step: the integrator's own buffer when it keeps one, else a copy.
        let kept = sim.integrator.previous().is_some();
        if !kept {
            before.clone_from(&sim.state.bodies.kin);
        }
        let moved = sim.advance().map_err(|e| Ended::Failed(e, true));
        let moved = moved.and_then(|_| {
            let sim = &*sim;
            let from = sim.integrator.previous().unwrap_or(&before);
            hooks.each(|h| h.on_moved(from, sim, step))
        });
        if let Err(e) = moved {
            if sim.state.clock.step > step {
                // The step went through but cannot be kept: back to the state before it.
                if let Some(previous) = sim.integrator.previous() {
                    before.clone_from(previous);
                }
                std::mem::swap(&mut sim.state.bodies.kin, &mut before);
                sim.state.clock.step = step;
            }
            return Err(e);
        }
    }
    Ok(())
}
