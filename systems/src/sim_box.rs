//! The periodic box and its deformation: Lees-Edwards simple shear, pure shear, or none.
//!
//! Coordinates are centred: the box spans `[-L_k/2, L_k/2)` in every direction, so that the
//! affine flow `v = G r` has zero mean and the box centre stays put under pure shear.
//! The box is a pure function of the strain: [`SimBox::geometry`] gives the lattice, the
//! minimum-image rule and the flow at any strain, which is what lets Heun evaluate its second
//! stage at the strain of the end of the step.

use crate::space::{Space, Vector};
use serde::{Deserialize, Serialize};

/// How the box deforms in time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Deformation {
    /// Periodic in every direction, no flow.
    Still,
    /// Simple shear, flow along x, gradient along y, Lees-Edwards images in y.
    SimpleShear {
        /// The shear strain rate `gammadot`.
        strain_rate: f64,
    },
    /// Pure shear: x expands as `exp(gamma/2)`, y compresses as `exp(-gamma/2)`, area kept.
    PureShear {
        /// The strain rate `gammadot` (velocity gradient `diag(gammadot/2, -gammadot/2)`).
        strain_rate: f64,
    },
}

impl Deformation {
    /// The strain rate, zero for a still box.
    pub fn strain_rate(&self) -> f64 {
        match *self {
            Deformation::Still => 0.0,
            Deformation::SimpleShear { strain_rate } | Deformation::PureShear { strain_rate } => {
                strain_rate
            }
        }
    }
}

/// The box: its sides at zero strain and how it deforms.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimBox<S: Space> {
    /// Side lengths at zero strain.
    pub sides: S::Vector,
    /// The deformation.
    pub deformation: Deformation,
}

/// `1.5 * 2^52`: adding and subtracting it rounds to the nearest integer.
pub(crate) const ROUNDING_MAGIC: f64 = 6_755_399_441_055_744.0;

/// Rounds to the nearest integer without a libm call: exact for |x| < 2^51, ties to even.
#[inline(always)]
fn nearest_integer(x: f64) -> f64 {
    (x + ROUNDING_MAGIC) - ROUNDING_MAGIC
}

impl<S: Space> SimBox<S> {
    /// The box at strain `strain`.
    pub fn geometry(&self, strain: f64) -> Geometry<S> {
        let mut sides = self.sides;
        let mut le_offset = 0.0;
        let mut flow = Flow::None;
        match self.deformation {
            Deformation::Still => {}
            Deformation::SimpleShear { strain_rate } => {
                let ly = sides.get(1);
                let lx = sides.get(0);
                // Image above is displaced by gamma * L_y, wrapped into [-L_x/2, L_x/2).
                let raw = strain * ly;
                le_offset = raw - lx * nearest_integer(raw / lx);
                flow = Flow::Simple(strain_rate);
            }
            Deformation::PureShear { strain_rate } => {
                let stretch = (0.5 * strain).exp();
                sides.set(0, sides.get(0) * stretch);
                sides.set(1, sides.get(1) / stretch);
                flow = Flow::Pure(strain_rate);
            }
        }
        let mut inv_sides = sides;
        for k in 0..S::DIM {
            inv_sides.set(k, 1.0 / sides.get(k));
        }
        Geometry {
            sides,
            inv_sides,
            le_offset,
            flow,
            strain,
        }
    }
}

/// The affine velocity field of the host flow.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Flow {
    /// No flow.
    None,
    /// `v = (gammadot y, 0[, 0])`.
    Simple(f64),
    /// `v = (gammadot x / 2, -gammadot y / 2[, 0])`.
    Pure(f64),
}

/// The box at one strain: lattice, minimum image, wrapping and the host flow.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Geometry<S: Space> {
    /// Side lengths.
    pub sides: S::Vector,
    /// Reciprocal side lengths.
    pub inv_sides: S::Vector,
    /// Lees-Edwards x displacement of the image one box above, in `[-L_x/2, L_x/2)`.
    pub le_offset: f64,
    /// The host flow.
    pub flow: Flow,
    /// The strain this geometry belongs to.
    pub strain: f64,
}

impl<S: Space> Geometry<S> {
    /// Nearest image of a separation `d = r_i - r_j`: returns `(d + shift, shift)` with `shift`
    /// a lattice vector, so that the image of j is at `r_j - shift`.
    #[inline]
    pub fn min_image(&self, d: S::Vector) -> (S::Vector, S::Vector) {
        let mut out = d;
        // y first: crossing the sheared boundary moves x by the Lees-Edwards offset.
        let ny = nearest_integer(d.get(1) * self.inv_sides.get(1));
        out.set(1, d.get(1) - ny * self.sides.get(1));
        let x = d.get(0) - ny * self.le_offset;
        let nx = nearest_integer(x * self.inv_sides.get(0));
        out.set(0, x - nx * self.sides.get(0));
        for k in 2..S::DIM {
            let n = nearest_integer(d.get(k) * self.inv_sides.get(k));
            out.set(k, d.get(k) - n * self.sides.get(k));
        }
        (out, out - d)
    }

