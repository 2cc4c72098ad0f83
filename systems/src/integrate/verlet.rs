//! Velocity Verlet for inertial rigid bodies, modified for velocity-dependent (dissipative)
//! forces: one force evaluation per step, at the new positions and orientations and at
//! velocities predicted for the new time.
//!
//! One step of length `dt`, from forces `F`, torques `tau` of the current configuration:
//! 1. `r' = r + v dt + (F/m) dt^2/2`; the orientation turns by the rotation vector
//!    `w dt + w_dot dt^2/2`, with `w_dot = I^-1 (tau - w x (I w))` (Euler's equations, the
//!    inertia rotated to the lab frame, gyroscopic term included), which is the second-order
//!    Magnus expansion of the rotation over the step;
//! 2. predicted velocities at the new time, `v_p = v + (F/m) dt` and `w_p = I'^-1 (L + tau dt)`
//!    with `L = I w` and `I'` the inertia at the new orientation;
//! 3. forces `F'`, `tau'` at (`r'`, `q'`, `v_p`, `w_p`): the dissipative part needs the
//!    velocities, which the plain scheme only has half a step later;
//! 4. corrected velocities `v' = v + (F + F') dt/(2m)` and `w' = I'^-1 (L + (tau + tau') dt/2)`.
//!
//! The angular part is advanced as the angular momentum `L` rather than `w`: `dL/dt = tau` has
//! no gyroscopic term, so a free body keeps its `L` exactly, and with every contact force acting
//! at one point on both bodies the total angular momentum (orbital plus spin) of an isolated
//! group is conserved to rounding, as the linear momentum is. With conservative forces the
//! scheme is the ordinary velocity Verlet: energy errors of order `dt^2`.
//!
//! Positions are wrapped into the box at the end of every step; a particle that crosses a
//! Lees-Edwards boundary becomes its image, whose velocity differs by the host flow over the
//! lattice shift (`G.shift`), so the velocity is shifted with it.
//!
//! The forces of the new configuration are kept for the next step's `prepare`, which then
//! costs nothing, unless the state was changed in between (detected by comparing it with a
//! copy): then they are evaluated afresh, with the state's own velocities.

use crate::bodies::Kinematics;
use crate::broadphase::Measured;
use crate::components::{BodyInertia, Mass, ParticleIndex};
use crate::contact::ContactList;
use crate::error::SimError;
use crate::forces::{check_finite, Accumulators, Configuration, ForcePipeline, Outputs};
use crate::persist::{Persist, RestoreError};
use crate::sim_box::{Flow, Geometry, SimBox};
use crate::space::{Space, Vector};
use crate::system::{restore_warm_starts, Integrator, IntegratorState, State};
use hecs::World;

pub(crate) mod lanes;

/// Modified velocity Verlet with its force pipeline and the bodies' masses and inertias.
pub struct VelocityVerlet<S: Space> {
    /// Forces (elastic and dissipative pair laws).
    pub pipeline: ForcePipeline<S>,
    inv_mass: Vec<f64>,
    inertia: Vec<S::Inertia>,
    // The evaluation of `prepare` (its sums are then handed to the state, which holds the
    // forces and torques of the evaluated configuration from then on) and of `advance`.
    now: Accumulators<S>,
    next: Accumulators<S>,
    next_contacts: ContactList<S>,
    moved: Kinematics<S>,
    // The half-step velocities, which the corrector turns into the new ones in place.
    half_vel: Vec<S::Vector>,
    half_momentum: Vec<S::Angular>,
    // The corrector's angular velocities (swapped into the state on success).
    spun: Vec<S::Angular>,
    // The sizes of `Integrator::measure_moves` (empty: none given) and the last step's move.
    move_sizes: Vec<f64>,
    last_move: Option<(f64, usize)>,
    // The state `now` belongs to: its kinematics, step and box.
    evaluated: Option<(Kinematics<S>, u64, SimBox<S>)>,
    // The predicted velocities `now` was evaluated at (after `advance`): a checkpoint saves
    // them, since the corrected velocities of the state give different dissipative forces.
    eval_vel: Vec<S::Vector>,
    eval_omega: Vec<S::Angular>,
    // Kinematics of a checkpoint to evaluate `now` at in the next `prepare` (see `restore`).
    pending: Option<Kinematics<S>>,
    // Whether the last `advance` went through: `moved` then holds the state before it.
    stepped: bool,
    // Whether the next `prepare` is observed (`Integrator::observe_next`): only then are the
    // energy and virial that `advance` leaves out made, from its contacts.
    observed: bool,
    // Whether a caller says which `prepare`s are observed (it called `observe_next`): only
    // then does `advance` leave energy and virial out. A caller that never says reads them
    // after any step, as they always were there.
    told: bool,
}

