//! The `/scene` channel: `foxglove.SceneUpdate` messages in JSON for Foxglove's 3D panel.
//!
//! Each frame replaces two entities in frame `sim`: `particles` (spherocylinders as capsules,
//! a cylinder and two spheres each; ellipsoids as scaled spheres; colored by species) and `box`
//! (the outline of the periodic cell at that strain). 2D models are drawn in the z = 0 plane,
//! a spherocylinder as the capsule whose mid-plane section it is.
//!
//! The JSON is written by hand into a reused buffer: serde_json's `Value` trees cost an
//! allocation per number, and a frame of 1024 particles holds about 30 000 numbers. Numbers are
//! rounded to 1e-4, which is plenty for drawing and a third of the text of full precision;
//! the exact state is in the `/state` channel.

use super::{RecordSpace, Shapes};
use glam::{DQuat, DVec3};
use std::io::Write;
use tumble_systems::components::{Species, Spherocylinder};
use tumble_systems::space::Vector;
use tumble_systems::system::State;

/// The official JSON schema of `foxglove.SceneUpdate`, from the `@foxglove/schemas` package
/// (version 2.1.0, MIT license), serialised compactly.
pub const SCHEMA: &str = include_str!("schemas/foxglove.SceneUpdate.json");
/// Schema name.
pub const SCHEMA_NAME: &str = "foxglove.SceneUpdate";
/// Frame id of every entity.
pub const FRAME_ID: &str = "sim";

/// The color of a species as JSON (a colorblind-safe blue and orange).
fn color(s: Species) -> &'static [u8] {
    match s {
        Species::Small => br#"{"r":0.25,"g":0.5,"b":0.8,"a":1}"#,
        Species::Big => br#"{"r":0.95,"g":0.6,"b":0.15,"a":1}"#,
    }
}

/// The color of the box outline as JSON.
const BOX_COLOR: &[u8] = br#"{"r":0.6,"g":0.6,"b":0.6,"a":1}"#;

/// Largest magnitude written in fixed point; larger (never in a sane state) falls back to
/// the shortest round-trip form.
const FIXED_LIMIT: f64 = 1e12;

/// Writes a number as JSON rounded to 1e-4 (a ten-thousandth of a particle diameter: plenty
/// for drawing, and a third of the text of full precision); non-finite values (never in a
/// valid state) become 0, since JSON has no NaN. Fixed point by hand, because float
/// formatting was most of the cost of a frame; the integer part by `itoa`, a quarter of a
/// frame's cost through `write!`.
fn num(out: &mut Vec<u8>, x: f64) {
    if !x.is_finite() {
        out.push(b'0');
        return;
    }
    if x.abs() >= FIXED_LIMIT {
        let _ = write!(out, "{x:?}");
        return;
    }
    let v = (x * 1e4).round() as i64;
    if v < 0 {
        out.push(b'-');
    }
    let v = v.unsigned_abs();
    let (int, mut frac) = (v / 10_000, v % 10_000);
    out.extend_from_slice(itoa::Buffer::new().format(int).as_bytes());
    if frac != 0 {
        out.push(b'.');
        let mut digits = 4;
        while frac % 10 == 0 {
            frac /= 10;
            digits -= 1;
        }
        let mut buf = [b'0'; 4];
        for d in (0..digits).rev() {
            buf[d] = b'0' + (frac % 10) as u8;
            frac /= 10;
        }
        out.extend_from_slice(&buf[..digits]);
    }
}

fn vec3(out: &mut Vec<u8>, v: DVec3) {
    out.extend_from_slice(b"{\"x\":");
    num(out, v.x);
    out.extend_from_slice(b",\"y\":");
    num(out, v.y);
    out.extend_from_slice(b",\"z\":");
    num(out, v.z);
    out.push(b'}');
}

