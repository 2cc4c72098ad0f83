//! Where contacts sit on a particle's surface: the density `P(vartheta)` of contacts per unit
//! surface (length in 2D, area in 3D) at polar angle `vartheta` from the particle's axis,
//! normalised as in the paper so that contacts spread evenly over the surface give 1
//! everywhere (a sphere's contacts give 1 at every angle).
//!
//! Both particles of a contact count, each at the polar angle of the contact point seen from
//! its own center. `vartheta = pi/2` is the particle's waist (its narrowest width).

use super::{Estimate, Observer, Table};
use crate::persist::{Persist, RestoreError, Series};
use crate::space::Space;
use crate::system::State;
use serde::{Deserialize, Serialize};
use std::marker::PhantomData;

/// Contact-location histogram over polar angle.
#[derive(Clone, Debug)]
pub struct ContactAngles<S: Space> {
    surface: Vec<f64>,
    range: f64,
    counts: Vec<u64>,
    space: PhantomData<S>,
}

impl<S: Space> ContactAngles<S> {
    /// An observer with bins of `[0, range)` whose shares of the particle surface are
    /// `surface` (fractions summing to 1, from the shape; see
    /// [`Spherocylinder::surface_by_polar_angle`](crate::components::Spherocylinder::surface_by_polar_angle)).
    pub fn new(surface: Vec<f64>, range: f64) -> Self {
        let bins = surface.len();
        ContactAngles {
            surface,
            range,
            counts: vec![0; bins],
            space: PhantomData,
        }
    }

    /// `P` per bin: share of contacts over share of surface.
    pub fn density(&self) -> Vec<f64> {
        let total = self.counts.iter().sum::<u64>().max(1) as f64;
        self.counts
            .iter()
            .zip(&self.surface)
            .map(|(&c, &a)| if a > 0.0 { c as f64 / total / a } else { 0.0 })
            .collect()
    }
}

impl<S: Space> Observer<S> for ContactAngles<S> {
    fn name(&self) -> &'static str {
        "ContactAngles"
    }

    fn columns(&self) -> &'static [&'static str] {
        &[]
    }

    fn sample(&mut self, state: &State<S>, steady: bool, _row: &mut Vec<f64>) {
        if !steady {
            return;
        }
        let bins = self.counts.len();
        let orient = &state.bodies.kin.orient;
        for c in state.contacts.iter() {
            for (k, arm) in [(c.i as usize, c.arm_i), (c.j as usize, c.arm_j)] {
                let angle = S::polar_angle(S::axis(&orient[k]), arm);
                let bin = ((angle / self.range * bins as f64) as usize).min(bins - 1);
                self.counts[bin] += 1;
            }
        }
    }

    fn summary(&self, _blocks: usize) -> Vec<Estimate> {
        Vec::new()
    }

    fn tables(&self) -> Vec<Table> {
        let bins = self.counts.len();
        let width = self.range / bins as f64;
        let rows = self
            .density()
            .into_iter()
            .enumerate()
            .map(|(k, p)| {
                vec![
                    k as f64 * width,
                    (k + 1) as f64 * width,
                    (k as f64 + 0.5) * width,
                    p,
                    self.counts[k] as f64,
                ]
            })
            .collect();
        vec![Table {
            name: "contact_angles",
            columns: vec!["theta_low", "theta_high", "theta", "P", "count"],
            rows,
        }]
    }
}

/// What [`ContactAngles`] carries across a checkpoint: its histogram's counts (as doubles,
/// exact below 2^53).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactAnglesState([Series; 1]);

impl<S: Space> Persist for ContactAngles<S> {
    type State = ContactAnglesState;
    fn save(&self) -> ContactAnglesState {
        ContactAnglesState([Series(self.counts.iter().map(|c| *c as f64).collect())])
    }
    fn restore(&mut self, s: ContactAnglesState) -> Result<(), RestoreError> {
        let [Series(counts)] = s.0;
        let bins = self.counts.len();
        if counts.len() != bins {
            return Err(RestoreError::invalid(format!(
                "ContactAngles has {bins} bins, the checkpoint {}",
                counts.len()
            )));
        }
        if counts
            .iter()
            .any(|c| !(c.is_finite() && *c >= 0.0 && c.fract() == 0.0 && *c < 9.0e15))
        {
            return Err(RestoreError::invalid(
                "ContactAngles: a saved count is not a whole number >= 0",
            ));
        }
        self.counts = counts.iter().map(|c| *c as u64).collect();
        Ok(())
    }
}
