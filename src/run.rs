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
//!   [`crate::checkpoint`] and [`resume`]).

use crate::checkpoint;
use crate::model::Simulation;
use crate::record::RecordSpace;
use crate::scene::{CheckpointCadence, Resolved};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde_json::{json, Map, Value};
use std::fs;
use std::io::{BufWriter, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tumble_systems::bodies::Kinematics;
use tumble_systems::error::SimError;
use tumble_systems::observe::Observer;
use tumble_systems::space::{Space, Vector};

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
}

/// Why a run did not finish.
#[derive(Debug)]
pub enum RunError {
    /// The output folder cannot be used.
    Output(String),
    /// The simulation failed; the state before the failing step was saved.
    Simulation(SimError, PathBuf),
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
            RunError::Output(m) | RunError::Resume(m) => write!(f, "{m}"),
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

fn format_value(v: f64) -> String {
    // Shortest representation that round-trips: bit-exact time series in text.
    format!("{v:?}")
}

/// Runs a built simulation to the end of the scene; returns the summary it wrote.
pub fn run<S: RecordSpace>(
    resolved: &Resolved,
    sim: Simulation<S>,
    options: &RunOptions,
) -> Result<Value, RunError> {
    let dir = options
        .output
        .clone()
        .unwrap_or_else(|| resolved.output_dir());
    prepare_output(&dir, options.overwrite)?;
    let scene_text = resolved.to_ron();
    let scene_path = dir.join("scene.resolved.ron");
    fs::write(&scene_path, &scene_text).map_err(|e| io_error("write", &scene_path, e))?;
    let csv_path = dir.join("timeseries.csv");
    let csv_file = fs::File::create(&csv_path).map_err(|e| io_error("create", &csv_path, e))?;
    let header = csv_header(&sim);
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
            scene_text,
            csv,
            recorder,
            samples: 0,
            segment: 0,
        },
    )
}

/// Continues the stopped run in `dir` from its newest good checkpoint (the older one if the
/// newest is unreadable, saying so): the simulation is rebuilt from `dir/scene.resolved.ron`,
/// the checkpoint applied, `timeseries.csv` cut back to the rows written before it, and the
/// trajectory continued in a new segment. Returns the summary, as [`run`] does.
pub fn resume(dir: &Path, options: &RunOptions) -> Result<Value, RunError> {
    let scene_path = dir.join("scene.resolved.ron");
    if !dir.is_dir() {
        return Err(RunError::Resume(format!(
            "{} is not a folder: give the output folder of a stopped run",
            dir.display()
        )));
    }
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
    match crate::model::build(&resolved).map_err(|e| RunError::Resume(format!("{e}")))? {
        crate::model::Model::Two(sim) => {
            let rebuild = || crate::model::build_2d(&resolved);
            resume_with(
                &resolved,
                sim,
                &rebuild,
                dir,
                &scene_text,
                &candidates,
                options,
            )
        }
        crate::model::Model::Three(sim) => {
            let rebuild = || crate::model::build_3d(&resolved);
            resume_with(
                &resolved,
                sim,
                &rebuild,
                dir,
                &scene_text,
                &candidates,
                options,
            )
        }
    }
}

