//! `DensityCorrelation(layer: 0.025)`: the transverse density correlation.

use crate::dimension::Dimension;
use crate::registry::{BuildContext, Info, ObserverParams, Role, Table};
use crate::scene::{BoxSpec, Checker, Scene};
use serde::{Deserialize, Serialize};
use tumble_systems::observe::Observer;

/// `C(y)` over layers `layer` thick, written to `density_correlation.csv` (not for pure
/// shear, whose box height changes).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DensityCorrelation {
    /// Layer width `Delta y` (default 0.025; the paper: 0.01 to 0.025 in 2D, 0.18 in 3D).
    #[serde(default = "default_layer")]
    pub layer: f64,
}

fn default_layer() -> f64 {
    0.025
}

impl Default for DensityCorrelation {
    fn default() -> Self {
        DensityCorrelation {
            layer: default_layer(),
        }
    }
}

impl ObserverParams for DensityCorrelation {
    const INFO: Info = Info {
        example: "DensityCorrelation(layer: 0.025)",
        more: &["(not with PureShear)"],
        tables: &[Table {
            name: "density_correlation",
            x: "y",
            x_label: "y (D_s)",
            ys: &[("C", "C(y)")],
            y_label: "C(y)",
            title: "Transverse density correlation C(y)",
            first: ("Transverse density correlation C(y)", "C(y)"),
            log: false,
            uniform: None,
        }],
        ..Info::new(
            "DensityCorrelation",
            Role::Observer,
            "transverse density correlation C(y) -> density_correlation.csv",
        )
    };
    fn validate(&self, scene: &Scene, c: &mut Checker) {
        c.positive("layer", self.layer, "the layer width Delta y, e.g. 0.025");
        if matches!(scene.sim_box, BoxSpec::PureShear { .. }) {
            c.fail(
                "observers",
                "DensityCorrelation needs a box of fixed height: not available with PureShear",
            );
        }
    }
    fn build<S: Dimension>(&self, _ctx: &BuildContext) -> Box<dyn Observer<S>> {
        Box::new(tumble_systems::observe::density::DensityCorrelation::<S>::new(self.layer))
    }
}
