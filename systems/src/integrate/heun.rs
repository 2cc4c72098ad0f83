//! Heun's method (explicit trapezoid) for overdamped dynamics: an Euler predictor, then the
//! average of the velocities at the start and at the predicted end of the step. The second
//! force evaluation uses the box at the strain of the end of the step.

use crate::bodies::{Kinematics, KinematicsMut};
use crate::broadphase::Measured;
use crate::contact::ContactList;
use crate::error::SimError;
use crate::forces::check_finite;
use crate::forces::{Accumulators, Configuration, ForcePipeline, Mobility, Outputs, Records};
use crate::par::{each, members, range, shared_out, split_mut};
use crate::persist::{Persist, RestoreError};
use crate::sim_box::Geometry;
use crate::space::{Space, Vector};
use crate::system::{restore_warm_starts, Integrator, IntegratorState, State};
use hecs::World;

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
    // Whether the last `advance` went through: `predicted` then holds the state before it.
    stepped: bool,
    // The sizes of `Integrator::measure_moves` (empty: none given).
    move_sizes: Vec<f64>,
    // The largest move of the last `advance`, when the fused corrector measured it.
    last_move: Option<(f64, usize)>,
    // The configuration `prepare` predicted (positions and orientations) for the next
    // `advance`, and what it is of: a buffer of its own, since `predicted` holds the state
    // before the last step until then.
    ahead: Kinematics<S>,
    // The rates `prepare` took of that configuration for the corrector.
    ahead_rates: (Vec<f64>, Vec<f64>),
    ahead_of: Option<Ahead<S>>,
}

/// The sweeps over the particles of a [`Heun`] step that a mobility may fuse with its own
/// velocities ([`Mobility::heun_sweeps`]): each gives bitwise what the general path (the
/// mobility's velocities, then the integrator's own loops) gives, in one pass.
pub trait HeunSweeps<S: Space>: Sync {
    /// The corrector: with the end-of-step sums `job.end` of the predicted configuration
    /// held in `out` (positions and orientations), sets `out` to the corrected state (the
    /// velocities averaged over the start and the end of the step, the move by them wrapped
    /// into the box), and reports what the checks of the step need.
    fn correct(&self, job: &Corrector<'_, S>, out: KinematicsMut<'_, S>) -> Corrected;
    /// [`start`](Self::start) fused with the predictor of the step: the velocities at the
    /// start of the step of configuration `cfg` (the state) under sums `acc` into `vel` and
    /// `omega`, and in the same pass `pos` and `orient` as [`predict`](Self::predict) makes
    /// them from the state with those velocities (`job.start` is not read) and the motion
    /// `job.measure` asks for; bitwise those passes. If `acc` holds the sums as
    /// [`Records`], they are read there and written to its arrays, and the records left
    /// zero. `None`: this mobility has no such pass here (`acc` then holds its sums in its
    /// arrays, and nothing else was done). On the way it takes what the corrector will
    /// read of the predicted configuration in the box `end` at the end of the step, for
    /// [`correct_taking`](Self::correct_taking): `rates.0` the host flow's `x` velocity at each
    /// predicted position, `rates.1` each predicted orientation's rate of turning by the
    /// flow (the drag's angular velocity but for the torque), each as the corrector forms
    /// it, so the same bits.
    #[allow(clippy::too_many_arguments)]
    fn start_predicting(
        &self,
        cfg: &Configuration<S>,
        acc: &mut Accumulators<S>,
        vel: &mut [S::Vector],
        omega: &mut [S::Angular],
        job: &Predictor<'_, S>,
        end: &Geometry<S>,
        pos: &mut [S::Vector],
        orient: &mut [S::Orientation],
        rates: (&mut [f64], &mut [f64]),
    ) -> Option<Started> {
        let _ = (cfg, acc, vel, omega, job, end, pos, orient, rates);
        None
    }
    /// Whether [`correct_taking`](Self::correct_taking) reads the end-of-step sums where the
    /// fused pair pass leaves them ([`Records`]), so that the integrator asks the pass to
    /// leave them there.
    fn takes_records(&self) -> bool {
        false
    }
    /// [`correct`](Self::correct) with the end-of-step sums in `sums` if it holds them
    /// (`job.end`'s force and torque arrays are then not read), which it leaves zero and
    /// empty, and, if given, the rates [`start_predicting`](Self::start_predicting) took of
    /// the predicted configuration held in `out` (which it may then read in their place);
    /// bitwise `correct` of the same sums. Called only if
    /// [`takes_records`](Self::takes_records).
    fn correct_taking(
        &self,
        job: &Corrector<'_, S>,
        sums: &mut Records,
        rates: Option<(&[f64], &[f64])>,
        out: KinematicsMut<'_, S>,
    ) -> Corrected {
        let _ = (sums, rates);
        self.correct(job, out)
    }
    /// The predictor: `pos` and `orient` of the predicted configuration (as the general
    /// path's `predict`) and, if `job.measure` asks, the motion the neighbor list checks
    /// ([`Space::max_displacement_squared`] of `pos`, bitwise), taken on the way.
    fn predict(
        &self,
        job: &Predictor<'_, S>,
        pos: &mut [S::Vector],
        orient: &mut [S::Orientation],
    ) -> Option<f64>;
    /// The mobility's velocities at the start of the step ([`Mobility::velocities`] of
    /// configuration `cfg` under sums `acc`, bitwise), with the check that every force and
    /// torque of `acc` is finite ([`Space::all_finite`]) in the same pass; returns whether
    /// they are (if not, the velocities are not to be used).
    fn start(
        &self,
        cfg: &Configuration<S>,
        acc: &Accumulators<S>,
        vel: &mut [S::Vector],
        omega: &mut [S::Angular],
    ) -> bool;
}

