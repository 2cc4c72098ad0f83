//! Heun's method (explicit trapezoid) for overdamped dynamics: an Euler predictor, then the
//! average of the velocities at the start and at the predicted end of the step. The second
//! force evaluation uses the box at the strain of the end of the step.

use crate::bodies::{Kinematics, KinematicsMut};
use crate::contact::ContactList;
use crate::error::SimError;
use crate::forces::{Accumulators, Configuration, ForcePipeline, Mobility, Outputs};
use crate::par::{shared_out, PARTICLE_CHUNK};
use crate::persist::{Persist, RestoreError};
use crate::sim_box::Geometry;
use crate::space::{Space, Vector};
use crate::system::{restore_warm_starts, Integrator, IntegratorState, State};
use hecs::World;
use rayon::prelude::*;

/// Heun integrator with its force pipeline and mobility.
pub struct Heun<S: Space> {
    /// Forces.
    pub pipeline: ForcePipeline<S>,
    /// Forces to velocities.
    pub mobility: Box<dyn Mobility<S>>,
    start: Accumulators<S>,
    end: Accumulators<S>,
    predicted: Kinematics<S>,
    end_vel: Vec<S::Vector>,
    end_omega: Vec<S::Angular>,
    end_contacts: ContactList<S>,
    // Whether the next `prepare` is observed (see `Integrator::observe_next`).
    observed: bool,
}

impl<S: Space> Heun<S> {
    /// A Heun integrator (stepping by the state's clock); call [`init`](Self::init) before
    /// stepping.
    pub fn new(pipeline: ForcePipeline<S>, mobility: Box<dyn Mobility<S>>) -> Self {
        Heun {
            pipeline,
            mobility,
            start: Accumulators::default(),
            end: Accumulators::default(),
            predicted: Kinematics::default(),
            end_vel: Vec::new(),
            end_omega: Vec::new(),
            end_contacts: ContactList::new(),
            observed: true,
        }
    }

    /// Reads static data of every stage from the world.
    pub fn init(&mut self, world: &World) -> Result<(), SimError> {
        self.pipeline.init(world)?;
        self.mobility.init(world)
    }
}

impl<S: Space> Integrator<S> for Heun<S> {
    fn name(&self) -> &'static str {
        "Heun"
    }

    fn observe_next(&mut self, observed: bool) {
        self.observed = observed;
    }

    fn prepare(&mut self, state: &mut State<S>) -> Result<(), SimError> {
        let outputs = if self.observed {
            Outputs::ALL
        } else {
            Outputs::FORCES
        };
        self.observed = true;
        self.pipeline
            .evaluate_current(state, &mut self.start, outputs)?;
        let geom = state.geometry();
        let bodies = &mut state.bodies;
        let cfg = Configuration {
            kin: &bodies.kin,
            bodies,
            geometry: &geom,
        };
        let mut vel = std::mem::take(&mut self.end_vel);
        let mut omega = std::mem::take(&mut self.end_omega);
        vel.resize(bodies.len(), S::Vector::ZERO);
        omega.resize(bodies.len(), <S::Angular as crate::space::Angular>::ZERO);
        self.mobility
            .velocities(&cfg, &self.start, &mut vel, &mut omega);
        std::mem::swap(&mut bodies.kin.vel, &mut vel);
        std::mem::swap(&mut bodies.kin.omega, &mut omega);
        self.end_vel = vel;
        self.end_omega = omega;
        // The start sums are not read again before the next `prepare` resets them: hand them
        // over rather than copy them.
        std::mem::swap(&mut state.force, &mut self.start.force);
        std::mem::swap(&mut state.torque, &mut self.start.torque);
        state.totals = self.start.totals;
        Ok(())
    }

    fn advance(&mut self, state: &mut State<S>) -> Result<(), SimError> {
        let step = state.clock.step;
        let dt = state.clock.dt;
        let end_geom = state.sim_box.geometry(state.strain_at(step + 1));
        let n = state.len();
        let p = &mut self.predicted;
        resize(p, n);
        let kin = &state.bodies.kin;
        if shared_out(n) {
            let c = PARTICLE_CHUNK;
            p.pos
                .par_chunks_mut(c)
                .zip(p.orient.par_chunks_mut(c))
                .zip(kin.pos.par_chunks(c).zip(kin.vel.par_chunks(c)))
                .zip(kin.orient.par_chunks(c).zip(kin.omega.par_chunks(c)))
                .for_each(|(((pos, orient), (r, v)), (q, w))| {
                    predict::<S>(r, v, q, w, dt, pos, orient)
                });
        } else {
            predict::<S>(
                &kin.pos,
                &kin.vel,
                &kin.orient,
                &kin.omega,
                dt,
                &mut p.pos,
                &mut p.orient,
            );
        }
        // The neighbor lists must hold every pair in contact there too.
        state
            .neighbors
            .ensure(&p.pos, &state.bodies.reach, &end_geom);
        // The predicted configuration moves with the velocities of the start of the step: lend
        // them rather than copy them (a configuration's force laws may read velocities; its
        // static part, the bodies, has no kinematics that are read).
        std::mem::swap(&mut p.vel, &mut state.bodies.kin.vel);
        std::mem::swap(&mut p.omega, &mut state.bodies.kin.omega);
        let cfg = Configuration {
            kin: &self.predicted,
            bodies: &state.bodies,
            geometry: &end_geom,
        };
        let evaluated = self.pipeline.evaluate_at_step(
            &cfg,
            state.neighbors.near(),
            &mut self.end_contacts,
            &mut self.end,
            step,
            Outputs::FORCES,
        );
        if evaluated.is_ok() {
            self.mobility
                .velocities(&cfg, &self.end, &mut self.end_vel, &mut self.end_omega);
        }
        let p = &mut self.predicted;
        std::mem::swap(&mut p.vel, &mut state.bodies.kin.vel);
        std::mem::swap(&mut p.omega, &mut state.bodies.kin.omega);
        evaluated?;
        // Corrector, written into the predictor's buffers; the state is replaced only if finite.
        let kin = &state.bodies.kin;
        let (v1, w1) = (&self.end_vel, &self.end_omega);
        if shared_out(n) {
            let c = PARTICLE_CHUNK;
            p.pos
                .par_chunks_mut(c)
                .zip(p.orient.par_chunks_mut(c))
                .zip(p.vel.par_chunks_mut(c).zip(p.omega.par_chunks_mut(c)))
                .enumerate()
                .for_each(|(k, ((pos, orient), (vel, omega)))| {
                    let r = k * c..(k * c + pos.len());
                    let out = Kinematics::<S>::slices(pos, orient, vel, omega);
                    correct::<S>(
                        kin,
                        &v1[r.clone()],
                        &w1[r.clone()],
                        r.start,
                        dt,
                        &end_geom,
                        out,
                    );
                });
        } else {
            let out = Kinematics::<S>::slices(&mut p.pos, &mut p.orient, &mut p.vel, &mut p.omega);
            correct::<S>(kin, v1, w1, 0, dt, &end_geom, out);
        }
        if let Some(k) = first_non_finite::<S>(p) {
            return Err(SimError::NonFinite {
                step,
                particle: k,
                what: "the position or orientation",
            });
        }
        std::mem::swap(&mut state.bodies.kin, &mut self.predicted);
        state.clock.step += 1;
        Ok(())
    }
}

