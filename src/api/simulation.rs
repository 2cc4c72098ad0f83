//! A simulation driven from code: stepped, read and changed between steps, or run to the end
//! of its scene with the files `tumble run` writes.

use super::engine::{self, Engine};
use super::{Error, Progress, Scene};
use crate::run::ProgressHook;
use crate::scene::Resolved;
use serde_json::Value;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

/// A simulation of a scene, in 2D or 3D as its particles are.
///
/// Between calls the state is *prepared*: the forces, torques, velocities and contacts it
/// reports belong to the configuration it holds (as at a sample of a run). Arrays are
/// particle-major and flat: `positions()[k * dimension() + d]` is coordinate `d` of particle
/// `k`. Stepping samples the observers at the scene's cadence (in memory:
/// [`timeseries`](Self::timeseries), [`results`](Self::results)); a run
/// ([`run`](Self::run)) writes the output folder as `tumble run` does. Results are bitwise
/// the same for any number of threads, and the same as `tumble run` of the same scene.
pub struct Simulation {
    resolved: Resolved,
    engine: Box<dyn Engine>,
    pool: rayon::ThreadPool,
    threads: usize,
    summary: Option<Value>,
}

/// A function a run calls with its progress, on the thread that steps.
pub type ProgressFn = Box<dyn FnMut(&Progress) + Send>;

/// Options of [`Simulation::run`].
#[derive(Default)]
pub struct RunOptions {
    /// Output folder instead of the scene's (`output.dir`, default `out/<name>`).
    pub output: Option<PathBuf>,
    /// Replace the results of an earlier run in the folder.
    pub overwrite: bool,
    /// Called a few times a second with the run's progress (on the thread that steps), and
    /// at the last step of a run that finishes.
    pub progress: Option<ProgressFn>,
    /// Set (from any thread) to stop the run at the next step with a checkpoint: the run
    /// then ends with [`Error::Stopped`], and `tumble run --resume` continues it.
    pub stop: Option<Arc<AtomicBool>>,
}

/// Every contact of the current configuration, as arrays (one entry per contact).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Contacts {
    /// 2 or 3: numbers per point, normal and force.
    pub dimension: usize,
    /// First particle of each pair.
    pub i: Vec<u32>,
    /// Second particle of each pair.
    pub j: Vec<u32>,
    /// Contact point, in the box (`n × dimension`).
    pub point: Vec<f64>,
    /// Unit normal from j toward i (`n × dimension`).
    pub normal: Vec<f64>,
    /// Overlap `1 - xi` (`xi = r_ij/d_ij` for spherocylinders, the Perram-Wertheim
    /// `delta_ij` for ellipsoids).
    pub overlap: Vec<f64>,
    /// Force on i (j feels minus it), elastic plus pair dissipation (`n × dimension`).
    pub force: Vec<f64>,
}

/// The observables of the current configuration: every time-series column, and the director.
#[derive(Clone, Debug, PartialEq)]
pub struct Observables {
    /// Column names: `step`, `time`, `strain`, then each observer's (`S2`, `theta2`, ...).
    pub names: Vec<String>,
    /// Their values, as a run would write them in a row of `timeseries.csv` now.
    pub values: Vec<f64>,
    /// The director: the unit eigenvector of the largest eigenvalue (`S2`) of the nematic
    /// tensor (its sign is arbitrary).
    pub director: Vec<f64>,
}

impl Observables {
    /// The value of a column, if there is one of that name.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|k| self.values[k])
    }
}

/// A steady-state estimate, as in `summary.json`.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    /// What is estimated (`S2`, `pressure`, ...).
    pub name: String,
    /// The mean over the steady-state samples (NaN without samples).
    pub mean: f64,
    /// Its standard error from block averages (NaN with fewer than two blocks).
    pub error: f64,
    /// Samples behind it.
    pub samples: usize,
}

/// The samples taken so far, as the rows of `timeseries.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct Timeseries {
    /// Column names.
    pub columns: Vec<String>,
    /// Rows, flat: `columns.len()` numbers each.
    pub values: Vec<f64>,
}

