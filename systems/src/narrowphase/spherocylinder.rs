//! Contacts of 2D spherocylinders: spine-spine distance (Pournin et al.), contact point on
//! the line joining the closest points, at `D_i/(D_i+D_j) r_ij` from spine i.

use super::spine::closest_points;
use crate::components::Spherocylinder;
use crate::contact::{Contact, ContactList};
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
    packed: Vec<Packed>,
}

/// What the kernel reads of one particle, side by side: one load site and one bounds check
/// per particle of a pair instead of four.
#[derive(Clone, Copy, Debug, Default)]
struct Packed {
    pos: DVec2,
    axis: DVec2,
    half_length: f64,
    diameter: f64,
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
        out: &mut ContactList<Space2>,
    ) -> Result<(), SimError> {
        self.packed.clear();
        self.packed.extend(
            cfg.kin
                .pos
                .iter()
                .zip(&cfg.kin.orient)
                .zip(self.half_length.iter().zip(&self.diameter))
                .map(|((pos, q), (h, d))| Packed {
                    pos: *pos,
                    axis: q.axis,
                    half_length: *h,
                    diameter: *d,
                }),
        );
        out.fill_in_chunks(pairs, |chunk, slots| self.kernel(cfg, chunk, slots))
    }
}

impl SpineContacts {
    /// Writes a candidate contact for every pair into `slots`; returns how many leading slots
    /// are real contacts, and a crossing if one was met.
    fn kernel(
        &self,
        cfg: &Configuration<Space2>,
        pairs: &[(u32, u32)],
        slots: &mut [Contact<Space2>],
    ) -> (usize, Option<SimError>) {
        let packed = &self.packed[..];
        let mut found = 0usize;
        let mut crossed = None;
        for &(i, j) in pairs {
            let (iu, ju) = (i as usize, j as usize);
            let (a, b) = (packed[iu], packed[ju]);
            let (d, shift) = cfg.geometry.min_image(a.pos - b.pos);
            let (di, dj) = (a.diameter, b.diameter);
            // One division for the three ratios below; it does not wait on the spine distance.
            let inv_sum = 1.0 / (di + dj);
            let dij = 0.5 * (di + dj);
            let inv_dij = 2.0 * inv_sum;
            // Work relative to the center of i: j's image sits at -d.
            let closest = closest_points(
                DVec2::ZERO,
                a.axis,
                a.half_length,
                -d,
                b.axis,
                b.half_length,
            );
            // Every pair is written to the next slot and kept only if in contact: a dense
            // packing makes that test a coin flip, too costly as a branch.
            let touching = closest.dist2 < dij * dij;
            let r = closest.dist2.sqrt();
            if touching && r < CROSSING * dij {
                crossed.get_or_insert((iu, ju));
            }
            let normal = closest.d * (1.0 / r);
            let on_i = a.axis * closest.si;
            let point = on_i - normal * (di * inv_sum * r);
            slots[found] = Contact {
                i,
                j,
                xi: r * inv_dij,
                grad: normal * inv_dij,
                normal,
                arm_i: point,
                arm_j: point + d,
                shift,
                aux: dij,
                force: DVec2::ZERO,
            };
            found += touching as usize;
        }
        let failure = crossed.map(|pair| SimError::SpinesCrossed { step: 0, pair });
        (found, failure)
    }
}
