//! What the recorder needs of a dimension, and the particles' shapes as it draws them.

use super::RecordError;
use glam::{DQuat, DVec3};
use hecs::World;
use tumble_systems::components::{Ellipsoid, Spherocylinder};
use tumble_systems::shapes::shapes_in_order;
use tumble_systems::space::{Angle2, Space, Space2, Space3};

/// What the recorder needs of a dimension beyond [`Space`]: how to lay out orientations and
/// angular velocities as words, and the orientation as a quaternion for drawing.
pub trait RecordSpace: Space {
    /// Orientation words per particle in the state layout.
    const ORIENTATION_WORDS: usize;
    /// Angular-velocity words per particle in the state layout.
    const ANGULAR_WORDS: usize;
    /// Writes the orientation's words into `out[..ORIENTATION_WORDS]`.
    fn orientation_words(q: &Self::Orientation, out: &mut [f64; 4]);
    /// Writes the angular velocity's words into `out[..ANGULAR_WORDS]`.
    fn angular_words(w: Self::Angular, out: &mut [f64; 4]);
    /// The rotation taking the body frame (symmetry axis = body x) to the lab frame.
    fn quaternion(q: &Self::Orientation) -> DQuat;
    /// The outline of the primary cell of half-sides `h` (its `z` unused in 2D) as a
    /// Foxglove line primitive: its type as an ASCII digit and its points.
    fn box_outline(h: DVec3) -> (u8, Vec<DVec3>);
}

impl RecordSpace for Space2 {
    const ORIENTATION_WORDS: usize = 3;
    const ANGULAR_WORDS: usize = 1;
    fn orientation_words(q: &Angle2, out: &mut [f64; 4]) {
        out[0] = q.theta;
        out[1] = q.axis.x;
        out[2] = q.axis.y;
    }
    fn angular_words(w: f64, out: &mut [f64; 4]) {
        out[0] = w;
    }
    fn quaternion(q: &Angle2) -> DQuat {
        DQuat::from_rotation_z(q.theta)
    }
    fn box_outline(h: DVec3) -> (u8, Vec<DVec3>) {
        // LINE_LOOP through the four corners of the rectangle.
        let corners = vec![
            DVec3::new(-h.x, -h.y, 0.0),
            DVec3::new(h.x, -h.y, 0.0),
            DVec3::new(h.x, h.y, 0.0),
            DVec3::new(-h.x, h.y, 0.0),
        ];
        (b'1', corners)
    }
}

impl RecordSpace for Space3 {
    const ORIENTATION_WORDS: usize = 4;
    const ANGULAR_WORDS: usize = 3;
    fn orientation_words(q: &DQuat, out: &mut [f64; 4]) {
        *out = q.to_array();
    }
    fn angular_words(w: DVec3, out: &mut [f64; 4]) {
        out[..3].copy_from_slice(&w.to_array());
    }
    fn quaternion(q: &DQuat) -> DQuat {
        *q
    }
    fn box_outline(h: DVec3) -> (u8, Vec<DVec3>) {
        // LINE_LIST: the cuboid's 12 edges, each a pair of points.
        let c = |i: u32| {
            DVec3::new(
                if i & 1 == 0 { -h.x } else { h.x },
                if i & 2 == 0 { -h.y } else { h.y },
                if i & 4 == 0 { -h.z } else { h.z },
            )
        };
        let mut pts = Vec::with_capacity(24);
        for i in 0..8u32 {
            for bit in [1u32, 2, 4] {
                if i & bit == 0 {
                    pts.push(c(i));
                    pts.push(c(i | bit));
                }
            }
        }
        (b'2', pts)
    }
}

/// The particle shapes, in index order, as found in the world.
#[derive(Clone, Debug, PartialEq)]
pub enum Shapes {
    /// Every particle is a spherocylinder.
    Spherocylinders(Vec<Spherocylinder>),
    /// Every particle is an ellipsoid.
    Ellipsoids(Vec<Ellipsoid>),
}

impl Shapes {
    /// The shapes of the `n` particles of `world`; fails unless all carry the same shape.
    pub fn from_world(world: &World, n: usize) -> Result<Self, RecordError> {
        let sc = shapes_in_order::<Spherocylinder>(world);
        if sc.len() == n {
            return Ok(Shapes::Spherocylinders(sc));
        }
        let el = shapes_in_order::<Ellipsoid>(world);
        if el.len() == n {
            return Ok(Shapes::Ellipsoids(el));
        }
        Err(RecordError::Particles(format!(
            "the trajectory recorder draws worlds of one shape; of {n} particles {} are spherocylinders and {} ellipsoids",
            sc.len(),
            el.len()
        )))
    }
}
