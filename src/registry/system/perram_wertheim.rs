//! `PerramWertheim`: the narrowphase of 3D ellipsoids.

use crate::dimension::Dimension;
use crate::registry::{only_in, BuildContext, Info, Part, Role, SystemParams};
use serde::{Deserialize, Serialize};
use tumble_systems::space::Space3;

/// The Perram-Wertheim scale factor `delta_ij`, warm-started per pair; no parameters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PerramWertheim;

impl SystemParams for PerramWertheim {
    const INFO: Info = Info {
        shape: Some((
            "Ellipsoid",
            "PerramWertheim works on Ellipsoid particles only: use SpineContacts for spherocylinders",
        )),
        ..Info::new(
            "PerramWertheim",
            Role::Narrowphase,
            "3D ellipsoids: Perram-Wertheim scale factor delta_ij",
        )
    };
    fn build<S: Dimension>(&self, _ctx: &BuildContext) -> Result<Part<S>, String> {
        let part = Part::<Space3>::Narrowphase(Box::new(
            tumble_systems::narrowphase::ellipsoid_contacts::PerramWertheim::new(),
        ));
        only_in::<Space3, S>(Self::INFO.name, part)
    }
}
