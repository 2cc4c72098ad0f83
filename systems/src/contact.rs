//! Contacts: what the narrowphase hands to force laws.

use crate::space::Space;

/// One overlapping pair at one force evaluation.
///
/// Every contact law here derives from a potential of an overlap coordinate `xi` (contact
/// when `xi < 1`): `xi = r_ij / d_ij` for spherocylinders, the Perram-Wertheim `delta_ij` for
/// ellipsoids. The narrowphase provides `xi`, its gradient with respect to the position of i,
/// and the contact geometry; force laws need nothing else.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact<S: Space> {
    /// First particle.
    pub i: u32,
    /// Second particle.
    pub j: u32,
    /// Overlap coordinate, `< 1` in contact.
    pub xi: f64,
    /// `d xi / d r_i` (minus the gradient with respect to `r_j`).
    pub grad: S::Vector,
    /// Unit normal at the contact point, from j toward i.
    pub normal: S::Vector,
    /// Contact point relative to the center of i (the moment arm `s_ij`).
    pub arm_i: S::Vector,
    /// Contact point relative to the center of j's image (the moment arm `s_ji`).
    pub arm_j: S::Vector,
    /// Lattice vector: the image of j used here sits at `r_j - shift`.
    pub shift: S::Vector,
    /// A narrowphase-specific number: `d_ij` for spherocylinders, `lambda*` for ellipsoids.
    pub aux: f64,
    /// Total pair force on i (elastic plus any pair dissipation); j gets minus this.
    pub force: S::Vector,
}

impl<S: Space> Contact<S> {
    /// Separation `r_i - r_j` of the centers (through the image used).
    #[inline]
    pub fn separation(&self) -> S::Vector {
        self.arm_j - self.arm_i
    }
}
