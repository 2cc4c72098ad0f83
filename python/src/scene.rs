//! `tumble._tumble.Scene`: a scene read, built from JSON, changed and checked.

use crate::{guard, to_py};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use tumble::api::{self, BoxKind, Error, Field, FieldValue, SceneError, SceneErrors};
use tumble::scene::{CheckpointEvery, Span};

/// A scene: the fields of a RON scene file (see `tumble.Scene`).
#[pyclass(module = "tumble._tumble", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct Scene {
    pub(crate) inner: api::Scene,
}

/// Fields `replace` sets besides those a sweep sets.
const OTHER_FIELDS: [&str; 6] = [
    "name",
    "dir",
    "sample_every",
    "blocks",
    "trajectory",
    "checkpoint",
];

fn bad_value(field: &str, message: String) -> Error {
    Error::Scene(SceneErrors(vec![SceneError {
        file: "<scene>".into(),
        position: None,
        field: field.into(),
        message,
    }]))
}

/// Parses the JSON text of a value for `field`, the way `what` describes.
fn parse<T: serde::de::DeserializeOwned>(field: &str, json: &str, what: &str) -> Result<T, Error> {
    serde_json::from_str(json)
        .map_err(|e| bad_value(field, format!("{json} is not accepted: give {what} ({e})")))
}

fn sweep_value(field: Field, json: &str) -> Result<FieldValue, Error> {
    let name = field.name();
    Ok(match field {
        Field::Phi | Field::Alpha | Field::StrainRate | Field::Dt => {
            FieldValue::Real(parse(name, json, "a number")?)
        }
        Field::Count | Field::Seed => {
            FieldValue::Integer(parse(name, json, "a whole number >= 0")?)
        }
        Field::Box => FieldValue::Box(parse::<BoxKind>(
            name,
            json,
            "\"LeesEdwards\", \"PureShear\" or \"Still\"",
        )?),
        Field::Duration | Field::Discard => FieldValue::Span(parse::<Span>(
            name,
            json,
            "a span: tumble.Strain(2.0) or tumble.Steps(1000)",
        )?),
    })
}

fn apply(scene: &mut api::Scene, field: &str, json: &str) -> Result<(), Error> {
    if let Some(f) = Field::from_name(field) {
        return scene.set(f, sweep_value(f, json)?);
    }
    match field {
        "name" => scene.set_name(&parse::<String>(field, json, "a text")?),
        "dir" => scene.set_output_dir(&parse::<PathBuf>(field, json, "a folder")?),
        "sample_every" => scene.set_sample_every(parse(
            field,
            json,
            "a span: tumble.Strain(0.01) or tumble.Steps(100)",
        )?),
        "blocks" => scene.set_blocks(parse(field, json, "a whole number >= 1")?),
        "trajectory" => scene.set_trajectory(parse::<Option<Span>>(
            field,
            json,
            "a span: tumble.Strain(0.02) or tumble.Steps(1000), or None",
        )?),
        "checkpoint" => scene.set_checkpoint(parse::<Option<CheckpointEvery>>(
            field,
            json,
            "tumble.Strain(0.5), tumble.Steps(100000) or tumble.Seconds(1800), or None",
        )?),
        other => {
            let names: Vec<&str> = tumble::sweep::spec::FIELD_NAMES
                .iter()
                .chain(OTHER_FIELDS.iter())
                .copied()
                .collect();
            return Err(bad_value(
                other,
                format!(
                    "replace() cannot set `{other}`: it sets {}; change other fields through to_dict() and Scene.from_dict()",
                    names.join(", ")
                ),
            ));
        }
    }
    Ok(())
}

#[pymethods]
impl Scene {
    /// Reads and parses a scene file (values are checked by `check`).
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        guard(py, || {
            api::Scene::load(&path)
                .map(|inner| Scene { inner })
                .map_err(|e| to_py(py, e))
        })
    }

    /// Parses RON scene text.
    #[staticmethod]
    fn from_ron(py: Python<'_>, text: &str) -> PyResult<Self> {
        guard(py, || {
            api::Scene::from_ron(text)
                .map(|inner| Scene { inner })
                .map_err(|e| to_py(py, e))
        })
    }

    /// Parses the scene's fields from JSON text (what `Scene.from_dict` hands over).
    #[staticmethod]
    fn from_json(py: Python<'_>, text: &str) -> PyResult<Self> {
        guard(py, || {
            api::Scene::from_json(text)
                .map(|inner| Scene { inner })
                .map_err(|e| to_py(py, e))
        })
    }

    /// The scene as RON text.
    fn to_ron(&self, py: Python<'_>) -> PyResult<String> {
        guard(py, || Ok(self.inner.to_ron()))
    }

    /// The scene's fields as JSON text.
    fn to_json(&self, py: Python<'_>) -> PyResult<String> {
        guard(py, || Ok(self.inner.to_json()))
    }

    /// The file the scene was read from, if any.
    #[getter]
    fn path(&self) -> Option<String> {
        self.inner.path().map(|p| p.display().to_string())
    }

    /// Checks every value as `tumble check` does; returns what it found, raises
    /// `SceneError` with every problem.
    fn check<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        guard(py, || {
            let c = self.inner.check().map_err(|e| to_py(py, e))?;
            let d = PyDict::new(py);
            d.set_item("resolved_ron", c.resolved_ron)?;
            d.set_item("steps", c.steps)?;
            d.set_item("sample_steps", c.sample_steps)?;
            d.set_item("discard_steps", c.discard_steps)?;
            d.set_item("warnings", c.warnings)?;
            Ok(d)
        })
    }

    /// This scene with fields set: `(name, JSON text of the value)` pairs, in order.
    fn replace(&self, py: Python<'_>, changes: Vec<(String, String)>) -> PyResult<Self> {
        guard(py, || {
            let mut inner = self.inner.clone();
            for (field, json) in &changes {
                apply(&mut inner, field, json).map_err(|e| to_py(py, e))?;
            }
            Ok(Scene { inner })
        })
    }
}
