//! Running a scene: the step loop, sampling, progress, and the files a run leaves.
//!
//! Output folder contents:
//! - `scene.resolved.ron`: the scene with every default filled in, written first;
//! - `timeseries.csv`: one row per sample (step, time, strain, then each observer's columns);
//! - `summary.json`: steady-state averages with block-average errors, written last and
//!   atomically, so a folder without it holds no finished run;
//! - on failure, `error.txt` (what went wrong) and `last_good_state.csv` (the particles
//!   before the failing step) instead of a summary;
//! - `trajectory.mcap` if the scene asks for one (see [`crate::record`]), continued in
//!   `trajectory-001.mcap`, ... by resumed runs;
//! - `checkpoint-<step>.tmbck`, the last two, while the run is not finished (see
//!   [`crate::checkpoint`] and [`resume`]);
//! - `run.lock` while a run writes to the folder (see [`crate::lock`]).

use crate::checkpoint;
use crate::health::{Fault, Health, OverlapWatch};
use crate::lock::{FolderLock, LockError};
use crate::model::Simulation;
use crate::progress::Progress;
use crate::record::RecordSpace;
use crate::scene::{CheckpointCadence, Resolved};
use crate::summary::{format_value, last_good_state, summarise, table_csv, Timing};
use serde_json::Value;
use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tumble_systems::bodies::Kinematics;
use tumble_systems::error::SimError;
use tumble_systems::space::Space;

/// How to run.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Replace the results of an earlier run in the output folder.
    pub overwrite: bool,
    /// No progress output.
    pub quiet: bool,
    /// Output folder instead of the scene's.
    pub output: Option<PathBuf>,
    /// Set (by a SIGINT or SIGTERM handler) to stop at the next step boundary with a
    /// checkpoint.
    pub stop: Option<Arc<AtomicBool>>,
    /// Testing aid: behave as if stopped by a signal once this many steps have been run by
    /// this call (`--stop-after-steps`).
    pub stop_after_steps: Option<u64>,
    /// Wall time between plain progress lines when standard error is not a terminal
    /// (default [`crate::progress::PLAIN_EVERY`]).
    pub progress_every: Option<Duration>,
    /// Called at every progress report (a few times a second), also with `quiet`.
    pub on_progress: Option<ProgressHook>,
    /// Also write a checkpoint whenever this much wall time (s) has passed since the last
    /// one, whatever the scene's cadence: what a batch job asks for so that a node failure
    /// loses little. It does not change the run's results.
    pub checkpoint_seconds: Option<f64>,
}

/// Where a run is, as handed to a [`ProgressHook`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunProgress {
    /// The step reached.
    pub step: u64,
    /// The last step of the run.
    pub steps: u64,
    /// The strain reached.
    pub strain: f64,
    /// `S2` of the last sample, if the run measures it.
    pub s2: Option<f64>,
    /// The pressure of the last sample, if the run measures it.
    pub pressure: Option<f64>,
}

/// A function a run calls with its progress: what drives a progress bar of a caller's own
/// or checks, between steps, whether the caller wants the run stopped (through
/// [`RunOptions::stop`]).
#[derive(Clone)]
pub struct ProgressHook(pub Arc<dyn Fn(&RunProgress) + Send + Sync>);

impl std::fmt::Debug for ProgressHook {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ProgressHook")
    }
}

