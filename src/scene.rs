//! Scenes: the RON file a user writes, its defaults, and its validation.
//!
//! Parsing rejects unknown fields and names (serde lists what is accepted); validation then
//! checks values and how the chosen systems fit together, and reports each problem with the
//! file, line and column of the field, what is wrong and what would be accepted.

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A whole scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Name of the scene; the default output folder is `out/<name>`.
    #[serde(default)]
    pub name: Option<String>,
    /// Seed of the random initial configuration (Xoshiro256++ seeded through SplitMix64).
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// The particles.
    pub particles: Particles,
    /// The box and its deformation.
    #[serde(rename = "box")]
    pub sim_box: BoxSpec,
    /// The systems that make up the dynamics, in the order they run; defaults to the paper's
    /// model for the particle shape.
    #[serde(default)]
    pub dynamics: Option<Vec<SystemSpec>>,
    /// What to measure; defaults to every observer.
    #[serde(default)]
    pub observers: Option<Vec<ObserverSpec>>,
    /// How long to run and how to sample.
    pub run: RunSpec,
    /// Where results go.
    #[serde(default)]
    pub output: OutputSpec,
    /// Lists of values that make this scene a sweep of many points (`tumble sweep`); see
    /// [`crate::sweep`]. A point's own scene has none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep: Option<crate::sweep::SweepSpec>,
}

/// The seed of a scene that gives none.
pub(crate) fn default_seed() -> u64 {
    1
}

/// Which particles, and where they start.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Particles {
    /// Equal numbers of small and big particles at random positions and orientations,
    /// in a box sized for packing fraction `phi`.
    Bidisperse {
        /// Particle shape.
        shape: ShapeSpec,
        /// Total number of particles (even).
        count: usize,
        /// Packing fraction: total particle area (volume) over box area (volume).
        phi: f64,
        /// Big-to-small size ratio.
        #[serde(default = "default_size_ratio")]
        size_ratio: f64,
        /// How the fill reaches `phi`: compressed without overlap (default) or drawn
        /// overlapping.
        #[serde(default)]
        start: Start,
    },
    /// Particles placed one by one in a box of given sides.
    Explicit {
        /// Particle shape (asphericity shared by all).
        shape: ShapeSpec,
        /// Box sides (2 numbers in 2D, 3 in 3D).
        box_size: Vec<f64>,
        /// The particles.
        particles: Vec<Placed>,
        /// Big-to-small size ratio.
        #[serde(default = "default_size_ratio")]
        size_ratio: f64,
    },
}

fn default_size_ratio() -> f64 {
    1.4
}

/// How a bidisperse fill reaches its packing fraction.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Start {
    /// Random sequential placement without overlap at a low packing fraction, then
    /// compression to `phi` in small steps with a FIRE energy minimisation after each: no
    /// crossed spines, and only the overlaps a packing at `phi` needs. Costs a few seconds at
    /// N = 1024 (see the README).
    #[default]
    Compressed,
    /// Random positions and orientations drawn directly at `phi`, overlapping (only exactly
    /// crossing spines or coincident centers are redrawn); the dynamics removes the overlaps.
    /// Long particles (alpha of 2 and more) at high `phi` can stay tangled.
    Overlapping,
}

/// A particle shape and its asphericity.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ShapeSpec {
    /// 2D spherocylinder, spine length `alpha D`.
    Spherocylinder {
        /// Asphericity `alpha = L / D`.
        alpha: f64,
    },
    /// 3D prolate ellipsoid of revolution, axis ratio `1 + alpha`.
    Ellipsoid {
        /// Asphericity `alpha = a_1 / a_2 - 1`.
        alpha: f64,
    },
}

impl ShapeSpec {
    /// The asphericity.
    pub fn alpha(&self) -> f64 {
        match *self {
            ShapeSpec::Spherocylinder { alpha } | ShapeSpec::Ellipsoid { alpha } => alpha,
        }
    }
    /// Number of dimensions of the model.
    pub fn dim(&self) -> usize {
        match self {
            ShapeSpec::Spherocylinder { .. } => 2,
            ShapeSpec::Ellipsoid { .. } => 3,
        }
    }
}

/// Size of one explicitly placed particle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Size {
    /// Small species (unit length scale).
    Small,
    /// Big species (`size_ratio` times larger).
    Big,
    /// Any size: the cap diameter (2D) or the equal-volume sphere diameter (3D).
    Diameter(f64),
}