// Heun recomputes everything from the state: it carries only its narrowphase's warm starts.
// Every evaluation begins from the starts the previous one left, the predictor's included,
// and `prepare` evaluates afresh: the next one begins from those.
impl<S: Space> Persist for Heun<S> {
    type State = IntegratorState<S>;

    fn save(&self) -> IntegratorState<S> {
        IntegratorState {
            carried: None,
            warm_starts: self.pipeline.narrowphase.save().map(|w| w.next),
        }
    }

    fn restore(&mut self, state: IntegratorState<S>) -> Result<(), RestoreError> {
        if state.carried.is_some() {
            return Err(RestoreError::invalid(
                "Heun keeps no state between steps, yet the checkpoint holds some",
            ));
        }
        restore_warm_starts(self.pipeline.narrowphase.as_mut(), state.warm_starts)
    }
}

/// Sizes every array of `kin` for `n` particles (contents are overwritten by the caller).
fn resize<S: Space>(kin: &mut Kinematics<S>, n: usize) {
    kin.pos.resize(n, S::Vector::ZERO);
    kin.orient.resize(n, Default::default());
    kin.vel.resize(n, S::Vector::ZERO);
    kin.omega
        .resize(n, <S::Angular as crate::space::Angular>::ZERO);
}

/// The first particle whose position or orientation is not finite.
fn first_non_finite<S: Space>(kin: &Kinematics<S>) -> Option<usize> {
    kin.pos
        .iter()
        .zip(&kin.orient)
        .position(|(r, q)| !r.is_finite() || !S::orientation_is_finite(q))
}

/// The predictor of particles `r, v, q, w`: `r + v dt`, left unwrapped so that the host-flow
/// velocity stays continuous, and the orientation turned by `w dt`.
fn predict<S: Space>(
    r: &[S::Vector],
    v: &[S::Vector],
    q: &[S::Orientation],
    w: &[S::Angular],
    dt: f64,
    pos: &mut [S::Vector],
    orient: &mut [S::Orientation],
) {
    for ((out, r), v) in pos.iter_mut().zip(r).zip(v) {
        *out = *r + *v * dt;
    }
    S::rotate_all(q, w, dt, orient);
}

/// The corrector of particles `from..from + out.len()` of `kin`, with `v1, w1` their
/// velocities at the predicted end of the step: the averaged velocities, and the move by
/// them, wrapped into the box at the end of the step.
fn correct<S: Space>(
    kin: &Kinematics<S>,
    v1: &[S::Vector],
    w1: &[S::Angular],
    from: usize,
    dt: f64,
    geom: &Geometry<S>,
    out: KinematicsMut<'_, S>,
) {
    let to = from + out.pos.len();
    let (r0, q0) = (&kin.pos[from..to], &kin.orient[from..to]);
    let (v0, w0) = (&kin.vel[from..to], &kin.omega[from..to]);
    for (((v, w), (v0, w0)), (v1, w1)) in out
        .vel
        .iter_mut()
        .zip(out.omega.iter_mut())
        .zip(v0.iter().zip(w0))
        .zip(v1.iter().zip(w1))
    {
        *v = (*v0 + *v1) * 0.5;
        *w = (*w0 + *w1) * 0.5;
    }
    for ((pos, r), v) in out.pos.iter_mut().zip(r0).zip(out.vel.iter()) {
        *pos = geom.wrap(*r + *v * dt).0;
    }
    S::rotate_all(q0, out.omega, dt, out.orient);
}
