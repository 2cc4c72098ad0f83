//! [`SpineContacts::pair`] for two pairs at once, on [`F2`] lanes: the same operations in the
//! same order, so each lane holds bitwise what the scalar routine gives for its pair.

use super::{table_index, Packed, PairConstants, SpineContacts};
use crate::lanes::F2;
use crate::narrowphase::spine::PARALLEL_EPS;
use crate::sim_box::{Geometry, ROUNDING_MAGIC};
use crate::space::Space2;

/// The box as the lane kernel reads it, every number spread over the lanes once per sweep.
#[derive(Clone, Copy, Debug)]
pub(super) struct BoxLanes {
    sides_x: F2,
    sides_y: F2,
    inv_x: F2,
    inv_y: F2,
    offset: F2,
}

impl BoxLanes {
    pub fn new(geom: &Geometry<Space2>) -> Self {
        BoxLanes {
            sides_x: F2::splat(geom.sides.x),
            sides_y: F2::splat(geom.sides.y),
            inv_x: F2::splat(geom.inv_sides.x),
            inv_y: F2::splat(geom.inv_sides.y),
            offset: F2::splat(geom.le_offset),
        }
    }
}

/// A 2D vector per lane.
#[derive(Clone, Copy, Debug)]
pub(super) struct V2 {
    pub x: F2,
    pub y: F2,
}

impl V2 {
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        V2 {
            x: self.x - o.x,
            y: self.y - o.y,
        }
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        V2 {
            x: self.x + o.x,
            y: self.y + o.y,
        }
    }
    #[inline(always)]
    fn scale(self, s: F2) -> Self {
        V2 {
            x: self.x * s,
            y: self.y * s,
        }
    }
    #[inline(always)]
    fn dot(self, o: Self) -> F2 {
        (self.x * o.x) + (self.y * o.y)
    }
    /// `self.x * o.y - self.y * o.x`, as glam's `perp_dot`.
    #[inline(always)]
    fn perp_dot(self, o: Self) -> F2 {
        (self.x * o.y) - (self.y * o.x)
    }
    /// Lane `l` as `(x, y)`.
    #[inline(always)]
    pub fn lane(self, l: usize) -> (f64, f64) {
        (self.x.lane(l), self.y.lane(l))
    }
}

/// Two [`PairGeometry`](super::PairGeometry)s, lane by lane (masks for the booleans).
#[derive(Clone, Copy, Debug)]
pub(super) struct PairLanes {
    pub touching: F2,
    pub crossed: F2,
    pub xi: F2,
    pub grad: V2,
    pub normal: V2,
    pub arm_i: V2,
    pub arm_j: V2,
    pub shift: V2,
    pub dij: F2,
}

/// `x` limited to `[-h, h]`, exactly as the scalar `clamp` of the spine routine: its two
/// compare-and-selects are `maxpd` and `minpd` with the bound first (no branch, no blend).
#[inline(always)]
fn clamp(x: F2, h: F2) -> F2 {
    h.min((-h).max(x))
}

#[inline(always)]
fn nearest_integer(x: F2) -> F2 {
    let magic = F2::splat(ROUNDING_MAGIC);
    (x + magic) - magic
}

