//! `HarmonicRepulsion(k_e: 1.0)`: the elastic force law of both models.

use crate::dimension::Dimension;
use crate::registry::{BuildContext, Info, Part, Role, SystemParams};
use crate::scene::Checker;
use serde::{Deserialize, Serialize};

/// One-sided harmonic repulsion `U = (k_e/2)(1 - xi)^2`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HarmonicRepulsion {
    /// Stiffness `k_e` (default 1, the paper's unit).
    #[serde(default = "super::one")]
    pub k_e: f64,
}

impl Default for HarmonicRepulsion {
    fn default() -> Self {
        HarmonicRepulsion { k_e: 1.0 }
    }
}

impl SystemParams for HarmonicRepulsion {
    const INFO: Info = Info {
        example: "HarmonicRepulsion(k_e: 1.0)",
        elastic: true,
        ..Info::new(
            "HarmonicRepulsion",
            Role::PairLaw,
            "one-sided harmonic contact force, U = (k_e/2)(1 - xi)^2",
        )
    };
    fn validate(&self, c: &mut Checker) {
        c.positive(
            "k_e",
            self.k_e,
            "the contact stiffness, 1 in the paper's units",
        );
    }
    fn build<S: Dimension>(&self, _ctx: &BuildContext) -> Result<Part<S>, String> {
        Ok(Part::PairLaw(Box::new(
            tumble_systems::forces::HarmonicRepulsion {
                stiffness: self.k_e,
            },
        )))
    }
    fn linear_stiffness(&self) -> Option<f64> {
        Some(self.k_e)
    }
}
