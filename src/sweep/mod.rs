//! Sweeps: one scene with lists of values, run as many independent points.
//!
//! A scene with a `sweep` section (see [`spec`]) expands into points ([`expand`]): the
//! cartesian product of the lists in `over`, times each `zip` group (lists that vary
//! together). Each point is an ordinary scene, validated like any other before anything
//! runs, and runs as a normal run into `<out>/points/<key>/` ([`runner`]), so that a
//! point's state can be read from its folder alone ([`status`]): `summary.json` = done,
//! `error.txt` = failed, checkpoints without a summary = stopped. The finished points are
//! gathered into `results.csv`, `results.json` and `results-combined.csv` ([`table`]).
//!
//! Sweep output folder:
//! - `sweep.json`: the sweep's axes and every point (index, key, values, folder);
//! - `points/<key>/`: one run folder per point (plus `log.txt`, the point's own output);
//! - `results.csv`, `results.json`, `results-combined.csv`: see [`table`];
//! - `figures/`: the sweep's figures (see [`crate::plot_sweep`]).

pub mod cli;
mod error;
pub mod expand;
pub mod runner;
pub mod slurm;
pub mod spec;
pub mod status;
pub mod table;

pub use error::{SlurmError, SweepError};
pub use expand::Point;
pub use spec::{Field, SweepSpec, Value};

use crate::scene::{self, SceneError, SceneErrors};
use std::path::{Path, PathBuf};

/// A sweep scene, expanded.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// The scene file.
    pub source: PathBuf,
    /// The sweep's name (the scene's `name`, or the file's stem).
    pub name: String,
    /// The sweep's output folder.
    pub dir: PathBuf,
    /// The swept fields and their values, in key order.
    pub axes: Vec<(Field, Vec<Value>)>,
    /// Every point, in point order.
    pub points: Vec<Point>,
}

impl Sweep {
    /// The folder of a point.
    pub fn point_dir(&self, point: &Point) -> PathBuf {
        point.resolved.output_dir()
    }

    /// The sweep as JSON (what `sweep.json` holds).
    pub fn to_json(&self) -> serde_json::Value {
        let axes: Vec<serde_json::Value> = self
            .axes
            .iter()
            .map(|(f, v)| {
                serde_json::json!({
                    "field": f.name(),
                    "values": v.iter().map(Value::to_json).collect::<Vec<_>>(),
                })
            })
            .collect();
        let points: Vec<serde_json::Value> = self
            .points
            .iter()
            .map(|p| {
                let values: serde_json::Map<String, serde_json::Value> = p
                    .values
                    .iter()
                    .map(|(f, v)| (f.name().to_string(), v.to_json()))
                    .collect();
                serde_json::json!({
                    "index": p.index,
                    "key": p.key,
                    "dir": format!("points/{}", p.key),
                    "values": values,
                })
            })
            .collect();
        serde_json::json!({
            "name": self.name,
            "scene": self.source.display().to_string(),
            "points": points.len(),
            "axes": axes,
            "point_list": points,
        })
    }
}

/// Reads a sweep scene and expands it; `output` overrides the scene's output folder.
/// A scene without a `sweep` section, or any point the single-scene validation refuses, is
/// an error naming the point and the field.
pub fn load(path: &Path, output: Option<&Path>) -> Result<Sweep, SceneErrors> {
    let text = scene::read(path)?;
    parse(&text, path, output)
}

/// Expands sweep scene text; `path` names it in errors.
pub fn parse(text: &str, path: &Path, output: Option<&Path>) -> Result<Sweep, SceneErrors> {
    let base = scene::parse_scene(text, path)?;
    let Some(spec) = base.sweep.clone() else {
        return Err(SceneErrors(vec![SceneError {
            file: path.display().to_string(),
            position: None,
            field: "sweep".into(),
            message: format!(
                "the scene has no `sweep` section, so it is one point: run it with `tumble run {}`, or add e.g. `sweep: (over: (phi: [0.82, 0.84]))`",
                path.display()
            ),
        }]));
    };
    let name = base.name.clone().unwrap_or_else(|| {
        path.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "sweep".into())
    });
    let dir = expand::sweep_dir(&base, &name, output);
    let (axes, points) = expand::points(&base, &spec, text, path, &dir, &name)?;
    Ok(Sweep {
        source: path.to_path_buf(),
        name,
        dir,
        axes,
        points,
    })
}
