//! What a run writes at its end: `summary.json`, the observers' tables, and after a failure
//! `last_good_state.csv`.

use crate::model::Simulation;
use crate::scene::{Particles, Resolved};
use serde_json::{json, Map, Value};
use tumble_systems::observe::{Observer, Table};
use tumble_systems::space::{Space, Vector};

/// Shortest representation of a double that parses back to it: bit-exact numbers in text.
pub fn format_value(v: f64) -> String {
    format!("{v:?}")
}

/// A table as CSV, numbers with full round-trip precision.
pub fn table_csv(table: &Table) -> String {
    let mut out = table.columns.join(",");
    out.push('\n');
    for row in &table.rows {
        let cells: Vec<String> = row.iter().map(|v| format_value(*v)).collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

fn estimate_json(obs: &[Box<dyn Observer<impl Space>>], blocks: usize) -> Map<String, Value> {
    let mut out = Map::new();
    for o in obs {
        for e in o.summary(blocks) {
            out.insert(
                e.name.to_string(),
                json!({ "mean": finite_or_null(e.mean), "error": finite_or_null(e.error), "samples": e.samples }),
            );
        }
    }
    out
}

fn finite_or_null(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

/// Wall time and speed: of the segment just run (its own steps over its own time), and of
/// the whole run over all its segments.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Timing {
    /// First step of this segment.
    pub first_step: u64,
    /// Wall time of this segment (s).
    pub segment_seconds: f64,
    /// Wall time of the whole run, all segments (s).
    pub total_seconds: f64,
    /// Segments of the run, this one included.
    pub segments: u32,
}

/// The packing fraction the scene asked for (a bidisperse fill's `phi`, as written), if any.
fn requested_phi(resolved: &Resolved) -> Option<f64> {
    match resolved.scene.particles {
        Particles::Bidisperse { phi, .. } => Some(phi),
        Particles::Explicit { .. } => None,
    }
}

/// The summary of a finished run.
pub fn summarise<S: Space>(
    resolved: &Resolved,
    sim: &Simulation<S>,
    timing: Timing,
    samples: usize,
    warnings: Vec<Value>,
) -> Value {
    let scene = &resolved.scene;
    let n = sim.state.len();
    let geom = sim.state.geometry();
    let packing = sim.state.bodies.measure.iter().sum::<f64>() / geom.volume();
    let blocks = scene.run.blocks;
    let steps = resolved.steps;
    let steady_samples = if resolved.sample_steps > 0 {
        (resolved.discard_steps..=steps)
            .filter(|s| s % resolved.sample_steps == 0 || *s == steps)
            .count()
    } else {
        0
    };
    let segment_steps = steps - timing.first_step;
    let rate = segment_steps as f64 / timing.segment_seconds.max(1e-9);
    json!({
        "scene": scene.name,
        "dimension": S::DIM,
        "particles": n,
        "phi": requested_phi(resolved),
        "phi_realised": packing,
        "alpha": match &scene.particles {
            Particles::Bidisperse { shape, .. } | Particles::Explicit { shape, .. } => shape.alpha(),
        },
        "strain_rate": scene.sim_box.strain_rate(),
        "dt": resolved.dt(),
        "seed": scene.seed,
        "steps": steps,
        "strain": sim.state.strain(),
        "samples": samples,
        "steady_state": {
            "from_step": resolved.discard_steps,
            "from_strain": sim.state.strain_at(resolved.discard_steps),
            "samples": steady_samples,
            "blocks": blocks,
            "estimates": Value::Object(estimate_json(&sim.observers, blocks)),
        },
        "warnings": warnings,
        "performance": {
            "segments": timing.segments,
            "segment_first_step": timing.first_step,
            "segment_steps": segment_steps,
            "wall_seconds": timing.segment_seconds,
            "steps_per_second": rate,
            "particle_steps_per_second": rate * n as f64,
            "total_wall_seconds": timing.total_seconds,
            "threads": rayon::current_num_threads(),
            "neighbor_list_builds": sim.state.neighbors.builds,
            "neighbor_pairs": sim.state.neighbors.pairs.len(),
            // The pairs the force kernels read: the near list (within a tenth of the skin, by
            // bounding circles, or by spines for alpha >= 0.4).
            "near_pairs": sim.state.neighbors.near_pairs().len(),
            "contacts": sim.state.contacts.len(),
        },
    })
}

/// The particles of `sim` as CSV: index, species, position, axis.
pub fn last_good_state<S: Space>(sim: &Simulation<S>) -> String {
    let kin = &sim.state.bodies.kin;
    let mut out = String::new();
    let dims = ["x", "y", "z"];
    out.push_str("index,species");
    for d in dims.iter().take(S::DIM) {
        out.push_str(&format!(",{d}"));
    }
    for d in dims.iter().take(S::DIM) {
        out.push_str(&format!(",axis_{d}"));
    }
    out.push('\n');
    for k in 0..kin.pos.len() {
        out.push_str(&format!("{k},{:?}", sim.state.bodies.species[k]));
        let axis = S::axis(&kin.orient[k]);
        for d in 0..S::DIM {
            out.push_str(&format!(",{}", format_value(kin.pos[k].get(d))));
        }
        for d in 0..S::DIM {
            out.push_str(&format!(",{}", format_value(axis.get(d))));
        }
        out.push('\n');
    }
    out
}
