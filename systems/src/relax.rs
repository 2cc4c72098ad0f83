//! Energy minimisation of a soft packing (FIRE) and its compression to a denser box.
//!
//! [`Relaxer::minimise`] runs FIRE (Bitzek et al., PRL 97, 170201 (2006)) in the form of
//! "FIRE 2.0" (Guénolé et al., Comput. Mater. Sci. 175, 109584 (2020)): semi-implicit Euler,
//! half a step back and a halved time step on every uphill move, and a delay before the time
//! step grows. It moves every position and orientation down the elastic energy of the engine's
//! own narrowphase and pair laws, so it finds a nearby local minimum of the energy the
//! dynamics will see. The metric is that of rigid bodies with mass `m_i = v_i` (the particle's
//! area or volume) and one moment `m_i reach_i^2` about every axis: a turn then moves the
//! particle's farthest point about as much as a push of the same generalized force moves its
//! center, so long rods relax as fast as round particles. A particle that turns past a
//! minimum of its angle stops turning, alone (the kink of side-by-side rods at parallel
//! spines would otherwise make it chatter and hold the whole packing at small steps).
//!
//! [`Relaxer::compress`] shrinks the box toward target sides in small affine steps and
//! minimises after each: no step pushes a pair into each other by more than a small fraction of
//! the particles' thickness, and each minimisation pushes overlapping pairs apart again, so
//! pairs that start apart never pass through each other (no crossed spines).
//!
//! Everything here runs in a still box and is deterministic: contacts come in pair order and
//! forces are summed serially, so the result is the same bit for bit on any number of threads.

use crate::bodies::Bodies;
use crate::broadphase::NeighborList;
use crate::contact::ContactList;
use crate::error::SimError;
use crate::forces::{Accumulators, Configuration, ForcePipeline};
use crate::sim_box::{Deformation, SimBox};
use crate::space::{Angular, Space, Vector};

/// Steps of downhill motion before the FIRE time step may grow (and before an uphill move may
/// shrink it, at the start).
const DELAY: usize = 20;
/// Growth of the time step after `DELAY` downhill steps.
const DT_GROW: f64 = 1.1;
/// Shrinking of the time step on an uphill move.
const DT_SHRINK: f64 = 0.5;
/// Mixing of the force direction into the velocity, at the start and after an uphill move.
const MIX_START: f64 = 0.25;
/// Decay of the mixing on downhill steps.
const MIX_DECAY: f64 = 0.99;

/// Settings of a FIRE minimisation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fire {
    /// Initial time step (in units of `sqrt(m / k)`, mass per contact stiffness).
    pub dt_start: f64,
    /// Largest time step.
    pub dt_max: f64,
    /// Largest distance any point of a particle moves in one iteration.
    pub max_move: f64,
    /// Converged when every particle's force, and torque over reach, is below this.
    pub force_tolerance: f64,
    /// Relaxed enough when no contact overlaps by more than this (`1 - xi`; 0: never).
    pub overlap_tolerance: f64,
    /// Stalled when the energy falls by less than this fraction of itself over
    /// [`STALL_WINDOW`] iterations. Spherocylinders side by side have a kink in their energy
    /// at parallel spines, where the torque never vanishes, so a packing of them may never
    /// meet a force tolerance.
    pub stall: f64,
    /// Iterations after which it stops, converged or not.
    pub max_iterations: usize,
}

/// Iterations over which a stall is judged.
pub const STALL_WINDOW: usize = 500;

impl Fire {
    /// Settings for particles of smallest width `thickness` and smallest mass (area or
    /// volume) `mass` under a unit contact stiffness: time steps up to about a twentieth of
    /// the period `2 pi thickness sqrt(mass)` of a contact's oscillation (larger ones made
    /// FIRE restart over and over in packings of long rods), moves of at most a tenth of the
    /// thickness per iteration. The
    /// tolerances are left at zero (the force tolerance then ends nothing short of a
    /// perfect minimum) and the iterations at 1000.
    pub fn for_particles(thickness: f64, mass: f64) -> Self {
        let dt_max = 0.35 * thickness * mass.sqrt();
        Fire {
            dt_start: 0.3 * dt_max,
            dt_max,
            max_move: 0.1 * thickness,
            force_tolerance: 0.0,
            overlap_tolerance: 0.0,
            stall: 0.0,
            max_iterations: 1000,
        }
    }
}

