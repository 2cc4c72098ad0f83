//! `tumble._tumble.Simulation`: stepping and running with the GIL released, Ctrl-C between
//! chunks of steps, and the state as numpy arrays.

use crate::scene::Scene;
use crate::{guard, internal, panic_text, to_py};
use numpy::{
    PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use serde_json::Value;
use std::borrow::Cow;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tumble::api::{self, Error, Progress, ProgressFn, RunOptions};

/// Wall time a chunk of steps aims at between two checks for Ctrl-C.
const CHUNK_SECONDS: f64 = 0.05;
/// Wall time between two looks at a running run's progress.
const POLL: Duration = Duration::from_millis(20);

/// The state arrays handed out to Python.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Positions,
    Velocities,
    Forces,
    Torques,
    AngularVelocities,
    Orientations,
    Axes,
    Box,
}

/// A simulation (see `tumble.Simulation`).
#[pyclass(module = "tumble._tumble")]
pub struct Simulation {
    /// The engine; behind a mutex only so that the class may be shared between threads.
    inner: Mutex<api::Simulation>,
    /// Arrays handed out, kept equal to the state after every change.
    mirrors: Vec<(Kind, Py<PyArrayDyn<f64>>)>,
    /// Set after an internal error: the state may be half-changed.
    broken: bool,
}

fn values(sim: &api::Simulation, kind: Kind) -> Cow<'_, [f64]> {
    match kind {
        Kind::Positions => Cow::Borrowed(sim.positions()),
        Kind::Velocities => Cow::Borrowed(sim.velocities()),
        Kind::Forces => Cow::Borrowed(sim.forces()),
        Kind::Torques => Cow::Borrowed(sim.torques()),
        Kind::AngularVelocities => Cow::Borrowed(sim.angular_velocities()),
        Kind::Orientations => Cow::Owned(sim.orientations()),
        Kind::Axes => Cow::Owned(sim.axes()),
        Kind::Box => Cow::Owned(sim.box_vectors()),
    }
}

fn shape(sim: &api::Simulation, kind: Kind) -> Vec<usize> {
    let (n, d) = (sim.len(), sim.dimension());
    let angular = if d == 2 { vec![n] } else { vec![n, 3] };
    match kind {
        Kind::Positions | Kind::Velocities | Kind::Forces | Kind::Axes => vec![n, d],
        Kind::Torques | Kind::AngularVelocities => angular,
        Kind::Orientations if d == 2 => vec![n],
        Kind::Orientations => vec![n, 4],
        Kind::Box => vec![d, d],
    }
}

/// A new float64 array of `shape` holding `data`.
fn array<'py>(
    py: Python<'py>,
    shape: &[usize],
    data: &[f64],
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    numpy::PyArray1::from_slice(py, data).reshape(shape.to_vec())
}

/// Makes an array read-only from Python.
fn freeze(a: &Bound<'_, PyArrayDyn<f64>>) -> PyResult<()> {
    let kwargs = PyDict::new(a.py());
    kwargs.set_item("write", false)?;
    a.call_method("setflags", (), Some(&kwargs))?;
    Ok(())
}

/// The numbers of a float64 array of exactly `expected` shape, or a clear exception.
fn numbers(
    py: Python<'_>,
    what: &str,
    value: &Bound<'_, PyAny>,
    expected: &[usize],
) -> PyResult<Vec<f64>> {
    let Ok(untyped) = value.cast::<PyUntypedArray>() else {
        return Err(PyTypeError::new_err(format!(
            "{what}: a numpy array of float64 is needed, got {}",
            value.get_type().name()?
        )));
    };
    if !untyped.dtype().is_equiv_to(&numpy::dtype::<f64>(py)) {
        return Err(PyTypeError::new_err(format!(
            "{what}: the array's dtype is {}, float64 is needed: convert it with .astype(float)",
            untyped.dtype()
        )));
    }
    if untyped.shape() != expected {
        return Err(to_py(
            py,
            Error::State(format!(
                "{what}: an array of shape {:?} was given, this simulation needs shape {expected:?}; nothing was changed",
                untyped.shape()
            )),
        ));
    }
    let typed = value.cast::<PyArrayDyn<f64>>()?;
    let ro = typed.readonly();
    Ok(ro.as_array().iter().copied().collect())
}