/// What [`HeunSweeps::start_predicting`] found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Started {
    /// Whether every force and torque of the start was finite (if not, nothing else is to
    /// be used).
    pub finite: bool,
    /// [`Space::max_displacement_squared`] of the predicted positions from the predictor's
    /// [`Measure`], if it asked for one (bitwise).
    pub moved_squared: Option<f64>,
}

/// The configuration `prepare` predicted on the way, and what it was predicted from: the
/// step, time step and box at the end of the step, the state's arrays (their buffers'
/// addresses and lengths) and the neighbor list's reference (its epoch). `advance` takes it
/// only for that very state.
#[derive(Clone, Copy, Debug)]
struct Ahead<S: Space> {
    step: u64,
    dt: f64,
    geometry: Geometry<S>,
    arrays: [(usize, usize); 4],
    epoch: u64,
    moved_squared: Option<f64>,
}

/// The addresses and lengths of `kin`'s arrays.
fn arrays_of<S: Space>(kin: &Kinematics<S>) -> [(usize, usize); 4] {
    [
        (kin.pos.as_ptr() as usize, kin.pos.len()),
        (kin.orient.as_ptr() as usize, kin.orient.len()),
        (kin.vel.as_ptr() as usize, kin.vel.len()),
        (kin.omega.as_ptr() as usize, kin.omega.len()),
    ]
}

/// What the fused predictor reads.
pub struct Predictor<'a, S: Space> {
    /// The state at the start of the step, with its velocities.
    pub start: &'a Kinematics<S>,
    /// The time step.
    pub dt: f64,
    /// The motion to measure, if any.
    pub measure: Option<Measure<'a, S>>,
}

/// The motion the neighbor list checks: from its reference
/// ([`NeighborList::displacement_reference`]) to the predicted positions.
///
/// [`NeighborList::displacement_reference`]: crate::broadphase::NeighborList::displacement_reference
#[derive(Clone, Copy)]
pub struct Measure<'a, S: Space> {
    /// The box at the end of the step.
    pub geometry: &'a Geometry<S>,
    /// The reference positions.
    pub reference: &'a [S::Vector],
    /// The strain they were taken at.
    pub strain: f64,
}