/// How a minimisation ended.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Minimised {
    /// Force evaluations after the first.
    pub iterations: usize,
    /// Elastic energy at the end.
    pub energy: f64,
    /// Largest force, or torque over reach, on any particle at the end.
    pub max_force: f64,
    /// Largest overlap `1 - xi` of any contact at the end (0 without contacts).
    pub max_overlap: f64,
    /// Whether the force or the overlap tolerance was met.
    pub converged: bool,
}

/// How a compression went.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Compressed {
    /// Affine compression steps taken.
    pub steps: usize,
    /// FIRE iterations over all minimisations.
    pub iterations: usize,
    /// The last minimisation, at the target box.
    pub last: Minimised,
}

/// A compression schedule: step sizes and the minimisations between and after the steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Compression {
    /// Largest relative shrinking of a side in one step.
    pub max_step: f64,
    /// Largest change of the separation of a pair within reach in one step (a step shrinks
    /// a separation `r` by `step * r`, and pairs within reach are at most `2 reach_max` apart).
    pub max_shift: f64,
    /// Minimisation after each step short of the target.
    pub between: Fire,
    /// Minimisation once the target is reached.
    pub last: Fire,
    /// Largest overlap `1 - xi` carried into the next step: above it the minimisation is
    /// repeated (while it lowers the energy), so that overlaps do not pile up step after step.
    pub guard: f64,
}

/// A FIRE minimiser with its force pipeline, neighbor list and scratch.
pub struct Relaxer<S: Space> {
    pipeline: ForcePipeline<S>,
    /// Candidate pairs, kept valid as particles move.
    pub neighbors: NeighborList<S>,
    /// Contacts of the last force evaluation.
    pub contacts: ContactList<S>,
    acc: Accumulators<S>,
    vel: Vec<S::Vector>,
    spin: Vec<S::Angular>,
    mass: Vec<f64>,
    inertia: Vec<f64>,
}

impl<S: Space> Relaxer<S> {
    /// A minimiser over `pipeline` (initialised for the particles it will see), with a
    /// neighbor list of skin `skin`.
    pub fn new(pipeline: ForcePipeline<S>, skin: f64) -> Self {
        Relaxer {
            pipeline,
            neighbors: NeighborList::new(skin),
            contacts: ContactList::new(),
            acc: Accumulators::default(),
            vel: Vec::new(),
            spin: Vec::new(),
            mass: Vec::new(),
            inertia: Vec::new(),
        }
    }

    /// Elastic energy of the last force evaluation.
    pub fn energy(&self) -> f64 {
        self.acc.totals.energy
    }

    /// Contacts, forces and torques of the configuration `bodies` in a still box of `sides`.
    pub fn evaluate(&mut self, bodies: &Bodies<S>, sides: S::Vector) -> Result<(), SimError> {
        let geom = still(sides).geometry(0.0);
        // The list is checked at the configuration it serves: no margin for a coming move.
        self.neighbors.update(bodies, &geom, 0.0);
        let cfg = Configuration {
            kin: &bodies.kin,
            bodies,
            geometry: &geom,
        };
        self.pipeline.evaluate(
            &cfg,
            &self.neighbors.pairs,
            &mut self.contacts,
            &mut self.acc,
        )
    }

    /// Largest force, or torque over reach, on any particle in the last evaluation.
    fn max_force(&self, bodies: &Bodies<S>) -> f64 {
        let mut worst: f64 = 0.0;
        for k in 0..bodies.len() {
            let f2 = self.acc.force[k].length_squared();
            let t2 = self.acc.torque[k].dot(self.acc.torque[k]);
            let r = bodies.reach[k];
            worst = worst.max(f2).max(t2 / (r * r));
        }
        worst.sqrt()
    }

    fn max_overlap(&self) -> f64 {
        self.contacts.iter().map(|c| 1.0 - c.xi).fold(0.0, f64::max)
    }

