//! The particle shapes a bidisperse fill places: what it needs to draw, test and spawn each.

use crate::scene::Placed;
use glam::{DQuat, DVec2, DVec3};
use rand_core::Rng;
use rand_xoshiro::Xoshiro256PlusPlus;
use tumble_systems::components::{Ellipsoid, Spherocylinder};
use tumble_systems::forces::Narrowphase;
use tumble_systems::narrowphase::ellipsoid::{inverse_shape_matrix, perram_wertheim};
use tumble_systems::narrowphase::ellipsoid_contacts::PerramWertheim;
use tumble_systems::narrowphase::spherocylinder::SpineContacts;
use tumble_systems::narrowphase::spine::closest_points;
use tumble_systems::shapes::Shape;
use tumble_systems::space::{Angle2, Space, Space2, Space3};

/// A uniform double in `[0, 1)` from the top 53 bits.
pub(super) fn uniform(rng: &mut Xoshiro256PlusPlus) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A particle shape of one dimension: what the fill needs to draw, test and spawn it.
pub trait Body: Shape + Send + Sync {
    /// The dimension it lives in.
    type S: Space;
    /// What the shapes are called in messages (plural).
    const NOUN: &'static str;
    /// The shape at size `diameter` (cap diameter in 2D, equal-volume sphere diameter in 3D)
    /// and asphericity `alpha`.
    fn sized(diameter: f64, alpha: f64) -> Self;
    /// Moment(s) of inertia at mass `mass`.
    fn inertia(&self, mass: f64) -> <Self::S as Space>::Inertia;
    /// Smallest width.
    fn thickness(&self) -> f64;
    /// Side of a cube (square) of volume (area) `volume`.
    fn side_of(volume: f64) -> f64;
    /// A uniformly random orientation (axis uniform on the circle or sphere).
    fn random_orientation(rng: &mut Xoshiro256PlusPlus) -> <Self::S as Space>::Orientation;
    /// The orientation of an explicitly placed particle.
    fn placed_orientation(p: &Placed) -> <Self::S as Space>::Orientation;
    /// Overlap coordinate `xi` (contact below 1) of `a` at the origin and `b` at `-d`.
    fn xi(
        a: (&Self, &<Self::S as Space>::Orientation),
        b: (&Self, &<Self::S as Space>::Orientation),
        d: <Self::S as Space>::Vector,
    ) -> f64;
    /// The engine's narrowphase for this shape.
    fn narrowphase() -> Box<dyn Narrowphase<Self::S>>;
    /// Whether the overlapping start draws the orientation with every trial position (its
    /// rejection test needs it) or once the position is accepted.
    const ORIENTATION_PER_TRIAL: bool;
    /// The overlapping start's rejection test: a pair without a contact normal.
    fn degenerate(
        a: (&Self, &<Self::S as Space>::Orientation),
        b: (&Self, &<Self::S as Space>::Orientation),
        d: <Self::S as Space>::Vector,
    ) -> bool;
}

/// Spines closer than this at insertion are redrawn: exactly crossing spines have no normal.
const MIN_SPINE_DISTANCE: f64 = 1e-6;

/// Centers closer than this at insertion are redrawn: coincident ellipsoid centers have no
/// contact normal.
const MIN_CENTER_DISTANCE: f64 = 1e-6;

impl Body for Spherocylinder {
    type S = Space2;
    const NOUN: &'static str = "rods";
    fn sized(diameter: f64, alpha: f64) -> Self {
        Spherocylinder::from_alpha(diameter, alpha)
    }
    fn inertia(&self, mass: f64) -> f64 {
        self.moment_of_inertia(mass)
    }
    fn thickness(&self) -> f64 {
        self.diameter
    }
    fn side_of(volume: f64) -> f64 {
        volume.sqrt()
    }
    fn random_orientation(rng: &mut Xoshiro256PlusPlus) -> Angle2 {
        Angle2::new(std::f64::consts::PI * uniform(rng))
    }
    fn placed_orientation(p: &Placed) -> Angle2 {
        Angle2::new(p.angle)
    }
    fn xi(a: (&Self, &Angle2), b: (&Self, &Angle2), d: DVec2) -> f64 {
        spine_distance2(a, b, d).sqrt() / (0.5 * (a.0.diameter + b.0.diameter))
    }
    fn narrowphase() -> Box<dyn Narrowphase<Space2>> {
        Box::new(SpineContacts::new())
    }
    const ORIENTATION_PER_TRIAL: bool = true;
    fn degenerate(a: (&Self, &Angle2), b: (&Self, &Angle2), d: DVec2) -> bool {
        let reach = a.0.reach() + b.0.reach();
        d.length_squared() < reach * reach
            && spine_distance2(a, b, d) < MIN_SPINE_DISTANCE * MIN_SPINE_DISTANCE
    }
}

/// The squared distance between the spines of `a` (centered at the origin) and `b` (centered
/// at `-d`).
fn spine_distance2(a: (&Spherocylinder, &Angle2), b: (&Spherocylinder, &Angle2), d: DVec2) -> f64 {
    closest_points(
        DVec2::ZERO,
        a.1.axis,
        0.5 * a.0.spine_length,
        -d,
        b.1.axis,
        0.5 * b.0.spine_length,
    )
    .dist2
}

impl Body for Ellipsoid {
    type S = Space3;
    const NOUN: &'static str = "ellipsoids";
    fn sized(diameter: f64, alpha: f64) -> Self {
        Ellipsoid::from_alpha(diameter, alpha)
    }
    fn inertia(&self, mass: f64) -> DVec3 {
        self.principal_inertia(mass)
    }
    fn thickness(&self) -> f64 {
        2.0 * self.semi_axes.min_element()
    }
    fn side_of(volume: f64) -> f64 {
        volume.cbrt()
    }
    fn random_orientation(rng: &mut Xoshiro256PlusPlus) -> DQuat {
        random_rotation(rng)
    }
    fn placed_orientation(p: &Placed) -> DQuat {
        let axis = p
            .axis
            .as_ref()
            .map(|a| DVec3::new(a[0], a[1], a[2]).normalize())
            .unwrap_or(DVec3::X);
        DQuat::from_rotation_arc(DVec3::X, axis)
    }
    fn xi(a: (&Self, &DQuat), b: (&Self, &DQuat), d: DVec3) -> f64 {
        let ai = inverse_shape_matrix(*a.1, a.0.semi_axes);
        let bi = inverse_shape_matrix(*b.1, b.0.semi_axes);
        perram_wertheim(DVec3::ZERO, ai, -d, bi).delta
    }
    fn narrowphase() -> Box<dyn Narrowphase<Space3>> {
        Box::new(PerramWertheim::new())
    }
    const ORIENTATION_PER_TRIAL: bool = false;
    fn degenerate(_a: (&Self, &DQuat), _b: (&Self, &DQuat), d: DVec3) -> bool {
        d.length_squared() < MIN_CENTER_DISTANCE * MIN_CENTER_DISTANCE
    }
}

/// A uniformly random rotation (Shoemake's method): uniform on SO(3), so the symmetry axis is
/// uniform on the sphere.
fn random_rotation(rng: &mut Xoshiro256PlusPlus) -> DQuat {
    let (u1, u2, u3) = (uniform(rng), uniform(rng), uniform(rng));
    let tau = std::f64::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    DQuat::from_xyzw(
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
        b * (tau * u3).cos(),
    )
    .normalize()
}
