//! `tumble contacts`: every contact of a scene's initial configuration, as JSON.

use crate::dimension::Dimension;
use crate::model::Simulation;
use serde_json::{json, Value};
use tumble_systems::error::SimError;
use tumble_systems::space::{Space, Vector};

fn vector<S: Space>(v: S::Vector) -> Value {
    json!((0..S::DIM).map(|k| v.get(k)).collect::<Vec<f64>>())
}

/// Contacts of the initial configuration with their geometry, forces and torques.
///
/// `kind` names the narrowphase's extra number (`d_ij` for spherocylinders).
pub fn initial_contacts<S: Dimension>(sim: &mut Simulation<S>) -> Result<Value, SimError> {
    sim.prepare()?;
    let state = &sim.state;
    let geom = state.geometry();
    let contacts: Vec<Value> = state
        .contacts
        .iter()
        .map(|c| {
            let (i, j) = (c.i as usize, c.j as usize);
            let point = geom.wrap(state.bodies.kin.pos[i] + c.arm_i).0;
            let torque_i = S::cross(c.arm_i, c.force);
            let torque_j = -S::cross(c.arm_j, c.force);
            let mut entry = json!({
                "i": i,
                "j": j,
                "xi": c.xi,
                "normal": vector::<S>(c.normal),
                "contact_point": vector::<S>(point),
                "arm_i": vector::<S>(c.arm_i),
                "arm_j": vector::<S>(c.arm_j),
                "force_on_i": vector::<S>(c.force),
                "force_on_j": vector::<S>(-c.force),
                "torque_on_i": torque_i,
                "torque_on_j": torque_j,
            });
            for (name, value) in S::contact_measures(c) {
                entry[name] = json!(value);
            }
            entry
        })
        .collect();
    Ok(json!({
        "particles": state.len(),
        "box": vector::<S>(geom.sides),
        "strain": geom.strain,
        "energy": state.totals.energy,
        "contacts": contacts,
    }))
}