/// Why a run did not finish.
#[derive(Debug)]
pub enum RunError {
    /// The output folder cannot be used.
    Output(String),
    /// Another run holds the output folder (its lock names it).
    InUse(String),
    /// The simulation failed; the state before the failing step was saved.
    Simulation(Fault, PathBuf),
    /// The run was stopped (signal or `--stop-after-steps`) at `step` and can be resumed from
    /// the checkpoint it wrote.
    Stopped {
        /// The output folder.
        dir: PathBuf,
        /// The step the checkpoint holds.
        step: u64,
        /// The checkpoint file.
        checkpoint: PathBuf,
    },
    /// A run could not be resumed (no usable checkpoint, a folder that holds no run).
    Resume(String),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Output(m) | RunError::Resume(m) | RunError::InUse(m) => write!(f, "{m}"),
            RunError::Simulation(e, dir) => {
                write!(
                    f,
                    "the run stopped: {e}\nthe last good state is in {}",
                    dir.join("last_good_state.csv").display()
                )?;
                if let Some((_, cp)) = checkpoint::list(dir).first() {
                    write!(
                        f,
                        "\nthe last checkpoint, {}, is kept: `tumble run --resume {}` continues from it (with the same scene)",
                        cp.display(),
                        dir.display()
                    )?;
                }
                Ok(())
            }
            RunError::Stopped {
                dir,
                step,
                checkpoint,
            } => write!(
                f,
                "stopped at step {step}; checkpoint {} written: `tumble run --resume {}` continues the run",
                checkpoint.display(),
                dir.display()
            ),
        }
    }
}

impl std::error::Error for RunError {}

fn io_error(what: &str, path: &Path, e: std::io::Error) -> RunError {
    RunError::Output(format!("cannot {what} {}: {e}", path.display()))
}

/// Files a finished or failed run writes; an earlier run's are replaced only when asked.
const RESULT_FILES: [&str; 9] = [
    crate::record::FILE_NAME,
    "summary.json",
    "timeseries.csv",
    "scene.resolved.ron",
    "error.txt",
    "last_good_state.csv",
    "contact_angles.csv",
    "density_correlation.csv",
    "spectrum.csv",
];

/// Every file of an earlier run in `dir`: results, checkpoints and trajectory segments.
fn earlier_results(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = RESULT_FILES
        .iter()
        .map(|f| dir.join(f))
        .filter(|p| p.exists())
        .collect();
    out.extend(checkpoint::list(dir).into_iter().map(|(_, p)| p));
    out.extend(
        crate::record::segments(dir)
            .into_iter()
            .filter(|(k, _)| *k > 0)
            .map(|(_, p)| p),
    );
    out
}

/// Makes the output folder ready, refusing to mix results with an earlier run's.
pub fn prepare_output(dir: &Path, overwrite: bool) -> Result<(), RunError> {
    let existing = earlier_results(dir);
    if !existing.is_empty() {
        if !overwrite {
            let names: Vec<String> = existing
                .iter()
                .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
                .collect();
            return Err(RunError::Output(format!(
                "{} already holds results of a run ({}); pass --overwrite to replace them, choose another folder with --output, or continue a stopped run with --resume",
                dir.display(),
                names.join(", ")
            )));
        }
        for f in existing {
            fs::remove_file(&f).map_err(|e| io_error("remove", &f, e))?;
        }
    }
    fs::create_dir_all(dir).map_err(|e| io_error("create", dir, e))
}

/// Writes `contents` to `path` through a temporary file and a rename.
pub fn write_atomically(path: &Path, contents: &[u8]) -> Result<(), RunError> {
    let tmp = path.with_extension("tmp");
    let mut f = fs::File::create(&tmp).map_err(|e| io_error("create", &tmp, e))?;
    f.write_all(contents)
        .and_then(|_| f.sync_all())
        .map_err(|e| io_error("write", &tmp, e))?;
    fs::rename(&tmp, path).map_err(|e| io_error("rename", path, e))
}

/// Takes the lock on `dir` (creating the folder), saying so when it was left by a killed run.
fn take_lock(dir: &Path) -> Result<FolderLock, RunError> {
    fs::create_dir_all(dir).map_err(|e| io_error("create", dir, e))?;
    let lock = crate::lock::acquire(dir).map_err(|e| match e {
        LockError::InUse(m) => RunError::InUse(m),
        LockError::Io(m) => RunError::Output(m),
    })?;
    if let Some(old) = &lock.taken_over {
        // Said even with --quiet: the folder may hold a killed run's partial files.
        eprintln!(
            "warning: took over the lock {} left by a run that ended without releasing it ({old}): that run was killed or its machine went down",
            dir.join(crate::lock::LOCK_FILE).display()
        );
    }
    Ok(lock)
}