fn pose(out: &mut Vec<u8>, p: DVec3, q: DQuat) {
    out.extend_from_slice(b"\"pose\":{\"position\":");
    vec3(out, p);
    out.extend_from_slice(b",\"orientation\":{\"x\":");
    num(out, q.x);
    out.extend_from_slice(b",\"y\":");
    num(out, q.y);
    out.extend_from_slice(b",\"z\":");
    num(out, q.z);
    out.extend_from_slice(b",\"w\":");
    num(out, q.w);
    out.extend_from_slice(b"}}");
}

/// A sphere (or ellipsoid, with unequal `size`) primitive.
fn sphere(out: &mut Vec<u8>, p: DVec3, q: DQuat, size: DVec3, c: &[u8]) {
    out.push(b'{');
    pose(out, p, q);
    out.extend_from_slice(b",\"size\":");
    vec3(out, size);
    out.extend_from_slice(b",\"color\":");
    out.extend_from_slice(c);
    out.push(b'}');
}

/// Opens an entity: everything before its primitive arrays. Every array the schema requires is
/// written by [`close_entity`] or by the caller.
fn open_entity(out: &mut Vec<u8>, sec: u64, nsec: u64, id: &str, metadata: &[(&str, String)]) {
    let _ = write!(
        out,
        "{{\"timestamp\":{{\"sec\":{sec},\"nsec\":{nsec}}},\"frame_id\":\"{FRAME_ID}\",\"id\":\"{id}\",\
         \"lifetime\":{{\"sec\":0,\"nsec\":0}},\"frame_locked\":false,\"metadata\":["
    );
    for (k, (key, value)) in metadata.iter().enumerate() {
        if k > 0 {
            out.push(b',');
        }
        let _ = write!(out, "{{\"key\":\"{key}\",\"value\":\"{value}\"}}");
    }
    out.extend_from_slice(
        b"],\"arrows\":[],\"cubes\":[],\"triangles\":[],\"texts\":[],\"models\":[]",
    );
}

/// Writes the SceneUpdate of `state` into `out` (cleared first); `log_time` is in ns.
pub fn encode<S: RecordSpace>(state: &State<S>, shapes: &Shapes, log_time: u64, out: &mut Vec<u8>) {
    let (sec, nsec) = (log_time / 1_000_000_000, log_time % 1_000_000_000);
    out.clear();
    out.extend_from_slice(b"{\"deletions\":[],\"entities\":[");
    open_entity(
        out,
        sec,
        nsec,
        "particles",
        &[
            ("step", state.clock.step.to_string()),
            ("strain", format!("{:?}", state.strain())),
        ],
    );
    out.extend_from_slice(b",\"lines\":[],\"spheres\":[");
    spheres(state, shapes, out);
    out.extend_from_slice(b"],\"cylinders\":[");
    if let Shapes::Spherocylinders(v) = shapes {
        cylinders(state, v, out);
    }
    out.extend_from_slice(b"]},");
    box_entity(state, sec, nsec, out);
}

/// A vector of the state's space as a 3D one (z = 0 in 2D).
fn lift<S: RecordSpace>(v: S::Vector) -> DVec3 {
    let mut r = DVec3::ZERO;
    for k in 0..S::DIM {
        r[k] = v.get(k);
    }
    r
}

/// The spheres of the particles: two caps per spherocylinder (one for a disk), one scaled
/// sphere per ellipsoid.
fn spheres<S: RecordSpace>(state: &State<S>, shapes: &Shapes, out: &mut Vec<u8>) {
    let kin = &state.bodies.kin;
    let species = &state.bodies.species;
    let mut first = true;
    let mut comma = |out: &mut Vec<u8>| {
        if !first {
            out.push(b',');
        }
        first = false;
    };
    match shapes {
        Shapes::Spherocylinders(v) => {
            for (k, sc) in v.iter().enumerate() {
                let c = lift::<S>(kin.pos[k]);
                let axis = lift::<S>(S::axis(&kin.orient[k]));
                let d = DVec3::splat(sc.diameter);
                let half = axis * (0.5 * sc.spine_length);
                // Caps are round: the identity orientation is shorter to write.
                let q = DQuat::IDENTITY;
                comma(out);
                sphere(out, c + half, q, d, color(species[k]));
                if sc.spine_length > 0.0 {
                    out.push(b',');
                    sphere(out, c - half, q, d, color(species[k]));
                }
            }
        }
        Shapes::Ellipsoids(v) => {
            for (k, e) in v.iter().enumerate() {
                comma(out);
                sphere(
                    out,
                    lift::<S>(kin.pos[k]),
                    S::quaternion(&kin.orient[k]),
                    e.semi_axes * 2.0,
                    color(species[k]),
                );
            }
        }
    }
}