impl<S: Space> VelocityVerlet<S> {
    /// A velocity Verlet integrator; call [`init`](Self::init) before stepping.
    pub fn new(pipeline: ForcePipeline<S>) -> Self {
        VelocityVerlet {
            pipeline,
            inv_mass: Vec::new(),
            inertia: Vec::new(),
            now: Accumulators::default(),
            next: Accumulators::default(),
            next_contacts: ContactList::new(),
            moved: Kinematics::default(),
            half_vel: Vec::new(),
            half_momentum: Vec::new(),
            spun: Vec::new(),
            move_sizes: Vec::new(),
            last_move: None,
            evaluated: None,
            eval_vel: Vec::new(),
            eval_omega: Vec::new(),
            pending: None,
            stepped: false,
            observed: true,
            told: false,
        }
    }

    /// Reads the pipeline's static data and every particle's [`Mass`] and [`BodyInertia`].
    pub fn init(&mut self, world: &World) -> Result<(), SimError> {
        self.pipeline.init(world)?;
        let mut rows: Vec<(u32, f64, S::Inertia)> = world
            .query::<(&ParticleIndex, &Mass, &BodyInertia<S>)>()
            .iter()
            .map(|(i, m, inertia)| (i.0, m.0, inertia.0))
            .collect();
        let particles = world.query::<&ParticleIndex>().iter().count();
        if rows.len() != particles || particles == 0 {
            return Err(SimError::Config(format!(
                "VelocityVerlet needs a Mass and a BodyInertia on every particle; {} of {particles} have both",
                rows.len()
            )));
        }
        rows.sort_by_key(|r| r.0);
        if let Some((k, _)) = rows
            .iter()
            .enumerate()
            .find(|(_, r)| !(r.1.is_finite() && r.1 > 0.0))
        {
            return Err(SimError::Config(format!(
                "particle {k} has mass {}: masses must be finite and > 0",
                rows[k].1
            )));
        }
        self.inv_mass = rows.iter().map(|r| 1.0 / r.1).collect();
        self.inertia = rows.iter().map(|r| r.2).collect();
        self.evaluated = None;
        Ok(())
    }

    fn is_current(&self, state: &State<S>) -> bool {
        match &self.evaluated {
            Some((kin, step, sim_box)) => {
                *step == state.clock.step
                    && *sim_box == state.sim_box
                    && same_bits(kin, &state.bodies.kin)
            }
            None => false,
        }
    }
}

/// The inputs of velocity Verlet's translational predictor ([`Space::verlet_predict`]), one
/// entry per particle in each slice (all of one length).
pub struct Predict<'a, S: Space> {
    /// The box at the end of the step.
    pub geometry: &'a Geometry<S>,
    /// Positions, velocities and forces at the start of the step.
    pub pos: &'a [S::Vector],
    /// Velocities at the start of the step.
    pub vel: &'a [S::Vector],
    /// Forces at the start of the step.
    pub force: &'a [S::Vector],
    /// Reciprocal masses.
    pub inv_mass: &'a [f64],
    /// Half the time step.
    pub half_dt: f64,
    /// The time step.
    pub dt: f64,
    /// The neighbor list's displacement check, if measured on the way: its reference
    /// positions and the shear of a box without pure shear since them (0 without flow).
    pub displacement: Option<(&'a [S::Vector], f64)>,
    /// The largest move, if measured on the way: the sizes it is measured in and the strain
    /// of the step's start.
    pub moves: Option<(&'a [f64], f64)>,
}

/// The outputs of velocity Verlet's translational predictor, one entry per particle.
pub struct Predicted<'a, S: Space> {
    /// The moved positions, wrapped into the box.
    pub pos: &'a mut [S::Vector],
    /// The half-step velocities `v + (F/m) dt/2` (of the wrapped image).
    pub half_vel: &'a mut [S::Vector],
    /// The predicted velocities `v + (F/m) dt` (of the wrapped image).
    pub vel: &'a mut [S::Vector],
}

