//! `SpineContacts`: the narrowphase of 2D spherocylinders.

use crate::dimension::Dimension;
use crate::registry::{only_in, BuildContext, Info, Part, Role, SystemParams};
use serde::{Deserialize, Serialize};
use tumble_systems::space::Space2;

/// Shortest spine-spine distance (Pournin et al.); no parameters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SpineContacts;

impl SystemParams for SpineContacts {
    const INFO: Info = Info {
        shape: Some((
            "Spherocylinder",
            "SpineContacts works on Spherocylinder particles only: use PerramWertheim for ellipsoids",
        )),
        ..Info::new(
            "SpineContacts",
            Role::Narrowphase,
            "2D spherocylinders: shortest spine-spine distance (Pournin et al.)",
        )
    };
    fn build<S: Dimension>(&self, _ctx: &BuildContext) -> Result<Part<S>, String> {
        let part = Part::<Space2>::Narrowphase(Box::new(
            tumble_systems::narrowphase::spherocylinder::SpineContacts::new(),
        ));
        only_in::<Space2, S>(Self::INFO.name, part)
    }
}