fn progress_args<'py>(py: Python<'py>, p: &Progress) -> PyResult<Bound<'py, PyTuple>> {
    (p.step, p.steps, p.strain, p.s2, p.pressure).into_pyobject(py)
}

/// Runs `work` (a run) on a thread of its own while this one, holding the GIL now and then,
/// checks for Ctrl-C and hands the progress to `callback`. A Ctrl-C (or an exception of the
/// callback) sets the run's stop flag: the run stops at its next step with a checkpoint, and
/// the exception is raised with the stop as its cause.
pub(crate) fn drive_run<F>(py: Python<'_>, callback: Option<&Py<PyAny>>, work: F) -> PyResult<Value>
where
    F: FnOnce(ProgressFn, Arc<AtomicBool>) -> Result<Value, Error> + Send,
{
    let latest: Arc<Mutex<Option<Progress>>> = Arc::new(Mutex::new(None));
    let sink = Arc::clone(&latest);
    let hook: ProgressFn = Box::new(move |p| {
        if let Ok(mut l) = sink.lock() {
            *l = Some(*p);
        }
    });
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    let mut raised: Option<PyErr> = None;
    let outcome = py.detach(|| {
        std::thread::scope(|s| {
            let worker = s.spawn(move || catch_unwind(AssertUnwindSafe(|| work(hook, flag))));
            // Hands the latest progress, if any came since the last look, to the callback.
            let mut look = |py: Python<'_>| {
                let seen = latest.lock().ok().and_then(|mut l| l.take());
                let called = match (callback, seen) {
                    (Some(cb), Some(p)) => progress_args(py, &p)
                        .and_then(|a| cb.call1(py, a))
                        .map(|_| ()),
                    _ => Ok(()),
                };
                if let Err(e) = py.check_signals().and(called) {
                    stop.store(true, Ordering::Relaxed);
                    raised.get_or_insert(e);
                }
            };
            while !worker.is_finished() {
                std::thread::sleep(POLL);
                Python::attach(&mut look);
            }
            // A run that ends between two looks (or before the first) still reports where
            // it ended.
            Python::attach(&mut look);
            worker.join()
        })
    });
    let result = match outcome {
        Ok(Ok(r)) => r,
        Ok(Err(panic)) | Err(panic) => return Err(internal(py, &panic_text(panic.as_ref()))),
    };
    match (raised, result) {
        (Some(e), Err(stopped)) => {
            e.set_cause(py, Some(to_py(py, stopped)));
            Err(e)
        }
        (Some(e), Ok(_)) => Err(e),
        (None, r) => r.map_err(|e| to_py(py, e)),
    }
}

impl Simulation {
    fn sim(&mut self, py: Python<'_>) -> PyResult<&mut api::Simulation> {
        if self.broken {
            return Err(internal(
                py,
                "this simulation stopped at an internal error and cannot be used; build a new one",
            ));
        }
        self.inner
            .get_mut()
            .map_err(|_| internal(py, "the simulation's lock was poisoned"))
    }

