//! Elastic energy per particle and contacts per particle.

use super::{check_series, scalar_estimate, Estimate, Observer};
use crate::space::Space;
use crate::system::State;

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

    fn save(&self) -> Vec<Vec<f64>> {
        vec![self.energy.clone(), self.contacts.clone()]
    }

    fn restore(&mut self, series: &[Vec<f64>]) -> Result<(), String> {
        check_series("Energy", series, 2)?;
        self.energy.clone_from(&series[0]);
        self.contacts.clone_from(&series[1]);
        Ok(())
    }
}
