#![doc = include_str!("state_layout.md")]

use super::{RecordSpace, Shapes};
use tumble_systems::components::Species;
use tumble_systems::space::Vector;
use tumble_systems::system::State;

/// Message encoding (and schema encoding) of the state channel.
pub const ENCODING: &str = "tumble.state.v1";
/// Schema name of the state channel.
pub const SCHEMA_NAME: &str = "tumble.State";
/// The layout, stored as the schema data so that a file describes itself.
pub const LAYOUT: &str = include_str!("state_layout.md");
/// First bytes of every state message.
pub const MAGIC: &[u8; 4] = b"TMBS";
/// Layout version written in the header.
pub const VERSION: u16 = 1;
/// Header length in bytes.
pub const HEADER_BYTES: usize = 72;

/// Shape code for spherocylinders.
pub const SHAPE_SPHEROCYLINDER: u8 = 1;
/// Shape code for ellipsoids.
pub const SHAPE_ELLIPSOID: u8 = 2;

fn f64s(out: &mut Vec<u8>, values: impl IntoIterator<Item = f64>) {
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// Appends the state message of `state` to `out` (cleared first).
pub fn encode<S: RecordSpace>(state: &State<S>, shapes: &Shapes, out: &mut Vec<u8>) {
    let kin = &state.bodies.kin;
    let n = kin.pos.len();
    let dim = S::DIM;
    let (code, s) = match shapes {
        Shapes::Spherocylinders(_) => (SHAPE_SPHEROCYLINDER, 2),
        Shapes::Ellipsoids(_) => (SHAPE_ELLIPSOID, 3),
    };
    let words = 2 * dim + S::ORIENTATION_WORDS + S::ANGULAR_WORDS + s;
    out.clear();
    out.reserve(HEADER_BYTES + 8 * n * words + n);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.push(dim as u8);
    out.push(code);
    out.extend_from_slice(&(n as u32).to_le_bytes());
    out.extend_from_slice(&[
        S::ORIENTATION_WORDS as u8,
        S::ANGULAR_WORDS as u8,
        s as u8,
        0,
    ]);
    out.extend_from_slice(&state.clock.step.to_le_bytes());
    let geom = state.geometry();
    let mut sides = [0.0; 3];
    for (k, side) in sides.iter_mut().enumerate().take(dim) {
        *side = geom.sides.get(k);
    }
    f64s(
        out,
        [state.clock.time(), state.strain(), geom.le_offset]
            .into_iter()
            .chain(sides),
    );
    debug_assert_eq!(out.len(), HEADER_BYTES);
    for p in &kin.pos {
        f64s(out, (0..dim).map(|k| p.get(k)));
    }
    let mut words = [0.0; 4];
    for q in &kin.orient {
        S::orientation_words(q, &mut words);
        f64s(out, words[..S::ORIENTATION_WORDS].iter().copied());
    }
    for v in &kin.vel {
        f64s(out, (0..dim).map(|k| v.get(k)));
    }
    for w in &kin.omega {
        S::angular_words(*w, &mut words);
        f64s(out, words[..S::ANGULAR_WORDS].iter().copied());
    }
    match shapes {
        Shapes::Spherocylinders(v) => {
            f64s(out, v.iter().flat_map(|c| [c.diameter, c.spine_length]))
        }
        Shapes::Ellipsoids(v) => f64s(out, v.iter().flat_map(|e| e.semi_axes.to_array())),
    }
    out.extend(state.bodies.species.iter().map(|s| match s {
        Species::Small => 0u8,
        Species::Big => 1u8,
    }));
}

/// A decoded state message: particle-major arrays as in the layout.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// 2 or 3.
    pub dim: usize,
    /// [`SHAPE_SPHEROCYLINDER`] or [`SHAPE_ELLIPSOID`].
    pub shape: u8,
    /// Number of particles.
    pub n: usize,
    /// Step.
    pub step: u64,
    /// Time.
    pub time: f64,
    /// Strain.
    pub strain: f64,
    /// Lees-Edwards offset.
    pub le_offset: f64,
    /// Box sides (third 0 in 2D).
    pub sides: [f64; 3],
    /// Orientation words per particle.
    pub orientation_words: usize,
    /// Angular-velocity words per particle.
    pub angular_words: usize,
    /// Size words per particle.
    pub size_words: usize,
    /// Positions, `n × dim`.
    pub position: Vec<f64>,
    /// Orientations, `n × orientation_words`.
    pub orientation: Vec<f64>,
    /// Velocities, `n × dim`.
    pub velocity: Vec<f64>,
    /// Angular velocities, `n × angular_words`.
    pub angular_velocity: Vec<f64>,
    /// Sizes, `n × size_words`.
    pub size: Vec<f64>,
    /// Species codes (0 small, 1 big).
    pub species: Vec<u8>,
}