/// The predictor one particle at a time, the rule of [`Space::verlet_predict`]: every
/// particle's move, wrapped, and its velocities, with the image across a sheared boundary
/// moving with the flow difference over the shift; with them the largest squared
/// displacement from the reference (`Space::max_displacement_squared` in the form of a box
/// without pure shear, `0` if not asked) and the largest move (`Space::largest_move`'s
/// fraction and particle, `(0, 0)` if not asked).
pub fn predict_scalar<S: Space>(p: Predict<'_, S>, out: Predicted<'_, S>) -> (f64, (f64, usize)) {
    let geom = p.geometry;
    let (half_dt, dt) = (p.half_dt, p.dt);
    let mut max2: f64 = 0.0;
    let mut worst = (0.0f64, 0usize);
    for k in 0..p.pos.len() {
        let v = p.vel[k];
        let acc = p.force[k] * p.inv_mass[k];
        let (r, shift) = geom.wrap(p.pos[k] + (v + acc * half_dt) * dt);
        // The image across a sheared boundary moves with the flow difference over the shift.
        let jump = geom.shift_velocity(shift);
        out.pos[k] = r;
        out.half_vel[k] = v + acc * half_dt + jump;
        out.vel[k] = v + acc * dt + jump;
        if let Some((reference, shear)) = p.displacement {
            let r0 = reference[k];
            let mut mapped = r0;
            mapped.set(0, r0.get(0) + shear * r0.get(1));
            let d2 = geom.min_image(r - mapped).0.length_squared();
            max2 = if d2 > max2 { d2 } else { max2 };
        }
        if let Some((size, from)) = p.moves {
            let (d, _) = geom.min_image(r - geom.affine_map(p.pos[k], from));
            let frac = d.length_squared().sqrt() / size[k];
            if frac > worst.0 || frac.is_nan() {
                worst = (frac, k);
            }
        }
    }
    (max2, worst)
}

/// Whether two kinematics hold the same bits: the copy of the evaluated state is made from
/// the very values the state holds, so any change made to the state since shows in its
/// bits. Compared as bytes (one `memcmp` per array, a few instructions per particle, where
/// the float comparison element by element cost about 60).
fn same_bits<S: Space>(a: &Kinematics<S>, b: &Kinematics<S>) -> bool {
    bytes(&a.pos) == bytes(&b.pos)
        && bytes(&a.orient) == bytes(&b.orient)
        && bytes(&a.vel) == bytes(&b.vel)
        && bytes(&a.omega) == bytes(&b.omega)
}

/// The numbers of a slice of kinematic values (vectors, orientations, angular velocities).
fn numbers<T: Copy>(v: &[T]) -> &[f64] {
    const { assert!(std::mem::size_of::<T>() % 8 == 0 && std::mem::align_of::<T>() == 8) };
    // SAFETY: as in `bytes`, `T` is a whole number of `f64`s with no padding, and `v` is
    // aligned for `f64`.
    unsafe { std::slice::from_raw_parts(v.as_ptr().cast::<f64>(), std::mem::size_of_val(v) / 8) }
}

