//! `HertzianRepulsion(k_e: 1.0)`: a one-sided Hertzian contact force, the README's worked
//! example of adding a force law (this file and one line in the registry's list).
//!
//! `U = (2/5) k_e (1 - xi)^(5/2)`, so the force on i is `-dU/dr_i = k_e (1 - xi)^(3/2)
//! grad_i xi` (with `grad xi` the contact's gradient of the overlap coordinate, as
//! [`tumble_systems::contact::Contact`] carries it). Like the harmonic law it acts on contacts
//! only (`xi < 1`), so it is zero, with its derivative, at first touch.

use crate::dimension::Dimension;
use crate::registry::{BuildContext, Info, Part, Role, SystemParams};
use crate::scene::Checker;
use serde::{Deserialize, Serialize};
use tumble_systems::contact::Contact;
use tumble_systems::forces::{Configuration, PairLaw};
use tumble_systems::space::Space;

/// Parameters of the Hertzian law.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HertzianRepulsion {
    /// Stiffness `k_e` (default 1).
    #[serde(default = "super::one")]
    pub k_e: f64,
}

impl SystemParams for HertzianRepulsion {
    const INFO: Info = Info {
        example: "HertzianRepulsion(k_e: 1.0)",
        elastic: true,
        ..Info::new(
            "HertzianRepulsion",
            Role::PairLaw,
            "one-sided Hertzian contact force, U = (2/5) k_e (1 - xi)^(5/2)",
        )
    };
    fn validate(&self, c: &mut Checker) {
        c.positive("k_e", self.k_e, "the contact stiffness, e.g. 1");
    }
    fn build<S: Dimension>(&self, _ctx: &BuildContext) -> Result<Part<S>, String> {
        Ok(Part::PairLaw(Box::new(Hertzian { k_e: self.k_e })))
    }
}

impl Default for HertzianRepulsion {
    fn default() -> Self {
        HertzianRepulsion { k_e: 1.0 }
    }
}

/// The law itself: generic over the dimension, like every pair law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hertzian {
    /// Stiffness `k_e`.
    pub k_e: f64,
}

impl<S: Space> PairLaw<S> for Hertzian {
    fn name(&self) -> &'static str {
        "HertzianRepulsion"
    }

    fn apply(&self, _cfg: &Configuration<S>, contacts: &mut [Contact<S>]) -> f64 {
        let mut energy = 0.0;
        for c in contacts.iter_mut() {
            let overlap = 1.0 - c.xi;
            let root = overlap.sqrt();
            c.force += c.grad * (self.k_e * overlap * root);
            energy += 0.4 * self.k_e * overlap * overlap * root;
        }
        energy
    }
}
