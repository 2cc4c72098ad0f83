//! When per-particle loops share out over threads: only for systems large enough that waking
//! the workers pays, and in fixed chunks. Each particle's result depends on that particle
//! alone (and maxima do not depend on order), so these loops give the same bits on any number
//! of threads.

/// Particles per task of a per-particle loop run in parallel.
pub const PARTICLE_CHUNK: usize = 4096;

/// Whether a per-particle loop over `n` particles runs on the thread pool.
pub fn shared_out(n: usize) -> bool {
    n >= 2 * PARTICLE_CHUNK && rayon::current_num_threads() > 1
}