/// Runs a built simulation to the end of the scene; returns the summary it wrote.
pub fn run<S: RecordSpace>(
    resolved: &Resolved,
    mut sim: Simulation<S>,
    options: &RunOptions,
) -> Result<Value, RunError> {
    run_in_place(resolved, &mut sim, options)
}

/// [`run`] on a simulation the caller keeps: at the end it holds the last state reached (the
/// run's last step, the step it was stopped at, or the last good state of a failed run).
pub fn run_in_place<S: RecordSpace>(
    resolved: &Resolved,
    sim: &mut Simulation<S>,
    options: &RunOptions,
) -> Result<Value, RunError> {
    let dir = options
        .output
        .clone()
        .unwrap_or_else(|| resolved.output_dir());
    // Locked before anything in it is touched: an earlier run's files are replaced only when
    // no run is writing them.
    let lock = take_lock(&dir)?;
    prepare_output(&dir, options.overwrite)?;
    let scene_text = resolved.to_ron();
    let scene_path = dir.join("scene.resolved.ron");
    fs::write(&scene_path, &scene_text).map_err(|e| io_error("write", &scene_path, e))?;
    let csv_path = dir.join("timeseries.csv");
    let csv_file = fs::File::create(&csv_path).map_err(|e| io_error("create", &csv_path, e))?;
    let header = csv_header(sim);
    let mut csv = Csv::new(csv_file, csv_path, 0);
    csv.line(&header.join(","))?;
    let recorder = crate::record::start(&dir, resolved, &sim.state, &header_refs(&header))
        .map_err(RunError::Output)?;
    drive(
        resolved,
        sim,
        options,
        Start {
            dir,
            _lock: lock,
            scene_text,
            csv,
            recorder,
            samples: 0,
            segment: 0,
            earlier: Earlier::default(),
        },
    )
}

/// Continues the stopped run in `dir` from its newest good checkpoint (the older one if the
/// newest is unreadable, saying so): the simulation is rebuilt from `dir/scene.resolved.ron`,
/// the checkpoint applied, `timeseries.csv` cut back to the rows written before it, every
/// earlier trajectory segment that its writer left open closed (see
/// [`crate::record::close_segments`]), and the trajectory continued in a new segment.
/// Returns the summary, as [`run`] does.
pub fn resume(dir: &Path, options: &RunOptions) -> Result<Value, RunError> {
    let scene_path = dir.join("scene.resolved.ron");
    if !dir.is_dir() {
        return Err(RunError::Resume(format!(
            "{} is not a folder: give the output folder of a stopped run",
            dir.display()
        )));
    }
    let lock = take_lock(dir)?;
    if dir.join("summary.json").exists() {
        return Err(RunError::Resume(format!(
            "{} holds a finished run (summary.json): there is nothing to resume",
            dir.display()
        )));
    }
    let scene_text = fs::read_to_string(&scene_path).map_err(|e| {
        RunError::Resume(format!(
            "cannot read {}: {e}; --resume needs the output folder of a run that wrote checkpoints",
            scene_path.display()
        ))
    })?;
    let resolved = crate::scene::parse(&scene_text, &scene_path)
        .map_err(|e| RunError::Resume(format!("{e}\n(the run's resolved scene is unusable)")))?;
    // An edited scene is caught by the checkpoint, which holds the text it was taken with.
    let candidates = checkpoint::list(dir);
    if candidates.is_empty() {
        return Err(RunError::Resume(format!(
            "{} holds no checkpoint (checkpoint-<step>.tmbck): the run cannot be resumed; start it again with --overwrite",
            dir.display()
        )));
    }
    let resumed = Resumed {
        resolved: &resolved,
        dir,
        scene_text: &scene_text,
        candidates: &candidates,
        options,
    };
    match crate::model::build(&resolved).map_err(|e| RunError::Resume(format!("{e}")))? {
        crate::model::Model::Two(sim) => {
            resumed.with(sim, &|| crate::model::build_2d(&resolved), lock)
        }
        crate::model::Model::Three(sim) => {
            resumed.with(sim, &|| crate::model::build_3d(&resolved), lock)
        }
    }
}

