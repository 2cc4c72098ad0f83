//! Nematic order: the tensor `T = d/((d-1)N) sum_i (l_i l_i - I/d)`, its largest eigenvalue
//! `S2` and the director angle `theta_2` in the xy plane.
//!
//! The steady-state `S2` comes from the tensor averaged over particles and samples first; the
//! mean of the instantaneous `S2` is reported beside it, and is biased upward by finite-N
//! fluctuations (about `sqrt(pi/(4N))` in 2D for a disordered system).

use super::{block_ranges, scalar_estimate, standard_error, Estimate, Observer};
use crate::persist::{Persist, RestoreError, Series};
use crate::space::{Space, Vector};
use crate::system::State;
use serde::{Deserialize, Serialize};

/// Nematic order observer.
#[derive(Clone, Debug, Default)]
pub struct Nematic<S: Space> {
    tensors: Vec<S::Tensor>,
    instantaneous: Vec<f64>,
}

impl<S: Space> Nematic<S> {
    /// An observer with no samples.
    pub fn new() -> Self {
        Nematic {
            tensors: Vec::new(),
            instantaneous: Vec::new(),
        }
    }
}

/// The nematic tensor of a set of unit axes.
pub fn nematic_tensor<S: Space>(axes: impl Iterator<Item = S::Vector>) -> S::Tensor {
    let d = S::DIM as f64;
    let mut sum = S::tensor_scale(S::identity(), 0.0);
    let mut n = 0usize;
    for l in axes {
        sum = S::tensor_add(sum, S::outer(l, l));
        n += 1;
    }
    if n == 0 {
        return sum;
    }
    let mean = S::tensor_scale(sum, 1.0 / n as f64);
    S::tensor_scale(
        S::tensor_add(mean, S::tensor_scale(S::identity(), -1.0 / d)),
        d / (d - 1.0),
    )
}

/// `S2` and the director angle from +x in the xy plane, in `(-pi/2, pi/2]`.
pub fn order_and_director<S: Space>(t: &S::Tensor) -> (f64, f64) {
    let (s2, dir) = S::max_eigen(t);
    let mut angle = dir.get(1).atan2(dir.get(0));
    if angle > std::f64::consts::FRAC_PI_2 {
        angle -= std::f64::consts::PI;
    } else if angle <= -std::f64::consts::FRAC_PI_2 {
        angle += std::f64::consts::PI;
    }
    (s2, angle)
}

fn mean_tensor<S: Space>(ts: &[S::Tensor]) -> S::Tensor {
    let mut sum = S::tensor_scale(S::identity(), 0.0);
    for t in ts {
        sum = S::tensor_add(sum, *t);
    }
    S::tensor_scale(sum, 1.0 / ts.len().max(1) as f64)
}

impl<S: Space> Observer<S> for Nematic<S> {
    fn name(&self) -> &'static str {
        "Nematic"
    }

    fn columns(&self) -> &'static [&'static str] {
        &["S2", "theta2"]
    }

    fn sample(&mut self, state: &State<S>, steady: bool, row: &mut Vec<f64>) {
        let t = nematic_tensor::<S>(state.bodies.kin.orient.iter().map(|q| S::axis(q)));
        let (s2, angle) = order_and_director::<S>(&t);
        row.push(s2);
        row.push(angle);
        if steady {
            self.tensors.push(t);
            self.instantaneous.push(s2);
        }
    }

    fn summary(&self, blocks: usize) -> Vec<Estimate> {
        let (s2, angle) = order_and_director::<S>(&mean_tensor::<S>(&self.tensors));
        let per_block: Vec<(f64, f64)> = block_ranges(self.tensors.len(), blocks)
            .into_iter()
            .map(|r| order_and_director::<S>(&mean_tensor::<S>(&self.tensors[r])))
            .collect();
        let s2_blocks: Vec<f64> = per_block.iter().map(|p| p.0).collect();
        let angle_blocks: Vec<f64> = per_block.iter().map(|p| p.1).collect();
        let n = self.tensors.len();
        vec![
            Estimate {
                name: "S2",
                mean: s2,
                error: standard_error(&s2_blocks),
                samples: n,
            },
            Estimate {
                name: "theta2",
                mean: angle,
                error: standard_error(&angle_blocks),
                samples: n,
            },
            scalar_estimate("S2_instantaneous_mean", &self.instantaneous, blocks),
        ]
    }
}

/// What [`Nematic`] carries across a checkpoint: its tensors' components, row by row, and its
/// instantaneous order parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NematicState(Series, Series);

impl<S: Space> Persist for Nematic<S> {
    type State = NematicState;
    fn save(&self) -> NematicState {
        let d = S::DIM;
        let mut flat = Vec::with_capacity(self.tensors.len() * d * d);
        for t in &self.tensors {
            for r in 0..d {
                for c in 0..d {
                    flat.push(S::tensor_get(t, r, c));
                }
            }
        }
        NematicState(Series(flat), Series::of(&self.instantaneous))
    }
    fn restore(&mut self, s: NematicState) -> Result<(), RestoreError> {
        let d = S::DIM;
        let (Series(flat), Series(instantaneous)) = (s.0, s.1);
        if flat.len() != instantaneous.len() * d * d {
            return Err(RestoreError::invalid(format!(
                "Nematic: {} tensor components do not make {} tensors of {d}x{d}",
                flat.len(),
                instantaneous.len()
            )));
        }
        self.tensors = flat
            .chunks_exact(d * d)
            .map(|w| {
                let mut t = S::Tensor::default();
                for r in 0..d {
                    for c in 0..d {
                        S::tensor_set(&mut t, r, c, w[r * d + c]);
                    }
                }
                t
            })
            .collect();
        self.instantaneous = instantaneous;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::space::{Space2, Space3};
    use glam::{DVec2, DVec3};

    #[test]
    fn aligned_axes_have_unit_order() {
        let a = DVec2::new(0.6, 0.8);
        let t = nematic_tensor::<Space2>([a, -a, a].into_iter());
        let (s2, angle) = order_and_director::<Space2>(&t);
        assert!((s2 - 1.0).abs() < 1e-14);
        assert!((angle - 0.8f64.atan2(0.6)).abs() < 1e-14);
        let b = DVec3::new(0.0, 0.0, 1.0);
        let t = nematic_tensor::<Space3>([b, -b].into_iter());
        assert!((order_and_director::<Space3>(&t).0 - 1.0).abs() < 1e-14);
    }

    #[test]
    fn isotropic_axes_have_no_order() {
        let n = 360;
        let axes = (0..n).map(|k| {
            let t = std::f64::consts::PI * k as f64 / n as f64;
            DVec2::new(t.cos(), t.sin())
        });
        let (s2, _) = order_and_director::<Space2>(&nematic_tensor::<Space2>(axes));
        assert!(s2.abs() < 1e-12);
        // The three axes of 3D: isotropic as well.
        let t = nematic_tensor::<Space3>([DVec3::X, DVec3::Y, DVec3::Z].into_iter());
        assert!(order_and_director::<Space3>(&t).0.abs() < 1e-14);
    }

    #[test]
    fn director_angle_is_folded_into_half_turn() {
        let a = DVec2::new(-0.8, -0.6);
        let (_, angle) = order_and_director::<Space2>(&nematic_tensor::<Space2>([a].into_iter()));
        assert!(angle > -std::f64::consts::FRAC_PI_2 && angle <= std::f64::consts::FRAC_PI_2);
        assert!((angle - 0.6f64.atan2(0.8)).abs() < 1e-14);
    }
}
