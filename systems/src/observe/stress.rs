//! Stress from the virial of the contact forces, `P = (1/V) sum_c r_ij (x) F_ij` (positive
//! for repulsion): pressure `tr P / d`, shear stress `sigma_xy = -P_xy` (positive when the
//! packing resists simple shear), normal-stress difference `P_xx - P_yy`, and the angle from
//! +x of the minimal stress axis of `sigma = -P` (the most compressive direction).

use super::{scalar_estimate, Estimate, Observer};
use crate::persist::{same_length, Persist, RestoreError, Series};
use crate::space::{Space, Vector};
use crate::system::State;
use serde::{Deserialize, Serialize};

/// Stress observer.
#[derive(Clone, Debug, Default)]
pub struct Stress {
    pressure: Vec<f64>,
    shear: Vec<f64>,
    normal_difference: Vec<f64>,
    angle: Vec<f64>,
}

impl Stress {
    /// An observer with no samples.
    pub fn new() -> Self {
        Self::default()
    }
}

/// Pressure, shear stress, normal-stress difference and compressive-axis angle of a state.
pub fn stress_components<S: Space>(state: &State<S>) -> [f64; 4] {
    let volume = state.geometry().volume();
    let p = S::tensor_scale(state.totals.virial, 1.0 / volume);
    let mut trace = 0.0;
    for k in 0..S::DIM {
        trace += S::tensor_get(&p, k, k);
    }
    let pxy = 0.5 * (S::tensor_get(&p, 0, 1) + S::tensor_get(&p, 1, 0));
    let (_, axis) = S::max_eigen(&p);
    let mut angle = axis.get(1).atan2(axis.get(0));
    if angle > std::f64::consts::FRAC_PI_2 {
        angle -= std::f64::consts::PI;
    } else if angle <= -std::f64::consts::FRAC_PI_2 {
        angle += std::f64::consts::PI;
    }
    [
        trace / S::DIM as f64,
        -pxy,
        S::tensor_get(&p, 0, 0) - S::tensor_get(&p, 1, 1),
        angle,
    ]
}

impl<S: Space> Observer<S> for Stress {
    fn name(&self) -> &'static str {
        "Stress"
    }

    fn columns(&self) -> &'static [&'static str] {
        &[
            "pressure",
            "shear_stress",
            "normal_stress_difference",
            "stress_angle",
        ]
    }

    fn sample(&mut self, state: &State<S>, steady: bool, row: &mut Vec<f64>) {
        let c = stress_components(state);
        row.extend_from_slice(&c);
        if steady {
            self.pressure.push(c[0]);
            self.shear.push(c[1]);
            self.normal_difference.push(c[2]);
            self.angle.push(c[3]);
        }
    }

    fn summary(&self, blocks: usize) -> Vec<Estimate> {
        vec![
            scalar_estimate("pressure", &self.pressure, blocks),
            scalar_estimate("shear_stress", &self.shear, blocks),
            scalar_estimate("normal_stress_difference", &self.normal_difference, blocks),
            scalar_estimate("stress_angle", &self.angle, blocks),
        ]
    }
}

/// What [`Stress`] carries across a checkpoint: its four series of samples.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StressState(Series, Series, Series, Series);

impl Persist for Stress {
    type State = StressState;
    fn save(&self) -> StressState {
        StressState(
            Series::of(&self.pressure),
            Series::of(&self.shear),
            Series::of(&self.normal_difference),
            Series::of(&self.angle),
        )
    }
    fn restore(&mut self, s: StressState) -> Result<(), RestoreError> {
        same_length(&[&s.0, &s.1, &s.2, &s.3])?;
        (
            self.pressure,
            self.shear,
            self.normal_difference,
            self.angle,
        ) = (s.0 .0, s.1 .0, s.2 .0, s.3 .0);
        Ok(())
    }
}
