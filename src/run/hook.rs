//! What the run loop tells the parts that watch it: the [`Hook`] trait.

use super::driver::Ended;
use super::OutputError;
use crate::checkpoint::Progress;
use crate::dimension::Dimension;
use crate::model::Simulation;
use tumble_systems::bodies::Kinematics;

/// A part of a run that is told where the loop is (`driver.rs`): the time series, the
/// trajectory, the health checks and the progress display each implement it in their own
/// file. Every method has a default that does nothing; an `Err` ends the run as it says.
pub trait Hook<S: Dimension> {
    /// `step` has been prepared (forces and velocities of its configuration evaluated);
    /// `sampled` says whether the observers are about to sample it.
    fn on_prepared(&mut self, _sim: &Simulation<S>, _sampled: bool) -> Result<(), Ended> {
        Ok(())
    }
    /// The prepared `step`, with the observers' row when it was sampled.
    fn on_step(
        &mut self,
        _sim: &Simulation<S>,
        _step: u64,
        _row: Option<&[f64]>,
    ) -> Result<(), Ended> {
        Ok(())
    }
    /// The state moved from `step` (whose kinematics were `before`) to the next.
    fn on_moved(
        &mut self,
        _before: &Kinematics<S>,
        _sim: &Simulation<S>,
        _step: u64,
    ) -> Result<(), Ended> {
        Ok(())
    }
    /// A checkpoint is about to be taken: make what was written durable and note the hook's
    /// part of the run's progress in it.
    fn on_checkpoint(&mut self, _progress: &mut Progress) -> Result<(), OutputError> {
        Ok(())
    }
}
