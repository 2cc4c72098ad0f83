//! The file format: a fixed header (magic, version, payload length, checksum) over a JSON
//! payload, and the checks a payload passes before anything of it is applied.

use super::parts::check_kinematics;
use super::{
    rows_before, Checkpoint, CheckpointError, HEADER_BYTES, MAGIC, OLDEST_VERSION, VERSION,
};
use crate::model::Simulation;
use crate::scene::Resolved;
use tumble_systems::space::Space;

/// FNV-1a, 64 bits: a checksum that catches flipped bits and truncation (not tampering).
pub fn fnv1a64(data: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in data {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The bytes of a checkpoint file.
pub fn encode<S: Space>(cp: &Checkpoint<S>) -> Vec<u8> {
    let payload = serde_json::to_vec(cp).expect("a checkpoint serialises");
    let mut out = Vec::with_capacity(HEADER_BYTES + payload.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&fnv1a64(&payload).to_le_bytes());
    out.extend_from_slice(&payload);
    out
}

/// Reads and checks a checkpoint for `sim` (built from `resolved`, whose text is
/// `scene_text`), without applying it.
pub fn decode<S: Space>(
    bytes: &[u8],
    resolved: &Resolved,
    scene_text: &str,
    sim: &Simulation<S>,
) -> Result<Checkpoint<S>, CheckpointError> {
    if bytes.len() < HEADER_BYTES {
        return Err(CheckpointError::Unreadable(format!(
            "truncated: {} bytes, shorter than the {HEADER_BYTES}-byte header",
            bytes.len()
        )));
    }
    if &bytes[..8] != MAGIC {
        return Err(CheckpointError::Unreadable(
            "not a tumble checkpoint (wrong magic)".into(),
        ));
    }
    let u32_at =
        |o: usize| u32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    let u64_at = |o: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&bytes[o..o + 8]);
        u64::from_le_bytes(b)
    };
    let version = u32_at(8);
    if !(OLDEST_VERSION..=VERSION).contains(&version) {
        return Err(CheckpointError::Unreadable(format!(
            "checkpoint format version {version}; this build reads versions {OLDEST_VERSION} to {VERSION} (written by a newer tumble? resume with that one)"
        )));
    }
    let len = u64_at(16);
    let payload = &bytes[HEADER_BYTES..];
    if payload.len() as u64 != len {
        return Err(CheckpointError::Unreadable(format!(
            "truncated or padded: the header announces {len} bytes of payload, the file has {}",
            payload.len()
        )));
    }
    let sum = fnv1a64(payload);
    if sum != u64_at(24) {
        return Err(CheckpointError::Unreadable(format!(
            "corrupt: checksum {sum:016x} does not match the recorded {:016x}",
            u64_at(24)
        )));
    }
    let cp: Checkpoint<S> = serde_json::from_slice(payload).map_err(|e| {
        CheckpointError::Unreadable(format!(
            "unreadable payload (checksum fine, so written by another build?): {e}"
        ))
    })?;
    validate(&cp, resolved, scene_text, sim)?;
    Ok(cp)
}

fn validate<S: Space>(
    cp: &Checkpoint<S>,
    resolved: &Resolved,
    scene_text: &str,
    sim: &Simulation<S>,
) -> Result<(), CheckpointError> {
    let n = sim.state.len();
    if cp.dim != S::DIM {
        return Err(CheckpointError::Mismatch(format!(
            "a {}D checkpoint for a {}D scene",
            cp.dim,
            S::DIM
        )));
    }
    if cp.particles != n {
        return Err(CheckpointError::Mismatch(format!(
            "a checkpoint of {} particles for a scene of {n}",
            cp.particles
        )));
    }
    if cp.scene != scene_text {
        return Err(CheckpointError::Mismatch(
            "the checkpoint belongs to another scene: its resolved scene differs from scene.resolved.ron (edited since the run started?)"
                .into(),
        ));
    }
    if cp.steps != resolved.steps || cp.step > resolved.steps {
        return Err(CheckpointError::Mismatch(format!(
            "step {} of a {}-step run does not fit this {}-step run",
            cp.step, cp.steps, resolved.steps
        )));
    }
    let (rows, _) = rows_before(resolved, cp.step);
    if cp.samples != rows {
        return Err(CheckpointError::Mismatch(format!(
            "{} time-series rows recorded, but {rows} are written before step {}",
            cp.samples, cp.step
        )));
    }
    if !(cp.wall_seconds.is_finite() && cp.wall_seconds >= 0.0) || cp.run_segments == 0 {
        return Err(CheckpointError::Mismatch(format!(
            "wall time {} s over {} segments is not a run's",
            cp.wall_seconds, cp.run_segments
        )));
    }
    check_kinematics(&cp.kinematics, "kinematics", n)?;
    if let Some(k) = &cp.integrator {
        check_kinematics(k, "integrator state", n)?;
        if k.pos != cp.kinematics.pos || k.orient != cp.kinematics.orient {
            return Err(CheckpointError::Mismatch(
                "the integrator's state belongs to another configuration than the particles'"
                    .into(),
            ));
        }
    }
    if cp.observers.len() != sim.observers.len() {
        return Err(CheckpointError::Mismatch(format!(
            "{} observers saved, the scene has {}",
            cp.observers.len(),
            sim.observers.len()
        )));
    }
    for (saved, o) in cp.observers.iter().zip(&sim.observers) {
        if saved.name != o.name() {
            return Err(CheckpointError::Mismatch(format!(
                "observer {} saved where the scene has {}",
                saved.name,
                o.name()
            )));
        }
    }
    Ok(())
}
