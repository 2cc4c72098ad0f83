//! Heun's method (explicit trapezoid) for overdamped dynamics: an Euler predictor, then the
//! average of the velocities at the start and at the predicted end of the step. The second
//! force evaluation uses the box at the strain of the end of the step.

use crate::bodies::Kinematics;
use crate::contact::ContactList;
use crate::error::SimError;
use crate::forces::{Accumulators, Configuration, ForcePipeline, Mobility, Outputs, WarmStarts};
use crate::space::{Space, Vector};
use crate::system::{Integrator, State};
use hecs::World;

/// Heun integrator with its force pipeline and mobility.
pub struct Heun<S: Space> {
    /// Time step.
    pub dt: f64,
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
}

impl<S: Space> Heun<S> {
    /// A Heun integrator; call [`init`](Self::init) before stepping.
    pub fn new(dt: f64, pipeline: ForcePipeline<S>, mobility: Box<dyn Mobility<S>>) -> Self {
        Heun {
            dt,
            pipeline,
            mobility,
            start: Accumulators::default(),
            end: Accumulators::default(),
            predicted: Kinematics::default(),
            end_vel: Vec::new(),
            end_omega: Vec::new(),
            end_contacts: ContactList::new(),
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

    fn dt(&self) -> f64 {
        self.dt
    }

    fn prepare(&mut self, state: &mut State<S>) -> Result<(), SimError> {
        self.pipeline.evaluate_current(state, &mut self.start)?;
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
        state.force.clone_from(&self.start.force);
        state.torque.clone_from(&self.start.torque);
        state.totals = self.start.totals;
        Ok(())
    }

    fn advance(&mut self, state: &mut State<S>) -> Result<(), SimError> {
        let step = state.clock.step;
        let dt = self.dt;
        let end_geom = state.sim_box.geometry(state.strain_at(step + 1));
        let kin = &state.bodies.kin;
        // Predictor, left unwrapped so that the host-flow velocity stays continuous.
        let p = &mut self.predicted;
        p.pos.clear();
        p.pos
            .extend(kin.pos.iter().zip(&kin.vel).map(|(r, v)| *r + *v * dt));
        p.orient.clear();
        p.orient.extend(
            kin.orient
                .iter()
                .zip(&kin.omega)
                .map(|(q, w)| S::rotate(q, *w * dt)),
        );
        p.vel.clone_from(&kin.vel);
        p.omega.clone_from(&kin.omega);
        let cfg = Configuration {
            kin: &self.predicted,
            bodies: &state.bodies,
            geometry: &end_geom,
        };
        self.pipeline.evaluate_at_step(
            &cfg,
            &state.neighbors.pairs,
            &mut self.end_contacts,
            &mut self.end,
            step,
            Outputs::FORCES,
        )?;
        self.mobility
            .velocities(&cfg, &self.end, &mut self.end_vel, &mut self.end_omega);
        // Corrector, written into the predictor's buffers; the state is replaced only if finite.
        for k in 0..kin.pos.len() {
            let v = (kin.vel[k] + self.end_vel[k]) * 0.5;
            let w = (kin.omega[k] + self.end_omega[k]) * 0.5;
            let (r, _) = end_geom.wrap(kin.pos[k] + v * dt);
            let q = S::rotate(&kin.orient[k], w * dt);
            if !r.is_finite() || !S::orientation_is_finite(&q) {
                return Err(SimError::NonFinite {
                    step,
                    particle: k,
                    what: "the position or orientation",
                });
            }
            self.predicted.pos[k] = r;
            self.predicted.orient[k] = q;
            self.predicted.vel[k] = v;
            self.predicted.omega[k] = w;
        }
        std::mem::swap(&mut state.bodies.kin, &mut self.predicted);
        state.clock.step += 1;
        Ok(())
    }

    // Every evaluation begins from the starts the previous one left, the predictor's
    // included, and `prepare` evaluates afresh: the next one begins from those.
    fn warm_starts(&self) -> Option<WarmStarts> {
        self.pipeline
            .narrowphase
            .warm_starts()
            .map(|(_, after)| after)
    }

    fn set_warm_starts(&mut self, starts: WarmStarts) -> Result<(), SimError> {
        self.pipeline.narrowphase.set_warm_starts(starts)
    }
}
