//! `tumble._tumble.Trajectory`: the frames of a run's MCAP segments as numpy arrays.

use crate::{guard, to_py};
use numpy::{PyArray1, PyArrayDyn, PyArrayMethods};
use pyo3::prelude::*;
use std::path::PathBuf;
use std::sync::Mutex;
use tumble::api;

/// A trajectory file or a run's folder (see `tumble.Trajectory`).
#[pyclass(module = "tumble._tumble", frozen)]
pub struct Trajectory {
    inner: api::Trajectory,
}

/// An iterator over a trajectory's frames.
#[pyclass(module = "tumble._tumble")]
pub struct Frames {
    /// Behind a mutex only so that the class may be shared between threads.
    inner: Mutex<api::TrajectoryFrames>,
}

/// One frame: the particle state at one step, as numpy arrays (copies the frame owns).
#[pyclass(module = "tumble._tumble", frozen)]
pub struct Frame {
    inner: api::Frame,
}

fn reshaped<'py>(
    py: Python<'py>,
    data: Vec<f64>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    PyArray1::from_vec(py, data).reshape(shape.to_vec())
}

#[pymethods]
impl Trajectory {
    #[new]
    fn new(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        guard(py, || {
            api::Trajectory::open(&path)
                .map(|inner| Trajectory { inner })
                .map_err(|e| to_py(py, e))
        })
    }

    /// The files read, in order.
    #[getter]
    fn files(&self) -> Vec<String> {
        self.inner
            .files()
            .iter()
            .map(|p| p.display().to_string())
            .collect()
    }

    fn __iter__(&self) -> Frames {
        Frames {
            inner: Mutex::new(self.inner.frames()),
        }
    }
}

#[pymethods]
impl Frames {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__(&mut self, py: Python<'_>) -> PyResult<Option<Frame>> {
        let frames = self
            .inner
            .get_mut()
            .map_err(|_| crate::internal(py, "a poisoned lock"))?;
        let next =
            py.detach(|| std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| frames.next())));
        match next {
            Ok(None) => Ok(None),
            Ok(Some(Ok(inner))) => Ok(Some(Frame { inner })),
            Ok(Some(Err(e))) => Err(to_py(py, e)),
            Err(panic) => Err(crate::internal(py, &crate::panic_text(panic.as_ref()))),
        }
    }
}

#[pymethods]
impl Frame {
    #[getter]
    fn dimension(&self) -> usize {
        self.inner.dimension()
    }
    fn __len__(&self) -> usize {
        self.inner.len()
    }
    #[getter]
    fn step(&self) -> u64 {
        self.inner.step()
    }
    #[getter]
    fn time(&self) -> f64 {
        self.inner.time()
    }
    #[getter]
    fn strain(&self) -> f64 {
        self.inner.strain()
    }
    /// Lattice vectors, one row each (`d × d`).
    #[getter(r#box)]
    fn box_vectors<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let d = self.inner.dimension();
        reshaped(py, self.inner.box_vectors(), &[d, d])
    }
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let f = &self.inner;
        reshaped(py, f.positions().to_vec(), &[f.len(), f.dimension()])
    }
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let f = &self.inner;
        reshaped(py, f.velocities().to_vec(), &[f.len(), f.dimension()])
    }
    #[getter]
    fn angular_velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let f = &self.inner;
        let shape: Vec<usize> = if f.dimension() == 2 {
            vec![f.len()]
        } else {
            vec![f.len(), 3]
        };
        reshaped(py, f.angular_velocities().to_vec(), &shape)
    }
    #[getter]
    fn orientations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let f = &self.inner;
        let shape: Vec<usize> = if f.dimension() == 2 {
            vec![f.len()]
        } else {
            vec![f.len(), 4]
        };
        reshaped(py, f.orientations(), &shape)
    }
    #[getter]
    fn axes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let f = &self.inner;
        reshaped(py, f.axes(), &[f.len(), f.dimension()])
    }
    /// Spherocylinders: cap diameter and spine length (`n × 2`); ellipsoids: semi-axes
    /// (`n × 3`).
    #[getter]
    fn sizes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let f = &self.inner;
        let per = f.sizes().len() / f.len().max(1);
        reshaped(py, f.sizes().to_vec(), &[f.len(), per])
    }
    #[getter]
    fn species<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u8>> {
        PyArray1::from_vec(py, self.inner.species().to_vec())
    }
}