/// A run being resumed: its scene, folder and checkpoints.
struct Resumed<'a> {
    resolved: &'a Resolved,
    dir: &'a Path,
    scene_text: &'a str,
    candidates: &'a [(u64, PathBuf)],
    options: &'a RunOptions,
}

impl Resumed<'_> {
    /// Tries the checkpoints newest first, each on a freshly built simulation (`first`, then
    /// what `rebuild` makes), so that a refused one leaves nothing behind.
    fn with<S: RecordSpace>(
        &self,
        first: Simulation<S>,
        rebuild: &dyn Fn() -> Result<Simulation<S>, crate::scene::SceneErrors>,
        lock: FolderLock,
    ) -> Result<Value, RunError> {
        let mut fresh = Some(first);
        let mut problems = Vec::new();
        for (_, path) in self.candidates {
            let mut sim = match fresh.take() {
                Some(s) => s,
                None => rebuild().map_err(|e| RunError::Resume(e.to_string()))?,
            };
            let attempt = checkpoint::read(path)
                .and_then(|bytes| checkpoint::decode(&bytes, self.resolved, self.scene_text, &sim))
                .and_then(|cp| {
                    let progress = checkpoint::Progress {
                        samples: cp.samples,
                        csv_bytes: cp.csv_bytes,
                        trajectory_segment: cp.trajectory_segment,
                        wall_seconds: cp.wall_seconds,
                        run_segments: cp.run_segments,
                        overlaps: cp.overlaps.clone(),
                    };
                    checkpoint::apply(cp, &mut sim).map(|_| progress)
                });
            match attempt {
                Ok(progress) => {
                    // Said even with --quiet: the run continues from further back than asked.
                    if !problems.is_empty() {
                        eprintln!(
                            "warning: resuming from the older checkpoint {}",
                            path.display()
                        );
                    }
                    return self.continue_from(&mut sim, progress, lock);
                }
                Err(m) => {
                    eprintln!("warning: checkpoint {} refused: {m}", path.display());
                    problems.push(format!("{}: {m}", path.display()));
                }
            }
        }
        Err(RunError::Resume(format!(
            "no usable checkpoint in {}:\n  {}",
            self.dir.display(),
            problems.join("\n  ")
        )))
    }

    fn continue_from<S: RecordSpace>(
        &self,
        sim: &mut Simulation<S>,
        progress: checkpoint::Progress,
        lock: FolderLock,
    ) -> Result<Value, RunError> {
        let dir = self.dir;
        let csv = cut_timeseries(dir, progress.csv_bytes)?;
        for f in ["error.txt", "last_good_state.csv"] {
            let _ = fs::remove_file(dir.join(f));
        }
        // Segments a killed writer left open are closed before the next one starts, so
        // that every segment is a complete file.
        // Said even with --quiet: a file of the run was rewritten.
        for note in crate::record::close_segments(dir).map_err(RunError::Output)? {
            eprintln!("{note}");
        }
        let header = csv_header(sim);
        // A new segment after every one on disk, so that none is overwritten (falling back to an
        // older checkpoint leaves the later segment's overlapping frames in place).
        let segment = crate::record::segments(dir)
            .last()
            .map(|(k, _)| k + 1)
            .unwrap_or(0)
            .max(progress.trajectory_segment + 1);
        let recorder = crate::record::start_segment(
            dir,
            self.resolved,
            &sim.state,
            &header_refs(&header),
            segment,
        )
        .map_err(RunError::Output)?;
        drive(
            self.resolved,
            sim,
            self.options,
            Start {
                dir: dir.to_path_buf(),
                _lock: lock,
                scene_text: self.scene_text.to_string(),
                csv,
                recorder,
                samples: progress.samples as usize,
                segment,
                earlier: Earlier {
                    wall_seconds: progress.wall_seconds,
                    segments: progress.run_segments,
                    overlaps: progress.overlaps,
                },
            },
        )
    }
}

