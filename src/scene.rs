//! Scenes: the RON file a user writes, its defaults, and its validation.
//!
//! Parsing rejects unknown fields and names (serde lists what is accepted); validation then
//! checks values and how the chosen systems fit together, and reports each problem with the
//! file, line and column of the field, what is wrong and what would be accepted.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};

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

/// The registry of dynamics systems: every name a scene may list in `dynamics`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum SystemSpec {
    /// Broadphase: cell list with a Verlet skin.
    CellList {
        /// Skin beyond the bounding circles of a pair.
        #[serde(default = "default_skin")]
        skin: f64,
    },
    /// Narrowphase for 2D spherocylinders (shortest spine-spine distance).
    SpineContacts,
    /// Elastic one-sided harmonic repulsion.
    HarmonicRepulsion {
        /// Stiffness `k_e`.
        #[serde(default = "one")]
        k_e: f64,
    },
    /// Overdamped mean-field drag against the host flow, with its dissipative torque.
    MeanFieldDrag {
        /// Drag coefficient `k_d` per unit area.
        #[serde(default = "one")]
        k_d: f64,
    },
    /// Heun (explicit trapezoid) integrator for overdamped dynamics.
    Heun {
        /// Time step.
        #[serde(default = "default_heun_dt")]
        dt: f64,
    },
    /// Narrowphase for 3D ellipsoids (Perram-Wertheim scale factor `delta_ij`).
    PerramWertheim,
    /// Collisional dissipation: viscous damping of the relative velocity at each contact point.
    /// Give the coefficient `k_d` or the quality factor `Q = sqrt(m_s k_e) / (k_d D_s)`
    /// (`m_s = D_s = 1`); the resolved scene carries both. Default `k_d = 0.5` (`Q = 2`).
    ContactDamping {
        /// Damping coefficient `k_d`.
        #[serde(default)]
        k_d: Option<f64>,
        /// Quality factor `Q` of a collision.
        #[serde(default, rename = "Q")]
        quality: Option<f64>,
    },
    /// Velocity Verlet for inertial rigid bodies, modified for velocity-dependent forces.
    VelocityVerlet {
        /// Time step.
        #[serde(default = "default_verlet_dt")]
        dt: f64,
    },
}

fn default_skin() -> f64 {
    0.3
}
fn one() -> f64 {
    1.0
}
fn default_heun_dt() -> f64 {
    0.02
}
fn default_verlet_dt() -> f64 {
    0.05
}
/// The paper's collisional damping, `k_d = 0.5` (`Q = 2` in units `m_s = k_e = D_s = 1`).
const DEFAULT_CONTACT_DAMPING: f64 = 0.5;

impl SystemSpec {
    /// The variant name, as written in scenes.
    pub fn name(&self) -> &'static str {
        match self {
            SystemSpec::CellList { .. } => "CellList",
            SystemSpec::SpineContacts => "SpineContacts",
            SystemSpec::HarmonicRepulsion { .. } => "HarmonicRepulsion",
            SystemSpec::MeanFieldDrag { .. } => "MeanFieldDrag",
            SystemSpec::Heun { .. } => "Heun",
            SystemSpec::PerramWertheim => "PerramWertheim",
            SystemSpec::ContactDamping { .. } => "ContactDamping",
            SystemSpec::VelocityVerlet { .. } => "VelocityVerlet",
        }
    }
}

/// The registry of observers.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ObserverSpec {
    /// Nematic order `S2` and director angle `theta_2`.
    Nematic,
    /// Rotation rate `-<omega_z>/gammadot`.
    Rotation,
    /// Virial stress: pressure, shear stress, normal-stress difference, stress axis.
    Stress,
    /// Elastic energy and contacts per particle.
    Energy,
    /// Where contacts sit on the surface: `P(vartheta)` per unit surface, written to
    /// `contact_angles.csv` (over `[0, 2 pi)` in 2D, `[0, pi]` in 3D).
    ContactAngles {
        /// Number of polar-angle bins.
        #[serde(default = "default_angle_bins")]
        bins: usize,
    },
    /// Fourier spectra of `S2(gamma)` and `theta_2(gamma)` over the steady state against
    /// `omega/gammadot`, written to `spectrum.csv`.
    Spectrum,
    /// Transverse density correlation `C(y)` over layers `layer` thick, written to
    /// `density_correlation.csv` (not for pure shear, whose box height changes).
    DensityCorrelation {
        /// Layer width `Delta y` (the paper: 0.01 to 0.025 in 2D, 0.18 in 3D).
        #[serde(default = "default_layer")]
        layer: f64,
    },
}