    fn summary(&self, bodies: &Bodies<S>, iterations: usize, converged: bool) -> Minimised {
        Minimised {
            iterations,
            energy: self.acc.totals.energy,
            max_force: self.max_force(bodies),
            max_overlap: self.max_overlap(),
            converged,
        }
    }

    /// Whether `fire`'s force or overlap tolerance is met by the last evaluation.
    fn relaxed(&self, bodies: &Bodies<S>, fire: &Fire) -> bool {
        self.max_force(bodies) < fire.force_tolerance || self.max_overlap() < fire.overlap_tolerance
    }

    /// Minimises the elastic energy of `bodies` (positions and orientations; velocities are
    /// not touched) in a still box of `sides`, by FIRE, until `fire`'s tolerances are met,
    /// the energy stalls or the iterations run out.
    pub fn minimise(
        &mut self,
        bodies: &mut Bodies<S>,
        sides: S::Vector,
        fire: &Fire,
    ) -> Result<Minimised, SimError> {
        let n = bodies.len();
        self.mass.clear();
        self.mass.extend_from_slice(&bodies.measure);
        self.inertia.clear();
        self.inertia.extend(
            bodies
                .measure
                .iter()
                .zip(&bodies.reach)
                .map(|(m, r)| m * r * r),
        );
        self.vel.clear();
        self.vel.resize(n, S::Vector::ZERO);
        self.spin.clear();
        self.spin.resize(n, S::Angular::ZERO);
        let geom = still(sides).geometry(0.0);
        let mut dt = fire.dt_start;
        let dt_min = 0.02 * fire.dt_start;
        let mut mix = MIX_START;
        let mut downhill = 0usize;
        let mut last_move = 0.0;
        self.evaluate(bodies, sides)?;
        let mut window_energy = self.acc.totals.energy;
        for iteration in 0..fire.max_iterations {
            if self.relaxed(bodies, fire) {
                return Ok(self.summary(bodies, iteration, true));
            }
            if iteration > 0 && iteration % STALL_WINDOW == 0 {
                let energy = self.acc.totals.energy;
                if window_energy - energy <= fire.stall * window_energy {
                    return Ok(self.summary(bodies, iteration, false));
                }
                window_energy = energy;
            }
            // A particle turning against its torque has passed a minimum in its angle: often
            // the kink of a side-by-side pair, where it would chatter and, through the global
            // power, keep the whole packing at small steps. Stop its turn alone.
            for (w, t) in self.spin.iter_mut().zip(&self.acc.torque) {
                if t.dot(*w) < 0.0 {
                    *w = S::Angular::ZERO;
                }
            }
            if self.power() > 0.0 {
                downhill += 1;
                if downhill > DELAY {
                    dt = (dt * DT_GROW).min(fire.dt_max);
                    mix *= MIX_DECAY;
                }
            } else {
                downhill = 0;
                if iteration >= DELAY {
                    dt = (dt * DT_SHRINK).max(dt_min);
                    mix = MIX_START;
                }
                // Back by half the last move: the minimum was passed on the way.
                self.shift(bodies, &geom, -0.5 * last_move);
                self.vel.iter_mut().for_each(|v| *v = S::Vector::ZERO);
                self.spin.iter_mut().for_each(|w| *w = S::Angular::ZERO);
            }
            self.accelerate(dt, mix);
            last_move = self.capped_step(bodies, dt, fire.max_move);
            self.shift(bodies, &geom, last_move);
            self.evaluate(bodies, sides)?;
        }
        let converged = self.relaxed(bodies, fire);
        Ok(self.summary(bodies, fire.max_iterations, converged))
    }

    /// `F.v + tau.w` over all particles.
    fn power(&self) -> f64 {
        let mut p = 0.0;
        for k in 0..self.vel.len() {
            p += self.acc.force[k].dot(self.vel[k]) + self.acc.torque[k].dot(self.spin[k]);
        }
        p
    }