impl SpineContacts {
    /// The contact geometry of pairs `(i[l], j[l])`, `l < W`.
    ///
    /// # Safety
    /// Every index must be below `self.packed.len()`.
    #[inline(always)]
    pub(super) unsafe fn pair_lanes<const DISKS: bool, const TABLE: bool>(
        &self,
        geom: &BoxLanes,
        i: &[u32; 2],
        j: &[u32; 2],
    ) -> PairLanes {
        // SAFETY: the caller's promise.
        let a: [&Packed; 2] =
            std::array::from_fn(|l| unsafe { self.packed.get_unchecked(i[l] as usize) });
        let b: [&Packed; 2] =
            std::array::from_fn(|l| unsafe { self.packed.get_unchecked(j[l] as usize) });
        let field = |p: &[&Packed; 2], f: fn(&Packed) -> f64| F2::new(f(p[0]), f(p[1]));
        // Minimum image of the center separation, as `Geometry::min_image`.
        let raw = V2 {
            x: field(&a, |p| p.pos.x) - field(&b, |p| p.pos.x),
            y: field(&a, |p| p.pos.y) - field(&b, |p| p.pos.y),
        };
        let ny = nearest_integer(raw.y * geom.inv_y);
        let dy = raw.y - ny * geom.sides_y;
        let x = raw.x - ny * geom.offset;
        let nx = nearest_integer(x * geom.inv_x);
        let d = V2 {
            x: x - nx * geom.sides_x,
            y: dy,
        };
        let shift = d.sub(raw);

        let (dij, dij2, inv_dij, ratio_i, crossing) = if TABLE {
            let k = [0, 1].map(|l| table_index(a[l].class, b[l].class));
            // SAFETY: classes index `sizes`, and the columns hold every pair of them.
            let col =
                |c: &Vec<f64>| unsafe { F2::new(*c.get_unchecked(k[0]), *c.get_unchecked(k[1])) };
            let c = &self.columns;
            (
                col(&c.dij),
                col(&c.dij2),
                col(&c.inv_dij),
                col(&c.ratio_i),
                col(&c.crossing),
            )
        } else {
            let consts = [0, 1].map(|l| {
                PairConstants::new(
                    self.sizes[a[l].class as usize],
                    self.sizes[b[l].class as usize],
                )
            });
            let pc = |f: fn(&PairConstants) -> f64| F2::new(f(&consts[0]), f(&consts[1]));
            (
                pc(|c| c.dij),
                pc(|c| c.dij2),
                pc(|c| c.inv_dij),
                pc(|c| c.ratio_i),
                pc(|c| c.crossing),
            )
        };

        let ui = V2 {
            x: field(&a, |p| p.axis.x),
            y: field(&a, |p| p.axis.y),
        };
        let (closest, dist2, si) = if DISKS {
            (d, d.dot(d), F2::zero())
        } else {
            let uj = V2 {
                x: field(&b, |p| p.axis.x),
                y: field(&b, |p| p.axis.y),
            };
            let hi = field(&a, |p| p.half_length);
            let hj = field(&b, |p| p.half_length);
            closest_points(d, ui, hi, uj, hj)
        };
        let touching = dist2.lt(dij2);
        let r = dist2.sqrt();
        let normal = closest.scale(F2::splat(1.0) / r);
        let on_i = if DISKS {
            V2 {
                x: F2::zero(),
                y: F2::zero(),
            }
        } else {
            ui.scale(si)
        };
        let point = on_i.sub(normal.scale(ratio_i * r));
        PairLanes {
            touching,
            crossed: touching & r.lt(crossing),
            xi: r * inv_dij,
            grad: normal.scale(inv_dij),
            normal,
            arm_i: point,
            arm_j: point.add(d),
            shift,
            dij,
        }
    }
}

/// `closest_points(0, ui, hi, -d, uj, hj)` of the spine routine on lanes: the vector between
/// the closest points, its squared length and the position along spine i.
#[inline(always)]
fn closest_points(d: V2, ui: V2, hi: F2, uj: V2, hj: F2) -> (V2, F2, F2) {
    // `0 - (-d)`, as the scalar routine forms `ci - cj`: `d` itself, but for `-0` made `+0`.
    let r = V2 {
        x: F2::zero() + d.x,
        y: F2::zero() + d.y,
    };
    let b = ui.dot(uj);
    let e = ui.dot(r);
    let f = uj.dot(r);
    let cross = ui.perp_dot(uj);
    let general = (cross * cross).gt(F2::splat(PARALLEL_EPS));
    let neg_hi = -hi;
    let lo = (-e) - hj;
    let up = hj - e;
    let lo = neg_hi.max(lo);
    let up = hi.min(up);
    let s_par = F2::splat(0.5) * (lo + up);
    let s_gen = uj.perp_dot(r) / F2::select(general, cross, F2::splat(1.0));
    let s0 = clamp(F2::select(general, s_gen, s_par), hi);
    let t = clamp(b * s0 + f, hj);
    let s = clamp(b * t - e, hi);
    let c = r.add(ui.scale(s)).sub(uj.scale(t));
    (c, c.dot(c), s)
}
