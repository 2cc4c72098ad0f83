//! The dimension-generic side of a [`super::Simulation`]: one implementation for both
//! dimensions behind an object-safe trait, so the dimension is chosen once, when it is built.

use super::simulation::{Contacts, Estimate, Observables};
use super::Error;
use crate::dimension::Dimension;
use crate::health::{Fault, Health};
use crate::model::{self, Simulation as Model};
use crate::registry::BuildContext;
use crate::run::{self, RunOptions};
use crate::scene::Resolved;
use glam::{DQuat, DVec2, DVec3};
use serde_json::Value;
use tumble_systems::bodies::Kinematics;
use tumble_systems::error::SimError;
use tumble_systems::observe::nematic::nematic_tensor;
use tumble_systems::space::{Angle2, Space2, Space3, Vector};

/// What the API needs of a dimension beyond what a run needs: its state as plain numbers.
pub(super) trait ApiSpace: Dimension {
    /// Numbers per orientation in the API: an angle in 2D, a quaternion `(w, x, y, z)` in 3D.
    const ORIENTATION_LEN: usize;
    /// Vectors as `n × DIM` numbers, without a copy.
    fn flat_vectors(v: &[Self::Vector]) -> &[f64];
    /// Angular quantities as `n × ANGULAR_LEN` numbers, without a copy.
    fn flat_angular(w: &[Self::Angular]) -> &[f64];
    /// Appends an orientation's API numbers.
    fn push_orientation(q: &Self::Orientation, out: &mut Vec<f64>);
    /// The orientation with these API numbers; says what is wrong with them.
    fn orientation(words: &[f64]) -> Result<Self::Orientation, String>;
    /// The orientation whose symmetry axis is the unit vector `axis`.
    fn orientation_along(axis: Self::Vector) -> Self::Orientation;
}

impl ApiSpace for Space2 {
    const ORIENTATION_LEN: usize = 1;
    fn flat_vectors(v: &[DVec2]) -> &[f64] {
        bytemuck::cast_slice(v)
    }
    fn flat_angular(w: &[f64]) -> &[f64] {
        w
    }
    fn push_orientation(q: &Angle2, out: &mut Vec<f64>) {
        out.push(q.theta);
    }
    fn orientation(words: &[f64]) -> Result<Angle2, String> {
        match words {
            [theta] if theta.is_finite() => Ok(Angle2::new(*theta)),
            _ => Err(format!("angle {words:?} is not a finite number")),
        }
    }
    fn orientation_along(axis: DVec2) -> Angle2 {
        Angle2::new(axis.y.atan2(axis.x))
    }
}

impl ApiSpace for Space3 {
    const ORIENTATION_LEN: usize = 4;
    fn flat_vectors(v: &[DVec3]) -> &[f64] {
        bytemuck::cast_slice(v)
    }
    fn flat_angular(w: &[DVec3]) -> &[f64] {
        bytemuck::cast_slice(w)
    }
    fn push_orientation(q: &DQuat, out: &mut Vec<f64>) {
        out.extend_from_slice(&[q.w, q.x, q.y, q.z]);
    }
    fn orientation(words: &[f64]) -> Result<DQuat, String> {
        let [w, x, y, z] = words else {
            return Err(format!("{words:?} is not 4 numbers (w, x, y, z)"));
        };
        let q = DQuat::from_xyzw(*x, *y, *z, *w);
        let norm = q.length();
        if !(q.is_finite() && (norm - 1.0).abs() <= UNIT_TOLERANCE) {
            return Err(format!(
                "quaternion {words:?} (w, x, y, z) has norm {norm}: give a unit quaternion (within {UNIT_TOLERANCE:e})"
            ));
        }
        Ok(q)
    }
    fn orientation_along(axis: DVec3) -> DQuat {
        // As explicit particles of a scene are turned (`crate::init`).
        DQuat::from_rotation_arc(DVec3::X, axis)
    }
}

/// How far from 1 the length of a unit axis or quaternion handed in may be: rounding of
/// numbers normalised in double precision, not a mistake.
pub(super) const UNIT_TOLERANCE: f64 = 1e-10;