    fn with<T>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&api::Simulation) -> PyResult<T>,
    ) -> PyResult<T> {
        if self.broken {
            return Err(internal(
                py,
                "this simulation stopped at an internal error and cannot be used; build a new one",
            ));
        }
        let sim = self
            .inner
            .lock()
            .map_err(|_| internal(py, "the simulation's lock was poisoned"))?;
        guard(py, || f(&sim))
    }

    /// Copies the state into every array handed out.
    fn refresh(&mut self, py: Python<'_>) -> PyResult<()> {
        if self.broken {
            return Ok(());
        }
        let sim = self
            .inner
            .get_mut()
            .map_err(|_| internal(py, "the simulation's lock was poisoned"))?;
        for (kind, mirror) in &self.mirrors {
            let data = values(sim, *kind);
            let a = mirror.bind(py);
            // SAFETY: the mirror is an array this class made, contiguous and of the state's
            // length (the particle count and dimension never change); with the GIL held no
            // other code runs in this interpreter while it is written. It is read-only from
            // Python, which cannot write to it meanwhile.
            let slice = unsafe { a.as_slice_mut() }.map_err(|e| internal(py, &e.to_string()))?;
            slice.copy_from_slice(&data);
        }
        Ok(())
    }

    /// The read-only array of `kind`, the same object each time, kept up to date.
    fn mirror(&mut self, py: Python<'_>, kind: Kind) -> PyResult<Py<PyArrayDyn<f64>>> {
        if let Some((_, m)) = self.mirrors.iter().find(|(k, _)| *k == kind) {
            return Ok(m.clone_ref(py));
        }
        let sim = self.sim(py)?;
        let a = array(py, &shape(sim, kind), &values(sim, kind))?;
        freeze(&a)?;
        let a = a.unbind();
        self.mirrors.push((kind, a.clone_ref(py)));
        Ok(a)
    }

    /// Runs a change of state with the GIL released, catching a panic; refreshes the arrays.
    fn change<T: Send>(
        &mut self,
        py: Python<'_>,
        f: impl FnOnce(&mut api::Simulation) -> Result<T, Error> + Send,
    ) -> PyResult<T> {
        let sim = self.sim(py)?;
        let out = py.detach(|| catch_unwind(AssertUnwindSafe(|| f(sim))));
        let out = match out {
            Ok(r) => r.map_err(|e| to_py(py, e)),
            Err(panic) => {
                self.broken = true;
                return Err(internal(py, &panic_text(panic.as_ref())));
            }
        };
        self.refresh(py)?;
        out
    }

    fn set(&mut self, py: Python<'_>, kind: Kind, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let (what, expected) = {
            let sim = self.sim(py)?;
            let what = match kind {
                Kind::Positions => "positions",
                Kind::Orientations => "orientations",
                _ => "axes",
            };
            (what, shape(sim, kind))
        };
        let v = numbers(py, what, value, &expected)?;
        self.change(py, |sim| match kind {
            Kind::Positions => sim.set_positions(&v),
            Kind::Orientations => sim.set_orientations(&v),
            _ => sim.set_axes(&v),
        })
    }
}

#[pymethods]
impl Simulation {
    #[new]
    #[pyo3(signature = (scene, threads = 1))]
    fn new(py: Python<'_>, scene: &Scene, threads: usize) -> PyResult<Self> {
        let scene = scene.inner.clone();
        let built =
            py.detach(|| catch_unwind(AssertUnwindSafe(|| api::Simulation::new(&scene, threads))));
        match built {
            Ok(Ok(sim)) => Ok(Simulation {
                inner: Mutex::new(sim),
                mirrors: Vec::new(),
                broken: false,
            }),
            Ok(Err(e)) => Err(to_py(py, e)),
            Err(panic) => Err(internal(py, &panic_text(panic.as_ref()))),
        }
    }

    /// Takes `n` steps with the GIL released, in chunks between which Ctrl-C is checked (it
    /// stops at a step boundary: `step_count` says which).
    fn step(&mut self, py: Python<'_>, n: u64) -> PyResult<()> {
        let mut done = 0u64;
        let mut chunk = 1u64;
        while done < n {
            let k = chunk.min(n - done);
            let started = Instant::now();
            self.change(py, |sim| sim.step(k))?;
            done += k;
            py.check_signals()?;
            let t = started.elapsed().as_secs_f64();
            if t < 0.5 * CHUNK_SECONDS {
                chunk = chunk.saturating_mul(2);
            } else if t > 2.0 * CHUNK_SECONDS {
                chunk = (chunk / 2).max(1);
            }
        }
        Ok(())
    }

