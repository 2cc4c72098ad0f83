//! Checkpoints at step boundaries: when one is due (the scene's cadence) or the run is asked
//! to stop, the hooks make their output durable and note their progress, and the
//! simulation's state is written ([`crate::checkpoint`]).

use super::driver::{Ended, Hooks, Segment};
use super::OutputError;
use crate::checkpoint;
use crate::dimension::Dimension;
use crate::model::Simulation;
use crate::scene::CheckpointCadence;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Instant;

/// The checkpoints of a run segment.
pub(super) struct Checkpoints {
    /// The resolved scene's text, which a checkpoint holds to refuse an edited scene.
    scene_text: String,
    last: Instant,
}

impl Checkpoints {
    /// Checkpoints of a run of the scene `scene_text`.
    pub fn new(scene_text: String) -> Self {
        Checkpoints {
            scene_text,
            last: Instant::now(),
        }
    }

    /// At the boundary before `step` (moved to, not prepared): a checkpoint if one is due or
    /// the run is asked to stop; `Err` when the run ends here.
    pub fn at_boundary<S: Dimension>(
        &mut self,
        seg: &Segment,
        hooks: &mut Hooks,
        sim: &Simulation<S>,
        step: u64,
    ) -> Result<(), Ended> {
        let options = seg.options;
        let stop = options
            .stop
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
            || options.stop_after_steps == Some(step - seg.first_step);
        let due = match seg.resolved.checkpoint {
            Some(CheckpointCadence::Steps(k)) => step % k == 0,
            Some(CheckpointCadence::Seconds(t)) => {
                step % 64 == 0 && self.last.elapsed().as_secs_f64() >= t
            }
            None => false,
        } || options
            .checkpoint_seconds
            .is_some_and(|t| step % 64 == 0 && self.last.elapsed().as_secs_f64() >= t);
        if !(stop || due) {
            return Ok(());
        }
        match self.write(seg, hooks, sim) {
            Ok(path) if stop => Err(Ended::Stopped(step, path)),
            Ok(_) => Ok(()),
            Err(e) => Err(Ended::Output(e)),
        }
    }

    fn write<S: Dimension>(
        &mut self,
        seg: &Segment,
        hooks: &mut Hooks,
        sim: &Simulation<S>,
    ) -> Result<PathBuf, OutputError> {
        let mut progress = checkpoint::Progress {
            run_segments: seg.earlier.segments + 1,
            ..Default::default()
        };
        hooks.on_checkpoint::<S>(&mut progress)?;
        progress.wall_seconds = seg.wall_seconds();
        let cp = checkpoint::capture(seg.resolved, &self.scene_text, sim, progress);
        let path = checkpoint::write(&seg.dir, sim.state.clock.step, &checkpoint::encode(&cp))?;
        self.last = Instant::now();
        Ok(path)
    }
}