    /// Semi-implicit Euler kick, then FIRE's mixing of the force direction into the velocity
    /// (in the mass-weighted metric, where it keeps the kinetic energy).
    fn accelerate(&mut self, dt: f64, mix: f64) {
        let (mut v2, mut f2) = (0.0, 0.0);
        for k in 0..self.vel.len() {
            let (m, i) = (self.mass[k], self.inertia[k]);
            let (f, t) = (self.acc.force[k], self.acc.torque[k]);
            self.vel[k] += f * (dt / m);
            self.spin[k] += t * (dt / i);
            v2 += m * self.vel[k].length_squared() + i * self.spin[k].dot(self.spin[k]);
            f2 += f.length_squared() / m + t.dot(t) / i;
        }
        if f2 > 0.0 {
            let c = mix * (v2 / f2).sqrt();
            for k in 0..self.vel.len() {
                let (m, i) = (self.mass[k], self.inertia[k]);
                self.vel[k] = self.vel[k] * (1.0 - mix) + self.acc.force[k] * (c / m);
                self.spin[k] = self.spin[k] * (1.0 - mix) + self.acc.torque[k] * (c / i);
            }
        }
    }

    /// The time to move for: `dt`, or less if some point of a particle would move farther
    /// than `max_move`.
    fn capped_step(&self, bodies: &Bodies<S>, dt: f64, max_move: f64) -> f64 {
        let mut fastest: f64 = 0.0;
        for k in 0..self.vel.len() {
            let w = self.spin[k].dot(self.spin[k]).sqrt();
            fastest = fastest.max(self.vel[k].length_squared().sqrt() + bodies.reach[k] * w);
        }
        if fastest * dt > max_move {
            max_move / fastest
        } else {
            dt
        }
    }

    /// Moves every particle along its velocity and spin for time `t` (negative: back).
    fn shift(&self, bodies: &mut Bodies<S>, geom: &crate::sim_box::Geometry<S>, t: f64) {
        if t == 0.0 {
            return;
        }
        let kin = &mut bodies.kin;
        for k in 0..self.vel.len() {
            kin.pos[k] = geom.wrap(kin.pos[k] + self.vel[k] * t).0;
            kin.orient[k] = S::rotate(&kin.orient[k], self.spin[k] * t);
        }
    }

    /// Compresses `bodies` from a still box of sides `from` (`to` times a factor of at
    /// least 1) to one of sides `to`: affine steps of the positions with the box, each followed
    /// by a minimisation, repeated while the largest overlap stays above `plan.guard`.
    /// `progress` hears the ratio of the current side to the target one after every step.
    pub fn compress(
        &mut self,
        bodies: &mut Bodies<S>,
        from: S::Vector,
        to: S::Vector,
        plan: &Compression,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Compressed, SimError> {
        let max_reach = bodies.reach.iter().cloned().fold(0.0, f64::max);
        let step = plan
            .max_step
            .min(plan.max_shift / (2.0 * max_reach).max(f64::MIN_POSITIVE));
        let mut scale = from.get(0) / to.get(0);
        let mut done = Compressed::default();
        loop {
            let next = (scale * (1.0 - step)).max(1.0);
            let factor = next / scale;
            scale = next;
            let sides = to * scale;
            let geom = still::<S>(sides).geometry(0.0);
            for r in bodies.kin.pos.iter_mut() {
                *r = geom.wrap(*r * factor).0;
            }
            self.neighbors.invalidate();
            let fire = if scale > 1.0 {
                &plan.between
            } else {
                &plan.last
            };
            let mut m = self.minimise(bodies, sides, fire)?;
            done.iterations += m.iterations;
            // Overlaps the next step would add to: relax further first, while that helps.
            for _ in 0..GUARD_ROUNDS {
                if m.max_overlap <= plan.guard {
                    break;
                }
                let again = self.minimise(bodies, sides, fire)?;
                done.iterations += again.iterations;
                let helped = again.energy < m.energy * (1.0 - 1e-3);
                m = again;
                if !helped {
                    break;
                }
            }
            done.steps += 1;
            done.last = m;
            progress(scale);
            if scale <= 1.0 {
                return Ok(done);
            }
        }
    }
}

/// Most extra minimisations after a compression step that left overlaps above the guard.
const GUARD_ROUNDS: usize = 10;

/// A still box of these sides.
fn still<S: Space>(sides: S::Vector) -> SimBox<S> {
    SimBox {
        sides,
        deformation: Deformation::Still,
    }
}