    /// Runs the scene to its end writing its folder; `progress(step, steps, strain, S2,
    /// pressure)` is called a few times a second. Returns `summary.json` as JSON text.
    #[pyo3(signature = (output = None, overwrite = false, progress = None))]
    fn run(
        &mut self,
        py: Python<'_>,
        output: Option<PathBuf>,
        overwrite: bool,
        progress: Option<Py<PyAny>>,
    ) -> PyResult<String> {
        let sim = self.sim(py)?;
        let result = drive_run(py, progress.as_ref(), |hook, stop| {
            sim.run(RunOptions {
                output,
                overwrite,
                progress: Some(hook),
                stop: Some(stop),
            })
        });
        self.refresh(py)?;
        Ok(result?.to_string())
    }

    #[getter]
    fn dimension(&self, py: Python<'_>) -> PyResult<usize> {
        self.with(py, |s| Ok(s.dimension()))
    }
    fn __len__(&self, py: Python<'_>) -> PyResult<usize> {
        self.with(py, |s| Ok(s.len()))
    }
    #[getter]
    fn step_count(&self, py: Python<'_>) -> PyResult<u64> {
        self.with(py, |s| Ok(s.step_count()))
    }
    #[getter]
    fn run_steps(&self, py: Python<'_>) -> PyResult<u64> {
        self.with(py, |s| Ok(s.run_steps()))
    }
    #[getter]
    fn strain(&self, py: Python<'_>) -> PyResult<f64> {
        self.with(py, |s| Ok(s.strain()))
    }
    #[getter]
    fn time(&self, py: Python<'_>) -> PyResult<f64> {
        self.with(py, |s| Ok(s.time()))
    }
    #[getter]
    fn threads(&self, py: Python<'_>) -> PyResult<usize> {
        self.with(py, |s| Ok(s.threads()))
    }
    #[getter]
    fn name(&self, py: Python<'_>) -> PyResult<String> {
        self.with(py, |s| Ok(s.name().to_string()))
    }
    #[getter]
    fn resolved_ron(&self, py: Python<'_>) -> PyResult<String> {
        self.with(py, |s| Ok(s.resolved_ron()))
    }
    #[getter]
    fn output_dir(&self, py: Python<'_>) -> PyResult<String> {
        self.with(py, |s| Ok(s.output_dir().display().to_string()))
    }
    /// `summary.json` of the last finished run, as JSON text, if any.
    #[getter]
    fn summary(&self, py: Python<'_>) -> PyResult<Option<String>> {
        self.with(py, |s| Ok(s.summary().map(|v| v.to_string())))
    }

    #[getter]
    fn positions(&mut self, py: Python<'_>) -> PyResult<Py<PyArrayDyn<f64>>> {
        self.mirror(py, Kind::Positions)
    }
    #[getter]
    fn velocities(&mut self, py: Python<'_>) -> PyResult<Py<PyArrayDyn<f64>>> {
        self.mirror(py, Kind::Velocities)
    }
    #[getter]
    fn forces(&mut self, py: Python<'_>) -> PyResult<Py<PyArrayDyn<f64>>> {
        self.mirror(py, Kind::Forces)
    }
    #[getter]
    fn torques(&mut self, py: Python<'_>) -> PyResult<Py<PyArrayDyn<f64>>> {
        self.mirror(py, Kind::Torques)
    }
    #[getter]
    fn angular_velocities(&mut self, py: Python<'_>) -> PyResult<Py<PyArrayDyn<f64>>> {
        self.mirror(py, Kind::AngularVelocities)
    }
    #[getter]
    fn orientations(&mut self, py: Python<'_>) -> PyResult<Py<PyArrayDyn<f64>>> {
        self.mirror(py, Kind::Orientations)
    }
    #[getter]
    fn axes(&mut self, py: Python<'_>) -> PyResult<Py<PyArrayDyn<f64>>> {
        self.mirror(py, Kind::Axes)
    }
    #[getter(r#box)]
    fn box_vectors(&mut self, py: Python<'_>) -> PyResult<Py<PyArrayDyn<f64>>> {
        self.mirror(py, Kind::Box)
    }
    #[getter]
    fn species<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray1<u8>>> {
        self.with(py, |s| Ok(numpy::PyArray1::from_vec(py, s.species())))
    }

