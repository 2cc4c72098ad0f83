//! Scenes in code: read from RON, built field by field, changed, checked.

use super::Error;
use crate::scene::{
    self as spec, BoxSpec, CheckpointEvery, CheckpointSpec, ObserverSpec, OutputSpec, Particles,
    Resolved, RunSpec, SceneError, SceneErrors, Span, SystemSpec, TrajectorySpec,
};
use crate::sweep::spec::{Field, Value};
use std::path::{Path, PathBuf};

/// The name errors give a scene that is not the unchanged text of a file: their line and
/// column then point into [`Scene::to_ron`].
const BUILT: &str = "<scene>";

/// A scene: the fields of a RON scene file, defaults not yet filled in.
///
/// A scene read from a file and left unchanged is checked against that file's text, so
/// [`check`](Self::check) reports the positions `tumble check FILE` reports. A scene built in
/// code or changed after it was read is checked against [`to_ron`](Self::to_ron), and its
/// errors name the file `<scene>`.
#[derive(Clone, Debug)]
pub struct Scene {
    spec: spec::Scene,
    /// The file it was read from, if any (it also gives the default name).
    path: Option<PathBuf>,
    /// The text it was parsed from, while unchanged.
    text: Option<String>,
}

/// Scenes are equal when their fields are, wherever they were read from.
impl PartialEq for Scene {
    fn eq(&self, other: &Self) -> bool {
        self.spec == other.spec
    }
}

/// What a check found in an accepted scene: its defaults filled in, its lengths in steps and
/// what is allowed but likely to go wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct Checked {
    /// The scene with every default filled in, as RON (what a run writes to
    /// `scene.resolved.ron`).
    pub resolved_ron: String,
    /// Steps the run takes.
    pub steps: u64,
    /// Steps between samples.
    pub sample_steps: u64,
    /// Steps discarded before steady-state averaging.
    pub discard_steps: u64,
    /// Warnings `tumble check` prints (a time step close to its stability limit).
    pub warnings: Vec<String>,
}

impl Scene {
    /// A scene from its fields (see [`crate::scene::Scene`], the RON file's structure).
    pub fn new(spec: spec::Scene) -> Self {
        Scene {
            spec,
            path: None,
            text: None,
        }
    }

    /// A builder with the three fields every scene needs still to be given.
    pub fn builder() -> SceneBuilder {
        SceneBuilder::default()
    }

    /// Parses RON scene text (unknown fields and names are refused with their position);
    /// values are checked by [`check`](Self::check).
    pub fn from_ron(text: &str) -> Result<Self, Error> {
        Self::parse(text, None)
    }

    /// Reads and parses a scene file, as `tumble check` does before it checks values.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, Error> {
        let path = path.as_ref();
        let text = spec::read(path)?;
        Self::parse(&text, Some(path))
    }

    fn parse(text: &str, path: Option<&Path>) -> Result<Self, Error> {
        let label = path.unwrap_or(Path::new(BUILT));
        let parsed = spec::parse_scene(text, label)?;
        Ok(Scene {
            spec: parsed,
            path: path.map(Path::to_path_buf),
            text: Some(text.to_string()),
        })
    }

    /// Parses the scene's fields from JSON (enum variants as `{"Variant": {fields}}`, unit
    /// variants as `"Variant"`, spans as `{"Strain": 2.0}`): the form a Python dict takes.
    pub fn from_json(text: &str) -> Result<Self, Error> {
        let parsed: spec::Scene = serde_json::from_str(text).map_err(|e| {
            Error::Scene(SceneErrors(vec![SceneError {
                file: BUILT.into(),
                position: None,
                field: String::new(),
                message: format!("{e}"),
            }]))
        })?;
        Ok(Scene::new(parsed))
    }

    /// The scene's fields as JSON, in the form [`from_json`](Self::from_json) reads.
    pub fn to_json(&self) -> String {
        serde_json::to_string(&self.spec).expect("a scene always serialises")
    }

    /// The scene as RON text (the fields given, no defaults filled in); parsing it gives
    /// this scene back.
    pub fn to_ron(&self) -> String {
        let config = ron::ser::PrettyConfig::default()
            .extensions(ron::extensions::Extensions::IMPLICIT_SOME);
        ron::ser::to_string_pretty(&self.spec, config).expect("a scene always serialises")
    }

    /// The scene's fields.
    pub fn spec(&self) -> &spec::Scene {
        &self.spec
    }

    /// The scene's fields, to change; the scene is then checked against
    /// [`to_ron`](Self::to_ron).
    pub fn spec_mut(&mut self) -> &mut spec::Scene {
        self.text = None;
        &mut self.spec
    }

    /// The file the scene was read from, if any.
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// This scene with one field set, as a sweep sets it (`phi`, `alpha`, `count`, `seed`,
    /// `strain_rate`, `dt`, `box`, `duration`, `discard`); refuses a field the scene does not
    /// have (`phi` of explicit particles, `strain_rate` of a still box). The value itself is
    /// checked by [`check`](Self::check).
    pub fn replace(&self, field: Field, value: Value) -> Result<Scene, Error> {
        let mut out = self.clone();
        out.set(field, value)?;
        Ok(out)
    }

    /// Sets one field in place (see [`replace`](Self::replace)).
    pub fn set(&mut self, field: Field, value: Value) -> Result<(), Error> {
        let mut changed = self.spec.clone();
        crate::sweep::expand::apply(&mut changed, field, value).map_err(|message| {
            Error::Scene(SceneErrors(vec![SceneError {
                file: self.label(),
                position: None,
                field: field.scene_field().into(),
                message,
            }]))
        })?;
        *self.spec_mut() = changed;
        Ok(())
    }

    /// Sets the scene's name (the default output folder is `out/<name>`).
    pub fn set_name(&mut self, name: &str) {
        self.spec_mut().name = Some(name.to_string());
    }

    /// Sets the output folder.
    pub fn set_output_dir(&mut self, dir: &Path) {
        self.spec_mut().output.dir = Some(dir.display().to_string());
    }

    /// Sets the sampling interval of the observers.
    pub fn set_sample_every(&mut self, every: Span) {
        self.spec_mut().run.sample_every = Some(every);
    }

    /// Sets the number of blocks of the block-average error bars.
    pub fn set_blocks(&mut self, blocks: usize) {
        self.spec_mut().run.blocks = blocks;
    }

    /// Records a trajectory at this cadence (`None`: no trajectory).
    pub fn set_trajectory(&mut self, every: Option<Span>) {
        let flush = self.spec.output.trajectory.map(|t| t.flush_seconds);
        self.spec_mut().output.trajectory = every.map(|every| TrajectorySpec {
            every,
            flush_seconds: flush.unwrap_or(2.0),
        });
    }

    /// Writes checkpoints at this cadence (`None`: only when stopped).
    pub fn set_checkpoint(&mut self, every: Option<CheckpointEvery>) {
        self.spec_mut().output.checkpoint = every.map(|every| CheckpointSpec { every });
    }

    /// Fills in the defaults and checks every value, as `tumble check` does (the time step
    /// against its stability limit included); returns every problem found.
    pub fn check(&self) -> Result<Checked, Error> {
        let r = self.resolve()?;
        Ok(Checked {
            resolved_ron: r.to_ron(),
            steps: r.steps,
            sample_steps: r.sample_steps,
            discard_steps: r.discard_steps,
            warnings: r.warnings.clone(),
        })
    }

    /// The scene resolved: what a simulation is built from.
    pub(crate) fn resolve(&self) -> Result<Resolved, Error> {
        if let (Some(text), Some(path)) = (&self.text, &self.path) {
            return Ok(spec::resolve(self.spec.clone(), text, path)?);
        }
        let mut named = self.spec.clone();
        if named.name.is_none() {
            // The name a file gives by its stem, or a plain default.
            let stem = self
                .path
                .as_deref()
                .and_then(Path::file_stem)
                .map(|s| s.to_string_lossy().into_owned());
            named.name = Some(stem.unwrap_or_else(|| "scene".into()));
        }
        let text = match &self.text {
            Some(t) => t.clone(),
            None => Scene::new(named.clone()).to_ron(),
        };
        Ok(spec::resolve(named, &text, Path::new(BUILT))?)
    }

    fn label(&self) -> String {
        match (&self.text, &self.path) {
            (Some(_), Some(p)) => p.display().to_string(),
            _ => BUILT.into(),
        }
    }
}

