//! Contacts of 2D spherocylinders: spine-spine distance (Pournin et al.), contact point on
//! the line joining the closest points, at `D_i/(D_i+D_j) r_ij` from spine i.

use super::spine::closest_points;
use crate::components::Spherocylinder;
use crate::contact::Contact;
use crate::error::SimError;
use crate::forces::{Configuration, Narrowphase};
use crate::shapes::shapes_in_order;
use crate::space::Space2;
use glam::DVec2;
use hecs::World;

/// Below this spine distance (relative to `d_ij`) the normal is taken as undefined.
const CROSSING: f64 = 1e-12;

/// Narrowphase for spherocylinders: `xi = r_ij / d_ij`.
#[derive(Clone, Debug, Default)]
pub struct SpineContacts {
    half_length: Vec<f64>,
    diameter: Vec<f64>,
}

impl SpineContacts {
    /// A narrowphase with no shapes yet; [`Narrowphase::init`] reads them.
    pub fn new() -> Self {
        Self::default()
    }
}

impl Narrowphase<Space2> for SpineContacts {
    fn name(&self) -> &'static str {
        "SpineContacts"
    }

    fn init(&mut self, world: &World) -> Result<(), SimError> {
        let shapes = shapes_in_order::<Spherocylinder>(world);
        if shapes.is_empty() {
            return Err(SimError::Config(
                "SpineContacts needs spherocylinder particles".into(),
            ));
        }
        self.half_length = shapes.iter().map(|s| 0.5 * s.spine_length).collect();
        self.diameter = shapes.iter().map(|s| s.diameter).collect();
        Ok(())
    }

    fn contacts(
        &mut self,
        cfg: &Configuration<Space2>,
        pairs: &[(u32, u32)],
        out: &mut Vec<Contact<Space2>>,
    ) -> Result<(), SimError> {
        let pos = &cfg.kin.pos;
        let orient = &cfg.kin.orient;
        let reach = &cfg.bodies.reach;
        for &(i, j) in pairs {
            let (iu, ju) = (i as usize, j as usize);
            let (d, shift) = cfg.geometry.min_image(pos[iu] - pos[ju]);
            let bound = reach[iu] + reach[ju];
            if d.length_squared() >= bound * bound {
                continue;
            }
            let (di, dj) = (self.diameter[iu], self.diameter[ju]);
            let dij = 0.5 * (di + dj);
            // Work relative to the center of i: j's image sits at -d.
            let closest = closest_points(
                DVec2::ZERO,
                orient[iu].axis,
                self.half_length[iu],
                -d,
                orient[ju].axis,
                self.half_length[ju],
            );
            if closest.dist2 >= dij * dij {
                continue;
            }
            let r = closest.dist2.sqrt();
            if r < CROSSING * dij {
                return Err(SimError::SpinesCrossed {
                    step: 0,
                    pair: (iu, ju),
                });
            }
            let inv_r = 1.0 / r;
            let normal = closest.d * inv_r;
            let on_i = orient[iu].axis * closest.si;
            let point = on_i - normal * (di / (di + dj) * r);
            out.push(Contact {
                i,
                j,
                xi: r / dij,
                grad: normal / dij,
                normal,
                arm_i: point,
                arm_j: point + d,
                shift,
                aux: dij,
                force: DVec2::ZERO,
            });
        }
        Ok(())
    }
}