/// What the fused corrector reads beside the predicted configuration.
pub struct Corrector<'a, S: Space> {
    /// The state at the start of the step, with its velocities.
    pub start: &'a Kinematics<S>,
    /// Forces and torques at the predicted end of the step.
    pub end: &'a Accumulators<S>,
    /// The box at the end of the step.
    pub geometry: &'a Geometry<S>,
    /// The time step.
    pub dt: f64,
    /// Measures the step's largest move ([`Space::largest_move`]) if given: the strain at
    /// the start of the step and each particle's size.
    pub moves: Option<(f64, &'a [f64])>,
    /// Measures the motion the neighbor list's next check needs if given: the list's
    /// [`displacement_reference`] (positions and their strain), to measure the corrected
    /// positions from in the box at the end of the step.
    ///
    /// [`displacement_reference`]: crate::broadphase::NeighborList::displacement_reference
    pub next: Option<(&'a [S::Vector], f64)>,
}

/// What the fused corrector found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Corrected {
    /// Whether every end-of-step force and torque was finite.
    pub forces_finite: bool,
    /// Whether every corrected position and orientation is finite.
    pub finite: bool,
    /// [`Space::largest_move`] of the step, if it was asked for (bitwise that rule's).
    pub largest_move: Option<(f64, usize)>,
    /// [`Space::max_length_squared`] of the corrected velocities (bitwise).
    pub longest_squared: f64,
    /// [`Space::max_displacement_squared`] of the corrected positions from
    /// [`Corrector::next`], if it was asked for and taken (bitwise; a sweep may leave it to
    /// the check's own pass).
    pub moved_squared: Option<f64>,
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
            stepped: false,
            move_sizes: Vec::new(),
            last_move: None,
            ahead: Kinematics::default(),
            ahead_rates: (Vec::new(), Vec::new()),
            ahead_of: None,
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
        let sweeps = self.mobility.heun_sweeps();
        let step = state.clock.step;
        let geom = state.geometry();
        let n = state.len();
        self.ahead_of = None;
        // The fused start reads the sums where the pair pass sums them if it can (one
        // thread: the members of a team copy their own out).
        self.start.records.wanted = sweeps.is_some_and(|s| s.takes_records()) && !shared_out(n);
        let end_geom = state.sim_box.geometry(state.strain_at(step + 1));
        let dt = state.clock.dt;
        if sweeps.is_some() {
            // As `evaluate_current`, but for the check that the sums are finite, which the
            // fused velocities below take in their pass.
            let State {
                bodies,
                neighbors,
                contacts,
                ..
            } = &mut *state;
            let cfg = Configuration {
                kin: &bodies.kin,
                bodies,
                geometry: &geom,
            };
            let pairs = neighbors.near();
            self.pipeline
                .evaluate_for(&cfg, pairs, contacts, &mut self.start, outputs)
                .map_err(|e| e.at_step(step))?;
        } else {
            self.pipeline
                .evaluate_current(state, &mut self.start, outputs)?;
        }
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
        let mut moved_squared = None;
        let finite = match sweeps {
            Some(sweeps) => {
                // The predictor of the coming step in the same pass, measuring the motion
                // the neighbor list's check of it needs.
                let measure =
                    state
                        .neighbors
                        .displacement_reference(n)
                        .map(|(reference, strain)| Measure {
                            geometry: &end_geom,
                            reference,
                            strain,
                        });
                let job = Predictor {
                    start: &bodies.kin,
                    dt,
                    measure,
                };
                let a = &mut self.ahead;
                a.pos.resize(n, S::Vector::ZERO);
                a.orient.resize(n, Default::default());
                let r = &mut self.ahead_rates;
                r.0.resize(n, 0.0);
                r.1.resize(n, 0.0);
                let rates = (&mut r.0[..], &mut r.1[..]);
                let (vel, omega) = (&mut vel, &mut omega);
                let (pos, orient) = (&mut a.pos, &mut a.orient);
                let start = &mut self.start;
                let done = sweeps
                    .start_predicting(&cfg, start, vel, omega, &job, &end_geom, pos, orient, rates);
                match done {
                    Some(done) => {
                        moved_squared = Some(done.moved_squared);
                        done.finite
                    }
                    None => sweeps.start(&cfg, &self.start, vel, omega),
                }
            }
            None => {
                self.mobility
                    .velocities(&cfg, &self.start, &mut vel, &mut omega);
                true
            }
        };
        if !finite {
            // The error `evaluate_current` reports, before any velocity reaches the state.
            if let Err(e) = check_finite(&self.start, step) {
                (self.end_vel, self.end_omega) = (vel, omega);
                return Err(e);
            }
        }
        std::mem::swap(&mut bodies.kin.vel, &mut vel);
        std::mem::swap(&mut bodies.kin.omega, &mut omega);
        self.end_vel = vel;
        self.end_omega = omega;
        if let Some(moved_squared) = moved_squared {
            self.ahead_of = Some(Ahead {
                step,
                dt,
                geometry: end_geom,
                arrays: arrays_of(&bodies.kin),
                epoch: state.neighbors.reference_epoch(),
                moved_squared,
            });
        }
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
        self.stepped = false;
        self.last_move = None;
        let p = &mut self.predicted;
        resize(p, n);
        let kin = &state.bodies.kin;
        let sweeps = self.mobility.heun_sweeps();
        let mut moved_squared = None;
        // The configuration `prepare` predicted, if it is of this very state.
        let ahead = self.ahead_of.take().filter(|a| {
            a.step == step
                && a.dt == dt
                && a.geometry == end_geom
                && a.arrays == arrays_of(kin)
                && a.epoch == state.neighbors.reference_epoch()
        });
        let rated = ahead.is_some();
        if let Some(ahead) = ahead {
            std::mem::swap(&mut p.pos, &mut self.ahead.pos);
            std::mem::swap(&mut p.orient, &mut self.ahead.orient);
            moved_squared = ahead.moved_squared;
        } else if let Some(sweeps) = sweeps {
            // The neighbor list's check of the predicted configuration, measured on the way.
            let measure = state
                .neighbors
                .displacement_reference(n)
                .map(|(reference, strain)| Measure {
                    geometry: &end_geom,
                    reference,
                    strain,
                });
            let job = Predictor {
                start: kin,
                dt,
                measure,
            };
            moved_squared = sweeps.predict(&job, &mut p.pos, &mut p.orient);
        } else if shared_out(n) {
            let m = members();
            let parts = split_mut(&mut p.pos, m)
                .into_iter()
                .zip(split_mut(&mut p.orient, m))
                .collect();
            each(parts, |t, (pos, orient)| {
                let r = range(n, t, m);
                predict::<S>(
                    &kin.pos[r.clone()],
                    &kin.vel[r.clone()],
                    &kin.orient[r.clone()],
                    &kin.omega[r],
                    dt,
                    pos,
                    orient,
                )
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
            .ensure_measured(&p.pos, &p.orient, &state.bodies, &end_geom, moved_squared);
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
        // The fused corrector checks the sums itself, in the pass that reads them, and reads
        // them where the pair pass sums them if it can.
        self.end.records.wanted = sweeps.is_some_and(|s| s.takes_records());
        let evaluated = self
            .pipeline
            .evaluate_for(
                &cfg,
                state.neighbors.near(),
                &mut self.end_contacts,
                &mut self.end,
                // Nothing reads the predicted configuration's totals, its deepest contact
                // included.
                Outputs::SUMS,
            )
            .map_err(|e| e.at_step(step));
        let evaluated = match sweeps {
            Some(_) => evaluated,
            None => evaluated.and_then(|_| {
                check_finite(&self.end, step)?;
                self.mobility
                    .velocities(&cfg, &self.end, &mut self.end_vel, &mut self.end_omega);
                Ok(())
            }),
        };
        let p = &mut self.predicted;
        std::mem::swap(&mut p.vel, &mut state.bodies.kin.vel);
        std::mem::swap(&mut p.omega, &mut state.bodies.kin.omega);
        evaluated?;
        // Corrector, written into the predictor's buffers; the state is replaced only if finite.
        let kin = &state.bodies.kin;
        let mut measured = None;
        if let Some(sweeps) = sweeps {
            let moves =
                (self.move_sizes.len() == n).then(|| (state.strain_at(step), &self.move_sizes[..]));
            // What the neighbor list's check at the start of the next step measures of the
            // corrected state, taken on the way (the list is as that check will find it).
            let next = state.neighbors.displacement_reference(n);
            let taken = self.end.records.held;
            let mut records = std::mem::take(&mut self.end.records);
            let job = Corrector {
                start: kin,
                end: &self.end,
                geometry: &end_geom,
                dt,
                moves,
                next,
            };
            let out = Kinematics::<S>::slices(&mut p.pos, &mut p.orient, &mut p.vel, &mut p.omega);
            let done = if records.wanted {
                let r = &self.ahead_rates;
                let rates = rated.then_some((&r.0[..], &r.1[..]));
                sweeps.correct_taking(&job, &mut records, rates, out)
            } else {
                sweeps.correct(&job, out)
            };
            self.end.records = records;
            if !done.forces_finite {
                if taken {
                    // The corrector took the sums out of the records: to name the culprit,
                    // the same sums again, into the arrays.
                    let pipeline = &mut self.pipeline;
                    let (end, contacts) = (&mut self.end, &mut self.end_contacts);
                    end_sums_again(pipeline, p, end, contacts, state, &end_geom)?;
                }
                check_finite(&self.end, step)?;
            }
            if !done.finite {
                return Err(non_finite::<S>(p, step));
            }
            self.last_move = done.largest_move;
            measured = Some(done);
        } else {
            let (v1, w1) = (&self.end_vel, &self.end_omega);
            if shared_out(n) {
                let m = members();
                let parts = split_mut(&mut p.pos, m)
                    .into_iter()
                    .zip(split_mut(&mut p.orient, m))
                    .zip(
                        split_mut(&mut p.vel, m)
                            .into_iter()
                            .zip(split_mut(&mut p.omega, m)),
                    )
                    .collect();
                each(parts, |t, ((pos, orient), (vel, omega))| {
                    let r = range(n, t, m);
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
                let out =
                    Kinematics::<S>::slices(&mut p.pos, &mut p.orient, &mut p.vel, &mut p.omega);
                correct::<S>(kin, v1, w1, 0, dt, &end_geom, out);
            }
            if first_non_finite::<S>(p).is_some() {
                return Err(non_finite::<S>(p, step));
            }
        }
        std::mem::swap(&mut state.bodies.kin, &mut self.predicted);
        self.stepped = true;
        state.clock.step += 1;
        if let Some(done) = measured {
            state.neighbors.offer(Measured::of(
                &state.bodies.kin,
                state.clock.step,
                end_geom,
                done.longest_squared,
                done.moved_squared,
            ));
        }
        Ok(())
    }

    fn measure_moves(&mut self, size: &[f64]) {
        self.move_sizes.clear();
        self.move_sizes.extend_from_slice(size);
    }

    fn largest_move(&self) -> Option<(f64, usize)> {
        self.stepped.then_some(self.last_move).flatten()
    }

    fn previous(&self) -> Option<&Kinematics<S>> {
        self.stepped.then_some(&self.predicted)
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

/// The end-of-step sums of the step from `state` once more, into `end`'s force and torque
/// arrays: the same predicted configuration (into `p`, by the general predictor, bitwise the
/// fused one) and the same evaluation, so the same sums. For the error of a step whose
/// corrector found a sum that is not finite after taking them out of the records.
fn end_sums_again<S: Space>(
    pipeline: &mut ForcePipeline<S>,
    p: &mut Kinematics<S>,
    end: &mut Accumulators<S>,
    contacts: &mut ContactList<S>,
    state: &mut State<S>,
    end_geom: &Geometry<S>,
) -> Result<(), SimError> {
    let step = state.clock.step;
    let kin = &state.bodies.kin;
    let (r, v, q, w) = (&kin.pos, &kin.vel, &kin.orient, &kin.omega);
    predict::<S>(r, v, q, w, state.clock.dt, &mut p.pos, &mut p.orient);
    std::mem::swap(&mut p.vel, &mut state.bodies.kin.vel);
    std::mem::swap(&mut p.omega, &mut state.bodies.kin.omega);
    let cfg = Configuration {
        kin: &*p,
        bodies: &state.bodies,
        geometry: end_geom,
    };
    end.records.wanted = false;
    let evaluated = pipeline
        .evaluate_for(&cfg, state.neighbors.near(), contacts, end, Outputs::SUMS)
        .map_err(|e| e.at_step(step));
    std::mem::swap(&mut p.vel, &mut state.bodies.kin.vel);
    std::mem::swap(&mut p.omega, &mut state.bodies.kin.omega);
    evaluated
}

/// Sizes every array of `kin` for `n` particles (contents are overwritten by the caller).
fn resize<S: Space>(kin: &mut Kinematics<S>, n: usize) {
    kin.pos.resize(n, S::Vector::ZERO);
    kin.orient.resize(n, Default::default());
    kin.vel.resize(n, S::Vector::ZERO);
    kin.omega
        .resize(n, <S::Angular as crate::space::Angular>::ZERO);
}

/// The error of a step whose corrected state `kin` holds a position or orientation that is
/// not finite (naming the first such particle).
fn non_finite<S: Space>(kin: &Kinematics<S>, step: u64) -> SimError {
    SimError::NonFinite {
        step,
        particle: first_non_finite::<S>(kin).unwrap_or(0),
        what: "the position or orientation",
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bodies::Bodies;
    use crate::drag::MeanFieldDrag;
    use crate::sim_box::{Deformation, SimBox};
    use crate::space::{Angle2, Space2};
    use glam::DVec2;

    fn same(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits()
    }

    /// The general predictor (`predict` and the neighbor list's measure of the motion) and
    /// corrector (the drag's velocities at the end of the step, `correct`, the checks and
    /// `Space::largest_move`), and the fused ones, on the same random step.
    #[test]
    fn fused_drag_sweeps_are_bitwise_the_general_ones() {
        let mut unif = crate::particle_lanes::tests::uniform(0x2545_f491_4f6c_dd1d);
        for deformation in [
            Deformation::Still,
            Deformation::SimpleShear { strain_rate: 0.3 },
            Deformation::PureShear { strain_rate: 0.3 },
        ] {
            let sim_box = SimBox::<Space2> {
                sides: DVec2::new(12.0, 9.0),
                deformation,
            };
            let (from, dt) = (0.68, 0.1);
            let geom = sim_box.geometry(0.71);
            // Past the size where the sweep is shared out over threads, too.
            for n in [0usize, 1, 2, 7, 100, 20001] {
                let drag = MeanFieldDrag::with_coefficients(
                    (0..n).map(|_| 0.5 + unif()).collect(),
                    (0..n).map(|_| 1.0 + 3.0 * unif()).collect(),
                    (0..n).map(|_| unif()).collect(),
                );
                let mut start = Kinematics::<Space2>::default();
                resize(&mut start, n);
                for k in 0..n {
                    start.pos[k] = DVec2::new(12.0 * unif() - 6.0, 9.0 * unif() - 4.5);
                    start.orient[k] = Angle2::new(20.0 * unif() - 10.0);
                    start.vel[k] = DVec2::new(unif() - 0.5, unif() - 0.5);
                    // Turns within the series' range and beyond it (the scalar route).
                    start.omega[k] = if k % 5 == 3 { 2.0 } else { 0.1 } * (unif() - 0.5);
                }
                let mut predicted = start.clone();
                let (r, v, q, w) = (&start.pos, &start.vel, &start.orient, &start.omega);
                let (pos, orient) = (&mut predicted.pos, &mut predicted.orient);
                predict::<Space2>(r, v, q, w, dt, pos, orient);
                // The fused predictor, with and without the neighbor list's measure.
                let reference: Vec<DVec2> = (0..n)
                    .map(|k| geom.wrap(start.pos[k] + DVec2::new(unif(), unif()) - 0.5).0)
                    .collect();
                let moved = Space2::max_displacement_squared(&geom, pos, &reference, from);
                let measure = Measure {
                    geometry: &geom,
                    reference: &reference,
                    strain: from,
                };
                for measure in [None, Some(measure)] {
                    let mut fused = start.clone();
                    let job = Predictor {
                        start: &start,
                        dt,
                        measure,
                    };
                    let (pos, orient) = (&mut fused.pos, &mut fused.orient);
                    let got = drag.heun_sweeps().unwrap().predict(&job, pos, orient);
                    assert_eq!(got.map(f64::to_bits), measure.map(|_| moved.to_bits()));
                    for k in 0..n {
                        let (g, f) = (&predicted, &fused);
                        assert!(
                            same(g.pos[k].x, f.pos[k].x)
                                && same(g.pos[k].y, f.pos[k].y)
                                && same(g.orient[k].theta, f.orient[k].theta)
                                && same(g.orient[k].axis.x, f.orient[k].axis.x)
                                && same(g.orient[k].axis.y, f.orient[k].axis.y),
                            "{deformation:?} {n}: predicted particle {k}"
                        );
                    }
                }
                let mut end = Accumulators::<Space2>::default();
                end.reset(n);
                for k in 0..n {
                    end.force[k] = DVec2::new(unif() - 0.5, unif() - 0.5) * 0.4;
                    end.torque[k] = if k % 7 == 2 { 30.0 } else { 0.2 } * (unif() - 0.5);
                }
                let size: Vec<f64> = (0..n).map(|k| if k % 2 == 0 { 1.0 } else { 1.4 }).collect();
                let bodies = Bodies::<Space2>::default();
                let check = |end: &Accumulators<Space2>, what: &str| {
                    // General.
                    let cfg = Configuration {
                        kin: &predicted,
                        bodies: &bodies,
                        geometry: &geom,
                    };
                    let (mut v1, mut w1) = (vec![DVec2::ZERO; n], vec![0.0; n]);
                    drag.velocities(&cfg, end, &mut v1, &mut w1);
                    // The fused velocities of the start of a step, with the sums' check.
                    let (mut v2, mut w2) = (vec![DVec2::NAN; n], vec![f64::NAN; n]);
                    let finite = drag
                        .heun_sweeps()
                        .unwrap()
                        .start(&cfg, end, &mut v2, &mut w2);
                    assert_eq!(
                        finite,
                        Space2::all_finite(&end.force, &end.torque),
                        "{what}"
                    );
                    for k in 0..n {
                        assert!(
                            same(v1[k].x, v2[k].x) && same(v1[k].y, v2[k].y) && same(w1[k], w2[k]),
                            "{deformation:?} {n} {what}: start velocities of particle {k}"
                        );
                    }
                    let mut general = predicted.clone();
                    let out = Kinematics::<Space2>::slices(
                        &mut general.pos,
                        &mut general.orient,
                        &mut general.vel,
                        &mut general.omega,
                    );
                    correct::<Space2>(&start, &v1, &w1, 0, dt, &geom, out);
                    let moved = Space2::largest_move(&geom, &general.pos, &start.pos, from, &size);
                    // Fused.
                    let mut fused = predicted.clone();
                    let job = Corrector {
                        start: &start,
                        end,
                        geometry: &geom,
                        dt,
                        moves: Some((from, &size[..])),
                        // The neighbor list's reference, at a strain of its own.
                        next: Some((&reference[..], 0.66)),
                    };
                    let out = Kinematics::<Space2>::slices(
                        &mut fused.pos,
                        &mut fused.orient,
                        &mut fused.vel,
                        &mut fused.omega,
                    );
                    let done = drag.heun_sweeps().unwrap().correct(&job, out);
                    for k in 0..n {
                        let (g, f) = (&general, &fused);
                        assert!(
                            same(g.pos[k].x, f.pos[k].x)
                                && same(g.pos[k].y, f.pos[k].y)
                                && same(g.vel[k].x, f.vel[k].x)
                                && same(g.vel[k].y, f.vel[k].y)
                                && same(g.omega[k], f.omega[k])
                                && same(g.orient[k].theta, f.orient[k].theta)
                                && same(g.orient[k].axis.x, f.orient[k].axis.x)
                                && same(g.orient[k].axis.y, f.orient[k].axis.y),
                            "{deformation:?} {n} {what}: particle {k}"
                        );
                    }
                    assert_eq!(
                        done.forces_finite,
                        Space2::all_finite(&end.force, &end.torque),
                        "{what}"
                    );
                    assert_eq!(done.finite, first_non_finite::<Space2>(&general).is_none());
                    let (frac, at) = done.largest_move.unwrap();
                    assert!(same(frac, moved.0) && at == moved.1, "{what} {n}");
                    // The next check's measures: the speed bound, and the displacement but
                    // under pure shear (left to the check's own pass).
                    let longest = Space2::max_length_squared(&general.vel);
                    assert!(same(done.longest_squared, longest), "{what} {n}");
                    let next =
                        Space2::max_displacement_squared(&geom, &general.pos, &reference, 0.66);
                    match deformation {
                        Deformation::PureShear { .. } => assert_eq!(done.moved_squared, None),
                        _ => assert_eq!(
                            done.moved_squared.map(f64::to_bits),
                            Some(next.to_bits()),
                            "{what} {n}"
                        ),
                    }
                    // Without sizes: no move measured, the same state.
                    let mut unmeasured = predicted.clone();
                    let job = Corrector {
                        moves: None,
                        next: None,
                        ..job
                    };
                    let out = Kinematics::<Space2>::slices(
                        &mut unmeasured.pos,
                        &mut unmeasured.orient,
                        &mut unmeasured.vel,
                        &mut unmeasured.omega,
                    );
                    let bare = drag.heun_sweeps().unwrap().correct(&job, out);
                    assert_eq!(bare.largest_move, None);
                    assert_eq!(bare.moved_squared, None);
                    assert!(same(bare.longest_squared, longest));
                    let bits = |v: &[DVec2]| -> Vec<[u64; 2]> {
                        v.iter().map(|v| [v.x.to_bits(), v.y.to_bits()]).collect()
                    };
                    assert_eq!(bits(&unmeasured.pos), bits(&fused.pos));
                    done
                };
                let done = check(&end, "random");
                assert!(done.forces_finite && done.finite);
                if n >= 7 {
                    // A force that is not finite, then one that is finite but throws a
                    // particle out of range, at the end of an odd count.
                    let mut bad = end.clone();
                    bad.torque[n / 2] = f64::NAN;
                    assert!(!check(&bad, "NaN torque").forces_finite);
                    // In a whole four and among the last few, in each component.
                    for (k, c) in [(1, 0), (n - 1, 1), (n - 2, 2), (4, 1)] {
                        let mut bad = end.clone();
                        match c {
                            0 => bad.force[k].x = f64::INFINITY,
                            1 => bad.force[k].y = f64::NAN,
                            _ => bad.torque[k] = f64::NEG_INFINITY,
                        }
                        assert!(!check(&bad, "infinite sum").forces_finite, "{k} {c}");
                    }
                    let mut far = end.clone();
                    // (The torque times a rotational mobility above 1 overflows.)
                    far.force[n - 1] = DVec2::new(f64::MAX, 0.0);
                    far.torque[n - 1] = f64::MAX;
                    let done = check(&far, "huge force");
                    assert!(done.forces_finite && !done.finite);
                }
            }
        }
    }
}