/// Copies `src` into `dst` (of one length) and tells whether every number of `src` is
/// finite, in one sweep: element by element (plain vector moves, where `copy_from_slice`
/// would call a `memcpy` that callgrind counts byte by byte) and without a branch (`x * 0`
/// is zero for a finite `x` and NaN otherwise, and a sum of them is zero only if all are).
fn copy_finite<T: Copy>(src: &[T], dst: &mut [T]) -> bool {
    assert_eq!(src.len(), dst.len());
    let src = numbers(src);
    // SAFETY: as in `numbers`; `dst` is borrowed mutably for as long as `out` lives.
    let out = unsafe {
        std::slice::from_raw_parts_mut(
            dst.as_mut_ptr().cast::<f64>(),
            std::mem::size_of_val(dst) / 8,
        )
    };
    let mut acc = [0.0f64; 4];
    let (chunks, mut out_chunks) = (src.chunks_exact(4), out.chunks_exact_mut(4));
    let rest = chunks.remainder();
    for (o, c) in (&mut out_chunks).zip(chunks) {
        // As arrays, so the copy is four moves, not a `memcpy` call.
        let o: &mut [f64; 4] = o.try_into().expect("a chunk of four");
        let c: &[f64; 4] = c.try_into().expect("a chunk of four");
        *o = *c;
        for l in 0..4 {
            acc[l] += c[l] * 0.0;
        }
    }
    for (o, &x) in out_chunks.into_remainder().iter_mut().zip(rest) {
        *o = x;
        acc[0] += x * 0.0;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) == 0.0
}

/// Whether every number of `v` is finite, without a branch (as [`copy_finite`]).
fn finite(v: &[f64]) -> bool {
    let mut acc = [0.0f64; 4];
    let chunks = v.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for l in 0..4 {
            acc[l] += c[l] * 0.0;
        }
    }
    for &x in rest {
        acc[0] += x * 0.0;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) == 0.0
}

/// The bytes of a slice of kinematic values (vectors, orientations, angular velocities).
fn bytes<T: Copy>(v: &[T]) -> &[u8] {
    // Every kinematic type of a dimension is made of `f64` fields only (glam's vectors and
    // quaternions, `Angle2`, `f64`), so it has no padding: a whole number of `f64`s.
    const { assert!(std::mem::size_of::<T>() % 8 == 0 && std::mem::align_of::<T>() == 8) };
    // SAFETY: `v` is `size_of_val(v)` initialised bytes with no padding (above), valid for
    // the lifetime of `v`, and `u8` has no alignment requirement.
    unsafe { std::slice::from_raw_parts(v.as_ptr().cast::<u8>(), std::mem::size_of_val(v)) }
}