/// Opens `timeseries.csv` in `dir` cut back to its first `bytes` bytes (the rows written
/// before the checkpoint; the resumed run writes the later ones again).
fn cut_timeseries(dir: &Path, bytes: u64) -> Result<Csv, RunError> {
    let csv_path = dir.join("timeseries.csv");
    let mut file = fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&csv_path)
        .map_err(|e| RunError::Resume(format!("cannot open {}: {e}", csv_path.display())))?;
    let len = file.metadata().map(|m| m.len()).unwrap_or(0);
    if len < bytes {
        return Err(RunError::Resume(format!(
            "{} has {len} bytes, fewer than the {bytes} the checkpoint was taken after: the time series was cut; the run cannot be continued bit for bit",
            csv_path.display(),
        )));
    }
    file.set_len(bytes)
        .map_err(|e| io_error("truncate", &csv_path, e))?;
    std::io::Seek::seek(&mut file, std::io::SeekFrom::End(0))
        .map_err(|e| io_error("seek", &csv_path, e))?;
    Ok(Csv::new(file, csv_path, bytes))
}

fn csv_header<S: Space>(sim: &Simulation<S>) -> Vec<String> {
    ["step", "time", "strain"]
        .into_iter()
        .chain(sim.columns())
        .map(String::from)
        .collect()
}

fn header_refs(h: &[String]) -> Vec<&str> {
    h.iter().map(String::as_str).collect()
}

/// `timeseries.csv`, counting the bytes written so that a checkpoint can say where it was.
struct Csv {
    out: BufWriter<fs::File>,
    path: PathBuf,
    bytes: u64,
}

impl Csv {
    fn new(file: fs::File, path: PathBuf, bytes: u64) -> Self {
        Csv {
            out: BufWriter::new(file),
            path,
            bytes,
        }
    }
    fn line(&mut self, text: &str) -> Result<(), RunError> {
        self.out
            .write_all(text.as_bytes())
            .and_then(|_| self.out.write_all(b"\n"))
            .map_err(|e| io_error("write", &self.path, e))?;
        self.bytes += text.len() as u64 + 1;
        Ok(())
    }
    fn flush(&mut self) -> Result<(), RunError> {
        self.out
            .flush()
            .and_then(|_| self.out.get_ref().sync_data())
            .map_err(|e| io_error("write", &self.path, e))
    }
}

/// What earlier segments of the run carried over (nothing for a fresh run).
#[derive(Clone, Debug, PartialEq)]
struct Earlier {
    /// Their wall time up to the checkpoint this segment starts from (s).
    wall_seconds: f64,
    /// Their number.
    segments: u32,
    /// The deep overlaps they saw.
    overlaps: OverlapWatch,
}

impl Default for Earlier {
    fn default() -> Self {
        Earlier {
            wall_seconds: 0.0,
            segments: 0,
            overlaps: OverlapWatch::default(),
        }
    }
}

/// Where a run starts: a fresh one or a resumed one.
struct Start {
    dir: PathBuf,
    /// Held for the whole run: one writer per folder.
    _lock: FolderLock,
    scene_text: String,
    csv: Csv,
    recorder: Option<crate::record::Recorder>,
    samples: usize,
    segment: u32,
    earlier: Earlier,
}

