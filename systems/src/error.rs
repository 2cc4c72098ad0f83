//! Errors raised while a simulation runs.

/// A simulation step failed; the state before the failing step is kept intact.
#[derive(Debug, Clone, PartialEq)]
pub enum SimError {
    /// A position, orientation or force became NaN or infinite.
    NonFinite {
        /// The step that produced the value.
        step: u64,
        /// Index of the offending particle.
        particle: usize,
        /// Which quantity was not finite.
        what: &'static str,
    },
    /// Two spines crossed exactly, so the contact normal is undefined.
    SpinesCrossed {
        /// The step at which it happened.
        step: u64,
        /// The two particles.
        pair: (usize, usize),
    },
    /// A configuration problem detected when systems are assembled.
    Config(String),
    /// The dynamics went unstable (a move or an overlap far too large for the time step);
    /// the message names the step, the particles and a time step that would do.
    Unstable {
        /// The step at which it was detected.
        step: u64,
        /// What happened, to whom, and what to change.
        message: String,
    },
}

impl std::fmt::Display for SimError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SimError::NonFinite { step, particle, what } => write!(
                f,
                "{what} of particle {particle} became NaN or infinite at step {step}"
            ),
            SimError::SpinesCrossed { step, pair } => write!(
                f,
                "the spines of particles {} and {} cross at step {step}: their contact has no normal, and crossed spines feel no force that would part them",
                pair.0, pair.1
            ),
            SimError::Config(msg) => write!(f, "{msg}"),
            SimError::Unstable { message, .. } => write!(f, "{message}"),
        }
    }
}

impl std::error::Error for SimError {}

impl SimError {
    /// The same error, attributed to step `step` where it carried no step of its own.
    pub fn at_step(self, step: u64) -> Self {
        match self {
            SimError::SpinesCrossed { pair, .. } => SimError::SpinesCrossed { step, pair },
            SimError::NonFinite { particle, what, .. } => SimError::NonFinite {
                step,
                particle,
                what,
            },
            other => other,
        }
    }
}
