//! Observers: sample the state at their cadence, write time-series columns, and estimate
//! steady-state averages with block-average error bars.

pub mod contact_angles;
pub mod density;
pub mod energy;
pub mod nematic;
pub mod rotation;
pub mod spectrum;
pub mod stress;

use crate::persist::PersistDyn;
use crate::space::Space;
use crate::system::State;

/// A steady-state estimate with its statistical error.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    /// What is estimated.
    pub name: &'static str,
    /// The estimate.
    pub mean: f64,
    /// Standard error from the spread of block averages (NaN with fewer than two blocks).
    pub error: f64,
    /// Number of samples behind it.
    pub samples: usize,
}

/// Something measured on the state at each sample.
///
/// Its [`Persist`](crate::persist::Persist) state is its accumulated samples: what it needs to
/// continue after a checkpoint as if the run had never stopped.
pub trait Observer<S: Space>: Send + PersistDyn {
    /// The name the scene uses for it.
    fn name(&self) -> &'static str;
    /// Names of the time-series columns it writes, in order.
    fn columns(&self) -> &'static [&'static str];
    /// Measures the state (positions, contacts, forces and velocities of one instant); pushes
    /// one value per column onto `row`, and accumulates it if `steady`.
    fn sample(&mut self, state: &State<S>, steady: bool, row: &mut Vec<f64>);
    /// Steady-state estimates from the accumulated samples, errors from `blocks` blocks.
    fn summary(&self, blocks: usize) -> Vec<Estimate>;
    /// Steady-state distributions (a histogram, a correlation function), one table each.
    fn tables(&self) -> Vec<Table> {
        Vec::new()
    }
}

/// A steady-state distribution: named columns of numbers, one row per bin.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// File stem the table is written under (`<name>.csv`).
    pub name: &'static str,
    /// Column names.
    pub columns: Vec<&'static str>,
    /// Rows, each as long as `columns`.
    pub rows: Vec<Vec<f64>>,
}

/// Splits `n` samples into `blocks` contiguous blocks of equal length (dropping the remainder
/// at the start, the part nearest the transient); returns the index ranges.
pub fn block_ranges(n: usize, blocks: usize) -> Vec<std::ops::Range<usize>> {
    if blocks == 0 || n < blocks {
        return Vec::new();
    }
    let len = n / blocks;
    let skip = n - len * blocks;
    (0..blocks)
        .map(|b| skip + b * len..skip + (b + 1) * len)
        .collect()
}

/// Mean of all samples, and the standard error of the mean of `blocks` block averages.
pub fn block_average(samples: &[f64], blocks: usize) -> (f64, f64) {
    let mean = if samples.is_empty() {
        f64::NAN
    } else {
        samples.iter().sum::<f64>() / samples.len() as f64
    };
    let means: Vec<f64> = block_ranges(samples.len(), blocks)
        .into_iter()
        .map(|r| samples[r.clone()].iter().sum::<f64>() / r.len() as f64)
        .collect();
    (mean, standard_error(&means))
}

/// Standard error of the mean of independent values (NaN for fewer than two).
pub fn standard_error(values: &[f64]) -> f64 {
    let n = values.len();
    if n < 2 {
        return f64::NAN;
    }
    let m = values.iter().sum::<f64>() / n as f64;
    let var = values.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1) as f64;
    (var / n as f64).sqrt()
}

/// Steady-state estimate of one scalar series.
pub fn scalar_estimate(name: &'static str, samples: &[f64], blocks: usize) -> Estimate {
    let (mean, error) = block_average(samples, blocks);
    Estimate {
        name,
        mean,
        error,
        samples: samples.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_error_of_independent_noise_matches_the_naive_error() {
        // Deterministic, uncorrelated sequence from a linear congruential generator.
        let mut x: u64 = 12345;
        let samples: Vec<f64> = (0..10_000)
            .map(|_| {
                x = x
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (x >> 11) as f64 / (1u64 << 53) as f64
            })
            .collect();
        let (mean, err) = block_average(&samples, 20);
        assert!((mean - 0.5).abs() < 0.01);
        let naive = (1.0 / 12.0 / 10_000f64).sqrt();
        assert!((err / naive - 1.0).abs() < 0.5, "{err} vs {naive}");
    }

    #[test]
    fn blocks_drop_the_leading_remainder() {
        let r = block_ranges(10, 3);
        assert_eq!(r, vec![1..4, 4..7, 7..10]);
        assert!(block_ranges(2, 3).is_empty());
    }
}
