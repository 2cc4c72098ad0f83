//! When and how per-particle loops share out over threads: only for systems large enough that
//! it pays, and over a persistent [team](Team) of workers, each of which always takes the
//! same particle range ([`range`]), so that its part of the arrays stays in its core's cache,
//! and which wait spinning between loops rather than being parked and woken for every one
//! (a step of a 2D Heun run has about ten loops). Each particle's result depends on that
//! particle alone (and maxima are merged in member order, the way one pass would meet them),
//! so these loops give the same bits on any number of threads.
//!
//! The team's size is the current rayon pool's (`rayon::current_num_threads()`, which
//! `--threads`, the Python API and sweeps set): one team per size is started on first use
//! and kept for the process; its workers park after a short spin without work, so an idle
//! team costs nothing. With one thread there is no team and no worker: every loop runs
//! inline. A team serves one caller at a time; a loop started while it is busy (from inside
//! another loop, or from a second simulation on another thread) runs every member's part
//! inline, in member order, which gives the same bits.

use std::any::Any;
use std::cell::UnsafeCell;
use std::ops::Range;
use std::panic::{self, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// Particles per task of a per-particle loop run in parallel.
pub const PARTICLE_CHUNK: usize = 4096;

/// Whether a per-particle loop over `n` particles runs on the team.
pub fn shared_out(n: usize) -> bool {
    n >= 2 * PARTICLE_CHUNK && members() > 1
}

/// How many members a team of the current pool has (its threads, the caller included): one
/// per thread of the pool, but no more than the machine has cores. Members beyond the cores
/// would take turns on them, and every loop would wait for the last one to get a core
/// (measured with `--threads 3` on two cores: 7.5e6 particle-steps/s against 1.5e7 for two
/// members); since the results do not depend on how the particles are shared out, fewer
/// members give the same bits.
pub fn members() -> usize {
    #[cfg(test)]
    if let Some(m) = tests::FORCED.with(|f| f.get()) {
        return m;
    }
    rayon::current_num_threads().clamp(1, cores())
}

/// The machine's cores, asked once: `available_parallelism` reads the cgroup's files, far too
/// slow for every loop (it took a quarter off the one-thread rate).
fn cores() -> usize {
    static CORES: OnceLock<usize> = OnceLock::new();
    *CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// Member `t`'s particles of `n` when `members` share them: contiguous ranges in member
/// order, their bounds multiples of 8 (the lanes' widths divide them, so every range but the
/// last runs whole batches), the last one taking what is left.
pub fn range(n: usize, t: usize, members: usize) -> Range<usize> {
    let per = n.div_ceil(members.max(1)).div_ceil(8) * 8;
    let from = (t * per).min(n);
    from..(from + per).min(n)
}

/// How long a worker without work spins before it parks, and how long the caller spins on
/// the workers before it parks: longer than the gaps between the loops of a step on an idle
/// machine, so that a running simulation does not park, and short enough that on a loaded
/// one, where a member may lose its core for milliseconds, the others soon give theirs up
/// rather than spin against it (spinning there made two threads several times slower).
const SPIN: Duration = Duration::from_micros(50);

/// How long the members of a team of `members` spin: [`SPIN`], or not at all when the team
/// has more members than the machine has cores (`--threads 3` on two): a spinning member
/// would then hold the core that the member it waits for needs (measured: half the
/// two-thread rate with spinning, where parking at once keeps rayon's rate).
fn spin_for(members: usize) -> Duration {
    if members > cores() {
        Duration::ZERO
    } else {
        SPIN
    }
}

/// The job of the moment: a borrowed closure, called with the member's number.
type Job = dyn Fn(usize) + Sync;

/// What the caller and the workers of a team share.
struct Shared {
    /// Bumped for every job; a worker runs each new value once.
    epoch: AtomicU64,
    /// The current job, valid from the epoch's bump until `remaining` is back to zero.
    job: UnsafeCell<Option<*const Job>>,
    /// Workers that have not finished the current job.
    remaining: AtomicUsize,
    /// The first panic of a worker in the current job.
    panic: Mutex<Option<Box<dyn Any + Send>>>,
    /// Workers parked (or about to park) on `wake`.
    parked: AtomicUsize,
    /// Whether the caller is parked (or about to park) on `done`.
    waiting: AtomicBool,
    /// Set when the team is dropped: the workers end at the next epoch.
    exit: AtomicBool,
    /// How long a member spins before it parks ([`spin_for`]).
    spin: Duration,
    lock: Mutex<()>,
    wake: Condvar,
    done: Condvar,
}

// SAFETY: `job` is written only by the caller holding the team (`busy`), while no worker
// reads it (between jobs), and read by workers only while the job runs.
unsafe impl Sync for Shared {}
// SAFETY: the job pointer refers to a `Sync` closure.
unsafe impl Send for Shared {}

/// A persistent team of worker threads: [`Team::run`] calls a job once for every member,
/// member 0 on the calling thread and each other one on its own worker, and returns when all
/// are done (a barrier).
pub struct Team {
    members: usize,
    shared: Arc<Shared>,
    /// Whether a caller holds the team.
    busy: AtomicBool,
}

impl Team {
    /// Starts a team of `members` (`members - 1` worker threads).
    fn start(members: usize) -> Self {
        let shared = Arc::new(Shared {
            epoch: AtomicU64::new(0),
            job: UnsafeCell::new(None),
            remaining: AtomicUsize::new(0),
            panic: Mutex::new(None),
            parked: AtomicUsize::new(0),
            waiting: AtomicBool::new(false),
            exit: AtomicBool::new(false),
            spin: spin_for(members),
            lock: Mutex::new(()),
            wake: Condvar::new(),
            done: Condvar::new(),
        });
        for t in 1..members {
            let shared = Arc::clone(&shared);
            std::thread::Builder::new()
                .name(format!("tumble-team-{t}"))
                .spawn(move || work(&shared, t))
                .expect("cannot start a worker thread of the team");
        }
        Team {
            members,
            shared,
            busy: AtomicBool::new(false),
        }
    }

    /// The team of the current pool's size, if it has more than one member (started on
    /// first use, kept for the process).
    pub fn current() -> Option<&'static Team> {
        let members = members();
        if members <= 1 {
            return None;
        }
        static TEAMS: OnceLock<Mutex<Vec<&'static Team>>> = OnceLock::new();
        let mut teams = TEAMS
            .get_or_init(|| Mutex::new(Vec::new()))
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        if let Some(team) = teams.iter().find(|t| t.members == members) {
            return Some(team);
        }
        let team: &'static Team = Box::leak(Box::new(Team::start(members)));
        teams.push(team);
        Some(team)
    }

    /// Its members, the caller included.
    pub fn members(&self) -> usize {
        self.members
    }

    /// Calls `job(t)` for every member `t`, in parallel if the team is free (otherwise one
    /// after the other here, in member order), and returns when every call has returned. A
    /// panic in any call is raised again here once all have returned.
    pub fn run(&self, job: &(dyn Fn(usize) + Sync)) {
        if self
            .busy
            .compare_exchange(false, true, Ordering::Acquire, Ordering::Relaxed)
            .is_err()
        {
            (0..self.members).for_each(job);
            return;
        }
        let s = &*self.shared;
        // SAFETY: the job outlives its use: this function does not return (nor unwind)
        // before every worker has finished it, and the pointer is cleared before it does.
        let erased: *const Job =
            unsafe { std::mem::transmute::<&(dyn Fn(usize) + Sync + '_), &'static Job>(job) };
        unsafe { *s.job.get() = Some(erased) };
        s.remaining.store(self.members - 1, Ordering::SeqCst);
        s.epoch.fetch_add(1, Ordering::SeqCst);
        if s.parked.load(Ordering::SeqCst) > 0 {
            let _guard = s.lock.lock().unwrap_or_else(|e| e.into_inner());
            s.wake.notify_all();
        }
        let own = panic::catch_unwind(AssertUnwindSafe(|| job(0)));
        let began = Instant::now();
        let mut spins = 0u32;
        while s.remaining.load(Ordering::Acquire) != 0 {
            spins = spins.wrapping_add(1);
            if spins % 64 != 0 || began.elapsed() < s.spin {
                std::hint::spin_loop();
                continue;
            }
            // A worker has lost its core (a loaded machine): park until the last one is done.
            // As for the workers' parking: the flag is raised before `remaining` is read again,
            // and the last worker lowers `remaining` before it reads the flag.
            let mut guard = s.lock.lock().unwrap_or_else(|e| e.into_inner());
            s.waiting.store(true, Ordering::SeqCst);
            while s.remaining.load(Ordering::SeqCst) != 0 {
                guard = s.done.wait(guard).unwrap_or_else(|e| e.into_inner());
            }
            s.waiting.store(false, Ordering::SeqCst);
            drop(guard);
        }
        unsafe { *s.job.get() = None };
        let theirs = s.panic.lock().unwrap_or_else(|e| e.into_inner()).take();
        self.busy.store(false, Ordering::Release);
        if let Err(p) = own {
            panic::resume_unwind(p);
        }
        if let Some(p) = theirs {
            panic::resume_unwind(p);
        }
    }
}

impl Drop for Team {
    /// Ends the workers (the global teams live for the process; others, in tests, do not).
    fn drop(&mut self) {
        let s = &*self.shared;
        s.exit.store(true, Ordering::Release);
        s.epoch.fetch_add(1, Ordering::SeqCst);
        let _guard = s.lock.lock().unwrap_or_else(|e| e.into_inner());
        s.wake.notify_all();
    }
}

/// The loop of worker `t`: waits for a new epoch (spinning for [`SPIN`], then parked), runs
/// the job for member `t`, and tells the caller.
fn work(s: &Shared, t: usize) {
    let mut seen = 0;
    loop {
        let began = Instant::now();
        let mut spins = 0u32;
        let epoch = loop {
            let e = s.epoch.load(Ordering::Acquire);
            if e != seen {
                break e;
            }
            spins = spins.wrapping_add(1);
            if spins % 64 != 0 || began.elapsed() < s.spin {
                std::hint::spin_loop();
                continue;
            }
            // Park until the next job. The count is raised before the epoch is read again
            // (both sequentially consistent), and the caller bumps the epoch before it reads
            // the count: either this sees the new epoch or the caller sees it parked and
            // notifies under the lock.
            let mut guard = s.lock.lock().unwrap_or_else(|e| e.into_inner());
            s.parked.fetch_add(1, Ordering::SeqCst);
            while s.epoch.load(Ordering::SeqCst) == seen {
                guard = s.wake.wait(guard).unwrap_or_else(|e| e.into_inner());
            }
            s.parked.fetch_sub(1, Ordering::SeqCst);
            drop(guard);
        };
        seen = epoch;
        if s.exit.load(Ordering::Acquire) {
            return;
        }
        // SAFETY: set before the epoch was bumped, and valid until `remaining` reaches zero,
        // which waits for this worker.
        let job = unsafe { (*s.job.get()).expect("a job is set for every epoch") };
        let job = unsafe { &*job };
        if let Err(p) = panic::catch_unwind(AssertUnwindSafe(|| job(t))) {
            let mut first = s.panic.lock().unwrap_or_else(|e| e.into_inner());
            first.get_or_insert(p);
        }
        if s.remaining.fetch_sub(1, Ordering::SeqCst) == 1 && s.waiting.load(Ordering::SeqCst) {
            let _guard = s.lock.lock().unwrap_or_else(|e| e.into_inner());
            s.done.notify_all();
        }
    }
}

/// Calls `body(t, part)` for every member `t` of the current team with its own `parts[t]`,
/// in parallel, and returns the results in member order. With one member (or when `parts`
/// does not have one per member) the calls run here, one after the other.
pub fn each<P: Send, R: Send>(parts: Vec<P>, body: impl Fn(usize, P) -> R + Sync) -> Vec<R> {
    let team = Team::current().filter(|team| team.members() == parts.len());
    let Some(team) = team else {
        return parts
            .into_iter()
            .enumerate()
            .map(|(t, p)| body(t, p))
            .collect();
    };
    let parts: Vec<Mutex<Option<P>>> = parts.into_iter().map(|p| Mutex::new(Some(p))).collect();
    let results: Vec<Mutex<Option<R>>> = parts.iter().map(|_| Mutex::new(None)).collect();
    team.run(&|t| {
        let part = parts[t].lock().unwrap_or_else(|e| e.into_inner()).take();
        if let Some(part) = part {
            let r = body(t, part);
            *results[t].lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
        }
    });
    results
        .into_iter()
        .map(|r| {
            r.into_inner()
                .unwrap_or_else(|e| e.into_inner())
                .expect("every member ran its part")
        })
        .collect()
}

/// `slice` cut into the ranges of `members` ([`range`] of its length), in member order.
pub fn split_mut<T>(slice: &mut [T], members: usize) -> Vec<&mut [T]> {
    let n = slice.len();
    let mut rest = slice;
    let mut parts = Vec::with_capacity(members);
    for t in 0..members {
        let (part, tail) = rest.split_at_mut(range(n, t, members).len());
        parts.push(part);
        rest = tail;
    }
    parts
}

/// `slice` cut into the ranges of `members`, in member order.
pub fn split<T>(slice: &[T], members: usize) -> Vec<&[T]> {
    let n = slice.len();
    (0..members).map(|t| &slice[range(n, t, members)]).collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use std::cell::Cell;

    thread_local! {
        /// Members forced on this thread's loops, past the machine's cores (tests only).
        pub(crate) static FORCED: Cell<Option<usize>> = const { Cell::new(None) };
    }

    /// Runs `f` with teams of `m` members whatever the cores (to test splits of more
    /// members than this machine has cores).
    pub(crate) fn with_members<R>(m: usize, f: impl FnOnce() -> R) -> R {
        FORCED.with(|c| c.set(Some(m)));
        let r = f();
        FORCED.with(|c| c.set(None));
        r
    }

    fn pool(threads: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
    }

    /// The per-particle reductions shared out over the team give the one-thread bits on 2
    /// and 3 threads (and with a NaN anywhere, the same verdicts).
    #[test]
    fn reductions_on_the_team_are_bitwise_one_thread() {
        use crate::particle_lanes::{
            all_finite, largest_move, max_displacement_squared, max_length_squared, tests::uniform,
        };
        use crate::sim_box::{Deformation, SimBox};
        use crate::space::Space2;
        use glam::DVec2;
        let mut unif = uniform(0x2545_f491_4f6c_dd1d);
        let n = 20001;
        let v = |unif: &mut dyn FnMut() -> f64| DVec2::new(unif() - 0.5, unif() - 0.5);
        let before: Vec<DVec2> = (0..n).map(|_| v(&mut unif) * 12.0).collect();
        let pos: Vec<DVec2> = before.iter().map(|r| *r + v(&mut unif) * 0.1).collect();
        let size: Vec<f64> = (0..n).map(|k| [1.0, 1.4][k % 2]).collect();
        let torque: Vec<f64> = (0..n).map(|_| unif() - 0.5).collect();
        let sim_box = SimBox::<Space2> {
            sides: DVec2::new(12.0, 9.0),
            deformation: Deformation::SimpleShear { strain_rate: 0.3 },
        };
        let geom = sim_box.geometry(0.71);
        let mut broken = pos.clone();
        broken[n - 5].x = f64::NAN;
        let all = |pos: &[DVec2]| {
            (
                max_length_squared(pos).to_bits(),
                all_finite(pos, &torque),
                max_displacement_squared(&geom, pos, &before, 0.7).to_bits(),
                largest_move(&geom, pos, &before, 0.7, &size),
            )
        };
        let one = pool(1).install(|| (all(&pos), all(&broken)));
        assert!(one.0 .1 && !one.1 .1, "the NaN is seen");
        for threads in [2, 3] {
            let many =
                pool(threads).install(|| with_members(threads, || (all(&pos), all(&broken))));
            assert_eq!(one.0 .0, many.0 .0, "{threads} threads");
            assert_eq!(one.0 .1, many.0 .1, "{threads} threads");
            assert_eq!(one.0 .2, many.0 .2, "{threads} threads");
            let (a, b) = (one.0 .3, many.0 .3);
            assert_eq!(
                (a.0.to_bits(), a.1),
                (b.0.to_bits(), b.1),
                "{threads} threads"
            );
            assert_eq!(one.1 .1, many.1 .1, "{threads} threads, NaN");
            let (a, b) = (one.1 .3, many.1 .3);
            assert_eq!(
                (a.0.to_bits(), a.1),
                (b.0.to_bits(), b.1),
                "{threads} threads, NaN"
            );
        }
    }

    #[test]
    fn ranges_cover_the_particles_in_order() {
        for n in [0, 1, 7, 8, 9, 100, 8191, 16384, 16385] {
            for members in 1..5 {
                let mut next = 0;
                for t in 0..members {
                    let r = range(n, t, members);
                    assert_eq!(r.start, next, "n {n} members {members}");
                    assert!(r.start % 8 == 0 || r.is_empty());
                    next = r.end;
                }
                assert_eq!(next, n);
            }
        }
    }

    #[test]
    fn every_member_runs_its_part_on_its_own_thread() {
        for threads in [2, 3] {
            pool(threads).install(|| {
                for k in 0..1000 {
                    let parts: Vec<usize> = (0..threads).map(|t| 10 * t + k).collect();
                    let got = each(parts, |t, p| (t, p));
                    let want: Vec<_> = (0..threads).map(|t| (t, 10 * t + k)).collect();
                    assert_eq!(got, want);
                }
            });
            // A team of its own (the global one is shared with the other tests, and a loop
            // that finds it busy runs inline).
            let team = Team::start(threads);
            for _ in 0..100 {
                let ids = Mutex::new(Vec::new());
                team.run(&|t| ids.lock().unwrap().push((t, std::thread::current().id())));
                let mut ids = ids.into_inner().unwrap();
                ids.sort_unstable_by_key(|&(t, _)| t);
                assert_eq!(
                    ids.iter().map(|&(t, _)| t).collect::<Vec<_>>(),
                    (0..threads).collect::<Vec<_>>()
                );
                assert_eq!(
                    ids[0].1,
                    std::thread::current().id(),
                    "member 0 is the caller"
                );
                let mut apart: Vec<_> = ids.iter().map(|&(_, id)| format!("{id:?}")).collect();
                apart.sort();
                apart.dedup();
                assert_eq!(apart.len(), threads, "each member on a thread of its own");
            }
        }
    }

    #[test]
    fn a_panic_in_a_member_reaches_the_caller_and_the_team_goes_on() {
        pool(2).install(|| {
            for culprit in [0, 1] {
                let caught = std::panic::catch_unwind(|| {
                    each(vec![(); 2], |t, ()| {
                        if t == culprit {
                            panic!("member {t} fails");
                        }
                        t
                    })
                });
                assert!(caught.is_err(), "the panic of member {culprit} was lost");
                // The team is free again and works.
                assert_eq!(each(vec![1, 2], |_, p| p * 2), vec![2, 4]);
            }
        });
    }

    #[test]
    fn a_loop_inside_a_loop_runs_inline() {
        pool(2).install(|| {
            let got = each(vec![0usize, 1], |_, p| {
                each(vec![p, p + 1], |_, q| q).into_iter().sum::<usize>()
            });
            assert_eq!(got, vec![1, 3]);
        });
    }

    #[test]
    fn a_team_woken_after_parking_still_runs() {
        pool(2).install(|| {
            assert_eq!(each(vec![1, 2], |_, p| p), vec![1, 2]);
            // Longer than the spin: the worker parks.
            std::thread::sleep(SPIN * 20);
            assert_eq!(each(vec![3, 4], |_, p| p), vec![3, 4]);
        });
    }

    #[test]
    fn two_callers_at_once_share_one_team() {
        pool(2).install(|| {
            std::thread::scope(|scope| {
                for c in 0..2 {
                    scope.spawn(move || {
                        pool(2).install(|| {
                            for k in 0..2000usize {
                                let got = each(vec![k, k + c], |t, p| p + t);
                                assert_eq!(got, vec![k, k + c + 1]);
                            }
                        })
                    });
                }
            });
        });
    }
}
