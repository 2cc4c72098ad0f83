//! What a trajectory file says before its first frame: its schemas and channels, and the
//! metadata that names its scene.

use super::{
    observables_schema, scene_update, state, RecordSpace, Shapes, OBSERVABLES_SCHEMA_NAME,
    OBSERVABLES_TOPIC, SCENE_TOPIC, STATE_TOPIC,
};
use crate::scene::Resolved;
use mcap::Writer;
use std::collections::BTreeMap;
use tumble_systems::system::State;

/// The schemas and channels of a trajectory (scene, observables with the time-series
/// `header`, state), in that order.
pub(super) fn add_channels<W: std::io::Write + std::io::Seek>(
    writer: &mut Writer<W>,
    header: &[&str],
) -> Result<(u16, u16, u16), mcap::McapError> {
    let none = BTreeMap::new();
    let schema = writer.add_schema(
        scene_update::SCHEMA_NAME,
        "jsonschema",
        scene_update::SCHEMA.trim_end().as_bytes(),
    )?;
    let scene = writer.add_channel(schema, SCENE_TOPIC, "json", &none)?;
    let schema = writer.add_schema(
        OBSERVABLES_SCHEMA_NAME,
        "jsonschema",
        observables_schema(header).as_bytes(),
    )?;
    let observables = writer.add_channel(schema, OBSERVABLES_TOPIC, "json", &none)?;
    let schema = writer.add_schema(
        state::SCHEMA_NAME,
        state::ENCODING,
        state::LAYOUT.as_bytes(),
    )?;
    let state_channel = writer.add_channel(schema, STATE_TOPIC, state::ENCODING, &none)?;

    Ok((scene, observables, state_channel))
}

/// The metadata `tumble.scene` of a trajectory: what the scene is and how it is recorded.
pub(super) fn scene_metadata<S: RecordSpace>(
    resolved: &Resolved,
    state: &State<S>,
    shapes: &Shapes,
    frame_every: u64,
) -> BTreeMap<String, String> {
    let scene_spec = &resolved.scene;
    let mut meta = BTreeMap::new();
    let mut put = |k: &str, v: String| {
        meta.insert(k.to_string(), v);
    };
    put("name", scene_spec.name.clone().unwrap_or_default());
    put("ron", resolved.to_ron());
    put("dimension", S::DIM.to_string());
    put("particles", state.len().to_string());
    put(
        "shape",
        match shapes {
            Shapes::Spherocylinders(_) => "spherocylinder",
            Shapes::Ellipsoids(_) => "ellipsoid",
        }
        .into(),
    );
    put("dt", format!("{:?}", resolved.dt()));
    put(
        "strain_rate",
        format!("{:?}", scene_spec.sim_box.strain_rate()),
    );
    put("steps", resolved.steps.to_string());
    put("sample_every_steps", resolved.sample_steps.to_string());
    put("frame_every_steps", frame_every.to_string());
    put(
        "log_time",
        "nanoseconds of simulated time, round(step * dt * 1e9): one time unit shows as one second"
            .into(),
    );
    put("tumble_version", env!("CARGO_PKG_VERSION").into());
    meta
}