/// How the step loop ended.
enum Ended {
    Finished,
    Stopped(u64, PathBuf),
    /// A fault, and whether it arose while taking a step (not in the state it started from).
    Failed(SimError, bool),
    Output(RunError),
}

/// The running segment: what the step loop keeps besides the simulation.
struct Segment<'a> {
    resolved: &'a Resolved,
    options: &'a RunOptions,
    start: Start,
    health: Health,
    first_step: u64,
    started: Instant,
    last_checkpoint: Instant,
}

impl Segment<'_> {
    /// Wall time of the run so far, earlier segments included.
    fn wall_seconds(&self) -> f64 {
        self.start.earlier.wall_seconds + self.started.elapsed().as_secs_f64()
    }

    fn write_checkpoint<S: Space>(&mut self, sim: &Simulation<S>) -> Result<PathBuf, RunError> {
        self.start.csv.flush()?;
        // Every frame before the checkpoint is on disk before it: a resume from it leaves no
        // gap in the trajectory.
        if let Some(r) = self.start.recorder.as_mut() {
            r.sync();
        }
        let progress = checkpoint::Progress {
            samples: self.start.samples as u64,
            csv_bytes: self.start.csv.bytes,
            trajectory_segment: self.start.segment,
            wall_seconds: self.wall_seconds(),
            run_segments: self.start.earlier.segments + 1,
            overlaps: self.health.overlaps.clone(),
        };
        let cp = checkpoint::capture(self.resolved, &self.start.scene_text, sim, progress);
        let path = checkpoint::write(
            &self.start.dir,
            sim.state.clock.step,
            &checkpoint::encode(&cp),
        )
        .map_err(RunError::Output)?;
        self.last_checkpoint = Instant::now();
        Ok(path)
    }

    /// At the boundary before `step` (moved to, not prepared): a checkpoint if one is due or
    /// the run is asked to stop; `Some` when the loop must end.
    fn boundary<S: Space>(&mut self, sim: &Simulation<S>, step: u64, first: u64) -> Option<Ended> {
        let stop = self
            .options
            .stop
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
            || self.options.stop_after_steps == Some(step - first);
        let due = match self.resolved.checkpoint {
            Some(CheckpointCadence::Steps(k)) => step % k == 0,
            Some(CheckpointCadence::Seconds(t)) => {
                step % 64 == 0 && self.last_checkpoint.elapsed().as_secs_f64() >= t
            }
            None => false,
        } || self
            .options
            .checkpoint_seconds
            .is_some_and(|t| step % 64 == 0 && self.last_checkpoint.elapsed().as_secs_f64() >= t);
        if !(stop || due) {
            return None;
        }
        match self.write_checkpoint(sim) {
            Ok(path) if stop => Some(Ended::Stopped(step, path)),
            Ok(_) => None,
            Err(e) => Some(Ended::Output(e)),
        }
    }

    /// Samples the prepared state at `step` into `row` and writes its time-series line.
    fn sample<S: Space>(
        &mut self,
        sim: &mut Simulation<S>,
        step: u64,
        row: &mut Vec<f64>,
    ) -> Result<(), RunError> {
        sample_row(sim, step >= self.resolved.discard_steps, row);
        let line: Vec<String> = std::iter::once(step.to_string())
            .chain(row[1..].iter().map(|v| format_value(*v)))
            .collect();
        self.start.csv.line(&line.join(","))?;
        self.start.samples += 1;
        Ok(())
    }
}

/// Whether a run samples its observers at `step`: at the scene's cadence and at its last step.
pub fn is_sampled(resolved: &Resolved, step: u64) -> bool {
    step % resolved.sample_steps == 0 || step == resolved.steps
}