/// One explicitly placed particle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Placed {
    /// Species or diameter.
    pub size: Size,
    /// Center position (2 or 3 numbers; the box spans `[-L/2, L/2)`).
    pub position: Vec<f64>,
    /// 2D: angle of the axis from +x, counter-clockwise, in radians.
    #[serde(default)]
    pub angle: f64,
    /// 3D: direction of the symmetry axis (normalised on use).
    #[serde(default)]
    pub axis: Option<Vec<f64>>,
}

/// The box and its deformation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum BoxSpec {
    /// Simple shear with Lees-Edwards boundaries: flow along x, gradient along y.
    LeesEdwards {
        /// Shear strain rate `gammadot`.
        strain_rate: f64,
    },
    /// Pure shear in a deforming box (x expands, y compresses, area kept).
    PureShear {
        /// Strain rate `gammadot`.
        strain_rate: f64,
        /// Initial aspect ratio `L_y / L_x` of a bidisperse fill's box (the paper starts at
        /// 8; default 8). Explicit particles give the box sides instead.
        #[serde(default)]
        aspect: Option<f64>,
    },
    /// A periodic box with no flow (relaxation).
    Still,
}

/// Largest particle count a scene may ask for; memory is checked too, before anything is
/// allocated (see [`crate::model::build`]).
pub const MAX_PARTICLES: usize = 1 << 26;

/// Largest total strain a run may reach (see the check in `resolve`).
pub const MAX_STRAIN: f64 = 1e9;

/// Default initial aspect ratio of a pure-shear box.
pub const DEFAULT_ASPECT: f64 = 8.0;

impl BoxSpec {
    /// The strain rate (zero for a still box).
    pub fn strain_rate(&self) -> f64 {
        match *self {
            BoxSpec::LeesEdwards { strain_rate } | BoxSpec::PureShear { strain_rate, .. } => {
                strain_rate
            }
            BoxSpec::Still => 0.0,
        }
    }
}

pub use crate::registry::{ObserverSpec, SystemSpec};

/// An amount of run, in strain or in steps.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Span {
    /// Accumulated strain `gammadot t`.
    Strain(f64),
    /// Integration steps.
    Steps(u64),
}

impl Span {
    /// In steps, for a strain per step `strain_per_step` (> 0 whenever a strain is given).
    pub fn steps(&self, strain_per_step: f64) -> u64 {
        match *self {
            Span::Steps(n) => n,
            Span::Strain(g) => (g / strain_per_step).round().max(0.0) as u64,
        }
    }
}

/// How long to run, how often to sample, what to discard.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// Length of the run.
    pub duration: Span,
    /// Sampling interval of the observers (and rows of `timeseries.csv`).
    #[serde(default)]
    pub sample_every: Option<Span>,
    /// Initial transient left out of the steady-state averages (default: the first fifth).
    #[serde(default)]
    pub discard: Option<Span>,
    /// Number of blocks for the block-average error bars.
    #[serde(default = "default_blocks")]
    pub blocks: usize,
}

/// Blocks of the error bars of a scene that gives none.
pub(crate) fn default_blocks() -> usize {
    10
}

/// Where results go.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Output folder (default `out/<scene name>`), relative to the working directory.
    #[serde(default)]
    pub dir: Option<String>,
    /// Record a trajectory (`trajectory.mcap`) at this cadence; none by default.
    #[serde(default)]
    pub trajectory: Option<TrajectorySpec>,
    /// Write checkpoints (`checkpoint-<step>.tmbck`) at this cadence, keeping the last two;
    /// none by default (a stopped run writes one anyway). See the README, Checkpoints.
    #[serde(default)]
    pub checkpoint: Option<CheckpointSpec>,
}

/// How often a run writes a checkpoint it can be resumed from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckpointSpec {
    /// Interval between checkpoints.
    pub every: CheckpointEvery,
}

/// A checkpoint interval: in strain, in steps, or in wall time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum CheckpointEvery {
    /// Accumulated strain.
    Strain(f64),
    /// Integration steps.
    Steps(u64),
    /// Wall-clock seconds (what a job's time limit is counted in).
    Seconds(f64),
}

