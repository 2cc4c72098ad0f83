//! `ContactDamping(k_d: 0.5)` or `ContactDamping(Q: 2.0)`: collisional dissipation.

use crate::dimension::Dimension;
use crate::registry::{BuildContext, Dynamics, Info, Need, Part, Requirement, Role};
use crate::registry::{SystemParams, SystemSpec};
use crate::scene::Checker;
use serde::{Deserialize, Serialize};

/// Viscous damping of the relative velocity at each contact point. Give the coefficient `k_d`
/// or the quality factor `Q = sqrt(m_s k_e) / (k_d D_s)` (`m_s = D_s = 1`); the resolved
/// scene carries both. Default `k_d = 0.5` (`Q = 2`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactDamping {
    /// Damping coefficient `k_d`.
    #[serde(default)]
    pub k_d: Option<f64>,
    /// Quality factor `Q` of a collision.
    #[serde(default, rename = "Q")]
    pub quality: Option<f64>,
}

/// The paper's collisional damping, `k_d = 0.5` (`Q = 2` in units `m_s = k_e = D_s = 1`).
pub const DEFAULT_CONTACT_DAMPING: f64 = 0.5;

impl ContactDamping {
    /// The paper's damping, both forms filled in.
    pub fn paper() -> Self {
        ContactDamping {
            k_d: Some(DEFAULT_CONTACT_DAMPING),
            quality: Some(1.0 / DEFAULT_CONTACT_DAMPING),
        }
    }
}

impl SystemParams for ContactDamping {
    const INFO: Info = Info {
        example: "ContactDamping(k_d: 0.5)",
        more: &["(or ContactDamping(Q: 2.0), Q = sqrt(m_s k_e)/(k_d D_s)); inertial dynamics only"],
        requires: &[Requirement {
            need: Need::Integrator(Dynamics::Inertial),
            message: "ContactDamping acts on velocities that only inertial dynamics has: use VelocityVerlet(dt: 0.05), or drop ContactDamping (Heun takes its dissipation from MeanFieldDrag)",
        }],
        at_most_one: true,
        ..Info::new(
            "ContactDamping",
            Role::PairLaw,
            "collisional dissipation on the contact-point relative velocity",
        )
    };
    fn validate(&self, c: &mut Checker) {
        if let Some(k) = self.k_d {
            if !(k.is_finite() && k >= 0.0) {
                c.fail(
                    "k_d",
                    format!("{k} is not accepted: the damping coefficient must be finite and >= 0 (0.5 in the paper, 0 for elastic collisions)"),
                );
            }
        }
    }
    /// Fills in both forms (using the stiffness of the scene's linear force law), and
    /// rejects a pair that disagree.
    fn resolve(&mut self, dynamics: &[SystemSpec], c: &mut Checker) {
        let k_e = dynamics
            .iter()
            .find_map(|s: &SystemSpec| s.params().linear_stiffness())
            .unwrap_or(1.0);
        // Q = sqrt(m_s k_e) / (k_d D_s), in units with m_s = D_s = 1.
        let scale = k_e.sqrt();
        match (self.k_d, self.quality) {
            (None, None) => {
                self.k_d = Some(DEFAULT_CONTACT_DAMPING);
                self.quality = Some(scale / DEFAULT_CONTACT_DAMPING);
            }
            (Some(k), None) => self.quality = Some(scale / k),
            (None, Some(q)) => {
                if !(q.is_finite() && q > 0.0) {
                    c.fail(
                        "Q",
                        format!("{q} is not accepted: the quality factor must be a finite number > 0 (the paper uses Q = 2)"),
                    );
                }
                self.k_d = Some(scale / q);
            }
            (Some(k), Some(q)) => {
                let expected = scale / q;
                if (k - expected).abs() > 1e-9 * expected.abs() {
                    c.fail(
                        "Q",
                        format!("k_d = {k} and Q = {q} disagree (Q = sqrt(k_e)/k_d gives k_d = {expected} with k_e = {k_e}): give only one of them"),
                    );
                }
            }
        }
    }
    fn build<S: Dimension>(&self, _ctx: &BuildContext) -> Result<Part<S>, String> {
        Ok(Part::PairLaw(Box::new(
            tumble_systems::damping::ContactDamping {
                k_d: self.k_d.unwrap_or(f64::NAN),
            },
        )))
    }
}
