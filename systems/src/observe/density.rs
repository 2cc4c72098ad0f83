//! Transverse density correlation `C(y)` (Supplemental Material, "Spatial Correlations"): the
//! density `n(y)` of particle centers in layers of width `Delta y` spanning the box across the
//! gradient direction, and
//! `C(y) = L_perp^{d-1} / (n L_y) int_0^{L_y} dy' [<n(y + y') n(y')> - <n>^2]`,
//! which is size-independent; an uncorrelated (ideal-gas) arrangement gives `1/Delta y` at
//! `y = 0` and zero elsewhere. Layering in the flow direction (smectic order) would show as
//! correlations that do not decay.
//!
//! The layers are fixed in number, so the box height must not change (not for pure shear).

use super::{Estimate, Observer, Table};
use crate::persist::{Persist, RestoreError, Series};
use crate::space::{Space, Vector};
use crate::system::State;
use serde::{Deserialize, Serialize};
use std::marker::PhantomData;

/// Density-correlation observer.
#[derive(Clone, Debug)]
pub struct DensityCorrelation<S: Space> {
    layer: f64,
    layers: usize,
    products: Vec<f64>,
    density_sum: f64,
    samples: usize,
    height: f64,
    cross_section: f64,
    number_density: f64,
    space: PhantomData<S>,
}

impl<S: Space> DensityCorrelation<S> {
    /// An observer with layers about `layer` thick (rounded so they tile the box).
    pub fn new(layer: f64) -> Self {
        DensityCorrelation {
            layer,
            layers: 0,
            products: Vec::new(),
            density_sum: 0.0,
            samples: 0,
            height: 0.0,
            cross_section: 0.0,
            number_density: 0.0,
            space: PhantomData,
        }
    }

    /// `(y, C(y))` for `y` from 0 to half the box height.
    pub fn correlation(&self) -> Vec<(f64, f64)> {
        if self.samples == 0 {
            return Vec::new();
        }
        let cells = (self.samples * self.layers) as f64;
        let mean = self.density_sum / cells;
        let width = self.height / self.layers as f64;
        (0..=self.layers / 2)
            .map(|m| {
                let pair = self.products[m] / cells;
                (
                    m as f64 * width,
                    self.cross_section / self.number_density * (pair - mean * mean),
                )
            })
            .collect()
    }
}

impl<S: Space> Observer<S> for DensityCorrelation<S> {
    fn name(&self) -> &'static str {
        "DensityCorrelation"
    }

    fn columns(&self) -> &'static [&'static str] {
        &[]
    }

    fn sample(&mut self, state: &State<S>, steady: bool, _row: &mut Vec<f64>) {
        if !steady {
            return;
        }
        let geom = state.geometry();
        let height = geom.sides.get(1);
        if self.layers == 0 {
            self.layers = ((height / self.layer).round() as usize).max(1);
            self.products = vec![0.0; self.layers / 2 + 1];
            self.height = height;
            self.cross_section = geom.volume() / height;
            self.number_density = state.len() as f64 / geom.volume();
        }
        let b = self.layers;
        let mut counts = vec![0.0f64; b];
        for r in &state.bodies.kin.pos {
            let s = r.get(1) / height + 0.5;
            let k = (((s - s.floor()) * b as f64) as usize).min(b - 1);
            counts[k] += 1.0;
        }
        let to_density = 1.0 / (height / b as f64 * self.cross_section);
        for c in counts.iter_mut() {
            *c *= to_density;
        }
        self.density_sum += counts.iter().sum::<f64>();
        for (m, product) in self.products.iter_mut().enumerate() {
            let mut sum = 0.0;
            for k in 0..b {
                sum += counts[(k + m) % b] * counts[k];
            }
            *product += sum;
        }
        self.samples += 1;
    }

    fn summary(&self, _blocks: usize) -> Vec<Estimate> {
        Vec::new()
    }

    fn tables(&self) -> Vec<Table> {
        vec![Table {
            name: "density_correlation",
            columns: vec!["y", "C"],
            rows: self
                .correlation()
                .into_iter()
                .map(|(y, c)| vec![y, c])
                .collect(),
        }]
    }
}

/// What [`DensityCorrelation`] carries across a checkpoint: its products, then the layer
/// count, density sum, sample count, height, cross-section and number density (counts as
/// doubles).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DensityCorrelationState(Series, Series);

impl<S: Space> Persist for DensityCorrelation<S> {
    type State = DensityCorrelationState;
    fn save(&self) -> DensityCorrelationState {
        DensityCorrelationState(
            Series::of(&self.products),
            Series(vec![
                self.layers as f64,
                self.density_sum,
                self.samples as f64,
                self.height,
                self.cross_section,
                self.number_density,
            ]),
        )
    }
    fn restore(&mut self, s: DensityCorrelationState) -> Result<(), RestoreError> {
        let (Series(products), Series(v)) = (s.0, s.1);
        if v.len() != 6 {
            return Err(RestoreError::invalid(
                "DensityCorrelation keeps its products and 6 numbers; the checkpoint holds another layout",
            ));
        }
        let whole = |x: f64| x.is_finite() && x >= 0.0 && x.fract() == 0.0 && x < 1e15;
        if !whole(v[0]) || !whole(v[2]) || v.iter().any(|x| !x.is_finite()) {
            return Err(RestoreError::invalid(
                "DensityCorrelation: a saved count is not a whole number >= 0",
            ));
        }
        let layers = v[0] as usize;
        let expected = if layers == 0 { 0 } else { layers / 2 + 1 };
        if products.len() != expected || products.iter().any(|x| !x.is_finite()) {
            return Err(RestoreError::invalid(format!(
                "DensityCorrelation: {} products saved for {layers} layers",
                products.len()
            )));
        }
        self.products = products;
        self.layers = layers;
        self.density_sum = v[1];
        self.samples = v[2] as usize;
        self.height = v[3];
        self.cross_section = v[4];
        self.number_density = v[5];
        Ok(())
    }
}