/// A built simulation of either dimension, as the API drives it.
pub(super) trait Engine: Send {
    fn dimension(&self) -> usize;
    fn len(&self) -> usize;
    fn step_count(&self) -> u64;
    fn strain(&self) -> f64;
    fn time(&self) -> f64;
    fn columns(&self) -> Vec<&'static str>;
    fn rows(&self) -> &[f64];
    fn set_rows(&mut self, rows: Vec<f64>);
    fn step(&mut self, resolved: &Resolved, n: u64) -> Result<(), Error>;
    fn run(&mut self, resolved: &Resolved, options: &RunOptions) -> Result<Value, Error>;
    fn positions(&self) -> &[f64];
    fn velocities(&self) -> &[f64];
    fn forces(&self) -> &[f64];
    fn torques(&self) -> &[f64];
    fn angular_velocities(&self) -> &[f64];
    fn orientations(&self) -> Vec<f64>;
    fn axes(&self) -> Vec<f64>;
    fn lattice(&self) -> Vec<f64>;
    fn species(&self) -> Vec<u8>;
    fn contacts(&self) -> Contacts;
    fn observables(&mut self, resolved: &Resolved) -> Observables;
    fn estimates(&self, blocks: usize) -> Vec<Estimate>;
    fn set_positions(&mut self, values: &[f64]) -> Result<(), Error>;
    fn set_orientations(&mut self, values: &[f64]) -> Result<(), Error>;
    fn set_axes(&mut self, values: &[f64]) -> Result<(), Error>;
}

/// Builds the engine a resolved scene describes, in the dimension of its particles: the one
/// place the API chooses the dimension.
pub(super) fn build(resolved: &Resolved) -> Result<Box<dyn Engine>, Error> {
    // Quiet: a caller shows progress through its own hook.
    let sim = model::build_with(resolved, true)?;
    // `model::build` picked the dimension; the engine takes the simulation back as its type.
    Ok(match sim.dimension() {
        2 => Box::new(Dim::new(resolved, typed::<Space2>(sim))?),
        _ => Box::new(Dim::new(resolved, typed::<Space3>(sim))?),
    })
}

fn typed<S: Dimension>(sim: Box<dyn model::AnySimulation>) -> Model<S> {
    sim.downcast::<S>()
        .expect("a simulation is of the dimension it reports")
}

/// Fresh observers (no samples) of the scene's observer specs, as a run starts with.
fn fresh_observers<S: Dimension>(
    resolved: &Resolved,
) -> Vec<Box<dyn tumble_systems::observe::Observer<S>>> {
    let scene = &resolved.scene;
    let ctx = BuildContext {
        resolved,
        shape: model::shape_of(scene),
    };
    crate::assemble::observers::<S>(scene.observers.as_deref().unwrap_or(&[]), &ctx)
}

/// A simulation of dimension `S`, kept prepared: forces, velocities and contacts always
/// belong to the configuration it holds.
struct Dim<S: ApiSpace> {
    sim: Model<S>,
    health: Health,
    /// The kinematics before the step being taken, to go back to if it fails.
    before: Kinematics<S>,
    /// Rows sampled so far, flat (`columns` numbers each).
    rows: Vec<f64>,
    row: Vec<f64>,
}

fn fault(e: SimError, health: &Health, resolved: &Resolved, strain: f64, in_step: bool) -> Error {
    let step = match &e {
        SimError::NonFinite { step, .. }
        | SimError::SpinesCrossed { step, .. }
        | SimError::Unstable { step, .. } => *step,
        SimError::Config(_) => 0,
    };
    let fault = Fault {
        advice: health.advice(&e, resolved, strain, in_step),
        error: e,
    };
    Error::Fault {
        step,
        message: format!("the run stopped: {fault}"),
    }
}

impl<S: ApiSpace> Dim<S> {
    fn new(resolved: &Resolved, sim: Model<S>) -> Result<Self, Error> {
        let health = Health::new(resolved, &sim);
        let mut dim = Dim {
            sim,
            health,
            before: Kinematics::default(),
            rows: Vec::new(),
            row: Vec::new(),
        };
        dim.prepare(resolved, false)?;
        Ok(dim)
    }

    /// Prepares the configuration held (the step `in_step` just took, or one given) and
    /// samples it if it is a sample step.
    fn prepare(&mut self, resolved: &Resolved, in_step: bool) -> Result<(), Error> {
        let step = self.sim.state.clock.step;
        let sampled = run::is_sampled(resolved, step);
        let checked = self
            .sim
            .prepare()
            .and_then(|_| self.health.watch(&self.sim, sampled));
        if let Err(e) = checked {
            return Err(fault(
                e,
                &self.health,
                resolved,
                self.sim.state.strain(),
                in_step,
            ));
        }
        if sampled {
            run::sample_row(&mut self.sim, step >= resolved.discard_steps, &mut self.row);
            self.rows.extend_from_slice(&self.row);
        }
        Ok(())
    }