impl<S: Space> Integrator<S> for VelocityVerlet<S> {
    fn name(&self) -> &'static str {
        "VelocityVerlet"
    }

    fn observe_next(&mut self, observed: bool) {
        self.observed = observed;
        self.told = true;
    }

    fn prepare(&mut self, state: &mut State<S>) -> Result<(), SimError> {
        let observed = std::mem::replace(&mut self.observed, true);
        let step = state.clock.step;
        if self.inv_mass.len() != state.len() {
            return Err(SimError::Config(format!(
                "VelocityVerlet was initialised for {} particles, the state has {}",
                self.inv_mass.len(),
                state.len()
            )));
        }
        if !self.is_current(state) {
            let geom = state.geometry();
            // After a resume, the forces are those of the checkpoint's predicted velocities,
            // as they were when the run went straight through.
            let pending = self.pending.take().filter(|p| {
                p.pos == state.bodies.kin.pos
                    && p.orient == state.bodies.kin.orient
                    && p.vel.len() == state.len()
                    && p.omega.len() == state.len()
            });
            let State {
                bodies,
                neighbors,
                contacts,
                ..
            } = state;
            let cfg = Configuration {
                kin: pending.as_ref().unwrap_or(&bodies.kin),
                bodies,
                geometry: &geom,
            };
            self.pipeline.evaluate_at_step(
                &cfg,
                neighbors.near(),
                contacts,
                &mut self.now,
                step,
                Outputs::ALL,
            )?;
            match pending {
                Some(p) => {
                    self.eval_vel = p.vel;
                    self.eval_omega = p.omega;
                }
                None => {
                    self.eval_vel.clone_from(&state.bodies.kin.vel);
                    self.eval_omega.clone_from(&state.bodies.kin.omega);
                }
            }
            self.evaluated = Some((state.bodies.kin.clone(), step, state.sim_box));
            // From here on the state holds the sums of the configuration evaluated (`advance`
            // reads them there and hands it the next ones): a swap, not a copy.
            std::mem::swap(&mut state.force, &mut self.now.force);
            std::mem::swap(&mut state.torque, &mut self.now.torque);
        }
        if observed {
            // The contacts of the configuration evaluated are the state's: `advance` handed
            // them over with the sums.
            self.pipeline
                .complete_totals(&state.contacts, &mut self.now);
        }
        state.totals = self.now.totals;
        Ok(())
    }

    fn advance(&mut self, state: &mut State<S>) -> Result<(), SimError> {
        let step = state.clock.step;
        let dt = state.clock.dt;
        let half_dt = 0.5 * dt;
        let from = state.strain_at(step);
        let end_geom = state.sim_box.geometry(state.strain_at(step + 1));
        self.stepped = false;
        self.last_move = None;
        let kin = &state.bodies.kin;
        let (force, torque) = (&state.force, &state.torque);
        let n = kin.pos.len();
        let m = &mut self.moved;
        // Sized only: the loops below overwrite every entry.
        for buf in [&mut m.pos, &mut m.vel, &mut self.half_vel] {
            buf.resize(n, S::Vector::ZERO);
        }
        for buf in [&mut m.omega, &mut self.half_momentum, &mut self.spun] {
            buf.resize(n, <S::Angular as crate::space::Angular>::ZERO);
        }
        m.orient.resize(n, Default::default());
        // Two measures of the moved positions taken on the way, bitwise the passes they
        // replace: the neighbor list's displacement check (`Space::max_displacement_squared`
        // in the form of a box without pure shear; 3D only, where that is the dimension's
        // rule) and the health check's largest move (`Space::largest_move`, if asked for).
        let displacement = state
            .neighbors
            .displacement_reference(n)
            .filter(|_| S::DIM == 3 && !matches!(end_geom.flow, Flow::Pure(_)))
            .map(|(reference, strain)| {
                let shear = match end_geom.flow {
                    Flow::Simple(_) => end_geom.strain - strain,
                    _ => 0.0,
                };
                (reference, shear)
            });
        let sizes = (self.move_sizes.len() == n).then_some(&self.move_sizes[..]);
        let (max2, worst) = S::verlet_predict(
            Predict {
                geometry: &end_geom,
                pos: &kin.pos,
                vel: &kin.vel,
                force,
                inv_mass: &self.inv_mass,
                half_dt,
                dt,
                displacement,
                moves: sizes.map(|size| (size, from)),
            },
            Predicted {
                pos: &mut m.pos,
                half_vel: &mut self.half_vel,
                vel: &mut m.vel,
            },
        );
        // The turn in one sweep of its own (on lanes in 3D): orientation, half-step angular
        // momentum and predicted angular velocity of every particle.
        S::verlet_turn(
            &self.inertia,
            &kin.orient,
            &kin.omega,
            torque,
            half_dt,
            dt,
            &mut m.orient,
            &mut self.half_momentum,
            &mut m.omega,
        );
        // The neighbor lists must hold every pair in contact in the moved configuration.
        let moved_squared = displacement.map(|_| max2);
        let reference_strain = |s: &State<S>| s.neighbors.displacement_reference(n).map(|r| r.1);
        let before = reference_strain(state);
        state.neighbors.ensure_measured(
            &self.moved.pos,
            &self.moved.orient,
            &state.bodies,
            &end_geom,
            moved_squared,
        );
        // The moved positions are the new state's, so the next step's check would measure
        // them again against the same reference, unless this check refreshed it: a refresh
        // takes the strain of the end of the step as the reference's, which tells it (with a
        // flow; without one the strain does not tell, and the check measures afresh).
        let same_reference = match (before, reference_strain(state)) {
            (Some(b), Some(a)) => {
                a.to_bits() == b.to_bits() && b.to_bits() != end_geom.strain.to_bits()
            }
            _ => false,
        };
        let moved_after = moved_squared.filter(|_| same_reference);
        let cfg = Configuration {
            kin: &self.moved,
            bodies: &state.bodies,
            geometry: &end_geom,
        };
        // The sums are checked below, in the pass that checks the new state. Energy and
        // virial may be left out for a caller that says which `prepare`s it observes: the
        // next `prepare` makes them from the contacts if it is observed (whether it is is
        // not known yet).
        self.pipeline
            .evaluate_for(
                &cfg,
                state.neighbors.near(),
                &mut self.next_contacts,
                &mut self.next,
                Outputs {
                    contacts: true,
                    totals: !self.told,
                    deepest: true,
                },
            )
            .map_err(|e| e.at_step(step))?;
        // Corrector, into buffers of its own; the state is replaced only if all is finite,
        // and the moved buffers keep the predicted velocities for a checkpoint. On the way,
        // the next step's speed bound: `Space::max_length_squared` of the new velocities, the
        // same fold.
        let mut longest_squared = 0.0;
        for k in 0..n {
            let v = self.half_vel[k] + self.next.force[k] * (self.inv_mass[k] * half_dt);
            self.half_vel[k] = v;
            longest_squared = f64::max(longest_squared, v.length_squared());
        }
        S::verlet_spin(
            &self.inertia,
            &self.moved.orient,
            &self.half_momentum,
            &self.next.torque,
            half_dt,
            &mut self.spun,
        );
        // One branch-free pass tells whether the sums and the new state are all finite, and
        // writes the copy of the new state that `prepare` compares the state with; only on
        // failure are the errors sought, the sums' first, as `ForcePipeline::evaluate_at_step`
        // reports them.
        let (pos, orient) = (&self.moved.pos[..n], &self.moved.orient[..n]);
        let (vel, omega) = (&self.half_vel[..n], &self.spun[..n]);
        let (f, t) = (&self.next.force[..n], &self.next.torque[..n]);
        let copy = &mut self
            .evaluated
            .get_or_insert_with(|| (Kinematics::default(), step, state.sim_box))
            .0;
        copy.pos.resize(n, S::Vector::ZERO);
        copy.vel.resize(n, S::Vector::ZERO);
        copy.orient.resize(n, Default::default());
        copy.omega
            .resize(n, <S::Angular as crate::space::Angular>::ZERO);
        // Every kinematic type is made of `f64`s only, each checked (`orientation_is_finite`
        // and `Angular::is_finite` check every component).
        let all = copy_finite(pos, &mut copy.pos[..n])
            & copy_finite(orient, &mut copy.orient[..n])
            & copy_finite(vel, &mut copy.vel[..n])
            & copy_finite(omega, &mut copy.omega[..n])
            & finite(numbers(f))
            & finite(numbers(t));
        if !all {
            // The copy belongs to the state, which stays as it was.
            copy.clone_from(&state.bodies.kin);
            check_finite(&self.next, step)?;
            let finite = |k: usize| {
                pos[k].is_finite()
                    && S::orientation_is_finite(&orient[k])
                    && vel[k].is_finite()
                    && crate::space::Angular::is_finite(omega[k])
            };
            let k = (0..n).find(|&k| !finite(k)).unwrap_or(0);
            return Err(SimError::NonFinite {
                step,
                particle: k,
                what: "the position, orientation or velocity",
            });
        }
        // The predicted velocities go to `eval_vel` (kept for a checkpoint), the corrected
        // ones into the moved state: swaps, not copies.
        std::mem::swap(&mut self.eval_vel, &mut self.moved.vel);
        std::mem::swap(&mut self.moved.vel, &mut self.half_vel);
        std::mem::swap(&mut self.eval_omega, &mut self.moved.omega);
        std::mem::swap(&mut self.moved.omega, &mut self.spun);
        std::mem::swap(&mut state.bodies.kin, &mut self.moved);
        self.stepped = true;
        self.last_move = sizes.map(|_| worst);
        std::mem::swap(&mut state.force, &mut self.next.force);
        std::mem::swap(&mut state.torque, &mut self.next.torque);
        self.now.totals = self.next.totals;
        self.now.totals_pending = self.next.totals_pending;
        std::mem::swap(&mut state.contacts, &mut self.next_contacts);
        state.clock.step += 1;
        state.totals = self.now.totals;
        if let Some((_, s, b)) = &mut self.evaluated {
            *s = state.clock.step;
            *b = state.sim_box;
        }
        // What the next step's neighbor-list check would measure of this state.
        state.neighbors.offer(Measured::of(
            &state.bodies.kin,
            state.clock.step,
            end_geom,
            longest_squared,
            moved_after,
        ));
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
        self.stepped.then_some(&self.moved)
    }
}