/// Strain stored in a state message's header, without decoding the arrays.
pub fn peek_strain(data: &[u8]) -> Option<(u64, f64)> {
    if data.len() < HEADER_BYTES || &data[..4] != MAGIC {
        return None;
    }
    let step = u64::from_le_bytes(data[16..24].try_into().ok()?);
    let strain = f64::from_le_bytes(data[32..40].try_into().ok()?);
    Some((step, strain))
}

/// Why a state message cannot be decoded.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum MalformedFrame {
    /// Shorter than the header.
    #[error("a state message is at least {HEADER_BYTES} bytes, this one has {0}")]
    Short(usize),
    /// Not a state message.
    #[error("not a state message (magic is not TMBS)")]
    Magic,
    /// A layout version this build does not read.
    #[error("state layout version {0}; this build reads version {VERSION}")]
    Version(u16),
    /// A length that does not fit its header.
    #[error("a state message of {particles} particles with {words} words each is {expected} bytes, this one has {found}")]
    Length {
        /// Particles the header announces.
        particles: usize,
        /// Words per particle.
        words: usize,
        /// The length they make.
        expected: usize,
        /// The message's length.
        found: usize,
    },
}

/// Decodes a state message; says what is wrong with a malformed one.
pub fn decode(data: &[u8]) -> Result<Frame, MalformedFrame> {
    if data.len() < HEADER_BYTES {
        return Err(MalformedFrame::Short(data.len()));
    }
    if &data[..4] != MAGIC {
        return Err(MalformedFrame::Magic);
    }
    let u16_at = |o: usize| u16::from_le_bytes([data[o], data[o + 1]]);
    let u32_at = |o: usize| u32::from_le_bytes(data[o..o + 4].try_into().expect("4 bytes"));
    let f64_at = |o: usize| f64::from_le_bytes(data[o..o + 8].try_into().expect("8 bytes"));
    let version = u16_at(4);
    if version != VERSION {
        return Err(MalformedFrame::Version(version));
    }
    let dim = data[6] as usize;
    let shape = data[7];
    let n = u32_at(8) as usize;
    let (q, w, s) = (data[12] as usize, data[13] as usize, data[14] as usize);
    let words = 2 * dim + q + w + s;
    let expected = HEADER_BYTES + 8 * n * words + n;
    if data.len() != expected {
        return Err(MalformedFrame::Length {
            particles: n,
            words,
            expected,
            found: data.len(),
        });
    }
    let mut at = HEADER_BYTES;
    let mut take = |count: usize| -> Vec<f64> {
        let v = (0..count).map(|k| f64_at(at + 8 * k)).collect();
        at += 8 * count;
        v
    };
    let position = take(n * dim);
    let orientation = take(n * q);
    let velocity = take(n * dim);
    let angular_velocity = take(n * w);
    let size = take(n * s);
    Ok(Frame {
        dim,
        shape,
        n,
        step: u64::from_le_bytes(data[16..24].try_into().expect("8 bytes")),
        time: f64_at(24),
        strain: f64_at(32),
        le_offset: f64_at(40),
        sides: [f64_at(48), f64_at(56), f64_at(64)],
        orientation_words: q,
        angular_words: w,
        size_words: s,
        position,
        orientation,
        velocity,
        angular_velocity,
        size,
        species: data[expected - n..].to_vec(),
    })
}
