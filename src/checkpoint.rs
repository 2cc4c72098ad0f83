//! Checkpoints: everything a stopped run needs to continue bit for bit, in one file.
//!
//! File layout (little-endian):
//!
//! | offset | bytes | field                                                  |
//! |-------:|------:|--------------------------------------------------------|
//! |      0 |     8 | magic `TUMBLECK`                                        |
//! |      8 |     4 | format version, 2 (version 1 is read too)               |
//! |     12 |     4 | reserved, 0                                             |
//! |     16 |     8 | payload length in bytes                                 |
//! |     24 |     8 | FNV-1a 64 of the payload                                |
//! |     32 |     … | payload: JSON ([`Checkpoint`])                          |
//!
//! JSON keeps the file readable and versionable; doubles are written in their shortest
//! round-trip form and parsed back exactly (serde_json's `float_roundtrip`), so kinematics
//! come back bit for bit. Observer series are stored as the bit patterns of their doubles,
//! which holds any value (a NaN sample included).
//!
//! A checkpoint is taken at a step boundary: after the move to step `step`, before that
//! step is prepared and sampled. The step counter gives the time, the strain and the box.
//! The neighbor list is not saved: contacts come from actual distances and candidate pairs
//! are kept sorted, so any valid list gives the same contacts in the same order.
//!
//! [`decode`] checks the magic, version, length and checksum, then every field against the
//! simulation it is meant for (particle count, dimension, lengths, finite numbers, unit axes,
//! the step within the run, the scene text), before anything is applied: a corrupt or
//! truncated file is refused with a message, never half loaded.
//!
//! Version 2 adds what the driver carries across segments: the wall time spent so far
//! (`wall_seconds`), the number of segments (`run_segments`) and the deep overlaps seen
//! (`overlaps`). A version-1 file lacks them and is read with zero wall time, one segment and
//! no overlaps; the summary of a run resumed from one then counts wall time from there on.

use crate::health::OverlapWatch;
use crate::model::Simulation;
use crate::scene::Resolved;
use serde::{Deserialize, Serialize};
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use tumble_systems::bodies::Kinematics;
use tumble_systems::forces::WarmStarts;
use tumble_systems::space::{Angular, Space, Vector};

/// First bytes of every checkpoint file.
pub const MAGIC: &[u8; 8] = b"TUMBLECK";
/// Format version written.
pub const VERSION: u32 = 2;
/// Oldest format version read.
pub const OLDEST_VERSION: u32 = 1;
/// Length of the fixed header.
pub const HEADER_BYTES: usize = 32;
/// Checkpoints kept in an output folder; older ones are removed after a new one is written.
pub const KEEP: usize = 2;
/// Largest checkpoint file read (a sanity bound against a hostile path, far above any run
/// this engine can hold in memory).
pub const MAX_BYTES: u64 = 64 << 30;

/// FNV-1a, 64 bits: a checksum that catches flipped bits and truncation (not tampering).
pub fn fnv1a64(data: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in data {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Particle kinematics as saved.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, bound(serialize = "", deserialize = ""))]
pub struct SavedKinematics<S: Space> {
    /// Positions.
    pub pos: Vec<S::Vector>,
    /// Orientations (2D: the unwrapped angle and the unit axis, both as the engine has them).
    pub orient: Vec<S::Orientation>,
    /// Velocities.
    pub vel: Vec<S::Vector>,
    /// Angular velocities.
    pub omega: Vec<S::Angular>,
}

impl<S: Space> SavedKinematics<S> {
    fn of(k: &Kinematics<S>) -> Self {
        SavedKinematics {
            pos: k.pos.clone(),
            orient: k.orient.clone(),
            vel: k.vel.clone(),
            omega: k.omega.clone(),
        }
    }
    fn into_kinematics(self) -> Kinematics<S> {
        Kinematics {
            pos: self.pos,
            orient: self.orient,
            vel: self.vel,
            omega: self.omega,
        }
    }
    fn check(&self, what: &str, n: usize) -> Result<(), String> {
        let lens = [
            self.pos.len(),
            self.orient.len(),
            self.vel.len(),
            self.omega.len(),
        ];
        if lens.iter().any(|l| *l != n) {
            return Err(format!(
                "{what}: positions, orientations, velocities and angular velocities number {lens:?}, the scene has {n} particles"
            ));
        }
        for k in 0..n {
            if !self.pos[k].is_finite()
                || !self.vel[k].is_finite()
                || !Angular::is_finite(self.omega[k])
                || !S::orientation_is_finite(&self.orient[k])
            {
                return Err(format!(
                    "{what}: particle {k} has a number that is not finite"
                ));
            }
            let axis = S::axis(&self.orient[k]).length_squared();
            if (axis - 1.0).abs() > 1e-6 {
                return Err(format!(
                    "{what}: particle {k} has an orientation that is not a unit rotation (|axis|^2 = {axis})"
                ));
            }
        }
        Ok(())
    }
}

