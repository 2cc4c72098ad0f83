//! The trajectory (`trajectory*.mcap`, [`crate::record`]) as a [`Hook`].

use super::driver::Ended;
use super::hook::Hook;
use super::OutputError;
use crate::checkpoint::Progress;
use crate::dimension::Dimension;
use crate::model::Simulation;
use crate::record::Recorder;

/// The recorder of this run segment, if the scene asks for a trajectory.
pub struct Trajectory {
    /// The recorder (taken when the run ends).
    pub recorder: Option<Recorder>,
    /// The segment it writes (`trajectory.mcap` is 0).
    pub segment: u32,
}

impl<S: Dimension> Hook<S> for Trajectory {
    fn on_step(
        &mut self,
        sim: &Simulation<S>,
        step: u64,
        row: Option<&[f64]>,
    ) -> Result<(), Ended> {
        // A recording error is reported by the recorder, which stops recording; the run goes
        // on and the error is returned when it ends.
        if let Some(r) = self.recorder.as_mut() {
            r.on_step(&sim.state, step, row);
        }
        Ok(())
    }

    fn on_checkpoint(&mut self, progress: &mut Progress) -> Result<(), OutputError> {
        // Every frame before the checkpoint is on disk before it: a resume from it leaves no
        // gap in the trajectory.
        if let Some(r) = self.recorder.as_mut() {
            r.sync();
        }
        progress.trajectory_segment = self.segment;
        Ok(())
    }
}
