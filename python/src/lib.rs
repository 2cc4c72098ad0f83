//! `tumble._tumble`: the extension module of the `tumble` Python package, a thin layer over
//! [`tumble::api`]. The Python modules beside it (python/tumble) add what is Python's own:
//! dict-like scenes, pandas tables, the progress bar, freud.
//!
//! Every error arrives as an exception of `tumble.errors` carrying the message the command
//! line prints; a panic is caught at the boundary and raised as `tumble.errors.InternalError`.

mod scene;
mod simulation;
mod trajectory;

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use pyo3::IntoPyObjectExt;
use std::panic::{catch_unwind, AssertUnwindSafe};
use tumble::api::Error;

/// The exception class `tumble.errors.<name>`.
fn error_class<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("tumble.errors")?.getattr(name)
}

/// An exception of class `name` with `message` and attributes `attrs`.
fn raise(py: Python<'_>, name: &str, message: &str, attrs: &[(&str, Py<PyAny>)]) -> PyErr {
    let made = (|| -> PyResult<PyErr> {
        let e = error_class(py, name)?.call1((message,))?;
        for (k, v) in attrs {
            e.setattr(*k, v)?;
        }
        Ok(PyErr::from_value(e))
    })();
    made.unwrap_or_else(|e| e)
}

/// The Python exception for an API error: the class says what kind, the message is the
/// command line's, the attributes carry the details.
pub(crate) fn to_py(py: Python<'_>, e: Error) -> PyErr {
    let text = e.to_string();
    let mut attrs: Vec<(&str, Py<PyAny>)> = Vec::new();
    if let Ok(s) = e.exit_status().into_py_any(py) {
        attrs.push(("exit_status", s));
    }
    let name = match &e {
        Error::Scene(list) => {
            let errors: Vec<Py<PyAny>> = list
                .0
                .iter()
                .filter_map(|s| {
                    let d = PyDict::new(py);
                    let (line, column) = s.position.unzip();
                    d.set_item("file", &s.file).ok()?;
                    d.set_item("line", line).ok()?;
                    d.set_item("column", column).ok()?;
                    d.set_item("field", &s.field).ok()?;
                    d.set_item("message", &s.message).ok()?;
                    Some(d.into_any().unbind())
                })
                .collect();
            if let Ok(list) = errors.into_py_any(py) {
                attrs.push(("errors", list));
            }
            "SceneError"
        }
        Error::State(_) => "StateError",
        Error::Fault { step, .. } => {
            if let Ok(s) = step.into_py_any(py) {
                attrs.push(("step", s));
            }
            "SimulationError"
        }
        Error::RunFailed { dir, .. } => {
            push_path(py, &mut attrs, "dir", dir);
            "SimulationError"
        }
        Error::Stopped {
            dir,
            step,
            checkpoint,
        } => {
            push_path(py, &mut attrs, "dir", dir);
            push_path(py, &mut attrs, "checkpoint", checkpoint);
            if let Ok(s) = step.into_py_any(py) {
                attrs.push(("step", s));
            }
            "Stopped"
        }
        Error::Output(_) | Error::InUse(_) | Error::Resume(_) => "RunError",
        Error::Trajectory(_) => "TrajectoryError",
        Error::Usage(_) => "UsageError",
    };
    raise(py, name, &text, &attrs)
}

fn push_path(
    py: Python<'_>,
    attrs: &mut Vec<(&'static str, Py<PyAny>)>,
    key: &'static str,
    path: &std::path::Path,
) {
    if let Ok(p) = path.display().to_string().into_py_any(py) {
        attrs.push((key, p));
    }
}

/// Runs `f`, turning a panic into `tumble.errors.InternalError` instead of letting it
/// cross into Python.
pub(crate) fn guard<T>(py: Python<'_>, f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => Err(internal(py, &panic_text(payload.as_ref()))),
    }
}

/// The message of a caught panic.
pub(crate) fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".into())
}

/// `tumble.errors.InternalError` (a `RuntimeError`): a bug in tumble, not in the input.
pub(crate) fn internal(py: Python<'_>, what: &str) -> PyErr {
    let message = format!("internal error in tumble (please report it): {what}");
    match error_class(py, "InternalError").and_then(|c| c.call1((message.as_str(),))) {
        Ok(e) => PyErr::from_value(e),
        Err(_) => PyRuntimeError::new_err(message),
    }
}

/// The extension module.
#[pymodule]
fn _tumble(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<scene::Scene>()?;
    m.add_class::<simulation::Simulation>()?;
    m.add_class::<trajectory::Trajectory>()?;
    m.add_class::<trajectory::Frames>()?;
    m.add_class::<trajectory::Frame>()?;
    m.add_function(wrap_pyfunction!(simulation::resume, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