/// Warm starts as saved: pairs and one value each.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SavedWarmStarts {
    /// Pairs `(i, j)`, sorted.
    pub pairs: Vec<(u32, u32)>,
    /// One start per pair.
    pub values: Vec<f64>,
}

/// One observer's accumulated samples.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SavedObserver {
    /// The observer's scene name.
    pub name: String,
    /// Its series, each double as its IEEE-754 bit pattern.
    pub series: Vec<Vec<u64>>,
}

/// The payload of a checkpoint file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, bound(serialize = "", deserialize = ""))]
pub struct Checkpoint<S: Space> {
    /// 2 or 3.
    pub dim: usize,
    /// Number of particles.
    pub particles: usize,
    /// The step the state belongs to (moved to, not yet sampled).
    pub step: u64,
    /// Steps of the whole run.
    pub steps: u64,
    /// The resolved scene (the text of `scene.resolved.ron`).
    pub scene: String,
    /// Time-series rows written before `step`.
    pub samples: u64,
    /// Length of `timeseries.csv` holding exactly those rows.
    pub csv_bytes: u64,
    /// Number of the trajectory segment being written (0 = `trajectory.mcap`).
    pub trajectory_segment: u32,
    /// Neighbor-list builds so far (reported in the summary).
    pub neighbor_builds: u64,
    /// The particles.
    pub kinematics: SavedKinematics<S>,
    /// What the integrator carries between steps, if anything.
    pub integrator: Option<SavedKinematics<S>>,
    /// Narrowphase warm starts the next evaluation begins from (Perram-Wertheim `lambda*`
    /// per pair), if the narrowphase keeps any.
    pub warm_starts: Option<SavedWarmStarts>,
    /// The observers, in schedule order.
    pub observers: Vec<SavedObserver>,
    /// Wall time of the run up to this checkpoint, over all its segments (s).
    #[serde(default)]
    pub wall_seconds: f64,
    /// Segments (invocations of `tumble run`) up to this checkpoint, this one included.
    #[serde(default = "one_segment")]
    pub run_segments: u32,
    /// Deep overlaps seen so far.
    #[serde(default)]
    pub overlaps: OverlapWatch,
}

fn one_segment() -> u32 {
    1
}

/// Where the run stands besides the simulation: what a checkpoint records of the driver.
#[derive(Clone, Debug, PartialEq)]
pub struct Progress {
    /// Time-series rows written.
    pub samples: u64,
    /// Bytes of `timeseries.csv` written.
    pub csv_bytes: u64,
    /// Trajectory segment being written.
    pub trajectory_segment: u32,
    /// Wall time of the run so far, over all segments (s).
    pub wall_seconds: f64,
    /// Segments so far, the current one included.
    pub run_segments: u32,
    /// Deep overlaps seen so far.
    pub overlaps: OverlapWatch,
}

impl Default for Progress {
    /// The start of a fresh run: nothing written, one segment.
    fn default() -> Self {
        Progress {
            samples: 0,
            csv_bytes: 0,
            trajectory_segment: 0,
            wall_seconds: 0.0,
            run_segments: 1,
            overlaps: OverlapWatch::default(),
        }
    }
}

