//! The one dispatch on the dimension: a scene's particle shape picks `Space2` or `Space3`
//! once ([`dispatch`]); everything after it is generic code over [`Dimension`].

use crate::init::Body;
use crate::record::RecordSpace;
use crate::scene::ShapeSpec;
use tumble_systems::components::{Ellipsoid, Spherocylinder};
use tumble_systems::contact::Contact;
use tumble_systems::space::{Space2, Space3};

/// A dimension the application runs: the physics' [`Space`](tumble_systems::space::Space), what the recorder needs of it,
/// and the particle shape a scene of that dimension fills it with.
pub trait Dimension: RecordSpace {
    /// The particle shape of this dimension's scenes.
    type Body: Body<S = Self>;
    /// Particle-steps per second and core of this dimension's model as measured by the
    /// benches at N = 1024 (what a wall-time estimate falls back to).
    const KNOWN_RATE: f64;
    /// The two numbers a contact of this dimension's narrowphase is described by beyond its
    /// geometry, named as `tumble contacts` prints them.
    fn contact_measures(c: &Contact<Self>) -> [(&'static str, f64); 2];
    /// The diameter of the disk (sphere) of area (volume) `measure`.
    fn equal_measure_diameter(measure: f64) -> f64;
}

impl Dimension for Space2 {
    type Body = Spherocylinder;
    const KNOWN_RATE: f64 = 6e6;
    fn contact_measures(c: &Contact<Space2>) -> [(&'static str, f64); 2] {
        // The spine narrowphase's `aux` is the contact distance d_ij, `xi = r_ij / d_ij`.
        [("d_ij", c.aux), ("r_ij", c.xi * c.aux)]
    }
    fn equal_measure_diameter(measure: f64) -> f64 {
        2.0 * (measure / std::f64::consts::PI).sqrt()
    }
}

impl Dimension for Space3 {
    type Body = Ellipsoid;
    const KNOWN_RATE: f64 = 1.7e6;
    fn contact_measures(c: &Contact<Space3>) -> [(&'static str, f64); 2] {
        // Perram-Wertheim: `xi` is the scale factor delta_ij, `aux` the maximising lambda.
        [("delta_ij", c.xi), ("lambda", c.aux)]
    }
    fn equal_measure_diameter(measure: f64) -> f64 {
        (6.0 * measure / std::f64::consts::PI).cbrt()
    }
}

/// Code generic over the dimension, called by [`dispatch`] with the scene's.
pub trait WithDimension {
    /// What the call returns.
    type Output;
    /// Runs with dimension `D`.
    fn call<D: Dimension>(self) -> Self::Output;
}

/// Calls `v` with the dimension of `shape`: the one `match` on the dimension.
pub fn dispatch<V: WithDimension>(shape: &ShapeSpec, v: V) -> V::Output {
    match shape {
        ShapeSpec::Spherocylinder { .. } => v.call::<Space2>(),
        ShapeSpec::Ellipsoid { .. } => v.call::<Space3>(),
    }
}