fn default_angle_bins() -> usize {
    72
}
fn default_layer() -> f64 {
    0.025
}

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

/// A scene problem, located in its file.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneError {
    /// The scene file.
    pub file: String,
    /// Line and column (1-based) of the offending text, when known.
    pub position: Option<(usize, usize)>,
    /// The field, as a dotted path (`particles.phi`).
    pub field: String,
    /// What is wrong and what would be accepted.
    pub message: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.position {
            Some((l, c)) => write!(f, "{}:{l}:{c}: ", self.file)?,
            None => write!(f, "{}: ", self.file)?,
        }
        if self.field.is_empty() {
            write!(f, "{}", self.message)
        } else {
            write!(f, "{}: {}", self.field, self.message)
        }
    }
}

impl std::error::Error for SceneError {}

/// Every problem found in a scene.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneErrors(pub Vec<SceneError>);

impl fmt::Display for SceneErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (k, e) in self.0.iter().enumerate() {
            if k > 0 {
                writeln!(f)?;
            }
            write!(f, "error: {e}")?;
        }
        Ok(())
    }
}

impl std::error::Error for SceneErrors {}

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
        integrator_dt(self.scene.dynamics.as_deref().unwrap_or(&[])).unwrap_or(f64::NAN)
    }
    /// The output folder.
    pub fn output_dir(&self) -> PathBuf {
        PathBuf::from(self.scene.output.dir.clone().unwrap_or_default())
    }
    /// The scene as RON, every default written out.
    pub fn to_ron(&self) -> String {
        let config = ron::ser::PrettyConfig::default()
            .extensions(ron::extensions::Extensions::IMPLICIT_SOME);
        ron::ser::to_string_pretty(&self.scene, config).expect("a scene always serialises")
    }
}

fn integrator_dt(systems: &[SystemSpec]) -> Option<f64> {
    systems.iter().find_map(|s| match s {
        SystemSpec::Heun { dt } | SystemSpec::VelocityVerlet { dt } => Some(*dt),
        _ => None,
    })
}

/// The paper's model for a shape, as the default `dynamics`.
pub fn default_dynamics(shape: &ShapeSpec) -> Vec<SystemSpec> {
    match shape {
        ShapeSpec::Spherocylinder { .. } => vec![
            SystemSpec::CellList {
                skin: default_skin(),
            },
            SystemSpec::SpineContacts,
            SystemSpec::HarmonicRepulsion { k_e: 1.0 },
            SystemSpec::MeanFieldDrag { k_d: 1.0 },
            SystemSpec::Heun {
                dt: default_heun_dt(),
            },
        ],
        ShapeSpec::Ellipsoid { .. } => vec![
            SystemSpec::CellList {
                skin: default_skin(),
            },
            SystemSpec::PerramWertheim,
            SystemSpec::HarmonicRepulsion { k_e: 1.0 },
            SystemSpec::ContactDamping {
                k_d: Some(DEFAULT_CONTACT_DAMPING),
                quality: Some(1.0 / DEFAULT_CONTACT_DAMPING),
            },
            SystemSpec::VelocityVerlet {
                dt: default_verlet_dt(),
            },
        ],
    }
}

/// Largest scene file read: far above any hand-written scene or explicit list of particles
/// the engine can run, and a bound on what a wrong path (a device, a huge file) can cost.
pub const MAX_SCENE_BYTES: u64 = 256 << 20;

/// Reads, parses and validates a scene file.
pub fn load(path: &Path) -> Result<Resolved, SceneErrors> {
    parse(&read(path)?, path)
}

