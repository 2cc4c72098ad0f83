//! Running a scene: the step loop, sampling, progress, and the files a run leaves.
//!
//! Output folder contents:
//! - `scene.resolved.ron`: the scene with every default filled in, written first;
//! - `timeseries.csv`: one row per sample (step, time, strain, then each observer's columns);
//! - `summary.json`: steady-state averages with block-average errors, written last and
//!   atomically, so a folder without it holds no finished run;
//! - on failure, `error.txt` (what went wrong) and `last_good_state.csv` (the particles
//!   before the failing step) instead of a summary;
//! - `trajectory.mcap` if the scene asks for one (see [`crate::record`]).

use crate::model::Simulation;
use crate::record::RecordSpace;
use crate::scene::Resolved;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde_json::{json, Map, Value};
use std::fs;
use std::io::{BufWriter, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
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
}

/// Why a run did not finish.
#[derive(Debug)]
pub enum RunError {
    /// The output folder cannot be used.
    Output(String),
    /// The simulation failed; the state before the failing step was saved.
    Simulation(SimError, PathBuf),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Output(m) => write!(f, "{m}"),
            RunError::Simulation(e, dir) => write!(
                f,
                "the run stopped: {e}\nthe last good state is in {}",
                dir.join("last_good_state.csv").display()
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

/// Makes the output folder ready, refusing to mix results with an earlier run's.
pub fn prepare_output(dir: &Path, overwrite: bool) -> Result<(), RunError> {
    let existing: Vec<&str> = RESULT_FILES
        .iter()
        .copied()
        .filter(|f| dir.join(f).exists())
        .collect();
    if !existing.is_empty() {
        if !overwrite {
            return Err(RunError::Output(format!(
                "{} already holds results of a run ({}); pass --overwrite to replace them or choose another folder with --output",
                dir.display(),
                existing.join(", ")
            )));
        }
        for f in existing {
            fs::remove_file(dir.join(f)).map_err(|e| io_error("remove", &dir.join(f), e))?;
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
    mut sim: Simulation<S>,
    options: &RunOptions,
) -> Result<Value, RunError> {
    let dir = options
        .output
        .clone()
        .unwrap_or_else(|| resolved.output_dir());
    prepare_output(&dir, options.overwrite)?;
    fs::write(dir.join("scene.resolved.ron"), resolved.to_ron())
        .map_err(|e| io_error("write", &dir.join("scene.resolved.ron"), e))?;
    let csv_path = dir.join("timeseries.csv");
    let csv_file = fs::File::create(&csv_path).map_err(|e| io_error("create", &csv_path, e))?;
    let mut csv = BufWriter::new(csv_file);
    let columns = sim.columns();
    let header: Vec<&str> = ["step", "time", "strain"]
        .into_iter()
        .chain(columns.iter().copied())
        .collect();
    writeln!(csv, "{}", header.join(",")).map_err(|e| io_error("write", &csv_path, e))?;
    let mut recorder =
        crate::record::start(&dir, resolved, &sim.state, &header).map_err(RunError::Output)?;

    let steps = resolved.steps;
    let n = sim.state.len();
    let progress = progress_bar(steps, options.quiet);
    let s2_column = columns.iter().position(|c| *c == "S2");
    let p_column = columns.iter().position(|c| *c == "pressure");
    let started = Instant::now();
    let mut last_report = Instant::now();
    let mut last_plain = Instant::now();
    let mut row: Vec<f64> = Vec::with_capacity(columns.len() + 3);
    let mut last_row: Vec<f64> = Vec::new();
    let mut samples = 0usize;

    let outcome: Result<(), SimError> = (|| {
        for step in 0..=steps {
            sim.prepare()?;
            let sampled = step % resolved.sample_steps == 0 || step == steps;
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
                let _ = writeln!(csv, "{}", line.join(","));
                last_row.clone_from(&row);
                samples += 1;
            }
            if let Some(r) = recorder.as_mut() {
                r.on_step(&sim.state, step, sampled.then_some(&row[..]));
            }
            if step == steps {
                break;
            }
            sim.advance()?;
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
        Ok(())
    })();
    progress.finish_and_clear();
    csv.flush().map_err(|e| io_error("write", &csv_path, e))?;
    let wall = started.elapsed().as_secs_f64();
    let recorded = recorder.map(|r| r.finish(&sim.state, outcome.as_ref().err()));

    if let Err(e) = outcome {
        if let Some(Err(m)) = recorded {
            eprintln!("warning: {m}");
        }
        let _ = fs::write(dir.join("error.txt"), format!("{e}\n"));
        write_last_good_state(&dir.join("last_good_state.csv"), &sim)?;
        return Err(RunError::Simulation(e, dir));
    }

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
