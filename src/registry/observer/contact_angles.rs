//! `ContactAngles(bins: 72)`: where contacts sit on the particle surface.

use crate::dimension::Dimension;
use crate::registry::{BuildContext, Info, ObserverParams, Role, Table};
use crate::scene::{Checker, Scene, ShapeSpec};
use serde::{Deserialize, Serialize};
use tumble_systems::components::{Ellipsoid, Spherocylinder};
use tumble_systems::observe::Observer;

/// `P(vartheta)` per unit surface, written to `contact_angles.csv` (over `[0, 2 pi)` in 2D,
/// `[0, pi]` in 3D).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactAngles {
    /// Number of polar-angle bins (default 72).
    #[serde(default = "default_bins")]
    pub bins: usize,
}

fn default_bins() -> usize {
    72
}

impl Default for ContactAngles {
    fn default() -> Self {
        ContactAngles {
            bins: default_bins(),
        }
    }
}

impl ObserverParams for ContactAngles {
    const INFO: Info = Info {
        example: "ContactAngles(bins: 72)",
        more: &["from the axis (1 everywhere for a sphere) -> contact_angles.csv"],
        tables: &[Table {
            name: "contact_angles",
            x: "theta",
            x_label: "contact angle ϑ from the axis (rad)",
            ys: &[("P", "P(ϑ)")],
            y_label: "P(ϑ) (contacts per unit surface, uniform = 1)",
            title: "Contact locations P(ϑ)",
            first: ("Contact locations P(ϑ)", "P(ϑ)"),
            log: false,
            uniform: Some(1.0),
        }],
        ..Info::new(
            "ContactAngles",
            Role::Observer,
            "P(vartheta): contacts per unit surface at polar angle vartheta",
        )
    };
    fn validate(&self, _scene: &Scene, c: &mut Checker) {
        let bins = self.bins;
        if bins == 0 || bins > 100_000 {
            c.fail(
                "bins",
                format!("{bins} is not accepted: give between 1 and 100000 bins, e.g. 72"),
            );
        }
    }
    fn build<S: Dimension>(&self, ctx: &BuildContext) -> Box<dyn Observer<S>> {
        // Big and small share the shape up to scale, so one surface serves both.
        let (surface, range) = match ctx.shape {
            ShapeSpec::Spherocylinder { alpha } => (
                Spherocylinder::from_alpha(1.0, alpha).surface_by_polar_angle(self.bins),
                std::f64::consts::TAU,
            ),
            ShapeSpec::Ellipsoid { alpha } => (
                Ellipsoid::from_alpha(1.0, alpha).surface_by_polar_angle(self.bins),
                std::f64::consts::PI,
            ),
        };
        Box::new(tumble_systems::observe::contact_angles::ContactAngles::<S>::new(surface, range))
    }
}