/// Reads a scene file's text: a regular file or a pipe, UTF-8, at most [`MAX_SCENE_BYTES`].
pub fn read(path: &Path) -> Result<String, SceneErrors> {
    let file = path.display().to_string();
    let fail = |message: String| {
        SceneErrors(vec![SceneError {
            file: file.clone(),
            position: None,
            field: String::new(),
            message,
        }])
    };
    let meta =
        std::fs::metadata(path).map_err(|e| fail(format!("cannot read the scene file: {e}")))?;
    // A pipe ends (`tumble run <(generate-scene)`); a device such as /dev/zero need not.
    #[cfg(unix)]
    let device = {
        use std::os::unix::fs::FileTypeExt;
        let t = meta.file_type();
        t.is_char_device() || t.is_block_device()
    };
    #[cfg(not(unix))]
    let device = false;
    if meta.is_dir() || device {
        return Err(fail(
            "cannot read the scene file: it is a folder or a device, not a file".into(),
        ));
    }
    if meta.len() > MAX_SCENE_BYTES {
        return Err(fail(format!(
            "the scene file is {} MB, more than the {} MB a scene may have",
            meta.len() >> 20,
            MAX_SCENE_BYTES >> 20
        )));
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| {
            std::io::Read::read_to_end(&mut std::io::Read::take(f, MAX_SCENE_BYTES), &mut bytes)
        })
        .map_err(|e| fail(format!("cannot read the scene file: {e}")))?;
    String::from_utf8(bytes).map_err(|e| fail(format!("the scene file is not UTF-8 text: {e}")))
}

/// Parses and validates scene text; `path` names it in errors and gives the default name.
pub fn parse(text: &str, path: &Path) -> Result<Resolved, SceneErrors> {
    resolve(parse_scene(text, path)?, text, path)
}

/// Parses scene text without validating its values (see [`resolve`]).
pub fn parse_scene(text: &str, path: &Path) -> Result<Scene, SceneErrors> {
    let file = path.display().to_string();
    // Optional fields are written plainly (`dir: "out/x"`, not `dir: Some("out/x")`).
    let options =
        ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
    let scene: Scene = options.from_str(text).map_err(|e| {
        SceneErrors(vec![SceneError {
            file: file.clone(),
            position: Some((e.span.start.line, e.span.start.col)),
            field: String::new(),
            message: explain_parse_error(&e.code),
        }])
    })?;
    Ok(scene)
}

fn explain_parse_error(code: &ron::Error) -> String {
    let base = code.to_string();
    match code {
        ron::Error::NoSuchStructField { .. } | ron::Error::MissingStructField { .. } => base,
        ron::Error::NoSuchEnumVariant { outer, .. } if outer.as_deref() == Some("Start") => {
            format!("{base} (`start` of a bidisperse fill; see `tumble systems`)")
        }
        ron::Error::NoSuchEnumVariant { .. } => format!(
            "{base} (systems are listed in `dynamics`, observers in `observers`; see `tumble systems`)"
        ),
        _ => base,
    }
}

struct Checker<'a> {
    text: &'a str,
    file: String,
    errors: Vec<SceneError>,
}

impl Checker<'_> {
    fn fail(&mut self, field: &str, message: impl Into<String>) {
        self.errors.push(SceneError {
            file: self.file.clone(),
            position: locate(self.text, field),
            field: field.to_string(),
            message: message.into(),
        });
    }

    fn positive(&mut self, field: &str, value: f64, hint: &str) {
        if !(value.is_finite() && value > 0.0) {
            self.fail(
                field,
                format!("{value} is not accepted: it must be a finite number > 0 ({hint})"),
            );
        }
    }
}

/// Line and column of the field at a dotted path, found by searching the keys in order.
pub fn locate(text: &str, path: &str) -> Option<(usize, usize)> {
    let mut from = 0usize;
    let mut found = None;
    for key in path.split('.') {
        let key = key.split('[').next().unwrap_or(key);
        let at = find_key(&text[from..], key)? + from;
        from = at + key.len();
        found = Some(at);
    }
    let at = found?;
    let line = text[..at].matches('\n').count() + 1;
    let col = at - text[..at].rfind('\n').map(|p| p + 1).unwrap_or(0) + 1;
    Some((line, col))
}