    /// Takes one step from a prepared state; a failing step leaves the state before it.
    fn step_once(&mut self, resolved: &Resolved) -> Result<(), Error> {
        let step = self.sim.state.clock.step;
        self.before.clone_from(&self.sim.state.bodies.kin);
        let moved = self
            .sim
            .advance()
            .and_then(|_| self.health.check_move(&self.before, &self.sim));
        let failed = match moved {
            Ok(()) => self.prepare(resolved, true).err(),
            Err(e) => Some(fault(
                e,
                &self.health,
                resolved,
                self.sim.state.strain(),
                true,
            )),
        };
        let Some(error) = failed else { return Ok(()) };
        // Back to the state before the failing step, prepared again (without sampling it a
        // second time), as a run keeps its last good state.
        std::mem::swap(&mut self.sim.state.bodies.kin, &mut self.before);
        self.sim.state.clock.step = step;
        self.sim.state.neighbors.invalidate();
        let _ = self.sim.prepare();
        Err(error)
    }

    /// Replaces the configuration after checking every value, then prepares it.
    fn replace_kinematics(&mut self, kin: Kinematics<S>) -> Result<(), Error> {
        let old = std::mem::replace(&mut self.sim.state.bodies.kin, kin);
        self.sim.state.neighbors.invalidate();
        if let Err(e) = self.sim.prepare() {
            // The state handed in cannot even be evaluated: keep the one before.
            self.sim.state.bodies.kin = old;
            self.sim.state.neighbors.invalidate();
            let _ = self.sim.prepare();
            return Err(Error::State(format!(
                "the configuration cannot be evaluated: {e}; nothing was changed"
            )));
        }
        Ok(())
    }

    fn expect_len(&self, values: &[f64], per: usize, what: &str) -> Result<(), Error> {
        let n = self.sim.state.len();
        if values.len() != n * per {
            return Err(Error::State(format!(
                "{what}: {} numbers given, {n} particles need {} ({n} × {per})",
                values.len(),
                n * per
            )));
        }
        Ok(())
    }
}

