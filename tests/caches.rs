//! The caches the speed work keeps between evaluations and steps, against oracles that keep
//! none: the 2D pair-constant table and the parallel split (kept while the near list's
//! version is the same), Heun's prediction made in `prepare` (kept for the state it was made
//! of), the sums handed over in records, velocity Verlet's energy and virial (made only for
//! observed steps), and the disks' exactly zero torques (a narrowphase of disks only). Each
//! test drives the simulations as their callers do (several in one process, stepped in turns,
//! on one and two threads, their state changed between steps) and compares with what a
//! freshly built pipeline or simulation gives for the same state.

mod common;

use common::dynamics;
use glam::DVec2;
use tumble::model::{build_2d, build_3d, Simulation};
use tumble_systems::broadphase::INDEXED_FROM;
use tumble_systems::contact::ContactList;
use tumble_systems::forces::{Accumulators, Configuration, ForcePipeline, HarmonicRepulsion};
use tumble_systems::narrowphase::spherocylinder::SpineContacts;
use tumble_systems::space::{Space, Space2, Space3};
use tumble_systems::system::State;

const K_E: f64 = 1.0;

/// A sheared bidisperse 2D packing under the default overdamped dynamics (stiffness
/// [`K_E`]), built with the engine's own compression.
fn packing(alpha: f64, count: usize, size_ratio: f64, seed: u64) -> Simulation<Space2> {
    packing_from(alpha, count, size_ratio, seed, "Compressed")
}

/// [`packing`] reaching its packing fraction by `start` (`Compressed` or `Overlapping`).
fn packing_from(
    alpha: f64,
    count: usize,
    size_ratio: f64,
    seed: u64,
    start: &str,
) -> Simulation<Space2> {
    let text = format!(
        "(name: \"caches\", seed: {seed}, particles: Bidisperse(shape: Spherocylinder(alpha: {alpha:?}), \
         count: {count}, phi: 0.9, size_ratio: {size_ratio:?}, start: {start}), box: LeesEdwards(strain_rate: 0.05), \
         dynamics: {}, run: (duration: Steps(1000)))",
        dynamics(K_E, 1.0, 0.02)
    );
    build(&text)
}

fn resolve(text: &str) -> tumble::scene::Resolved {
    tumble::scene::parse(text, std::path::Path::new("caches.ron"))
        .unwrap_or_else(|e| panic!("scene rejected: {e}\n{text}"))
}

fn build(text: &str) -> Simulation<Space2> {
    build_2d(&resolve(text)).unwrap_or_else(|e| panic!("scene not built: {e}\n{text}"))
}

/// Asserts two lists of bits equal, naming the first place they differ (not the lists).
#[track_caller]
fn same(a: &[u64], b: &[u64], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    if let Some(k) = (0..a.len()).find(|&k| a[k] != b[k]) {
        panic!("{what}: word {k} of {} differs", a.len());
    }
}