/// Offset of `key` used as a field name (`key:`) or variant (`Key(`), skipping comments.
fn find_key(text: &str, key: &str) -> Option<usize> {
    let bytes = text.as_bytes();
    let mut search = 0;
    while let Some(p) = text[search..].find(key) {
        let at = search + p;
        search = at + key.len();
        let before_ok =
            at == 0 || !(bytes[at - 1].is_ascii_alphanumeric() || bytes[at - 1] == b'_');
        let rest = text[at + key.len()..].trim_start();
        let after_ok = rest.starts_with(':') || rest.starts_with('(');
        let line_start = text[..at].rfind('\n').map(|p| p + 1).unwrap_or(0);
        let in_comment = text[line_start..at].contains("//");
        if before_ok && after_ok && !in_comment {
            return Some(at);
        }
    }
    None
}

/// Fills in a scene's defaults and checks its values; `text` (the scene's source, for the
/// positions of errors) and `path` name it in errors, and the path gives the default name.
pub fn resolve(mut scene: Scene, text: &str, path: &Path) -> Result<Resolved, SceneErrors> {
    let mut c = Checker {
        text,
        file: path.display().to_string(),
        errors: Vec::new(),
    };
    if scene.sweep.is_some() {
        c.fail(
            "sweep",
            format!("this scene is a sweep of many points: run it with `tumble sweep {}` (`tumble sweep {} --list` shows its points)", path.display(), path.display()),
        );
        return Err(SceneErrors(c.errors));
    }
    let shape = match &scene.particles {
        Particles::Bidisperse { shape, .. } | Particles::Explicit { shape, .. } => *shape,
    };
    let dim = shape.dim();
    let alpha = shape.alpha();
    if !(alpha.is_finite() && alpha >= 0.0) {
        c.fail(
            "particles.shape.alpha",
            format!("{alpha} is not accepted: the asphericity must be finite and >= 0 (0 gives disks or spheres)"),
        );
    }
    let size_ratio = match &scene.particles {
        Particles::Bidisperse { size_ratio, .. } | Particles::Explicit { size_ratio, .. } => {
            *size_ratio
        }
    };
    if !(size_ratio.is_finite() && size_ratio >= 1.0) {
        c.fail(
            "particles.size_ratio",
            format!("{size_ratio} is not accepted: the big/small size ratio must be finite and >= 1 (the paper uses 1.4)"),
        );
    }
    match &scene.particles {
        Particles::Bidisperse { count, phi, .. } => {
            if *count > MAX_PARTICLES {
                c.fail(
                    "particles.count",
                    format!("{count} is not accepted: at most {MAX_PARTICLES} particles (particle indices are 32-bit and every particle costs about {} bytes)", crate::model::BYTES_PER_PARTICLE),
                );
            } else if *count == 0 || count % 2 == 1 {
                c.fail(
                    "particles.count",
                    format!("{count} is not accepted: a bidisperse fill needs an even number > 0 of particles (equal numbers of small and big), e.g. 1024"),
                );
            }
            if !(phi.is_finite() && *phi > 0.0 && *phi < 1.0) {
                c.fail(
                    "particles.phi",
                    format!("{phi} is not accepted: the packing fraction must lie strictly between 0 and 1, e.g. 0.84"),
                );
            }
        }
        Particles::Explicit {
            box_size,
            particles,
            ..
        } => {
            if box_size.len() != dim || box_size.iter().any(|l| !(l.is_finite() && *l > 0.0)) {
                c.fail(
                    "particles.box_size",
                    format!("{box_size:?} is not accepted: give {dim} finite side lengths > 0 for a {dim}D shape"),
                );
            }
            if particles.is_empty() {
                c.fail(
                    "particles.particles",
                    "the list is empty: place at least one particle",
                );
            }
            for (k, p) in particles.iter().enumerate() {
                if p.position.len() != dim || p.position.iter().any(|x| !x.is_finite()) {
                    c.fail(
                        "particles.particles",
                        format!("particle {k}: position {:?} is not accepted: give {dim} finite coordinates", p.position),
                    );
                }
                if let Size::Diameter(d) = p.size {
                    if !(d.is_finite() && d > 0.0) {
                        c.fail(
                            "particles.particles",
                            format!("particle {k}: Diameter({d}) must be finite and > 0"),
                        );
                    }
                }
                if !p.angle.is_finite() {
                    c.fail(
                        "particles.particles",
                        format!("particle {k}: angle must be finite"),
                    );
                }
                if dim == 3 && p.angle != 0.0 {
                    c.fail(
                        "particles.particles",
                        format!(
                            "particle {k}: `angle` is for 2D shapes; give `axis: [x, y, z]` in 3D"
                        ),
                    );
                }
                if dim == 2 && p.axis.is_some() {
                    c.fail(
                        "particles.particles",
                        format!("particle {k}: `axis` is for 3D shapes; give `angle` in 2D"),
                    );
                }
                if let Some(a) = &p.axis {
                    let n: f64 = a.iter().map(|x| x * x).sum();
                    if a.len() != 3 || !(n.is_finite() && n > 0.0) {
                        c.fail(
                            "particles.particles",
                            format!(
                                "particle {k}: axis {a:?} must be 3 finite numbers, not all zero"
                            ),
                        );
                    }
                }
            }
        }
    }

    let rate = scene.sim_box.strain_rate();
    if !rate.is_finite() {
        c.fail(
            "box.strain_rate",
            format!("{rate} is not accepted: the strain rate must be finite"),
        );
    }
    if let BoxSpec::PureShear {
        aspect,
        strain_rate,
    } = scene.sim_box
    {
        match (&scene.particles, aspect) {
            (Particles::Explicit { .. }, Some(_)) => c.fail(
                "box.aspect",
                "explicit particles take their box from `box_size`: remove `aspect` or give the sides you want",
            ),
            (Particles::Explicit { .. }, None) => {}
            (Particles::Bidisperse { .. }, a) => {
                let a = a.unwrap_or(DEFAULT_ASPECT);
                c.positive("box.aspect", a, "the initial L_y/L_x, e.g. 8");
                scene.sim_box = BoxSpec::PureShear {
                    strain_rate,
                    aspect: Some(a),
                };
            }
        }
        if dim != 2 {
            c.fail(
                "box",
                "PureShear is available for 2D shapes only; use LeesEdwards or Still",
            );
        }
    }

    let mut dynamics = scene
        .dynamics
        .clone()
        .unwrap_or_else(|| default_dynamics(&shape));
    resolve_damping(&mut c, &mut dynamics);
    check_dynamics(&mut c, &dynamics, &shape);
    scene.dynamics = Some(dynamics.clone());
    if scene.observers.is_none() {
        scene.observers = Some(vec![
            ObserverSpec::Nematic,
            ObserverSpec::Rotation,
            ObserverSpec::Stress,
            ObserverSpec::Energy,
            ObserverSpec::ContactAngles {
                bins: default_angle_bins(),
            },
            ObserverSpec::Spectrum,
        ]);
    }
    for o in scene.observers.iter().flatten() {
        match *o {
            ObserverSpec::ContactAngles { bins } if bins == 0 || bins > 100_000 => {
                c.fail(
                    "bins",
                    format!("{bins} is not accepted: give between 1 and 100000 bins, e.g. 72"),
                );
            }
            ObserverSpec::DensityCorrelation { layer } => {
                c.positive("layer", layer, "the layer width Delta y, e.g. 0.025");
                if matches!(scene.sim_box, BoxSpec::PureShear { .. }) {
                    c.fail(
                        "observers",
                        "DensityCorrelation needs a box of fixed height: not available with PureShear",
                    );
                }
            }
            _ => {}
        }
    }

    let dt = integrator_dt(&dynamics).unwrap_or(f64::NAN);
    let strain_per_step = rate.abs() * dt;
    let run = scene.run.clone();
    let span_steps = |c: &mut Checker, field: &str, span: &Span| -> u64 {
        match *span {
            Span::Steps(n) => n,
            Span::Strain(g) => {
                if !(g.is_finite() && g >= 0.0) {
                    c.fail(
                        field,
                        format!("Strain({g}) is not accepted: give a finite strain >= 0"),
                    );
                    0
                } else if !(rate.is_finite() && dt.is_finite() && dt > 0.0) {
                    // The strain rate or the time step is invalid and already reported: a
                    // span in strain cannot be converted, and saying so would only mislead.
                    0
                } else if !strain_per_step.is_finite() {
                    c.fail(field, format!("the strain per step, strain rate times dt, overflows ({strain_per_step}): lower the strain rate or the time step"));
                    0
                } else if strain_per_step == 0.0 {
                    if g > 0.0 {
                        c.fail(field, "a span in strain needs a box with a non-zero strain rate: use Steps(n) instead");
                    }
                    0
                } else {
                    span.steps(strain_per_step)
                }
            }
        }
    };
    let steps = span_steps(&mut c, "run.duration", &run.duration);
    // Past this the Lees-Edwards offset, strain times box height, keeps no digit below the
    // particle size: the run would be meaningless (and beyond ~1e308 not even a number).
    let total_strain = strain_per_step * steps as f64;
    if total_strain > MAX_STRAIN {
        c.fail(
            "run.duration",
            format!(
                "the run reaches a strain of {total_strain:.3e}, beyond the {MAX_STRAIN:.0e} that double precision resolves: lower the strain rate or the number of steps"
            ),
        );
    }
    if steps == 0 && c.errors.is_empty() {
        c.fail(
            "run.duration",
            "the run is empty: give a duration of at least one step",
        );
    }
    let sample_every = run
        .sample_every
        .unwrap_or(Span::Steps((steps / 1000).max(1)));
    let sample_steps = span_steps(&mut c, "run.sample_every", &sample_every);
    if sample_steps == 0 && c.errors.is_empty() {
        c.fail(
            "run.sample_every",
            "the sampling interval is shorter than one step: give at least Steps(1)",
        );
    }
    let discard = run.discard.unwrap_or(Span::Steps(steps / 5));
    let discard_steps = span_steps(&mut c, "run.discard", &discard);
    if discard_steps >= steps && c.errors.is_empty() {
        c.fail(
            "run.discard",
            "the discarded transient covers the whole run: leave some steady state to average",
        );
    }
    if run.blocks == 0 {
        c.fail(
            "run.blocks",
            "0 is not accepted: give at least 1 block (2 or more for error bars), e.g. 10",
        );
    }
    let trajectory_steps = scene.output.trajectory.map(|t| {
        let field = "output.trajectory.every";
        let n = span_steps(&mut c, field, &t.every);
        if n == 0 && c.errors.is_empty() {
            c.fail(field, "the interval is shorter than one step: give at least Steps(1), e.g. Strain(0.01)");
        }
        let flush = t.flush_seconds;
        if !(flush.is_finite() && flush > 0.0 && flush <= 3600.0) {
            c.fail("output.trajectory.flush_seconds", format!("{flush} is not accepted: give a wall time in seconds, > 0 and at most 3600, e.g. 2"));
        }
        // Log times are simulated time in ns (one time unit as one second) and must fit in u64.
        if steps as f64 * dt * 1e9 >= u64::MAX as f64 {
            c.fail("output.trajectory", format!("the run ends at time {:e}, past what MCAP timestamps hold (1.8e10 time units at 1 ns each): shorten the run or record no trajectory", steps as f64 * dt));
        }
        n
    });
    let checkpoint = scene.output.checkpoint.map(|cp| {
        let field = "output.checkpoint.every";
        match cp.every {
            CheckpointEvery::Steps(n) => {
                if n == 0 {
                    c.fail(field, "Steps(0) is not accepted: give at least Steps(1), e.g. Strain(0.5) or Seconds(600)");
                }
                CheckpointCadence::Steps(n.max(1))
            }
            CheckpointEvery::Strain(g) => {
                let n = span_steps(&mut c, field, &Span::Strain(g));
                if n == 0 && c.errors.is_empty() {
                    c.fail(field, "the interval is shorter than one step: give a longer strain, or Steps(n)");
                }
                CheckpointCadence::Steps(n.max(1))
            }
            CheckpointEvery::Seconds(t) => {
                if !(t.is_finite() && t > 0.0 && t <= 1e7) {
                    c.fail(field, format!("Seconds({t}) is not accepted: give a wall time in seconds, > 0 and at most 1e7, e.g. Seconds(600)"));
                }
                CheckpointCadence::Seconds(t)
            }
        }
    });
    scene.run.sample_every = Some(sample_every);
    scene.run.discard = Some(discard);
    let warnings = if c.errors.is_empty() {
        check_time_step(&mut c, &scene)
    } else {
        Vec::new()
    };

    let name = scene.name.clone().unwrap_or_else(|| {
        path.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scene".into())
    });
    // The name becomes a folder under out/: it must not lead anywhere else.
    if name.is_empty()
        || name == "."
        || name == ".."
        || name.len() > 200
        || name
            .chars()
            .any(|ch| matches!(ch, '/' | '\\' | ':') || ch.is_control())
    {
        c.fail(
            "name",
            format!("{name:?} is not accepted: a scene name becomes the folder out/<name>; use letters, digits, '-', '_' or '.', without '/', '\\' or '..', at most 200 characters"),
        );
    }
    scene.name = Some(name.clone());
    if scene.output.dir.is_none() {
        scene.output.dir = Some(format!("out/{name}"));
    }

    if c.errors.is_empty() {
        Ok(Resolved {
            scene,
            source: path.to_path_buf(),
            steps,
            sample_steps,
            discard_steps,
            trajectory_steps,
            checkpoint,
            warnings,
        })
    } else {
        Err(SceneErrors(c.errors))
    }
}