impl Simulation {
    /// Checks the scene and builds its simulation on `threads` worker threads (its own
    /// pool; results do not depend on the count).
    pub fn new(scene: &Scene, threads: usize) -> Result<Self, Error> {
        if threads == 0 {
            return Err(Error::Usage("threads must be at least 1".into()));
        }
        let resolved = scene.resolve()?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| Error::Usage(format!("cannot start {threads} threads: {e}")))?;
        let engine = pool.install(|| engine::build(&resolved))?;
        Ok(Simulation {
            resolved,
            engine,
            pool,
            threads,
            summary: None,
        })
    }

    /// 2 or 3.
    pub fn dimension(&self) -> usize {
        self.engine.dimension()
    }
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.engine.len()
    }
    /// Whether there are no particles (never, for a built simulation).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Worker threads.
    pub fn threads(&self) -> usize {
        self.threads
    }
    /// Steps taken.
    pub fn step_count(&self) -> u64 {
        self.engine.step_count()
    }
    /// Steps the scene's run takes.
    pub fn run_steps(&self) -> u64 {
        self.resolved.steps
    }
    /// Accumulated strain.
    pub fn strain(&self) -> f64 {
        self.engine.strain()
    }
    /// Simulated time.
    pub fn time(&self) -> f64 {
        self.engine.time()
    }
    /// The scene's name (resolved: a scene without one is named after its file).
    pub fn name(&self) -> &str {
        self.resolved.scene.name.as_deref().unwrap_or_default()
    }
    /// The scene with every default filled in, as RON.
    pub fn resolved_ron(&self) -> String {
        self.resolved.to_ron()
    }
    /// The output folder a [`run`](Self::run) writes without [`RunOptions::output`].
    pub fn output_dir(&self) -> PathBuf {
        self.resolved.output_dir()
    }

    /// Takes `n` steps, sampling the observers at the scene's cadence. A step that fails
    /// (NaN, crossing spines, a move the time step does not resolve) returns
    /// [`Error::Fault`] and leaves the state before it.
    pub fn step(&mut self, n: u64) -> Result<(), Error> {
        let (engine, resolved) = (&mut self.engine, &self.resolved);
        self.pool.install(|| engine.step(resolved, n))
    }

    /// Runs the scene from its start to its end, writing its output folder as `tumble run`
    /// does (`timeseries.csv`, `summary.json`, tables, figures, trajectory and checkpoints as
    /// the scene asks); returns the summary. Refused once the simulation has been stepped:
    /// a run's files cover it from step 0.
    pub fn run(&mut self, options: RunOptions) -> Result<Value, Error> {
        if self.step_count() > 0 {
            return Err(Error::Usage(format!(
                "run() writes a whole run from step 0, and this simulation is at step {}: build a new Simulation of the scene to run it, or continue with step()",
                self.step_count()
            )));
        }
        let dir = options
            .output
            .clone()
            .unwrap_or_else(|| self.resolved.output_dir());
        let run_options = engine_options(options, dir.clone());
        let (engine, resolved) = (&mut self.engine, &self.resolved);
        let result = self.pool.install(|| engine.run(resolved, &run_options));
        // The samples are what the run wrote, stopped or not.
        if let Some(rows) = read_timeseries(&dir.join("timeseries.csv"), self.columns().len()) {
            self.engine.set_rows(rows);
        }
        let summary = result?;
        self.summary = Some(summary.clone());
        Ok(summary)
    }

    /// The summary of the last finished [`run`](Self::run) (`summary.json`), if any.
    pub fn summary(&self) -> Option<&Value> {
        self.summary.as_ref()
    }

    /// Centre positions, `n × dimension`, in the box `[-L/2, L/2)`.
    pub fn positions(&self) -> &[f64] {
        self.engine.positions()
    }
    /// Centre velocities, `n × dimension`.
    pub fn velocities(&self) -> &[f64] {
        self.engine.velocities()
    }
    /// Forces, `n × dimension`.
    pub fn forces(&self) -> &[f64] {
        self.engine.forces()
    }
    /// Torques: `n` (z components) in 2D, `n × 3` in 3D.
    pub fn torques(&self) -> &[f64] {
        self.engine.torques()
    }
    /// Angular velocities: `n` in 2D, `n × 3` in 3D.
    pub fn angular_velocities(&self) -> &[f64] {
        self.engine.angular_velocities()
    }
    /// Orientations: in 2D the unwrapped angle of each axis from +x (counter-clockwise,
    /// radians), `n`; in 3D unit quaternions `(w, x, y, z)` taking the body frame (symmetry
    /// axis along body x) to the lab, `n × 4`. A copy: the engine keeps them with other
    /// numbers.
    pub fn orientations(&self) -> Vec<f64> {
        self.engine.orientations()
    }
    /// Unit symmetry axes, `n × dimension` (a copy).
    pub fn axes(&self) -> Vec<f64> {
        self.engine.axes()
    }
    /// The box's lattice vectors now, one row each (`dimension × dimension`, row-major):
    /// `(L_x, 0)`, `(offset, L_y)` with the Lees-Edwards offset of the image above, and
    /// `(0, 0, L_z)` in 3D.
    pub fn box_vectors(&self) -> Vec<f64> {
        self.engine.lattice()
    }
    /// Species of each particle: 0 small, 1 big.
    pub fn species(&self) -> Vec<u8> {
        self.engine.species()
    }
    /// Every contact of the current configuration.
    pub fn contacts(&self) -> Contacts {
        self.engine.contacts()
    }
    /// The observables of the current configuration (nothing is accumulated).
    pub fn observables(&mut self) -> Observables {
        let (engine, resolved) = (&mut self.engine, &self.resolved);
        self.pool.install(|| engine.observables(resolved))
    }
    /// The steady-state estimates of the samples so far, as `summary.json` gives them
    /// (samples after the scene's `discard` count).
    pub fn results(&self) -> Vec<Estimate> {
        self.engine.estimates(self.resolved.scene.run.blocks)
    }
    /// The samples taken so far, as the rows of `timeseries.csv`.
    pub fn timeseries(&self) -> Timeseries {
        Timeseries {
            columns: self.columns().into_iter().map(String::from).collect(),
            values: self.engine.rows().to_vec(),
        }
    }
    fn columns(&self) -> Vec<&'static str> {
        self.engine.columns()
    }

    /// Moves the particles to new positions (`n × dimension`, each finite and in the box
    /// `[-L/2, L/2)`) and prepares the new configuration; refuses the whole array otherwise.
    pub fn set_positions(&mut self, positions: &[f64]) -> Result<(), Error> {
        let engine = &mut self.engine;
        self.pool.install(|| engine.set_positions(positions))
    }
    /// Turns the particles (2D: angles, `n`; 3D: unit quaternions `(w, x, y, z)`, `n × 4`).
    pub fn set_orientations(&mut self, orientations: &[f64]) -> Result<(), Error> {
        let engine = &mut self.engine;
        self.pool.install(|| engine.set_orientations(orientations))
    }
    /// Turns the particles so that their symmetry axes are these unit vectors
    /// (`n × dimension`).
    pub fn set_axes(&mut self, axes: &[f64]) -> Result<(), Error> {
        let engine = &mut self.engine;
        self.pool.install(|| engine.set_axes(axes))
    }
}