/// The cylinders of the spherocylinders' spines (none for disks).
fn cylinders<S: RecordSpace>(state: &State<S>, shapes: &[Spherocylinder], out: &mut Vec<u8>) {
    let kin = &state.bodies.kin;
    let species = &state.bodies.species;
    // A cylinder's axis is its local z; turning z onto body x lines it up with the body axis.
    let z_to_x = DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2);
    let mut first = true;
    for (k, sc) in shapes.iter().enumerate() {
        if sc.spine_length <= 0.0 {
            continue;
        }
        if !first {
            out.push(b',');
        }
        first = false;
        let q = S::quaternion(&kin.orient[k]) * z_to_x;
        out.push(b'{');
        pose(out, lift::<S>(kin.pos[k]), q);
        out.extend_from_slice(b",\"size\":");
        vec3(out, DVec3::new(sc.diameter, sc.diameter, sc.spine_length));
        out.extend_from_slice(b",\"bottom_scale\":1,\"top_scale\":1,\"color\":");
        out.extend_from_slice(color(species[k]));
        out.push(b'}');
    }
}

/// The box entity: the primary cell, a rectangle (2D) or cuboid (3D) centred on the origin.
fn box_entity<S: RecordSpace>(state: &State<S>, sec: u64, nsec: u64, out: &mut Vec<u8>) {
    open_entity(out, sec, nsec, "box", &[]);
    out.extend_from_slice(b",\"spheres\":[],\"cylinders\":[],\"lines\":[{\"type\":");
    let h = lift::<S>(state.geometry().sides) * 0.5;
    let (line_type, corners) = S::box_outline(h);
    out.push(line_type);
    out.push(b',');
    pose(out, DVec3::ZERO, DQuat::IDENTITY);
    out.extend_from_slice(b",\"thickness\":2,\"scale_invariant\":true,\"points\":[");
    for (k, p) in corners.iter().enumerate() {
        if k > 0 {
            out.push(b',');
        }
        vec3(out, *p);
    }
    out.extend_from_slice(b"],\"color\":");
    out.extend_from_slice(BOX_COLOR);
    out.extend_from_slice(b",\"colors\":[],\"indices\":[]}]}]}");
}

#[cfg(test)]
mod tests {
    use super::num;

    fn text(x: f64) -> String {
        let mut out = Vec::new();
        num(&mut out, x);
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn numbers_are_json_rounded_to_a_ten_thousandth() {
        assert_eq!(text(0.0), "0");
        assert_eq!(text(-0.0), "0");
        assert_eq!(text(-0.00004), "0");
        assert_eq!(text(1.0), "1");
        assert_eq!(text(-2.5), "-2.5");
        assert_eq!(text(0.61237244), "0.6124");
        assert_eq!(text(-0.00006), "-0.0001");
        assert_eq!(text(12345.06789), "12345.0679");
        assert_eq!(text(0.0102), "0.0102");
        assert_eq!(text(f64::NAN), "0");
        assert_eq!(text(3e13), "30000000000000.0");
        for x in [0.0102, -7.3, 1234.5678, -0.0005] {
            let back: f64 = text(x).parse().unwrap();
            assert!((back - x).abs() <= 0.5e-4 + 1e-12, "{x}");
        }
    }
}