/// The checkpoint of a simulation at its current step.
pub fn capture<S: Space>(
    resolved: &Resolved,
    scene_text: &str,
    sim: &Simulation<S>,
    progress: Progress,
) -> Checkpoint<S> {
    Checkpoint {
        dim: S::DIM,
        particles: sim.state.len(),
        step: sim.state.clock.step,
        steps: resolved.steps,
        scene: scene_text.to_string(),
        samples: progress.samples,
        csv_bytes: progress.csv_bytes,
        trajectory_segment: progress.trajectory_segment,
        wall_seconds: progress.wall_seconds,
        run_segments: progress.run_segments,
        overlaps: progress.overlaps,
        neighbor_builds: sim.state.neighbors.builds,
        kinematics: SavedKinematics::of(&sim.state.bodies.kin),
        integrator: sim.integrator.carried().map(|k| SavedKinematics::of(&k)),
        warm_starts: sim.integrator.warm_starts().map(|w| SavedWarmStarts {
            pairs: w.pairs,
            values: w.values,
        }),
        observers: sim
            .observers
            .iter()
            .map(|o| SavedObserver {
                name: o.name().to_string(),
                series: o
                    .save()
                    .into_iter()
                    .map(|s| s.into_iter().map(f64::to_bits).collect())
                    .collect(),
            })
            .collect(),
    }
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

/// Number of time-series rows a run writes before `step` (rows at multiples of the sampling
/// interval and at the last step), and how many of them are in the steady state.
pub fn rows_before(resolved: &Resolved, step: u64) -> (u64, u64) {
    let every = resolved.sample_steps.max(1);
    let count = |from: u64| -> u64 {
        // Multiples of `every` in [from, step).
        if step <= from {
            return 0;
        }
        let first = from.div_ceil(every);
        let last = (step - 1) / every;
        // The last step, sampled even off the grid, is never before `step <= steps`.
        if last >= first {
            last - first + 1
        } else {
            0
        }
    };
    (count(0), count(resolved.discard_steps))
}

/// Reads and checks a checkpoint for `sim` (built from `resolved`, whose text is
/// `scene_text`), without applying it.
pub fn decode<S: Space>(
    bytes: &[u8],
    resolved: &Resolved,
    scene_text: &str,
    sim: &Simulation<S>,
) -> Result<Checkpoint<S>, String> {
    if bytes.len() < HEADER_BYTES {
        return Err(format!(
            "truncated: {} bytes, shorter than the {HEADER_BYTES}-byte header",
            bytes.len()
        ));
    }
    if &bytes[..8] != MAGIC {
        return Err("not a tumble checkpoint (wrong magic)".into());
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
        return Err(format!(
            "checkpoint format version {version}; this build reads versions {OLDEST_VERSION} to {VERSION} (written by a newer tumble? resume with that one)"
        ));
    }
    let len = u64_at(16);
    let payload = &bytes[HEADER_BYTES..];
    if payload.len() as u64 != len {
        return Err(format!(
            "truncated or padded: the header announces {len} bytes of payload, the file has {}",
            payload.len()
        ));
    }
    let sum = fnv1a64(payload);
    if sum != u64_at(24) {
        return Err(format!(
            "corrupt: checksum {sum:016x} does not match the recorded {:016x}",
            u64_at(24)
        ));
    }
    let cp: Checkpoint<S> = serde_json::from_slice(payload).map_err(|e| {
        format!("unreadable payload (checksum fine, so written by another build?): {e}")
    })?;
    validate(&cp, resolved, scene_text, sim)?;
    Ok(cp)
}

fn validate<S: Space>(
    cp: &Checkpoint<S>,
    resolved: &Resolved,
    scene_text: &str,
    sim: &Simulation<S>,
) -> Result<(), String> {
    let n = sim.state.len();
    if cp.dim != S::DIM {
        return Err(format!("a {}D checkpoint for a {}D scene", cp.dim, S::DIM));
    }
    if cp.particles != n {
        return Err(format!(
            "a checkpoint of {} particles for a scene of {n}",
            cp.particles
        ));
    }
    if cp.scene != scene_text {
        return Err(
            "the checkpoint belongs to another scene: its resolved scene differs from scene.resolved.ron (edited since the run started?)"
                .into(),
        );
    }
    if cp.steps != resolved.steps || cp.step > resolved.steps {
        return Err(format!(
            "step {} of a {}-step run does not fit this {}-step run",
            cp.step, cp.steps, resolved.steps
        ));
    }
    let (rows, _) = rows_before(resolved, cp.step);
    if cp.samples != rows {
        return Err(format!(
            "{} time-series rows recorded, but {rows} are written before step {}",
            cp.samples, cp.step
        ));
    }
    if !(cp.wall_seconds.is_finite() && cp.wall_seconds >= 0.0) || cp.run_segments == 0 {
        return Err(format!(
            "wall time {} s over {} segments is not a run's",
            cp.wall_seconds, cp.run_segments
        ));
    }
    cp.kinematics.check("kinematics", n)?;
    if let Some(k) = &cp.integrator {
        k.check("integrator state", n)?;
        if k.pos != cp.kinematics.pos || k.orient != cp.kinematics.orient {
            return Err(
                "the integrator's state belongs to another configuration than the particles'"
                    .into(),
            );
        }
    }
    if cp.observers.len() != sim.observers.len() {
        return Err(format!(
            "{} observers saved, the scene has {}",
            cp.observers.len(),
            sim.observers.len()
        ));
    }
    for (saved, o) in cp.observers.iter().zip(&sim.observers) {
        if saved.name != o.name() {
            return Err(format!(
                "observer {} saved where the scene has {}",
                saved.name,
                o.name()
            ));
        }
    }
    Ok(())
}

/// Applies a decoded checkpoint to a freshly built simulation. An error leaves `sim`
/// unusable; callers build a new one to try another checkpoint.
pub fn apply<S: Space>(cp: Checkpoint<S>, sim: &mut Simulation<S>) -> Result<(), String> {
    for (saved, o) in cp.observers.iter().zip(sim.observers.iter_mut()) {
        let series: Vec<Vec<f64>> = saved
            .series
            .iter()
            .map(|s| s.iter().copied().map(f64::from_bits).collect())
            .collect();
        o.restore(&series)?;
    }
    sim.integrator
        .resume(cp.integrator.map(SavedKinematics::into_kinematics))
        .map_err(|e| e.to_string())?;
    if let Some(w) = cp.warm_starts {
        sim.integrator
            .set_warm_starts(WarmStarts {
                pairs: w.pairs,
                values: w.values,
            })
            .map_err(|e| e.to_string())?;
    }
    sim.state.bodies.kin = cp.kinematics.into_kinematics();
    sim.state.clock.step = cp.step;
    sim.state.neighbors.invalidate();
    sim.state.neighbors.builds = cp.neighbor_builds;
    sim.state.sync_world();
    Ok(())
}

/// File name of the checkpoint at `step`.
pub fn file_name(step: u64) -> String {
    format!("checkpoint-{step:020}.tmbck")
}

/// The step in a checkpoint file name, if it is one.
pub fn step_of(name: &str) -> Option<u64> {
    let digits = name.strip_prefix("checkpoint-")?.strip_suffix(".tmbck")?;
    if digits.len() != 20 || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// The checkpoints in `dir`, newest (highest step) first.
pub fn list(dir: &Path) -> Vec<(u64, PathBuf)> {
    let mut found: Vec<(u64, PathBuf)> = fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name();
            step_of(name.to_str()?).map(|s| (s, e.path()))
        })
        .collect();
    found.sort_by_key(|c| std::cmp::Reverse(c.0));
    found
}