fn bits2(v: &[DVec2]) -> Vec<u64> {
    v.iter()
        .flat_map(|p| [p.x.to_bits(), p.y.to_bits()])
        .collect()
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// The sums of `state`'s configuration over its near list, by the general pipeline of a
/// narrowphase made for these particles just now: nothing kept from any earlier evaluation.
fn fresh_sums(state: &State<Space2>) -> (Vec<DVec2>, Vec<f64>) {
    let mut p = ForcePipeline::<Space2> {
        narrowphase: Box::new(SpineContacts::new()),
        laws: vec![Box::new(HarmonicRepulsion { stiffness: K_E })],
    };
    p.init(&state.world).unwrap();
    let geom = state.geometry();
    let cfg = Configuration {
        kin: &state.bodies.kin,
        bodies: &state.bodies,
        geometry: &geom,
    };
    let (mut contacts, mut acc) = (ContactList::new(), Accumulators::default());
    p.evaluate_general(&cfg, state.neighbors.near().pairs, &mut contacts, &mut acc)
        .unwrap();
    (acc.force, acc.torque)
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

/// Question 1: the pair constants are kept per narrowphase while its list's version is the
/// same. Simulations of different sizes and shapes (disks, spherocylinders, another size
/// ratio, and disks enough for a near list long enough to be shared out over threads)
/// stepped in turns in one process, one more built halfway, each step on one or two threads
/// by turns (the one-thread table and the two-thread split of one narrowphase both in use),
/// observed or not: after every `prepare` the sums the state holds are bitwise
/// those of a pipeline made for the particles just then.
#[test]
fn interleaved_simulations_sum_as_a_fresh_pipeline() {
    let pools = [pool(1), pool(2)];
    let mut sims = vec![
        packing(0.0, 96, 1.4, 3),
        packing(1.5, 96, 2.0, 4),
        packing_from(0.0, 5000, 1.4, 6, "Overlapping"),
    ];
    let mut refreshes = vec![0; 4];
    let mut contacts = vec![0; 4];
    let mut shared = 0;
    for step in 0..120usize {
        if step == 40 {
            sims.push(packing(0.5, 96, 1.2, 5));
        }
        for (s, sim) in sims.iter_mut().enumerate() {
            let pool = &pools[(step + s) % 2];
            let observed = (step + s) % 3 == 0;
            let before = sim.state.neighbors.near().pairs.len();
            pool.install(|| {
                sim.integrator.observe_next(observed);
                sim.prepare().unwrap();
            });
            contacts[s] += sim.state.contacts.len();
            let (force, torque) = fresh_sums(&sim.state);
            let at = format!("sim {s} step {step} (observed {observed})");
            same(&bits2(&sim.state.force), &bits2(&force), &at);
            same(&bits(&sim.state.torque), &bits(&torque), &at);
            refreshes[s] += usize::from(before != sim.state.neighbors.near().pairs.len());
            // The unobserved evaluations of a long list on two threads are shared out.
            let long = sim.state.neighbors.near().pairs.len() >= INDEXED_FROM;
            shared += usize::from(long && !observed && (step + s) % 2 == 1);
            pool.install(|| sim.advance()).unwrap();
        }
    }
    // The lists were refreshed on the way (their pair counts changed): the tables were made
    // again, and a stale one would have been read with the wrong constants.
    assert!(refreshes.iter().all(|&r| r > 3), "refreshes {refreshes:?}");
    // And the sums compared were of packings in contact.
    assert!(contacts.iter().all(|&c| c > 1000), "contacts {contacts:?}");
    let pairs: Vec<usize> = sims
        .iter()
        .map(|s| s.state.neighbors.near().pairs.len())
        .collect();
    assert!(
        shared > 30,
        "{shared} evaluations shared out, pairs {pairs:?}"
    );
}

/// Everything a step leaves in the state, as bits, but for energy and virial (which an
/// unobserved evaluation may leave out).
fn state_bits<S: Space>(state: &State<S>) -> Vec<u64> {
    fn words<T>(v: &[T]) -> Vec<u64> {
        // Every kinematic type is made of `f64`s only.
        let n = std::mem::size_of_val(v) / 8;
        // SAFETY: `v` is `n` whole `f64`s (see above), alive for this call.
        let f = unsafe { std::slice::from_raw_parts(v.as_ptr().cast::<f64>(), n) };
        bits(f)
    }
    let k = &state.bodies.kin;
    let mut all = words(&k.pos);
    all.extend(words(&k.orient));
    all.extend(words(&k.vel));
    all.extend(words(&k.omega));
    all.extend(words(&state.force));
    all.extend(words(&state.torque));
    all.push(state.clock.step);
    all
}

/// The state's arrays moved to new buffers (the same numbers): a prediction `prepare` kept
/// for the old ones is not taken.
fn rehome<S: Space>(state: &mut State<S>) {
    let kin = state.bodies.kin.clone();
    state.bodies.kin = kin;
}

/// Question 2: Heun keeps the configuration `prepare` predicted for `advance`, which takes it
/// only for the very state it was made of. Whatever changes between the two (positions in
/// place with the list invalidated, the time step, the step count, the arrays themselves),
/// `advance` gives bitwise what it gives when the prediction cannot be taken (the state
/// moved to new buffers first, so it predicts afresh), and with nothing changed, taking the
/// prediction gives the bits of making it again.
#[test]
fn heun_takes_its_prediction_only_for_the_state_it_was_made_of() {
    type Change = fn(&mut State<Space2>);
    let changes: [(&str, Change); 5] = [
        ("nothing", |_| {}),
        ("positions in place", |s| {
            for p in s.bodies.kin.pos.iter_mut().step_by(7) {
                p.x = (p.x + 0.013).min(s.sim_box.sides.x * 0.49);
            }
            s.neighbors.invalidate();
        }),
        ("orientations in place", |s| {
            for q in s.bodies.kin.orient.iter_mut().step_by(5) {
                *q = tumble_systems::space::Angle2::new(q.theta + 0.02);
            }
            s.neighbors.invalidate();
        }),
        ("the time step", |s| s.clock.dt *= 0.5),
        ("the step count", |s| s.clock.step += 3),
    ];
    for alpha in [0.0, 1.5] {
        for (name, change) in changes {
            let run = |rehomed: bool| {
                let mut s = packing(alpha, 96, 1.4, 7);
                for _ in 0..20 {
                    s.step().unwrap();
                }
                s.prepare().unwrap();
                change(&mut s.state);
                if rehomed {
                    rehome(&mut s.state);
                }
                s.advance().unwrap();
                let mut trace = state_bits(&s.state);
                // And the steps after it, each with its own prediction, observed.
                for _ in 0..5 {
                    s.step().unwrap();
                    s.prepare().unwrap();
                    trace.extend(state_bits(&s.state));
                    trace.push(s.state.totals.energy.to_bits());
                }
                trace
            };
            assert!(run(false) == run(true), "alpha {alpha}: {name} changed");
        }
    }
}

/// 64 ellipsoids under the default inertial dynamics (velocity Verlet).
const SCENE_3D: &str = r#"(
    name: "caches3d",
    seed: 2,
    particles: Bidisperse(shape: Ellipsoid(alpha: 0.5), count: 64, phi: 0.55),
    box: LeesEdwards(strain_rate: 5e-2),
    run: (duration: Steps(30), sample_every: Steps(3)),
)"#;

fn ellipsoids() -> Simulation<Space3> {
    build_3d(&resolve(SCENE_3D)).unwrap()
}

/// Energy, virial and contact count of an evaluation, as exact text (`{:?}` of a float
/// round-trips, signs of zero included).
fn totals_of(state: &State<Space3>) -> String {
    format!(
        "{:?} {:?} {}",
        state.totals.energy.to_bits(),
        state.totals.virial,
        state.contacts.len()
    )
}

/// Question 4: velocity Verlet leaves energy and virial out of `advance` for a caller that
/// says which `prepare`s it observes, and makes them in an observed `prepare`. A twin never
/// told (every evaluation makes them) is the oracle: the same trajectory bit for bit, the
/// same totals on every observed step, whether the caller observes by the run's cadence,
/// stops saying (as `Simulation::step` of the API does after a `run`: every `prepare` then
/// observed), or goes back to a state before (a rollback) and steps on.
#[test]
fn verlet_totals_of_observed_steps_are_those_of_a_simulation_never_told() {
    let mut told = ellipsoids();
    let mut plain = ellipsoids();
    let mut contacts = 0;
    for step in 0..60u64 {
        // The run driver's cadence for 40 steps, then none (every `prepare` observed).
        let observed = step >= 40 || step % 3 == 0;
        if step < 40 {
            told.integrator.observe_next(observed);
        }
        if step == 25 {
            // A rollback as the run driver and the API make it: the state before the last
            // step back in place, its step count with it (the API also invalidates the list).
            let back = told.integrator.previous().unwrap().clone();
            told.state.bodies.kin = back.clone();
            told.state.clock.step -= 1;
            told.state.neighbors.invalidate();
            plain.state.bodies.kin = back;
            plain.state.clock.step -= 1;
            plain.state.neighbors.invalidate();
        }
        told.prepare().unwrap();
        plain.prepare().unwrap();
        let at = format!("step {step}");
        same(&state_bits(&told.state), &state_bits(&plain.state), &at);
        if observed {
            assert_eq!(
                totals_of(&told.state),
                totals_of(&plain.state),
                "step {step}"
            );
            contacts += told.state.contacts.len();
        }
        told.advance().unwrap();
        plain.advance().unwrap();
    }
    assert!(contacts > 100, "{contacts} contacts observed in all");
}

/// Question 5: the disks' contact torques are left exactly zero only by a narrowphase whose
/// particles are all disks. The scene format gives all particles one asphericity, so a
/// mixed set is made here: a spherocylinder packing with every third particle's spine taken
/// away. Its narrowphase is not central, its fused pass (on the near list with its table,
/// or on the bare pairs; observed or not) gives bitwise the general pipeline's forces and
/// torques, and the spherocylinders touching others turn.
#[test]
fn a_mixed_set_of_disks_and_spherocylinders_gets_its_torques() {
    use tumble_systems::components::{ParticleIndex, Spherocylinder};
    use tumble_systems::forces::{Narrowphase, Outputs};
    let mut sim = packing(1.0, 96, 1.4, 9);
    sim.prepare().unwrap();
    let st = &sim.state;
    let mut world = hecs::World::new();
    let mut disks = Vec::new();
    for (index, shape) in st.world.query::<(&ParticleIndex, &Spherocylinder)>().iter() {
        let disk = index.0 % 3 == 0;
        let spine_length = if disk { 0.0 } else { shape.spine_length };
        world.spawn((
            ParticleIndex(index.0),
            Spherocylinder {
                diameter: shape.diameter,
                spine_length,
            },
        ));
        if disk {
            disks.push(index.0 as usize);
        }
    }
    let mut sc = SpineContacts::new();
    sc.init(&world).unwrap();
    assert!(
        !Narrowphase::<Space2>::central(&sc),
        "a mixed set taken for disks"
    );
    let pipeline = || {
        let mut p = ForcePipeline::<Space2> {
            narrowphase: Box::new(SpineContacts::new()),
            laws: vec![Box::new(HarmonicRepulsion { stiffness: K_E })],
        };
        p.init(&world).unwrap();
        p
    };
    let geom = st.geometry();
    let cfg = Configuration {
        kin: &st.bodies.kin,
        bodies: &st.bodies,
        geometry: &geom,
    };
    let (mut c_general, mut general) = (ContactList::new(), Accumulators::default());
    pipeline()
        .evaluate_general(
            &cfg,
            st.neighbors.near().pairs,
            &mut c_general,
            &mut general,
        )
        .unwrap();
    let turning = (0..st.len())
        .filter(|k| !disks.contains(k) && general.torque[*k].abs() > 1e-9)
        .count();
    assert!(turning > 20, "{turning} spherocylinders turn");
    // One pipeline for every pass (the table and records it keeps included) and one fresh.
    let mut kept = pipeline();
    for round in 0..2 {
        for candidates in [st.neighbors.near(), st.neighbors.near().pairs.into()] {
            for outputs in [Outputs::ALL, Outputs::FORCES, Outputs::SUMS] {
                for p in [&mut kept, &mut pipeline()] {
                    let (mut c, mut acc) = (ContactList::new(), Accumulators::default());
                    p.evaluate_for(&cfg, candidates, &mut c, &mut acc, outputs)
                        .unwrap();
                    let at = format!("round {round}, {outputs:?}");
                    same(&bits2(&acc.force), &bits2(&general.force), &at);
                    same(&bits(&acc.torque), &bits(&general.torque), &at);
                }
            }
        }
    }
}

/// Three unit disks on the `y` axis of a box in pure shear so fast that one step squeezes
/// the two above onto the one at the origin; no contact at the start.
fn squeezed() -> Simulation<Space2> {
    let particles: Vec<common::Particle> = [0.0, 1.05, 2.2]
        .into_iter()
        .map(|y| common::small(DVec2::new(0.0, y), 0.0))
        .collect();
    let text = common::explicit_scene(
        0.0,
        [12.0, 12.0],
        "PureShear(strain_rate: 90.0)",
        &particles,
        &dynamics(K_E, 1.0, 0.02),
        1,
    );
    let mut sim = build(&text);
    // A stiffness no scene would pass: the squeezed disks' forces add up past the largest
    // float, so the end-of-step sums are infinite though every one of their terms is finite.
    let pipeline = ForcePipeline::<Space2> {
        narrowphase: Box::new(SpineContacts::new()),
        laws: vec![Box::new(HarmonicRepulsion {
            stiffness: f64::MAX,
        })],
    };
    let mobility = Box::new(tumble_systems::drag::MeanFieldDrag::new(1.0));
    let mut heun = tumble_systems::integrate::heun::Heun::new(pipeline, mobility);
    heun.init(&sim.state.world).unwrap();
    sim.integrator = Box::new(heun);
    sim
}

/// Question 3: Heun's corrector takes the end-of-step sums out of the fused pass's records.
/// When one is not finite, the step evaluates them again into the arrays to name the
/// culprit: the error names the particle whose sum is infinite (the disk at the origin, the
/// first), whether the step took the prediction `prepare` made or made its own, leaves the
/// state as it was, and leaves the records zero: the same integrator then steps bitwise as
/// a fresh one from the same state.
#[test]
fn a_step_whose_end_sums_are_not_finite_names_its_culprit_and_leaves_the_records_clean() {
    for rehomed in [true, false] {
        let mut sim = squeezed();
        for attempt in 0..2 {
            sim.prepare().unwrap();
            let before = state_bits(&sim.state);
            assert_eq!(sim.state.contacts.len(), 0, "a contact at the start");
            if rehomed {
                rehome(&mut sim.state);
            }
            match sim.advance() {
                Err(tumble_systems::SimError::NonFinite {
                    step: 0,
                    particle: 0,
                    what,
                }) => assert!(what.contains("force"), "{what}"),
                other => panic!("attempt {attempt}, rehomed {rehomed}: {other:?}"),
            }
            same(
                &state_bits(&sim.state),
                &before,
                "the state after the error",
            );
        }
        // The disks above taken out of the squeeze (no contact in the step): the step goes
        // through, as a fresh integrator's from the same state.
        sim.state.bodies.kin.pos[1].x = -4.0;
        sim.state.bodies.kin.pos[2].x = 4.0;
        sim.state.neighbors.invalidate();
        let mut fresh = squeezed();
        fresh.state.bodies.kin = sim.state.bodies.kin.clone();
        fresh.state.neighbors.invalidate();
        for s in [&mut sim, &mut fresh] {
            s.prepare().unwrap();
            s.advance().unwrap();
            s.prepare().unwrap();
        }
        assert_eq!(
            state_bits(&sim.state),
            state_bits(&fresh.state),
            "{rehomed}"
        );
    }
}