/// Samples the prepared state of `sim` into `row`: step, time, strain, then every observer's
/// columns, accumulating steady-state samples when `steady`. The world is brought up to date
/// first: it is the state of record for everything that reads a sample.
pub fn sample_row<S: Space>(sim: &mut Simulation<S>, steady: bool, row: &mut Vec<f64>) {
    sim.state.sync_world();
    row.clear();
    row.push(sim.state.clock.step as f64);
    row.push(sim.state.clock.time());
    row.push(sim.state.strain());
    for o in sim.observers.iter_mut() {
        o.sample(&sim.state, steady, row);
    }
}

fn drive<S: RecordSpace>(
    resolved: &Resolved,
    sim: &mut Simulation<S>,
    options: &RunOptions,
    start: Start,
) -> Result<Value, RunError> {
    for w in &resolved.warnings {
        eprintln!("warning: {w}");
    }
    let columns = sim.columns();
    let steps = resolved.steps;
    let first_step = sim.state.clock.step;
    let mut progress = Progress::new(
        steps,
        first_step,
        sim.state.len(),
        options.quiet,
        options
            .progress_every
            .unwrap_or(crate::progress::PLAIN_EVERY),
    );
    let s2_column = columns.iter().position(|c| *c == "S2");
    let p_column = columns.iter().position(|c| *c == "pressure");
    let mut health = Health::new(resolved, sim);
    health.overlaps = start.earlier.overlaps.clone();
    let mut seg = Segment {
        resolved,
        options,
        start,
        health,
        first_step,
        started: Instant::now(),
        last_checkpoint: Instant::now(),
    };
    let mut last_report = Instant::now();
    let mut row: Vec<f64> = Vec::with_capacity(columns.len() + 3);
    let mut last_row: Vec<f64> = Vec::new();
    let mut before = Kinematics::<S>::default();

    let mut ended = Ended::Finished;
    for step in first_step..=steps {
        if step > first_step {
            if let Some(e) = seg.boundary(sim, step, first_step) {
                ended = e;
                break;
            }
        }
        let sampled = is_sampled(resolved, step);
        // Contacts, energy and virial are listed only for a step that is sampled.
        sim.integrator.observe_next(sampled);
        if let Err(e) = sim.prepare().and_then(|_| seg.health.watch(sim, sampled)) {
            ended = Ended::Failed(e, false);
            break;
        }
        if sampled {
            if let Err(e) = seg.sample(sim, step, &mut row) {
                ended = Ended::Output(e);
                break;
            }
            last_row.clone_from(&row);
        }
        if let Some(r) = seg.start.recorder.as_mut() {
            r.on_step(&sim.state, step, sampled.then_some(&row[..]));
        }
        if step == steps {
            break;
        }
        before.clone_from(&sim.state.bodies.kin);
        if let Err(e) = sim
            .advance()
            .and_then(|_| seg.health.check_move(&before, sim))
        {
            if sim.state.clock.step > step {
                // The step went through but moved too far: keep the state before it.
                std::mem::swap(&mut sim.state.bodies.kin, &mut before);
                sim.state.clock.step = step;
            }
            ended = Ended::Failed(e, true);
            break;
        }
        if step % 256 == 0 && last_report.elapsed() > Duration::from_millis(200) {
            last_report = Instant::now();
            let pick = |c: Option<usize>| c.and_then(|k| last_row.get(k + 3)).copied();
            progress.update(
                step,
                &status_line(sim.state.strain(), pick(s2_column), pick(p_column)),
            );
            if let Some(hook) = &options.on_progress {
                (hook.0)(&RunProgress {
                    step,
                    steps,
                    strain: sim.state.strain(),
                    s2: pick(s2_column),
                    pressure: pick(p_column),
                });
            }
        }
    }
    progress.finish();
    finish(seg, sim, ended)
}