    /// Brings a position back into the box; returns the lattice shift that was added.
    #[inline]
    pub fn wrap(&self, r: S::Vector) -> (S::Vector, S::Vector) {
        // Same rule as the minimum image of the separation from the box centre.
        let (out, shift) = self.min_image(r);
        (out, shift)
    }

    /// Velocity of the host flow at position `r`.
    #[inline]
    pub fn flow_velocity(&self, r: S::Vector) -> S::Vector {
        let mut v = S::Vector::ZERO;
        match self.flow {
            Flow::None => {}
            Flow::Simple(rate) => v.set(0, rate * r.get(1)),
            Flow::Pure(rate) => {
                v.set(0, 0.5 * rate * r.get(0));
                v.set(1, -0.5 * rate * r.get(1));
            }
        }
        v
    }

    /// Velocity difference between a point and its image displaced by the lattice vector
    /// `shift` (the flow is affine, so this is `G . shift`).
    #[inline]
    pub fn shift_velocity(&self, shift: S::Vector) -> S::Vector {
        self.flow_velocity(shift)
    }

    /// Where the host flow takes a point from strain `from` to this geometry's strain.
    #[inline]
    pub fn affine_map(&self, r: S::Vector, from: f64) -> S::Vector {
        let dg = self.strain - from;
        let mut out = r;
        match self.flow {
            Flow::None => {}
            Flow::Simple(_) => out.set(0, r.get(0) + dg * r.get(1)),
            Flow::Pure(_) => {
                let s = (0.5 * dg).exp();
                out.set(0, r.get(0) * s);
                out.set(1, r.get(1) / s);
            }
        }
        out
    }

    /// The velocity gradient split into vorticity `(dv_y/dx - dv_x/dy)/2` and the strain-rate
    /// components `(E_xx, E_xy)` of the xy plane.
    pub fn plane_rates(&self) -> (f64, f64, f64) {
        match self.flow {
            Flow::None => (0.0, 0.0, 0.0),
            Flow::Simple(rate) => (-0.5 * rate, 0.0, 0.5 * rate),
            Flow::Pure(rate) => (0.0, 0.5 * rate, 0.0),
        }
    }

    /// Volume (area in 2D) of the box.
    pub fn volume(&self) -> f64 {
        S::volume(self.sides)
    }

    /// The smallest perpendicular width of the box (the lattice's shortest height).
    pub fn min_width(&self) -> f64 {
        let mut w = f64::INFINITY;
        for k in 0..S::DIM {
            w = w.min(self.sides.get(k));
        }
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::space::Space2;
    use glam::DVec2;

    fn sheared(strain: f64) -> Geometry<Space2> {
        SimBox::<Space2> {
            sides: DVec2::new(10.0, 8.0),
            deformation: Deformation::SimpleShear { strain_rate: 1.0 },
        }
        .geometry(strain)
    }

    #[test]
    fn lees_edwards_offset_wraps_into_the_box() {
        let g = sheared(0.3);
        assert!((g.le_offset - 2.4).abs() < 1e-12);
        let g = sheared(0.7); // 5.6 -> -4.4
        assert!((g.le_offset + 4.4).abs() < 1e-12);
        let g = sheared(1.25); // 10.0 -> 0.0
        assert!(g.le_offset.abs() < 1e-12);
    }

    #[test]
    fn image_across_the_sheared_boundary_is_displaced_by_the_offset() {
        let g = sheared(0.3);
        // i near the top, j near the bottom: j's image above sits at x_j + offset.
        let ri = DVec2::new(1.0, 3.9);
        let rj = DVec2::new(-1.0, -3.9);
        let (d, shift) = g.min_image(ri - rj);
        let image = rj - shift;
        assert!((image - DVec2::new(-1.0 + 2.4, -3.9 + 8.0)).length() < 1e-12);
        assert!((d - (ri - image)).length() < 1e-12);
        // Velocity of that image differs by gammadot * L_y along x.
        assert!((g.shift_velocity(-shift) - DVec2::new(8.0, 0.0)).length() < 1e-12);
    }

    #[test]
    fn pure_shear_keeps_area() {
        let b = SimBox::<Space2> {
            sides: DVec2::new(2.0, 16.0),
            deformation: Deformation::PureShear { strain_rate: 1.0 },
        };
        let g = b.geometry(64f64.ln());
        assert!((g.sides - DVec2::new(16.0, 2.0)).length() < 1e-12);
        assert!((g.volume() - 32.0).abs() < 1e-12);
    }
}