/// Refuses a time step beyond the stability limit of one contact (see [`crate::stability`]);
/// returns a warning for one above the limit a packing is expected to tolerate.
fn check_time_step(c: &mut Checker, scene: &Scene) -> Vec<String> {
    use crate::stability::{num, SAFETY};
    let Some(b) = crate::stability::bound(scene) else {
        return Vec::new();
    };
    let paper = format!("the paper uses dt = {} with {}", b.paper_dt, b.integrator);
    if b.dt > b.dt_max {
        c.fail(
            "dt",
            format!(
                "{} is beyond the stability limit of this scene: {}; in a packing, where a particle has several contacts, keep dt below about {} (the limit over {SAFETY}); {paper}",
                num(b.dt),
                b.explain(),
                num(b.advised()),
            ),
        );
        return Vec::new();
    }
    if b.dt > b.advised() {
        return vec![format!(
            "dt = {} is within the stability limit of one contact ({}) but above {}, the limit over {SAFETY}: a dense packing, where a particle has several contacts, is stiffer and may blow up ({}); {paper}",
            num(b.dt),
            num(b.dt_max),
            num(b.advised()),
            b.explain(),
        )];
    }
    Vec::new()
}

/// Fills in both forms of every `ContactDamping` (`k_d` and `Q`, using the stiffness of the
/// scene's `HarmonicRepulsion`), and rejects a pair of them that disagree.
fn resolve_damping(c: &mut Checker, systems: &mut [SystemSpec]) {
    let k_e = systems
        .iter()
        .find_map(|s| match s {
            SystemSpec::HarmonicRepulsion { k_e } => Some(*k_e),
            _ => None,
        })
        .unwrap_or(1.0);
    // Q = sqrt(m_s k_e) / (k_d D_s), in units with m_s = D_s = 1.
    let scale = k_e.sqrt();
    for s in systems.iter_mut() {
        if let SystemSpec::ContactDamping { k_d, quality } = s {
            match (*k_d, *quality) {
                (None, None) => {
                    *k_d = Some(DEFAULT_CONTACT_DAMPING);
                    *quality = Some(scale / DEFAULT_CONTACT_DAMPING);
                }
                (Some(k), None) => *quality = Some(scale / k),
                (None, Some(q)) => {
                    if !(q.is_finite() && q > 0.0) {
                        c.fail(
                            "Q",
                            format!("{q} is not accepted: the quality factor must be a finite number > 0 (the paper uses Q = 2)"),
                        );
                    }
                    *k_d = Some(scale / q);
                }
                (Some(k), Some(q)) => {
                    let expected = scale / q;
                    if (k - expected).abs() > 1e-9 * expected.abs() {
                        c.fail(
                            "Q",
                            format!("k_d = {k} and Q = {q} disagree (Q = sqrt(k_e)/k_d gives k_d = {expected} with k_e = {k_e}): give only one of them"),
                        );
                    }
                }
            }
        }
    }
}