    fn set_positions(&mut self, py: Python<'_>, value: &Bound<'_, PyAny>) -> PyResult<()> {
        self.set(py, Kind::Positions, value)
    }
    fn set_orientations(&mut self, py: Python<'_>, value: &Bound<'_, PyAny>) -> PyResult<()> {
        self.set(py, Kind::Orientations, value)
    }
    fn set_axes(&mut self, py: Python<'_>, value: &Bound<'_, PyAny>) -> PyResult<()> {
        self.set(py, Kind::Axes, value)
    }

    /// Every contact: a dict of arrays `i`, `j`, `point`, `normal`, `overlap`, `force`.
    fn contacts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.with(py, |s| {
            let c = s.contacts();
            let m = c.i.len();
            let d = PyDict::new(py);
            d.set_item("i", numpy::PyArray1::from_vec(py, c.i))?;
            d.set_item("j", numpy::PyArray1::from_vec(py, c.j))?;
            for (k, v) in [
                ("point", &c.point),
                ("normal", &c.normal),
                ("force", &c.force),
            ] {
                d.set_item(k, array(py, &[m, c.dimension], v)?)?;
            }
            d.set_item("overlap", numpy::PyArray1::from_vec(py, c.overlap))?;
            Ok(d)
        })
    }

    /// The observables of the current configuration: every time-series column by name,
    /// and `director` (an array).
    fn observables<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let obs = self.change(py, |s| Ok(s.observables()))?;
        let d = PyDict::new(py);
        for (name, v) in obs.names.iter().zip(&obs.values) {
            d.set_item(name, *v)?;
        }
        d.set_item("director", numpy::PyArray1::from_vec(py, obs.director))?;
        Ok(d)
    }

    /// Steady-state estimates of the samples so far: name -> {mean, error, samples}.
    fn results<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.with(py, |s| {
            let d = PyDict::new(py);
            for e in s.results() {
                let one = PyDict::new(py);
                one.set_item("mean", e.mean)?;
                one.set_item("error", e.error)?;
                one.set_item("samples", e.samples)?;
                d.set_item(e.name, one)?;
            }
            Ok(d)
        })
    }

    /// The samples so far: (column names, array of rows).
    fn timeseries<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Vec<String>, Bound<'py, PyArrayDyn<f64>>)> {
        self.with(py, |s| {
            let t = s.timeseries();
            let cols = t.columns.len().max(1);
            let rows = array(py, &[t.values.len() / cols, cols], &t.values)?;
            Ok((t.columns, rows))
        })
    }
}

/// Continues the stopped run in `outdir` (`tumble run --resume`); returns `summary.json` as
/// JSON text. Progress and Ctrl-C as in `Simulation.run`.
#[pyfunction]
#[pyo3(signature = (outdir, threads = 1, progress = None))]
pub(crate) fn resume(
    py: Python<'_>,
    outdir: PathBuf,
    threads: usize,
    progress: Option<Py<PyAny>>,
) -> PyResult<String> {
    let result = drive_run(py, progress.as_ref(), |hook, stop| {
        api::resume(
            &outdir,
            threads,
            RunOptions {
                progress: Some(hook),
                stop: Some(stop),
                ..Default::default()
            },
        )
    })?;
    Ok(result.to_string())
}