impl<S: Space> Persist for VelocityVerlet<S> {
    type State = IntegratorState<S>;

    // The forces cached by `advance` were evaluated at the predicted velocities: a resumed run
    // evaluates that configuration again (see `restore`), so it must begin from the warm
    // starts that evaluation began from, not from those it left.
    fn save(&self) -> IntegratorState<S> {
        let starts = self.pipeline.narrowphase.save();
        let Some((kin, _, _)) = self.evaluated.as_ref() else {
            return IntegratorState {
                carried: None,
                warm_starts: starts.map(|w| w.next),
            };
        };
        IntegratorState {
            carried: Some(Kinematics {
                pos: kin.pos.clone(),
                orient: kin.orient.clone(),
                vel: self.eval_vel.clone(),
                omega: self.eval_omega.clone(),
            }),
            warm_starts: starts.map(|w| w.began),
        }
    }

    fn restore(&mut self, state: IntegratorState<S>) -> Result<(), RestoreError> {
        restore_warm_starts(self.pipeline.narrowphase.as_mut(), state.warm_starts)?;
        self.evaluated = None;
        self.pending = state.carried;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DQuat, DVec3};

    /// The branch-free checks see a NaN or an infinity of either sign in any component of
    /// any element, at every length (every remainder of the four-number chunks), and pass
    /// finite numbers, zeros of both signs and the largest and smallest ones; the copy is
    /// bit for bit.
    #[test]
    fn fused_finite_checks_catch_every_non_finite_number() {
        let finite_values = [1.5, -0.0, 0.0, f64::MAX, -f64::MAX, 5e-324, -2.5e-300];
        for n in 0..9 {
            let vectors: Vec<DVec3> = (0..n)
                .map(|k| DVec3::new(finite_values[k % 7], finite_values[(k + 3) % 7], k as f64))
                .collect();
            let quats: Vec<DQuat> = (0..n)
                .map(|k| DQuat::from_xyzw(finite_values[(k + 1) % 7], 0.5, -0.0, k as f64))
                .collect();
            let mut out = vec![DVec3::splat(7.0); n];
            assert!(copy_finite(&vectors, &mut out));
            assert_eq!(bytes(&out), bytes(&vectors));
            let mut out_q = vec![DQuat::IDENTITY; n];
            assert!(copy_finite(&quats, &mut out_q));
            assert_eq!(bytes(&out_q), bytes(&quats));
            assert!(finite(numbers(&vectors)));
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                for at in 0..3 * n {
                    let mut v = vectors.clone();
                    v[at / 3][at % 3] = bad;
                    assert!(!copy_finite(&v, &mut out), "{n} {at} {bad}");
                    assert!(!finite(numbers(&v)), "{n} {at} {bad}");
                }
                for at in 0..4 * n {
                    let mut q = quats.clone();
                    let mut a = q[at / 4].to_array();
                    a[at % 4] = bad;
                    q[at / 4] = DQuat::from_array(a);
                    assert!(!copy_finite(&q, &mut out_q), "{n} {at} {bad}");
                }
            }
        }
    }
}
