//! `MeanFieldDrag(k_d: 1.0)`: the overdamped mobility of the 2D model.

use crate::dimension::Dimension;
use crate::registry::{only_in, BuildContext, Info, Part, Role, SystemParams};
use crate::scene::Checker;
use serde::{Deserialize, Serialize};
use tumble_systems::space::Space2;

/// Drag against the host flow and its orientation-dependent dissipative torque.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeanFieldDrag {
    /// Drag coefficient `k_d` per unit area (default 1, the paper's unit).
    #[serde(default = "super::one")]
    pub k_d: f64,
}

impl Default for MeanFieldDrag {
    fn default() -> Self {
        MeanFieldDrag { k_d: 1.0 }
    }
}

impl SystemParams for MeanFieldDrag {
    const INFO: Info = Info {
        example: "MeanFieldDrag(k_d: 1.0)",
        shape: Some((
            "Spherocylinder",
            "MeanFieldDrag (the 2D mean-field model) works on Spherocylinder particles only: use ContactDamping with VelocityVerlet for ellipsoids",
        )),
        ..Info::new(
            "MeanFieldDrag",
            Role::Mobility,
            "drag against the host flow and its dissipative torque (2D, overdamped)",
        )
    };
    fn validate(&self, c: &mut Checker) {
        c.positive(
            "k_d",
            self.k_d,
            "the drag coefficient, 1 in the paper's units",
        );
    }
    fn build<S: Dimension>(&self, _ctx: &BuildContext) -> Result<Part<S>, String> {
        let part =
            Part::<Space2>::Mobility(Box::new(tumble_systems::drag::MeanFieldDrag::new(self.k_d)));
        only_in::<Space2, S>(Self::INFO.name, part)
    }
}
