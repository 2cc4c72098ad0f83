//! Fourier spectra of the instantaneous nematic order `S2(gamma)` and director angle
//! `theta_2(gamma)` over the steady state, against the dimensionless frequency
//! `omega / gammadot` (a coherent tumbling of the director would show as a peak).
//!
//! With `N` samples `x_j` evenly spaced by `Delta gamma` in strain, the one-sided periodogram
//! `P_k = (Delta gamma / N) |sum_j (x_j - <x>) exp(-2 pi i j k / N)|^2` at
//! `omega / gammadot = 2 pi k / (N Delta gamma)`, `k = 1 .. N/2`: a density per unit of
//! `omega/gammadot` up to a constant, so spectra of runs of different lengths compare.

use super::nematic::{nematic_tensor, order_and_director};
use super::{Estimate, Observer, Table};
use crate::persist::{same_length, Persist, RestoreError, Series};
use crate::space::Space;
use crate::system::State;
use rustfft::{num_complex::Complex, FftPlanner};
use serde::{Deserialize, Serialize};
use std::marker::PhantomData;

/// Spectrum observer.
#[derive(Clone, Debug, Default)]
pub struct Spectrum<S: Space> {
    order: Vec<f64>,
    angle: Vec<f64>,
    strain: Vec<f64>,
    space: PhantomData<S>,
}

impl<S: Space> Spectrum<S> {
    /// An observer with no samples.
    pub fn new() -> Self {
        Spectrum {
            order: Vec::new(),
            angle: Vec::new(),
            strain: Vec::new(),
            space: PhantomData,
        }
    }
}

/// `(omega/gammadot, power)` of evenly spaced samples `x` (spacing `step` in strain).
pub fn periodogram(x: &[f64], step: f64) -> Vec<(f64, f64)> {
    let n = x.len();
    if n < 4 || step <= 0.0 {
        return Vec::new();
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let mut buf: Vec<Complex<f64>> = x.iter().map(|v| Complex::new(v - mean, 0.0)).collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    (1..=n / 2)
        .map(|k| {
            let omega = std::f64::consts::TAU * k as f64 / (n as f64 * step);
            (omega, step / n as f64 * buf[k].norm_sqr())
        })
        .collect()
}

impl<S: Space> Observer<S> for Spectrum<S> {
    fn name(&self) -> &'static str {
        "Spectrum"
    }

    fn columns(&self) -> &'static [&'static str] {
        &[]
    }

    fn sample(&mut self, state: &State<S>, steady: bool, _row: &mut Vec<f64>) {
        if !steady {
            return;
        }
        let t = nematic_tensor::<S>(state.bodies.kin.orient.iter().map(|q| S::axis(q)));
        let (s2, angle) = order_and_director::<S>(&t);
        self.order.push(s2);
        self.angle.push(angle);
        self.strain.push(state.strain());
    }

    fn summary(&self, _blocks: usize) -> Vec<Estimate> {
        Vec::new()
    }

    fn tables(&self) -> Vec<Table> {
        // The last sample of a run may fall off the cadence: keep the evenly spaced ones.
        let n = self.strain.len();
        let step = if n >= 2 {
            self.strain[1] - self.strain[0]
        } else {
            0.0
        };
        let even = (1..n)
            .take_while(|&k| {
                ((self.strain[k] - self.strain[k - 1]) - step).abs()
                    <= 1e-9 * step.abs().max(1e-300)
            })
            .count()
            + usize::from(n > 0);
        let order = periodogram(&self.order[..even], step);
        let angle = periodogram(&self.angle[..even], step);
        vec![Table {
            name: "spectrum",
            columns: vec!["omega_over_strain_rate", "power_S2", "power_theta2"],
            rows: order
                .iter()
                .zip(&angle)
                .map(|(a, b)| vec![a.0, a.1, b.1])
                .collect(),
        }]
    }
}

/// What [`Spectrum`] carries across a checkpoint: its series of order parameters, angles and
/// strains.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpectrumState(Series, Series, Series);

impl<S: Space> Persist for Spectrum<S> {
    type State = SpectrumState;
    fn save(&self) -> SpectrumState {
        SpectrumState(
            Series::of(&self.order),
            Series::of(&self.angle),
            Series::of(&self.strain),
        )
    }
    fn restore(&mut self, s: SpectrumState) -> Result<(), RestoreError> {
        same_length(&[&s.0, &s.1, &s.2])?;
        if [&s.0, &s.1, &s.2]
            .iter()
            .any(|x| x.0.iter().any(|v| !v.is_finite()))
        {
            return Err(RestoreError::invalid(
                "Spectrum: the saved samples are not all finite",
            ));
        }
        (self.order, self.angle, self.strain) = (s.0 .0, s.1 .0, s.2 .0);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sine_shows_at_its_frequency_with_its_power() {
        // x = A sin(w g) sampled every 0.01 in strain, w = 2 pi * 8 / (512 * 0.01).
        let (n, step, k0) = (512usize, 0.01, 8usize);
        let w = std::f64::consts::TAU * k0 as f64 / (n as f64 * step);
        let x: Vec<f64> = (0..n).map(|j| 0.3 * (w * j as f64 * step).sin()).collect();
        let p = periodogram(&x, step);
        let (peak, _) = p
            .iter()
            .enumerate()
            .max_by(|a, b| a.1 .1.total_cmp(&b.1 .1))
            .unwrap();
        assert_eq!(peak + 1, k0);
        assert!((p[peak].0 - w).abs() < 1e-9);
        // Parseval: the periodogram over all frequencies sums to N * variance * step / N ...
        // for a pure sine all power sits in one bin: (step/N) (A N / 2)^2.
        let expected = step / n as f64 * (0.3 * n as f64 / 2.0).powi(2);
        assert!(
            (p[peak].1 / expected - 1.0).abs() < 1e-9,
            "{} vs {expected}",
            p[peak].1
        );
    }
}