/// A trajectory in MCAP: frames (the Foxglove scene and the full state) at a cadence, and
/// every time-series row as observables (see [`crate::record`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectorySpec {
    /// Interval between frames, in strain or steps; the last step is always recorded.
    pub every: Span,
    /// Longest wall time (s) recorded data waits in memory before it is written out: what a
    /// run killed outright may lose.
    #[serde(default = "default_flush_seconds")]
    pub flush_seconds: f64,
}

fn default_flush_seconds() -> f64 {
    2.0
}

/// A scene with every default filled in and its values checked: what a run is built from.
#[derive(Clone, Debug, PartialEq)]
pub struct Resolved {
    /// The scene, with `dynamics`, `observers`, `sample_every`, `discard`, `name` and
    /// `output.dir` filled in.
    pub scene: Scene,
    /// Where it came from.
    pub source: PathBuf,
    /// Steps to run.
    pub steps: u64,
    /// Steps between samples.
    pub sample_steps: u64,
    /// Steps discarded before steady-state averaging.
    pub discard_steps: u64,
    /// Steps between trajectory frames, if a trajectory is recorded.
    pub trajectory_steps: Option<u64>,
    /// Checkpoint cadence in steps or in wall time, if the scene asks for checkpoints.
    pub checkpoint: Option<CheckpointCadence>,
    /// What is allowed but likely to go wrong (a time step close to its stability limit),
    /// for `check` and `run` to print.
    pub warnings: Vec<String>,
}

/// A resolved checkpoint cadence.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CheckpointCadence {
    /// Every this many steps.
    Steps(u64),
    /// Every this many wall-clock seconds.
    Seconds(f64),
}

impl Resolved {
    /// The time step of the scene's integrator.
    pub fn dt(&self) -> f64 {
        SystemSpec::time_step_of(self.scene.dynamics.as_deref().unwrap_or(&[])).unwrap_or(f64::NAN)
    }
    /// The output folder.
    pub fn output_dir(&self) -> PathBuf {
        PathBuf::from(self.scene.output.dir.clone().unwrap_or_default())
    }
    /// The scene as RON, every default written out.
    pub fn to_ron(&self) -> String {
        // The file names `implicit_some` (so that ron reads it without our options) and
        // needs no header for newtype variants, which it writes unwrapped either way.
        let config = ron::ser::PrettyConfig::default().extensions(
            ron::extensions::Extensions::IMPLICIT_SOME
                | ron::extensions::Extensions::UNWRAP_VARIANT_NEWTYPES,
        );
        ron::Options::default()
            .with_default_extension(ron::extensions::Extensions::UNWRAP_VARIANT_NEWTYPES)
            .to_string_pretty(&self.scene, config)
            .expect("a scene always serialises")
    }
}

/// The paper's model for a shape, as the default `dynamics`.
pub fn default_dynamics(shape: &ShapeSpec) -> Vec<SystemSpec> {
    use crate::registry::system::*;
    match shape {
        ShapeSpec::Spherocylinder { .. } => vec![
            SystemSpec::CellList(Default::default()),
            SystemSpec::SpineContacts,
            SystemSpec::HarmonicRepulsion(Default::default()),
            SystemSpec::MeanFieldDrag(Default::default()),
            SystemSpec::Heun(Default::default()),
        ],
        ShapeSpec::Ellipsoid { .. } => vec![
            SystemSpec::CellList(Default::default()),
            SystemSpec::PerramWertheim,
            SystemSpec::HarmonicRepulsion(Default::default()),
            SystemSpec::ContactDamping(contact_damping::ContactDamping::paper()),
            SystemSpec::VelocityVerlet(Default::default()),
        ],
    }
}

/// The observers a scene without `observers` gets.
pub fn default_observers() -> Vec<ObserverSpec> {
    vec![
        ObserverSpec::Nematic,
        ObserverSpec::Rotation,
        ObserverSpec::Stress,
        ObserverSpec::Energy,
        ObserverSpec::ContactAngles(Default::default()),
        ObserverSpec::Spectrum,
    ]
}

mod checker;
mod error;
mod read;
mod resolve;
pub use checker::{locate, Checker};
pub use error::{SceneError, SceneErrors};
pub use read::{load, parse, parse_scene, read, ron_options, MAX_SCENE_BYTES};
pub use resolve::resolve;