/// Builds a [`Scene`] field by field, the fields of a RON scene; `particles`, `box` and
/// `run` are required, the others have defaults.
#[derive(Clone, Debug, Default)]
pub struct SceneBuilder {
    name: Option<String>,
    seed: Option<u64>,
    particles: Option<Particles>,
    sim_box: Option<BoxSpec>,
    dynamics: Option<Vec<SystemSpec>>,
    observers: Option<Vec<ObserverSpec>>,
    run: Option<RunSpec>,
    output: OutputSpec,
}

impl SceneBuilder {
    /// `name`.
    pub fn name(mut self, name: &str) -> Self {
        self.name = Some(name.into());
        self
    }
    /// `seed`.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = Some(seed);
        self
    }
    /// `particles`.
    pub fn particles(mut self, particles: Particles) -> Self {
        self.particles = Some(particles);
        self
    }
    /// `box`.
    pub fn sim_box(mut self, sim_box: BoxSpec) -> Self {
        self.sim_box = Some(sim_box);
        self
    }
    /// `dynamics`.
    pub fn dynamics(mut self, systems: Vec<SystemSpec>) -> Self {
        self.dynamics = Some(systems);
        self
    }
    /// `observers`.
    pub fn observers(mut self, observers: Vec<ObserverSpec>) -> Self {
        self.observers = Some(observers);
        self
    }
    /// `run`, from its duration (sampling, discard and blocks at their defaults).
    pub fn duration(mut self, duration: Span) -> Self {
        self.run = Some(RunSpec {
            duration,
            sample_every: None,
            discard: None,
            blocks: spec::default_blocks(),
        });
        self
    }
    /// `run`, every field.
    pub fn run(mut self, run: RunSpec) -> Self {
        self.run = Some(run);
        self
    }
    /// `output`.
    pub fn output(mut self, output: OutputSpec) -> Self {
        self.output = output;
        self
    }

    /// The scene; refuses one without `particles`, `box` or `run`, naming them.
    pub fn build(self) -> Result<Scene, Error> {
        let missing: Vec<&str> = [
            ("particles", self.particles.is_none()),
            ("box", self.sim_box.is_none()),
            ("run", self.run.is_none()),
        ]
        .into_iter()
        .filter(|(_, m)| *m)
        .map(|(f, _)| f)
        .collect();
        let (Some(particles), Some(sim_box), Some(run)) = (self.particles, self.sim_box, self.run)
        else {
            return Err(Error::Scene(SceneErrors(
                missing
                    .into_iter()
                    .map(|f| SceneError {
                        file: BUILT.into(),
                        position: None,
                        field: f.into(),
                        message: format!(
                            "missing field `{f}`: every scene gives `particles`, `box` and `run`"
                        ),
                    })
                    .collect(),
            )));
        };
        Ok(Scene::new(spec::Scene {
            name: self.name,
            seed: self.seed.unwrap_or_else(spec::default_seed),
            particles,
            sim_box,
            dynamics: self.dynamics,
            observers: self.observers,
            run,
            output: self.output,
            sweep: None,
        }))
    }
}
