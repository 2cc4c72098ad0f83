//! `CellList(skin: 0.3)`: the broadphase.

use crate::dimension::Dimension;
use crate::registry::{BuildContext, Info, Part, Role, SystemParams};
use crate::scene::Checker;
use serde::{Deserialize, Serialize};

/// Cell list with a Verlet skin: the candidate pairs, rebuilt only when a pair outside the
/// list could have come into reach.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellList {
    /// Skin beyond the bounding circles of a pair (default 0.3).
    #[serde(default = "default_skin")]
    pub skin: f64,
}

/// The default Verlet skin.
pub const DEFAULT_SKIN: f64 = 0.3;

fn default_skin() -> f64 {
    DEFAULT_SKIN
}

impl Default for CellList {
    fn default() -> Self {
        CellList { skin: DEFAULT_SKIN }
    }
}

impl SystemParams for CellList {
    const INFO: Info = Info {
        example: "CellList(skin: 0.3)",
        ..Info::new(
            "CellList",
            Role::Broadphase,
            "cell list + Verlet skin, valid under Lees-Edwards and pure shear",
        )
    };
    fn validate(&self, c: &mut Checker) {
        c.positive("skin", self.skin, "the Verlet skin, e.g. 0.3");
    }
    fn build<S: Dimension>(&self, _ctx: &BuildContext) -> Result<Part<S>, String> {
        Ok(Part::Broadphase(
            Box::new(tumble_systems::broadphase::CellList),
            self.skin,
        ))
    }
}