/// Continues the stopped run in `dir` from its newest good checkpoint, as `tumble run
/// --resume` does, on `threads` worker threads; returns the summary of the finished run
/// ([`RunOptions::output`] and [`RunOptions::overwrite`] do not apply: the run stays in its
/// folder).
pub fn resume(dir: &std::path::Path, threads: usize, options: RunOptions) -> Result<Value, Error> {
    if threads == 0 {
        return Err(Error::Usage("threads must be at least 1".into()));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::Usage(format!("cannot start {threads} threads: {e}")))?;
    let run_options = engine_options(options, dir.to_path_buf());
    Ok(pool.install(|| crate::run::resume(dir, &run_options))?)
}

/// The engine's options for the API's: quiet (a caller shows progress through its own
/// function), into `dir`.
fn engine_options(options: RunOptions, dir: PathBuf) -> crate::run::RunOptions {
    let progress = options.progress.map(|f| {
        let f = Mutex::new(f);
        ProgressHook(Arc::new(move |p: &Progress| {
            if let Ok(mut f) = f.lock() {
                f(p)
            }
        }))
    });
    crate::run::RunOptions {
        overwrite: options.overwrite,
        quiet: true,
        output: Some(dir),
        stop: options.stop,
        on_progress: progress,
        ..Default::default()
    }
}

/// The rows of a `timeseries.csv` with `columns` columns, flat; `None` if it cannot be read.
fn read_timeseries(path: &std::path::Path, columns: usize) -> Option<Vec<f64>> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut out = Vec::new();
    for line in text.lines().skip(1) {
        let cells: Vec<f64> = line
            .split(',')
            .map(|c| c.parse::<f64>().unwrap_or(f64::NAN))
            .collect();
        if cells.len() != columns {
            return None;
        }
        out.extend(cells);
    }
    Some(out)
}
