//! Elastic energy per particle and contacts per particle.

use super::{scalar_estimate, Estimate, Observer};
use crate::persist::{same_length, Persist, RestoreError, Series};
use crate::space::Space;
use crate::system::State;
use serde::{Deserialize, Serialize};

/// Energy observer.
#[derive(Clone, Debug, Default)]
pub struct Energy {
    energy: Vec<f64>,
    contacts: Vec<f64>,
}

impl Energy {
    /// An observer with no samples.
    pub fn new() -> Self {
        Self::default()
    }
}

impl<S: Space> Observer<S> for Energy {
    fn name(&self) -> &'static str {
        "Energy"
    }

    fn columns(&self) -> &'static [&'static str] {
        &["energy", "contacts_per_particle"]
    }

    fn sample(&mut self, state: &State<S>, steady: bool, row: &mut Vec<f64>) {
        let n = state.len().max(1) as f64;
        let e = state.totals.energy / n;
        let z = 2.0 * state.contacts.len() as f64 / n;
        row.push(e);
        row.push(z);
        if steady {
            self.energy.push(e);
            self.contacts.push(z);
        }
    }

    fn summary(&self, blocks: usize) -> Vec<Estimate> {
        vec![
            scalar_estimate("energy", &self.energy, blocks),
            scalar_estimate("contacts_per_particle", &self.contacts, blocks),
        ]
    }
}

/// What [`Energy`] carries across a checkpoint: its series of energies and contact numbers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnergyState(Series, Series);

impl Persist for Energy {
    type State = EnergyState;
    fn save(&self) -> EnergyState {
        EnergyState(Series::of(&self.energy), Series::of(&self.contacts))
    }
    fn restore(&mut self, s: EnergyState) -> Result<(), RestoreError> {
        same_length(&[&s.0, &s.1])?;
        (self.energy, self.contacts) = (s.0 .0, s.1 .0);
        Ok(())
    }
}
