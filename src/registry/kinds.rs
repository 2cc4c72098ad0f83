//! The box kinds and particle kinds a scene may name: their entries in the registry's
//! listing (the scene enums they describe are in [`crate::scene`]; a test checks that the two
//! name the same variants).

/// A box kind or particle kind: its scene syntax and what it is.
#[derive(Clone, Copy, Debug)]
pub struct Kind {
    /// The variant name a scene writes.
    pub name: &'static str,
    /// How a scene writes it, defaults shown.
    pub example: &'static str,
    /// One line of help.
    pub help: &'static str,
}

/// The boxes (scene field `box`, [`crate::scene::BoxSpec`]).
pub const BOXES: &[Kind] = &[
    Kind {
        name: "LeesEdwards",
        example: "LeesEdwards(strain_rate: r)",
        help: "simple shear, flow x, gradient y",
    },
    Kind {
        name: "PureShear",
        example: "PureShear(strain_rate: r, aspect: 8.0)",
        help: "deforming box, x expands, y compresses (2D)",
    },
    Kind {
        name: "Still",
        example: "Still",
        help: "periodic, no flow",
    },
];

/// The particle shapes (`shape` of the scene field `particles`, [`crate::scene::ShapeSpec`]).
pub const SHAPES: &[Kind] = &[
    Kind {
        name: "Spherocylinder",
        example: "Spherocylinder(alpha: 1.0)",
        help: "2D spherocylinder, spine length alpha D",
    },
    Kind {
        name: "Ellipsoid",
        example: "Ellipsoid(alpha: 0.2)",
        help: "3D prolate ellipsoid of revolution, axis ratio 1 + alpha",
    },
];

/// The ways of placing particles (scene field `particles`, [`crate::scene::Particles`]).
pub const PARTICLES: &[Kind] = &[
    Kind {
        name: "Bidisperse",
        example: "Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 1024, phi: 0.84, size_ratio: 1.4)",
        help: "equal numbers of small and big particles at random, box from phi (cubic in 3D)",
    },
    Kind {
        name: "Explicit",
        example: "Explicit(shape: ..., box_size: [Lx, Ly], particles: [(size: Small, position: [x, y], angle: 0.0), ...])",
        help: "particles placed one by one; in 3D `axis: [ax, ay, az]` instead of `angle`",
    },
];

/// How a bidisperse fill starts (`start`, [`crate::scene::Start`]).
pub const STARTS: &[Kind] = &[
    Kind {
        name: "Compressed",
        example: "Compressed",
        help: "the default: placed apart, compressed to phi with FIRE; seconds at N = 1024",
    },
    Kind {
        name: "Overlapping",
        example: "Overlapping",
        help: "drawn at phi directly, overlapping; the dynamics removes the overlaps",
    },
];
