//! The `/scene` channel: `foxglove.SceneUpdate` messages in JSON for Foxglove's 3D panel.
//!
//! Each frame replaces two entities in frame `sim`: `particles` (spherocylinders as capsules,
//! a cylinder and two spheres each; ellipsoids as scaled spheres; colored by species) and `box`
//! (the outline of the periodic cell at that strain). 2D models are drawn in the z = 0 plane,
//! a spherocylinder as the capsule whose mid-plane section it is.
//!
//! The JSON is written by hand into a reused buffer: serde_json's `Value` trees cost an
//! allocation per number, and a frame of 1024 particles holds about 30 000 numbers. Numbers are
//! written at single precision, which is plenty for drawing and halves the text; the exact
//! state is in the `/state` channel.

use super::{RecordSpace, Shapes};
use glam::{DQuat, DVec3};
use std::io::Write;
use tumble_systems::components::Species;
use tumble_systems::space::Vector;
use tumble_systems::system::State;

/// The official JSON schema of `foxglove.SceneUpdate`, from the `@foxglove/schemas` package
/// (version 2.1.0, MIT license), serialised compactly.
pub const SCHEMA: &str = include_str!("schemas/foxglove.SceneUpdate.json");
/// Schema name.
pub const SCHEMA_NAME: &str = "foxglove.SceneUpdate";
/// Frame id of every entity.
pub const FRAME_ID: &str = "sim";

/// RGBA of a species (a colorblind-safe blue and orange).
fn color(s: Species) -> [f32; 4] {
    match s {
        Species::Small => [0.25, 0.5, 0.8, 1.0],
        Species::Big => [0.95, 0.6, 0.15, 1.0],
    }
}

/// Writes a number as JSON at single precision; non-finite values (never in a valid state)
/// become 0, since JSON has no NaN.
fn num(out: &mut Vec<u8>, x: f64) {
    let f = x as f32;
    if !f.is_finite() || f == 0.0 {
        out.push(b'0');
    } else if f.abs() < 1e-4 || f.abs() >= 1e7 {
        let _ = write!(out, "{f:e}");
    } else {
        let _ = write!(out, "{f}");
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

fn rgba(out: &mut Vec<u8>, c: [f32; 4]) {
    let _ = write!(
        out,
        "{{\"r\":{},\"g\":{},\"b\":{},\"a\":{}}}",
        c[0], c[1], c[2], c[3]
    );
}

/// A sphere (or ellipsoid, with unequal `size`) primitive.
fn sphere(out: &mut Vec<u8>, p: DVec3, q: DQuat, size: DVec3, c: [f32; 4]) {
    out.push(b'{');
    pose(out, p, q);
    out.extend_from_slice(b",\"size\":");
    vec3(out, size);
    out.extend_from_slice(b",\"color\":");
    rgba(out, c);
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
    let kin = &state.bodies.kin;
    let species = &state.bodies.species;
    let lift = |v: S::Vector| {
        let mut r = DVec3::ZERO;
        for k in 0..S::DIM {
            r[k] = v.get(k);
        }
        r
    };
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
    // A cylinder's axis is its local z; turning z onto body x lines it up with the body axis.
    let z_to_x = DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2);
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
                let c = lift(kin.pos[k]);
                let axis = lift(S::axis(&kin.orient[k]));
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
                    lift(kin.pos[k]),
                    S::quaternion(&kin.orient[k]),
                    e.semi_axes * 2.0,
                    color(species[k]),
                );
            }
        }
    }
    out.extend_from_slice(b"],\"cylinders\":[");
    if let Shapes::Spherocylinders(v) = shapes {
        let mut first = true;
        for (k, sc) in v.iter().enumerate() {
            if sc.spine_length <= 0.0 {
                continue;
            }
            if !first {
                out.push(b',');
            }
            first = false;
            let q = S::quaternion(&kin.orient[k]) * z_to_x;
            out.push(b'{');
            pose(out, lift(kin.pos[k]), q);
            out.extend_from_slice(b",\"size\":");
            vec3(out, DVec3::new(sc.diameter, sc.diameter, sc.spine_length));
            out.extend_from_slice(b",\"bottom_scale\":1,\"top_scale\":1,\"color\":");
            rgba(out, color(species[k]));
            out.push(b'}');
        }
    }
    out.extend_from_slice(b"]},");

    // The box: the primary cell, a rectangle (2D) or cuboid (3D) centred on the origin.
    open_entity(out, sec, nsec, "box", &[]);
    out.extend_from_slice(b",\"spheres\":[],\"cylinders\":[],\"lines\":[{\"type\":");
    let h = lift(state.geometry().sides) * 0.5;
    let corners: Vec<DVec3> = if S::DIM == 2 {
        out.push(b'1'); // LINE_LOOP
        vec![
            DVec3::new(-h.x, -h.y, 0.0),
            DVec3::new(h.x, -h.y, 0.0),
            DVec3::new(h.x, h.y, 0.0),
            DVec3::new(-h.x, h.y, 0.0),
        ]
    } else {
        out.push(b'2'); // LINE_LIST: 12 edges, each a pair of points
        let mut pts = Vec::with_capacity(24);
        let c = |i: u32| {
            DVec3::new(
                if i & 1 == 0 { -h.x } else { h.x },
                if i & 2 == 0 { -h.y } else { h.y },
                if i & 4 == 0 { -h.z } else { h.z },
            )
        };
        for i in 0..8u32 {
            for bit in [1u32, 2, 4] {
                if i & bit == 0 {
                    pts.push(c(i));
                    pts.push(c(i | bit));
                }
            }
        }
        pts
    };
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
    rgba(out, [0.6, 0.6, 0.6, 1.0]);
    out.extend_from_slice(b",\"colors\":[],\"indices\":[]}]}]}");
}
