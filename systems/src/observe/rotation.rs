//! Rotation rate: `-<omega_z> / gammadot`, averaged over particles (and, in the summary, over
//! samples). Clockwise rotation, the sense simple shear drives, gives positive values; a free
//! disk gives 1/2. With no strain rate the column holds `-<omega_z>` itself.

use super::{scalar_estimate, Estimate, Observer};
use crate::persist::{Persist, RestoreError, Series};
use crate::space::{Angular, Space};
use crate::system::State;
use serde::{Deserialize, Serialize};

/// Rotation-rate observer.
#[derive(Clone, Debug, Default)]
pub struct Rotation {
    samples: Vec<f64>,
}

impl Rotation {
    /// An observer with no samples.
    pub fn new() -> Self {
        Self::default()
    }
}

impl<S: Space> Observer<S> for Rotation {
    fn name(&self) -> &'static str {
        "Rotation"
    }

    fn columns(&self) -> &'static [&'static str] {
        &["rotation"]
    }

    fn sample(&mut self, state: &State<S>, steady: bool, row: &mut Vec<f64>) {
        let omega = &state.bodies.kin.omega;
        let mean = omega.iter().map(|w| w.z()).sum::<f64>() / omega.len().max(1) as f64;
        let rate = state.sim_box.deformation.strain_rate();
        let value = if rate != 0.0 { -mean / rate } else { -mean };
        row.push(value);
        if steady {
            self.samples.push(value);
        }
    }

    fn summary(&self, blocks: usize) -> Vec<Estimate> {
        vec![scalar_estimate("rotation", &self.samples, blocks)]
    }
}

/// What [`Rotation`] carries across a checkpoint: its one series of samples.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RotationState([Series; 1]);

impl Persist for Rotation {
    type State = RotationState;
    fn save(&self) -> RotationState {
        RotationState([Series::of(&self.samples)])
    }
    fn restore(&mut self, s: RotationState) -> Result<(), RestoreError> {
        let [samples] = s.0;
        self.samples = samples.0;
        Ok(())
    }
}