impl<S: ApiSpace> Engine for Dim<S> {
    fn dimension(&self) -> usize {
        S::DIM
    }
    fn len(&self) -> usize {
        self.sim.state.len()
    }
    fn step_count(&self) -> u64 {
        self.sim.state.clock.step
    }
    fn strain(&self) -> f64 {
        self.sim.state.strain()
    }
    fn time(&self) -> f64 {
        self.sim.state.clock.time()
    }
    fn columns(&self) -> Vec<&'static str> {
        ["step", "time", "strain"]
            .into_iter()
            .chain(self.sim.columns())
            .collect()
    }
    fn rows(&self) -> &[f64] {
        &self.rows
    }
    fn set_rows(&mut self, rows: Vec<f64>) {
        self.rows = rows;
    }

    fn step(&mut self, resolved: &Resolved, n: u64) -> Result<(), Error> {
        for _ in 0..n {
            self.step_once(resolved)?;
        }
        Ok(())
    }

    fn run(&mut self, resolved: &Resolved, options: &RunOptions) -> Result<Value, Error> {
        // The run samples from its first step, as `tumble run` does.
        self.sim.observers = fresh_observers(resolved);
        self.rows.clear();
        let result = run::run_in_place(resolved, &mut self.sim, options);
        // A stopped run ends before it prepares its step: prepare it, as every state here is.
        let _ = self.sim.prepare();
        Ok(result?)
    }

    fn positions(&self) -> &[f64] {
        S::flat_vectors(&self.sim.state.bodies.kin.pos)
    }
    fn velocities(&self) -> &[f64] {
        S::flat_vectors(&self.sim.state.bodies.kin.vel)
    }
    fn forces(&self) -> &[f64] {
        S::flat_vectors(&self.sim.state.force)
    }
    fn torques(&self) -> &[f64] {
        S::flat_angular(&self.sim.state.torque)
    }
    fn angular_velocities(&self) -> &[f64] {
        S::flat_angular(&self.sim.state.bodies.kin.omega)
    }
    fn orientations(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.len() * S::ORIENTATION_LEN);
        for q in &self.sim.state.bodies.kin.orient {
            S::push_orientation(q, &mut out);
        }
        out
    }
    fn axes(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.len() * S::DIM);
        for q in &self.sim.state.bodies.kin.orient {
            let a = S::axis(q);
            out.extend((0..S::DIM).map(|k| a.get(k)));
        }
        out
    }
    fn lattice(&self) -> Vec<f64> {
        let g = self.sim.state.geometry();
        lattice(S::DIM, |k| g.sides.get(k), g.le_offset)
    }
    fn species(&self) -> Vec<u8> {
        use tumble_systems::components::Species;
        let species = &self.sim.state.bodies.species;
        species
            .iter()
            .map(|s| u8::from(*s == Species::Big))
            .collect()
    }

    fn contacts(&self) -> Contacts {
        let st = &self.sim.state;
        let geom = st.geometry();
        let list = st.contacts.as_slice();
        let mut c = Contacts {
            dimension: S::DIM,
            ..Contacts::default()
        };
        for k in list {
            c.i.push(k.i);
            c.j.push(k.j);
            let point = geom.wrap(st.bodies.kin.pos[k.i as usize] + k.arm_i).0;
            for d in 0..S::DIM {
                c.point.push(point.get(d));
                c.normal.push(k.normal.get(d));
                c.force.push(k.force.get(d));
            }
            c.overlap.push(1.0 - k.xi);
        }
        c
    }

    fn observables(&mut self, resolved: &Resolved) -> Observables {
        let mut fresh = fresh_observers::<S>(resolved);
        let st = &self.sim.state;
        let mut values = vec![st.clock.step as f64, st.clock.time(), st.strain()];
        for o in fresh.iter_mut() {
            o.sample(st, false, &mut values);
        }
        let t = nematic_tensor::<S>(st.bodies.kin.orient.iter().map(|q| S::axis(q)));
        let (_, director) = S::max_eigen(&t);
        Observables {
            names: self.columns().into_iter().map(String::from).collect(),
            values,
            director: (0..S::DIM).map(|k| director.get(k)).collect(),
        }
    }

    fn estimates(&self, blocks: usize) -> Vec<Estimate> {
        self.sim
            .observers
            .iter()
            .flat_map(|o| o.summary(blocks))
            .map(|e| Estimate {
                name: e.name.to_string(),
                mean: e.mean,
                error: e.error,
                samples: e.samples,
            })
            .collect()
    }

    fn set_positions(&mut self, values: &[f64]) -> Result<(), Error> {
        self.expect_len(values, S::DIM, "positions")?;
        let geom = self.sim.state.geometry();
        let mut kin = self.sim.state.bodies.kin.clone();
        for (k, (p, words)) in kin.pos.iter_mut().zip(values.chunks(S::DIM)).enumerate() {
            let mut v = S::Vector::ZERO;
            for (d, w) in words.iter().enumerate() {
                v.set(d, *w);
            }
            if !v.is_finite() {
                return Err(Error::State(format!(
                    "positions: particle {k} at {words:?} is not finite; nothing was changed"
                )));
            }
            let inside = (0..S::DIM).all(|d| {
                let half = 0.5 * geom.sides.get(d);
                (-half..half).contains(&v.get(d))
            });
            if !inside {
                let sides: Vec<f64> = (0..S::DIM).map(|d| geom.sides.get(d)).collect();
                return Err(Error::State(format!(
                    "positions: particle {k} at {words:?} is outside the box, which spans [-L/2, L/2) with sides L = {sides:?}; nothing was changed"
                )));
            }
            *p = v;
        }
        self.replace_kinematics(kin)
    }

    fn set_orientations(&mut self, values: &[f64]) -> Result<(), Error> {
        self.expect_len(values, S::ORIENTATION_LEN, "orientations")?;
        let mut kin = self.sim.state.bodies.kin.clone();
        for (k, (q, words)) in kin
            .orient
            .iter_mut()
            .zip(values.chunks(S::ORIENTATION_LEN))
            .enumerate()
        {
            *q = S::orientation(words).map_err(|m| {
                Error::State(format!(
                    "orientations: particle {k}: {m}; nothing was changed"
                ))
            })?;
        }
        self.replace_kinematics(kin)
    }

    fn set_axes(&mut self, values: &[f64]) -> Result<(), Error> {
        self.expect_len(values, S::DIM, "axes")?;
        let mut kin = self.sim.state.bodies.kin.clone();
        for (k, (q, words)) in kin.orient.iter_mut().zip(values.chunks(S::DIM)).enumerate() {
            let mut a = S::Vector::ZERO;
            for (d, w) in words.iter().enumerate() {
                a.set(d, *w);
            }
            let norm = a.length_squared().sqrt();
            if !(a.is_finite() && (norm - 1.0).abs() <= UNIT_TOLERANCE) {
                return Err(Error::State(format!(
                    "axes: particle {k}: {words:?} has length {norm}: give unit vectors (within {UNIT_TOLERANCE:e}); nothing was changed"
                )));
            }
            *q = S::orientation_along(a);
        }
        self.replace_kinematics(kin)
    }
}

/// The lattice vectors of a box, one row each (`dim × dim`, row-major): the sides along the
/// axes, the image above displaced by the Lees-Edwards offset along x.
pub(super) fn lattice(dim: usize, side: impl Fn(usize) -> f64, le_offset: f64) -> Vec<f64> {
    let mut m = vec![0.0; dim * dim];
    for k in 0..dim {
        m[k * dim + k] = side(k);
    }
    m[dim] = le_offset;
    m
}
