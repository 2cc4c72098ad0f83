//! The health checks ([`crate::health`]) as a [`Hook`]: a deformed box or a deep overlap
//! after each force evaluation, a move the step cannot resolve after each step.

use super::driver::Ended;
use super::hook::Hook;
use super::OutputError;
use crate::checkpoint::Progress;
use crate::dimension::Dimension;
use crate::health::Health;
use crate::model::Simulation;
use tumble_systems::bodies::Kinematics;

impl<S: Dimension> Hook<S> for Health {
    fn on_prepared(&mut self, sim: &Simulation<S>, sampled: bool) -> Result<(), Ended> {
        self.watch(sim, sampled)
            .map_err(|e| Ended::Failed(e, false))
    }

    fn on_moved(
        &mut self,
        before: &Kinematics<S>,
        sim: &Simulation<S>,
        _step: u64,
    ) -> Result<(), Ended> {
        self.check_move(before, sim)
            .map_err(|e| Ended::Failed(e, true))
    }

    fn on_checkpoint(&mut self, progress: &mut Progress) -> Result<(), OutputError> {
        progress.overlaps = self.overlaps.clone();
        Ok(())
    }
}