/// Tries the checkpoints newest first, each on a freshly built simulation (`first`, then
/// what `rebuild` makes), so that a refused one leaves nothing behind.
fn resume_with<S: RecordSpace>(
    resolved: &Resolved,
    first: Simulation<S>,
    rebuild: &dyn Fn() -> Result<Simulation<S>, crate::scene::SceneErrors>,
    dir: &Path,
    scene_text: &str,
    candidates: &[(u64, PathBuf)],
    options: &RunOptions,
) -> Result<Value, RunError> {
    let mut fresh = Some(first);
    let mut problems = Vec::new();
    for (_, path) in candidates {
        let mut sim = match fresh.take() {
            Some(s) => s,
            None => rebuild().map_err(|e| RunError::Resume(e.to_string()))?,
        };
        let attempt = checkpoint::read(path)
            .and_then(|bytes| checkpoint::decode(&bytes, resolved, scene_text, &sim))
            .and_then(|cp| {
                let progress = checkpoint::Progress {
                    samples: cp.samples,
                    csv_bytes: cp.csv_bytes,
                    trajectory_segment: cp.trajectory_segment,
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
                return continue_from(resolved, sim, dir, scene_text, progress, options);
            }
            Err(m) => {
                eprintln!("warning: checkpoint {} refused: {m}", path.display());
                problems.push(format!("{}: {m}", path.display()));
            }
        }
    }
    Err(RunError::Resume(format!(
        "no usable checkpoint in {}:\n  {}",
        dir.display(),
        problems.join("\n  ")
    )))
}

fn continue_from<S: RecordSpace>(
    resolved: &Resolved,
    sim: Simulation<S>,
    dir: &Path,
    scene_text: &str,
    progress: checkpoint::Progress,
    options: &RunOptions,
) -> Result<Value, RunError> {
    let csv_path = dir.join("timeseries.csv");
    let file = fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&csv_path)
        .map_err(|e| RunError::Resume(format!("cannot open {}: {e}", csv_path.display())))?;
    let len = file.metadata().map(|m| m.len()).unwrap_or(0);
    if len < progress.csv_bytes {
        return Err(RunError::Resume(format!(
            "{} has {len} bytes, fewer than the {} the checkpoint was taken after: the time series was cut; the run cannot be continued bit for bit",
            csv_path.display(),
            progress.csv_bytes
        )));
    }
    // Rows written after the checkpoint are written again by the resumed run.
    file.set_len(progress.csv_bytes)
        .map_err(|e| io_error("truncate", &csv_path, e))?;
    let mut file = file;
    std::io::Seek::seek(&mut file, std::io::SeekFrom::End(0))
        .map_err(|e| io_error("seek", &csv_path, e))?;
    let csv = Csv::new(file, csv_path, progress.csv_bytes);
    for f in ["error.txt", "last_good_state.csv"] {
        let _ = fs::remove_file(dir.join(f));
    }
    let header = csv_header(&sim);
    // A new segment after every one on disk, so that none is overwritten (falling back to an
    // older checkpoint leaves the later segment's overlapping frames in place).
    let segment = crate::record::segments(dir)
        .last()
        .map(|(k, _)| k + 1)
        .unwrap_or(0)
        .max(progress.trajectory_segment + 1);
    let recorder =
        crate::record::start_segment(dir, resolved, &sim.state, &header_refs(&header), segment)
            .map_err(RunError::Output)?;
    drive(
        resolved,
        sim,
        options,
        Start {
            dir: dir.to_path_buf(),
            scene_text: scene_text.to_string(),
            csv,
            recorder,
            samples: progress.samples as usize,
            segment,
        },
    )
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

/// Where a run starts: a fresh one or a resumed one.
struct Start {
    dir: PathBuf,
    scene_text: String,
    csv: Csv,
    recorder: Option<crate::record::Recorder>,
    samples: usize,
    segment: u32,
}

/// How the step loop ended.
enum Ended {
    Finished,
    Stopped(u64, PathBuf),
    Failed(SimError),
    Output(RunError),
}

/// Largest non-affine move in one step, as a fraction of the particle's size, before the run
/// is stopped as unstable: a stable step moves particles by a few percent of their size.
const MAX_STEP_FRACTION: f64 = 0.25;
/// Move per step, as a fraction of a particle's size, that a suggested time step aims at.
const SAFE_STEP_FRACTION: f64 = 0.05;
/// Deepest overlap `1 - xi` tolerated once the initial configuration has relaxed.
const MAX_OVERLAP: f64 = 0.5;
/// Simulated time given to the random initial configuration to relax its overlaps.
const RELAX_TIME: f64 = 50.0;

/// Size of each particle: the diameter of the disk (sphere) of the same area (volume).
fn sizes<S: Space>(sim: &Simulation<S>) -> Vec<f64> {
    sim.state
        .bodies
        .measure
        .iter()
        .map(|m| {
            if S::DIM == 2 {
                2.0 * (m / std::f64::consts::PI).sqrt()
            } else {
                (6.0 * m / std::f64::consts::PI).cbrt()
            }
        })
        .collect()
}

/// Catches a time step too large for the dynamics before it produces NaN: a step that moved
/// a particle (beyond the host flow) by a large part of its size. `before` is the state
/// before the step, `sim` the state after it.
fn check_step<S: Space>(
    before: &Kinematics<S>,
    sim: &Simulation<S>,
    size: &[f64],
) -> Result<(), SimError> {
    let st = &sim.state;
    let step = st.clock.step - 1;
    let dt = st.clock.dt;
    let from = st.strain_at(step);
    let geom = st.geometry();
    let mut worst = (0.0f64, 0usize);
    for (k, (r, r0)) in st.bodies.kin.pos.iter().zip(&before.pos).enumerate() {
        let (d, _) = geom.min_image(*r - geom.affine_map(*r0, from));
        let frac = d.length_squared().sqrt() / size[k];
        if frac > worst.0 || frac.is_nan() {
            worst = (frac, k);
        }
    }
    if worst.0 > MAX_STEP_FRACTION || worst.0.is_nan() {
        let (frac, k) = worst;
        return Err(SimError::Unstable {
            step,
            message: format!(
                "particle {k} moved {:.3} beyond the host flow ({:.0}% of its size) in step {step}: the time step dt = {dt} is too large for the forces present (the dynamics is unstable); dt = {:.3e} keeps every move below {:.0}% of a particle's size",
                frac * size[k],
                100.0 * frac,
                dt * SAFE_STEP_FRACTION / frac,
                100.0 * SAFE_STEP_FRACTION
            ),
        });
    }
    Ok(())
}

/// Catches what a prepared state shows of a time step too large: a contact overlapping far
/// more than a relaxed packing allows; and a box deformed past what its particles need.
fn check_health<S: Space>(
    sim: &Simulation<S>,
    relax_steps: u64,
    needed_width: f64,
) -> Result<(), SimError> {
    let st = &sim.state;
    let step = st.clock.step;
    let dt = st.clock.dt;
    let geom = st.geometry();
    if step >= relax_steps {
        if let Some(c) = st.totals.deepest {
            let overlap = c.overlap;
            if overlap > MAX_OVERLAP {
                return Err(SimError::Unstable {
                    step,
                    message: format!(
                        "particles {} and {} overlap by {overlap:.3} (1 - xi; relaxed packings stay below {MAX_OVERLAP}) at step {step}, after the initial relaxation of {relax_steps} steps: the time step dt = {dt} is too large for this strain rate and packing; try dt = {:.3e}",
                        c.i,
                        c.j,
                        dt * 0.25
                    ),
                });
            }
        }
    }
    let width = geom.min_width();
    if width <= needed_width {
        return Err(SimError::Unstable {
            step,
            message: format!(
                "the box is deformed past its limit at step {step} (strain {:.4}): its narrowest side {width:.3} is below the {needed_width:.3} the particles and the skin need; shorten the pure-shear run or start from a less elongated box",
                st.strain()
            ),
        });
    }
    Ok(())
}

fn drive<S: RecordSpace>(
    resolved: &Resolved,
    mut sim: Simulation<S>,
    options: &RunOptions,
    start: Start,
) -> Result<Value, RunError> {
    let Start {
        dir,
        scene_text,
        mut csv,
        mut recorder,
        mut samples,
        segment,
    } = start;
    let columns = sim.columns();
    let steps = resolved.steps;
    let n = sim.state.len();
    let first_step = sim.state.clock.step;
    let progress = progress_bar(steps, options.quiet);
    progress.set_position(first_step);
    let s2_column = columns.iter().position(|c| *c == "S2");
    let p_column = columns.iter().position(|c| *c == "pressure");
    let size = sizes(&sim);
    let dt = sim.state.clock.dt;
    let relax_steps = (RELAX_TIME / dt).ceil().min(u64::MAX as f64) as u64;
    let max_reach = sim.state.bodies.reach.iter().cloned().fold(0.0, f64::max);
    let needed_width = 2.0 * (2.0 * max_reach + sim.state.neighbors.skin);
    let started = Instant::now();
    let mut last_report = Instant::now();
    let mut last_plain = Instant::now();
    let mut last_checkpoint = Instant::now();
    let mut row: Vec<f64> = Vec::with_capacity(columns.len() + 3);
    let mut last_row: Vec<f64> = Vec::new();
    let mut before = Kinematics::<S>::default();

    let write_checkpoint =
        |sim: &Simulation<S>, csv: &mut Csv, samples: usize| -> Result<PathBuf, RunError> {
            csv.flush()?;
            let progress = checkpoint::Progress {
                samples: samples as u64,
                csv_bytes: csv.bytes,
                trajectory_segment: segment,
            };
            let cp = checkpoint::capture(resolved, &scene_text, sim, progress);
            checkpoint::write(&dir, sim.state.clock.step, &checkpoint::encode(&cp))
                .map_err(RunError::Output)
        };

    let mut ended = Ended::Finished;
    for step in first_step..=steps {
        // A step boundary: the state has moved to `step` and is not yet prepared.
        if step > first_step {
            let stop = options
                .stop
                .as_ref()
                .is_some_and(|f| f.load(Ordering::Relaxed))
                || options.stop_after_steps == Some(step - first_step);
            let due = match resolved.checkpoint {
                Some(CheckpointCadence::Steps(k)) => step % k == 0,
                Some(CheckpointCadence::Seconds(t)) => {
                    step % 64 == 0 && last_checkpoint.elapsed().as_secs_f64() >= t
                }
                None => false,
            };
            if stop || due {
                match write_checkpoint(&sim, &mut csv, samples) {
                    Ok(path) => {
                        last_checkpoint = Instant::now();
                        if stop {
                            ended = Ended::Stopped(step, path);
                            break;
                        }
                    }
                    Err(e) => {
                        ended = Ended::Output(e);
                        break;
                    }
                }
            }
        }
        let sampled = step % resolved.sample_steps == 0 || step == steps;
        // Contacts, energy and virial are listed only for a step that is sampled.
        sim.integrator.observe_next(sampled);
        if let Err(e) = sim
            .prepare()
            .and_then(|_| check_health(&sim, relax_steps, needed_width))
        {
            ended = Ended::Failed(e);
            break;
        }
        if sampled {
            // The world is the state of record: bring it up to date for everything that
            // reads the sample (observers, recorder).
            sim.state.sync_world();
            let steady = step >= resolved.discard_steps;
            row.clear();
            row.push(step as f64);
            row.push(sim.state.clock.time());
            row.push(sim.state.strain());
            for o in sim.observers.iter_mut() {
                o.sample(&sim.state, steady, &mut row);
            }
            let line: Vec<String> = std::iter::once(step.to_string())
                .chain(row[1..].iter().map(|v| format_value(*v)))
                .collect();
            if let Err(e) = csv.line(&line.join(",")) {
                ended = Ended::Output(e);
                break;
            }
            last_row.clone_from(&row);
            samples += 1;
        }
        if let Some(r) = recorder.as_mut() {
            r.on_step(&sim.state, step, sampled.then_some(&row[..]));
        }
        if step == steps {
            break;
        }
        before.clone_from(&sim.state.bodies.kin);
        if let Err(e) = sim.advance().and_then(|_| check_step(&before, &sim, &size)) {
            if sim.state.clock.step > step {
                // The step went through but moved too far: keep the state before it.
                std::mem::swap(&mut sim.state.bodies.kin, &mut before);
                sim.state.clock.step = step;
            }
            ended = Ended::Failed(e);
            break;
        }
        if step % 256 == 0 && last_report.elapsed() > Duration::from_millis(200) {
            last_report = Instant::now();
            let pick = |c: Option<usize>| c.and_then(|k| last_row.get(k + 3)).copied();
            let msg = status_line(sim.state.strain(), pick(s2_column), pick(p_column));
            progress.set_position(step);
            progress.set_message(msg.clone());
            if progress.is_hidden()
                && !options.quiet
                && last_plain.elapsed() > Duration::from_secs(30)
            {
                last_plain = Instant::now();
                eprintln!("step {step}/{steps} {msg}");
            }
        }
    }
    progress.finish_and_clear();
    let flushed = csv.flush();
    let wall = started.elapsed().as_secs_f64();
    let failure = match &ended {
        Ended::Failed(e) => Some(e),
        _ => None,
    };
    let recorded = recorder.map(|mut r| {
        if matches!(ended, Ended::Stopped(..) | Ended::Output(_)) {
            r.set_stopped();
        }
        r.finish(&sim.state, failure)
    });
    if let Some(Err(m)) = &recorded {
        if !matches!(ended, Ended::Finished) {
            eprintln!("warning: {m}");
        }
    }

    match ended {
        Ended::Failed(e) => {
            let _ = fs::write(dir.join("error.txt"), format!("{e}\n"));
            write_last_good_state(&dir.join("last_good_state.csv"), &sim)?;
            return Err(RunError::Simulation(e, dir));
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
    let summary = summarise(resolved, &sim, wall, samples, n);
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

/// A table as CSV, numbers with full round-trip precision.
fn table_csv(table: &tumble_systems::observe::Table) -> String {
    let mut out = table.columns.join(",");
    out.push('\n');
    for row in &table.rows {
        let cells: Vec<String> = row.iter().map(|v| format_value(*v)).collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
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

fn progress_bar(steps: u64, quiet: bool) -> ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(steps), ProgressDrawTarget::stderr_with_hz(5));
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:28.cyan/blue} {percent:>3}%  {msg}  {per_sec}  ETA {eta}",
        )
        .expect("valid template"),
    );
    bar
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

fn summarise<S: Space>(
    resolved: &Resolved,
    sim: &Simulation<S>,
    wall: f64,
    samples: usize,
    n: usize,
) -> Value {
    let scene = &resolved.scene;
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
    let rate = steps as f64 / wall.max(1e-9);
    json!({
        "scene": scene.name,
        "dimension": S::DIM,
        "particles": n,
        "phi": packing,
        "alpha": match &scene.particles {
            crate::scene::Particles::Bidisperse { shape, .. }
            | crate::scene::Particles::Explicit { shape, .. } => shape.alpha(),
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
        "performance": {
            "wall_seconds": wall,
            "steps_per_second": rate,
            "particle_steps_per_second": rate * n as f64,
            "threads": rayon::current_num_threads(),
            "neighbor_list_builds": sim.state.neighbors.builds,
            "neighbor_pairs": sim.state.neighbors.pairs.len(),
            "contacts": sim.state.contacts.len(),
        },
    })
}

fn write_last_good_state<S: Space>(path: &Path, sim: &Simulation<S>) -> Result<(), RunError> {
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
    fs::write(path, out).map_err(|e| io_error("write", path, e))
}