/// Closes the files of a segment that ended as `ended` and writes what it leaves: the
/// summary of a finished run, the last good state of a failed one.
fn finish<S: RecordSpace>(
    mut seg: Segment<'_>,
    sim: &mut Simulation<S>,
    ended: Ended,
) -> Result<Value, RunError> {
    let resolved = seg.resolved;
    let flushed = seg.start.csv.flush();
    let segment_seconds = seg.started.elapsed().as_secs_f64();
    let fault = match &ended {
        Ended::Failed(e, in_step) => Some(Fault {
            advice: seg.health.advice(e, resolved, sim.state.strain(), *in_step),
            error: e.clone(),
        }),
        _ => None,
    };
    let recorded = seg.start.recorder.take().map(|mut r| {
        if matches!(ended, Ended::Stopped(..) | Ended::Output(_)) {
            r.set_stopped();
        }
        r.finish(
            &sim.state,
            fault.as_ref().map(|f| f as &dyn std::fmt::Display),
        )
    });
    if let Some(Err(m)) = &recorded {
        if !matches!(ended, Ended::Finished) {
            eprintln!("warning: {m}");
        }
    }
    let dir = seg.start.dir.clone();
    let warnings = seg.health.warnings(resolved.steps);
    if !matches!(ended, Ended::Stopped(..)) {
        for w in &warnings {
            eprintln!("warning: {}", w["message"].as_str().unwrap_or_default());
        }
    }
    match ended {
        Ended::Failed(..) => {
            let fault = fault.expect("a failed run has its fault");
            let _ = fs::write(dir.join("error.txt"), format!("{fault}\n"));
            let path = dir.join("last_good_state.csv");
            fs::write(&path, last_good_state(sim)).map_err(|e| io_error("write", &path, e))?;
            return Err(RunError::Simulation(fault, dir));
        }
        Ended::Output(e) => {
            let mut m = format!("{e}\nthe run stopped at step {}", sim.state.clock.step);
            if let Some((_, cp)) = checkpoint::list(&dir).first() {
                m.push_str(&format!(
                    "; its last checkpoint, {}, is kept: `tumble run --resume {}` continues from it once the problem is fixed",
                    cp.display(),
                    dir.display()
                ));
            }
            return Err(RunError::Output(m));
        }
        Ended::Stopped(step, checkpoint) => {
            flushed?;
            return Err(RunError::Stopped {
                dir,
                step,
                checkpoint,
            });
        }
        Ended::Finished => {}
    }
    flushed?;

    sim.state.sync_world();
    for table in sim.observers.iter().flat_map(|o| o.tables()) {
        write_atomically(
            &dir.join(format!("{}.csv", table.name)),
            table_csv(&table).as_bytes(),
        )?;
    }
    let timing = Timing {
        first_step: seg.first_step,
        segment_seconds,
        total_seconds: seg.start.earlier.wall_seconds + segment_seconds,
        segments: seg.start.earlier.segments + 1,
    };
    let mut summary = summarise(resolved, sim, timing, seg.start.samples, warnings);
    summary["steady_state"]["stationarity"] = crate::stationarity::assess(
        &dir.join("timeseries.csv"),
        resolved.discard_steps,
        resolved.scene.run.blocks,
    );
    let text = serde_json::to_string_pretty(&summary).expect("summary serialises");
    write_atomically(&dir.join("summary.json"), format!("{text}\n").as_bytes())?;
    // A finished run needs no checkpoints: its results are complete.
    for (_, cp) in checkpoint::list(&dir) {
        let _ = fs::remove_file(cp);
    }
    if let Some(Err(m)) = recorded {
        return Err(RunError::Output(format!(
            "{m}\nthe other results are complete; `tumble inspect` reads what was recorded"
        )));
    }
    Ok(summary)
}

fn status_line(strain: f64, s2: Option<f64>, p: Option<f64>) -> String {
    let mut s = format!("strain {strain:.4}");
    if let Some(v) = s2 {
        s.push_str(&format!("  S2 {v:.3}"));
    }
    if let Some(v) = p {
        s.push_str(&format!("  p {v:.3e}"));
    }
    s
}