fn check_dynamics(c: &mut Checker, systems: &[SystemSpec], shape: &ShapeSpec) {
    let count = |pred: &dyn Fn(&SystemSpec) -> bool| systems.iter().filter(|s| pred(s)).count();
    let broadphase = count(&|s| matches!(s, SystemSpec::CellList { .. }));
    let spine = count(&|s| matches!(s, SystemSpec::SpineContacts));
    let perram = count(&|s| matches!(s, SystemSpec::PerramWertheim));
    let laws = count(&|s| matches!(s, SystemSpec::HarmonicRepulsion { .. }));
    let damping = count(&|s| matches!(s, SystemSpec::ContactDamping { .. }));
    let mobility = count(&|s| matches!(s, SystemSpec::MeanFieldDrag { .. }));
    let heun = count(&|s| matches!(s, SystemSpec::Heun { .. }));
    let verlet = count(&|s| matches!(s, SystemSpec::VelocityVerlet { .. }));
    let mut need = |n: usize, what: &str, options: &str| {
        if n != 1 {
            c.fail(
                "dynamics",
                format!("found {n} {what}; exactly one is needed: {options}"),
            );
        }
    };
    need(broadphase, "broadphase systems", "CellList(skin: 0.3)");
    need(
        spine + perram,
        "narrowphase systems",
        "SpineContacts (2D spherocylinders) or PerramWertheim (3D ellipsoids)",
    );
    need(
        heun + verlet,
        "integrators",
        "Heun(dt: 0.02) for overdamped dynamics or VelocityVerlet(dt: 0.05) for inertial dynamics",
    );
    if laws == 0 {
        c.fail("dynamics", "no force law: add HarmonicRepulsion(k_e: 1.0)");
    }
    if damping > 1 {
        c.fail(
            "dynamics",
            format!("found {damping} ContactDamping systems; give at most one"),
        );
    }
    if heun == 1 && mobility != 1 {
        c.fail(
            "dynamics",
            format!("Heun integrates overdamped dynamics and needs exactly one mobility, found {mobility}: add MeanFieldDrag(k_d: 1.0)"),
        );
    }
    if heun == 1 && damping > 0 {
        c.fail(
            "dynamics",
            "ContactDamping acts on velocities that only inertial dynamics has: use VelocityVerlet(dt: 0.05), or drop ContactDamping (Heun takes its dissipation from MeanFieldDrag)",
        );
    }
    if verlet == 1 && mobility > 0 {
        c.fail(
            "dynamics",
            "VelocityVerlet integrates Newton's equations and takes no mobility: remove MeanFieldDrag (use ContactDamping(k_d: 0.5) for dissipation), or integrate overdamped dynamics with Heun(dt: 0.02)",
        );
    }
    if spine == 1 && !matches!(shape, ShapeSpec::Spherocylinder { .. }) {
        c.fail(
            "dynamics",
            "SpineContacts works on Spherocylinder particles only: use PerramWertheim for ellipsoids",
        );
    }
    if perram == 1 && !matches!(shape, ShapeSpec::Ellipsoid { .. }) {
        c.fail(
            "dynamics",
            "PerramWertheim works on Ellipsoid particles only: use SpineContacts for spherocylinders",
        );
    }
    if mobility == 1 && !matches!(shape, ShapeSpec::Spherocylinder { .. }) {
        c.fail(
            "dynamics",
            "MeanFieldDrag (the 2D mean-field model) works on Spherocylinder particles only: use ContactDamping with VelocityVerlet for ellipsoids",
        );
    }
    for s in systems {
        match *s {
            SystemSpec::CellList { skin } => c.positive("skin", skin, "the Verlet skin, e.g. 0.3"),
            SystemSpec::HarmonicRepulsion { k_e } => {
                c.positive("k_e", k_e, "the contact stiffness, 1 in the paper's units")
            }
            SystemSpec::MeanFieldDrag { k_d } => {
                c.positive("k_d", k_d, "the drag coefficient, 1 in the paper's units")
            }
            SystemSpec::Heun { dt } => c.positive("dt", dt, "the time step, 0.02 in the paper"),
            SystemSpec::VelocityVerlet { dt } => {
                c.positive("dt", dt, "the time step, 0.05 in the paper's 3D model")
            }
            SystemSpec::ContactDamping { k_d, .. } => {
                if let Some(k) = k_d {
                    if !(k.is_finite() && k >= 0.0) {
                        c.fail(
                            "k_d",
                            format!("{k} is not accepted: the damping coefficient must be finite and >= 0 (0.5 in the paper, 0 for elastic collisions)"),
                        );
                    }
                }
            }
            SystemSpec::SpineContacts | SystemSpec::PerramWertheim => {}
        }
    }
}
