//! [`AnySimulation`]: a built simulation of either dimension behind one object-safe trait,
//! so that the command line, the resume path and the sweep runner hold no fork on the
//! dimension ([`crate::model::build`] makes one).

use crate::dimension::Dimension;
use crate::lock::FolderLock;
use crate::model::Simulation;
use crate::run::{Resumed, RunError, RunOptions};
use crate::scene::Resolved;
use serde_json::Value;
use std::any::Any;
use std::time::Duration;
use tumble_systems::error::SimError;

/// A simulation of some dimension: what the commands do with one.
pub trait AnySimulation: Send {
    /// Its number of dimensions.
    fn dimension(&self) -> usize;
    /// Runs it to the end of the scene ([`crate::run::run`]).
    fn run(self: Box<Self>, resolved: &Resolved, options: &RunOptions) -> Result<Value, RunError>;
    /// Continues a stopped run from its checkpoints, this being a freshly built simulation of
    /// its scene ([`crate::run::resume`]).
    fn resume(self: Box<Self>, resumed: &Resumed, lock: FolderLock) -> Result<Value, RunError>;
    /// One whole step ([`Simulation::step`]).
    fn step(&mut self) -> Result<(), SimError>;
    /// Whether the next step's contacts, energy and virial are listed (see
    /// [`Integrator::observe_next`](tumble_systems::system::Integrator::observe_next)).
    fn observe_next(&mut self, observed: bool);
    /// Every contact of the current configuration ([`crate::contacts::initial_contacts`]).
    fn contacts(&mut self) -> Result<Value, SimError>;
    /// Particle-steps per second from a short timing ([`crate::progress::estimate_rate`]).
    fn estimate_rate(&mut self, budget: Duration) -> (f64, String);
    /// The simulation itself, for [`downcast`](trait.AnySimulation.html#method.downcast).
    fn into_any(self: Box<Self>) -> Box<dyn Any>;
}

impl<S: Dimension> AnySimulation for Simulation<S> {
    fn dimension(&self) -> usize {
        S::DIM
    }
    fn run(self: Box<Self>, resolved: &Resolved, options: &RunOptions) -> Result<Value, RunError> {
        crate::run::run(resolved, *self, options)
    }
    fn resume(self: Box<Self>, resumed: &Resumed, lock: FolderLock) -> Result<Value, RunError> {
        resumed.with(*self, lock)
    }
    fn step(&mut self) -> Result<(), SimError> {
        Simulation::step(self)
    }
    fn observe_next(&mut self, observed: bool) {
        self.integrator.observe_next(observed);
    }
    fn contacts(&mut self) -> Result<Value, SimError> {
        crate::contacts::initial_contacts(self)
    }
    fn estimate_rate(&mut self, budget: Duration) -> (f64, String) {
        crate::progress::estimate_rate(self, budget)
    }
    fn into_any(self: Box<Self>) -> Box<dyn Any> {
        self
    }
}

impl dyn AnySimulation {
    /// The simulation as the dimension `S` it was built in; `None` for the other dimension.
    pub fn downcast<S: Dimension>(self: Box<Self>) -> Option<Simulation<S>> {
        self.into_any().downcast::<Simulation<S>>().ok().map(|s| *s)
    }
}