/// Writes a checkpoint file atomically (temporary file, fsync, rename, fsync of the folder)
/// and removes all but the newest [`KEEP`]; returns its path. On error the earlier
/// checkpoints are untouched.
pub fn write(dir: &Path, step: u64, bytes: &[u8]) -> Result<PathBuf, String> {
    let path = dir.join(file_name(step));
    let tmp = dir.join(format!(".{}.tmp", file_name(step)));
    let result = (|| -> std::io::Result<()> {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        fs::rename(&tmp, &path)?;
        // The rename is durable only once the folder itself is synced.
        fs::File::open(dir)?.sync_all()
    })();
    if let Err(e) = result {
        let _ = fs::remove_file(&tmp);
        return Err(format!(
            "cannot write the checkpoint {}: {e}",
            path.display()
        ));
    }
    for (_, old) in list(dir).into_iter().skip(KEEP) {
        let _ = fs::remove_file(old);
    }
    Ok(path)
}

/// Reads a checkpoint file, refusing what is not a regular file and one larger than
/// [`MAX_BYTES`] or than the memory available; never reads past the size it had when opened
/// (plus one byte, so that a file still growing fails its length check).
pub fn read(path: &Path) -> Result<Vec<u8>, String> {
    let meta = fs::metadata(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    if !meta.is_file() {
        // A device or a pipe (a symlink to /dev/zero) would never end.
        return Err(format!("{} is not a regular file", path.display()));
    }
    if meta.len() > MAX_BYTES {
        return Err(format!(
            "{} is {} bytes, larger than any checkpoint",
            path.display(),
            meta.len()
        ));
    }
    // Reading it and parsing it takes about twice its size: refuse what the machine cannot hold.
    if let Some(have) = crate::model::available_memory() {
        if meta.len().saturating_mul(2) > have {
            return Err(format!(
                "{} is {} MB, more than this machine can load ({} MB available)",
                path.display(),
                meta.len() >> 20,
                have >> 20
            ));
        }
    }
    let mut bytes = Vec::new();
    fs::File::open(path)
        .and_then(|f| {
            std::io::Read::read_to_end(&mut std::io::Read::take(f, meta.len() + 1), &mut bytes)
        })
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn fnv1a64_matches_the_reference_values() {
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn file_names_carry_their_step() {
        for step in [0, 7, 123_456_789, u64::MAX] {
            assert_eq!(step_of(&file_name(step)), Some(step));
        }
        assert_eq!(step_of("checkpoint-12.tmbck"), None);
        assert_eq!(step_of("checkpoint-0000000000000000000x.tmbck"), None);
    }

    #[test]
    fn rows_before_counts_what_the_run_loop_writes() {
        for (steps, every, discard) in
            [(50, 7, 10), (300, 7, 50), (40, 1, 0), (12, 5, 3), (7, 9, 1)]
        {
            let text = format!(
                "(particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 16, phi: 0.5), \
                 box: LeesEdwards(strain_rate: 0.01), run: (duration: Steps({steps}), \
                 sample_every: Steps({every}), discard: Steps({discard})))"
            );
            let r = crate::scene::parse(&text, Path::new("t.ron")).unwrap();
            for step in 0..=steps {
                let sampled = |s: u64| s % every == 0 || s == steps;
                let rows = (0..step).filter(|s| sampled(*s)).count() as u64;
                let steady = (discard..step).filter(|s| sampled(*s)).count() as u64;
                assert_eq!(
                    rows_before(&r, step),
                    (rows, steady),
                    "{steps} {every} {discard} {step}"
                );
            }
        }
    }

    /// A file with `payload` under a header of `version`.
    fn with_header(version: u32, payload: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&version.to_le_bytes());
        out.extend_from_slice(&0u32.to_le_bytes());
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&fnv1a64(payload).to_le_bytes());
        out.extend_from_slice(payload);
        out
    }

    #[test]
    fn version_1_checkpoints_are_read_and_newer_ones_refused() {
        let text =
            "(particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 16, phi: 0.5), \
                    box: LeesEdwards(strain_rate: 0.01), run: (duration: Steps(50)))";
        let r = crate::scene::parse(text, Path::new("t.ron")).unwrap();
        let scene_text = r.to_ron();
        let sim = crate::model::build_2d(&r).unwrap();
        let progress = Progress {
            wall_seconds: 12.5,
            run_segments: 2,
            ..Default::default()
        };
        let bytes = encode(&capture(&r, &scene_text, &sim, progress));
        let cp = decode(&bytes, &r, &scene_text, &sim).unwrap();
        assert_eq!((cp.wall_seconds, cp.run_segments), (12.5, 2));
        // Version 1 had no wall time, segments or overlaps.
        let mut payload: serde_json::Value =
            serde_json::from_slice(&bytes[HEADER_BYTES..]).unwrap();
        for k in ["wall_seconds", "run_segments", "overlaps"] {
            payload.as_object_mut().unwrap().remove(k);
        }
        let old = with_header(1, &serde_json::to_vec(&payload).unwrap());
        let cp = decode(&old, &r, &scene_text, &sim).expect("a version-1 checkpoint reads");
        assert_eq!((cp.wall_seconds, cp.run_segments), (0.0, 1));
        assert_eq!(cp.overlaps, OverlapWatch::default());
        let newer = with_header(VERSION + 1, &bytes[HEADER_BYTES..]);
        let err = decode(&newer, &r, &scene_text, &sim).unwrap_err();
        assert!(err.contains("version 3") && err.contains("newer"), "{err}");
    }

    #[test]
    fn a_write_that_fails_names_the_file() {
        let dir = Path::new("/nonexistent-tumble-folder/run");
        let err = write(dir, 10, b"x").unwrap_err();
        assert!(
            err.contains("/nonexistent-tumble-folder/run/checkpoint-"),
            "{err}"
        );
    }
}
