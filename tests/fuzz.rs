//! Hostile input: random and mutated scenes thrown at `tumble::scene::parse` and the model
//! builder, and random and mutated checkpoint bytes thrown at the checkpoint loader. Nothing
//! may panic, and every rejection must be a message. Bounded: a fixed number of cases each.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use tumble::checkpoint;
use tumble::model::{build, Model, Simulation};
use tumble_systems::space::Space;

/// Cases per property.
const CASES: u32 = 2000;
/// Scenes with more particles than this are parsed and validated but not built: the random
/// fill's insertion test grows as N^2 and would make the test slow, not more thorough.
const BUILD_AT_MOST: usize = 400;

/// The scenes of the repository, made small enough to build (counts of up to 64 particles).
fn seeds() -> Vec<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut out = Vec::new();
    for folder in ["scenes", "tests/scenes"] {
        let mut paths: Vec<_> = std::fs::read_dir(root.join(folder))
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|e| e == "ron"))
            .collect();
        paths.sort();
        for p in paths {
            let text = std::fs::read_to_string(&p).unwrap();
            out.push(shrink_counts(&text));
        }
    }
    assert!(out.len() >= 8);
    out
}

fn shrink_counts(text: &str) -> String {
    let mut out = String::new();
    let mut rest = text;
    while let Some(at) = rest.find("count: ") {
        out.push_str(&rest[..at + 7]);
        rest = &rest[at + 7..];
        let digits = rest.bytes().take_while(u8::is_ascii_digit).count();
        out.push_str("64");
        rest = &rest[digits..];
    }
    out.push_str(rest);
    out
}

/// Tokens a mutation may insert: numbers at and past every limit, wrong types, structure.
const TOKENS: &[&str] = &[
    "0",
    "-1",
    "1e308",
    "-1e308",
    "1e-320",
    "NaN",
    "inf",
    "-inf",
    "18446744073709551615",
    "18446744073709551616",
    "4294967296",
    "100000000000",
    "0.0",
    "-0.0",
    "2",
    "3",
    "\"x\"",
    "\"../../etc\"",
    "\"/tmp/x\"",
    "(",
    ")",
    "[",
    "]",
    ",",
    ":",
    "Some(",
    "None",
    "true",
    "Steps(0)",
    "Strain(-1.0)",
    "Seconds(0.0)",
    "Steps(18446744073709551615)",
    "Strain(1e300)",
    "count: 4000000000",
    "count: 0",
    "phi: 1.0",
    "alpha: -1.0",
    "dt: 0.0",
    "dt: 1e9",
    "Ellipsoid(alpha: 0.2)",
    "Spherocylinder(alpha: 1.0)",
    "PureShear(strain_rate: 1.0)",
    "Still",
    "checkpoint: (every: Steps(1))",
    "box_size: [0.0, 1.0]",
    "[1.0]",
    "position: [1e300, 1e300]",
    "size: Diameter(1e200)",
    "size: Diameter(0.0)",
    "//",
    "/*",
    "\u{0}",
    "é",
    "🦀",
];

#[derive(Clone, Debug)]
enum Edit {
    Flip(usize, u8),
    Delete(usize, usize),
    Insert(usize, usize),
    ReplaceNumber(usize, usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(a, b)| Edit::Flip(a, b)),
        (any::<usize>(), 1usize..40).prop_map(|(a, n)| Edit::Delete(a, n)),
        (any::<usize>(), 0..TOKENS.len()).prop_map(|(a, t)| Edit::Insert(a, t)),
        (any::<usize>(), 0..TOKENS.len()).prop_map(|(a, t)| Edit::ReplaceNumber(a, t)),
    ]
}

fn mutate(text: &str, edits: &[Edit]) -> String {
    let mut bytes = text.as_bytes().to_vec();
    for e in edits {
        let len = bytes.len().max(1);
        match *e {
            Edit::Flip(at, b) => {
                if !bytes.is_empty() {
                    bytes[at % len] ^= b;
                }
            }
            Edit::Delete(at, n) => {
                let at = at % len;
                let end = (at + n).min(bytes.len());
                if at < end {
                    bytes.drain(at..end);
                }
            }
            Edit::Insert(at, t) => {
                let at = at % (bytes.len() + 1);
                bytes.splice(at..at, TOKENS[t].bytes());
            }
            Edit::ReplaceNumber(at, t) => {
                // The number (or word) at a random place becomes a token.
                let starts: Vec<usize> = (0..bytes.len())
                    .filter(|&k| {
                        bytes[k].is_ascii_digit() && (k == 0 || !bytes[k - 1].is_ascii_digit())
                    })
                    .collect();
                if let Some(&s) = starts.get(at % starts.len().max(1)) {
                    let end = (s..bytes.len())
                        .find(|&k| !(bytes[k].is_ascii_digit() || b".e-".contains(&bytes[k])))
                        .unwrap_or(bytes.len());
                    bytes.splice(s..end, TOKENS[t].bytes());
                }
            }
        }
    }
    String::from_utf8_lossy(&bytes).into_owned()
}

fn particle_count(r: &tumble::scene::Resolved) -> usize {
    match &r.scene.particles {
        tumble::scene::Particles::Bidisperse { count, .. } => *count,
        tumble::scene::Particles::Explicit { particles, .. } => particles.len(),
    }
}

/// Parses, validates and (if small) builds and steps a scene; every failure must be a message.
fn try_scene(text: &str) {
    match tumble::scene::parse(text, Path::new("fuzz.ron")) {
        Err(e) => assert!(!e.to_string().trim().is_empty(), "an empty rejection"),
        Ok(r) => {
            SCENES_ACCEPTED.fetch_add(1, Ordering::Relaxed);
            assert!(r.steps > 0);
            if particle_count(&r) > BUILD_AT_MOST {
                return;
            }
            match build(&r) {
                Err(e) => assert!(!e.to_string().trim().is_empty(), "an empty rejection"),
                Ok(Model::Two(mut sim)) => {
                    SCENES_BUILT.fetch_add(1, Ordering::Relaxed);
                    step_a_little(&mut sim)
                }
                Ok(Model::Three(mut sim)) => {
                    SCENES_BUILT.fetch_add(1, Ordering::Relaxed);
                    step_a_little(&mut sim)
                }
            }
        }
    }
}

fn step_a_little<S: Space>(sim: &mut Simulation<S>) {
    for _ in 0..2 {
        if let Err(e) = sim.step() {
            assert!(!e.to_string().is_empty());
            return;
        }
    }
}

static SCENES_TRIED: AtomicUsize = AtomicUsize::new(0);
static CHECKPOINTS_TRIED: AtomicUsize = AtomicUsize::new(0);
static SCENES_ACCEPTED: AtomicUsize = AtomicUsize::new(0);
static SCENES_BUILT: AtomicUsize = AtomicUsize::new(0);
static CHECKPOINTS_ACCEPTED: AtomicUsize = AtomicUsize::new(0);

#[test]
fn mutated_and_random_scenes_never_panic() {
    let seeds = seeds();
    let runner = || {
        // A fixed generator: CI tries the same inputs every time, so a failure reproduces.
        TestRunner::new_with_rng(
            Config {
                cases: CASES,
                failure_persistence: None,
                ..Config::default()
            },
            TestRng::deterministic_rng(RngAlgorithm::ChaCha),
        )
    };
    let strategy = (0..seeds.len(), prop::collection::vec(edit(), 1..6));
    runner()
        .run(&strategy, |(k, edits)| {
            SCENES_TRIED.fetch_add(1, Ordering::Relaxed);
            try_scene(&mutate(&seeds[k], &edits));
            Ok(())
        })
        .unwrap();
    // Wholly random text, and random token soup.
    let soup = prop::collection::vec(0..TOKENS.len(), 0..40);
    runner()
        .run(&(".{0,200}", soup), |(random, tokens)| {
            SCENES_TRIED.fetch_add(2, Ordering::Relaxed);
            try_scene(&random);
            let text: Vec<&str> = tokens.iter().map(|t| TOKENS[*t]).collect();
            try_scene(&format!("({})", text.join(" ")));
            Ok(())
        })
        .unwrap();
    println!(
        "scene inputs tried: {} ({} accepted by validation, {} built and stepped)",
        SCENES_TRIED.load(Ordering::Relaxed),
        SCENES_ACCEPTED.load(Ordering::Relaxed),
        SCENES_BUILT.load(Ordering::Relaxed)
    );
}

const CHECKPOINT_SCENE: &str = r#"(
    name: "fuzzckpt",
    seed: 5,
    particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 16, phi: 0.6),
    box: LeesEdwards(strain_rate: 0.01),
    run: (duration: Steps(40), sample_every: Steps(3), discard: Steps(5), blocks: 2),
)"#;

#[test]
fn mutated_and_random_checkpoints_are_refused_or_load_cleanly() {
    let resolved = tumble::scene::parse(CHECKPOINT_SCENE, Path::new("fuzz.ron")).unwrap();
    let scene_text = resolved.to_ron();
    let fresh = || match build(&resolved).unwrap() {
        Model::Two(sim) => sim,
        Model::Three(_) => unreachable!(),
    };
    // A genuine checkpoint at step 20 (7 samples written, 5 of them steady).
    let mut sim = fresh();
    for _ in 0..20 {
        sim.step().unwrap();
    }
    let (rows, _) = checkpoint::rows_before(&resolved, 20);
    for o in sim.observers.iter_mut() {
        // Accumulate as many steady samples as a run would have by now.
        let mut row = Vec::new();
        for _ in 0..checkpoint::rows_before(&resolved, 20).1 {
            o.sample(&sim.state, true, &mut row);
        }
    }
    let progress = checkpoint::Progress {
        samples: rows,
        csv_bytes: 100,
        trajectory_segment: 0,
        ..Default::default()
    };
    let good = checkpoint::encode(&checkpoint::capture(&resolved, &scene_text, &sim, progress));
    let probe = fresh();
    checkpoint::decode(&good, &resolved, &scene_text, &probe).expect("the genuine one loads");

    let try_bytes = |bytes: &[u8]| {
        CHECKPOINTS_TRIED.fetch_add(1, Ordering::Relaxed);
        match checkpoint::decode(bytes, &resolved, &scene_text, &probe) {
            Err(m) => assert!(!m.is_empty()),
            Ok(cp) => {
                CHECKPOINTS_ACCEPTED.fetch_add(1, Ordering::Relaxed);
                let mut sim = fresh();
                if checkpoint::apply(cp, &mut sim).is_ok() {
                    step_a_little(&mut sim);
                }
            }
        }
    };

    let runner = || {
        // A fixed generator: CI tries the same inputs every time, so a failure reproduces.
        TestRunner::new_with_rng(
            Config {
                cases: CASES,
                failure_persistence: None,
                ..Config::default()
            },
            TestRng::deterministic_rng(RngAlgorithm::ChaCha),
        )
    };
    // Raw mutations (flips, cuts, insertions): the checksum must catch them.
    let raw = prop::collection::vec((any::<usize>(), any::<u8>(), 0u8..3), 1..6);
    runner()
        .run(&raw, |edits| {
            let mut b = good.clone();
            for (at, v, kind) in edits {
                let at = at % b.len().max(1);
                match kind {
                    0 if !b.is_empty() => b[at] ^= v.max(1),
                    1 => b.truncate(at),
                    _ => b.insert(at.min(b.len()), v),
                }
            }
            let refused = checkpoint::decode(&b, &resolved, &scene_text, &probe).is_err();
            prop_assert!(refused || b == good, "a damaged checkpoint was accepted");
            try_bytes(&b);
            Ok(())
        })
        .unwrap();
    // Mutations of the payload with a recomputed checksum: the validation must catch them.
    let payload = good[checkpoint::HEADER_BYTES..].to_vec();
    let text = String::from_utf8(payload).unwrap();
    let edits = prop::collection::vec(edit(), 1..4);
    runner()
        .run(&edits, |edits| {
            let p = mutate(&text, &edits).into_bytes();
            let mut b = good[..checkpoint::HEADER_BYTES].to_vec();
            b[16..24].copy_from_slice(&(p.len() as u64).to_le_bytes());
            b[24..32].copy_from_slice(&checkpoint::fnv1a64(&p).to_le_bytes());
            b.extend_from_slice(&p);
            try_bytes(&b);
            Ok(())
        })
        .unwrap();
    // Random bytes, with and without the magic.
    runner()
        .run(&prop::collection::vec(any::<u8>(), 0..400), |mut b| {
            try_bytes(&b);
            if b.len() >= 8 {
                b[..8].copy_from_slice(checkpoint::MAGIC);
                try_bytes(&b);
            }
            Ok(())
        })
        .unwrap();
    println!(
        "checkpoint inputs tried: {} ({} passed validation and were applied)",
        CHECKPOINTS_TRIED.load(Ordering::Relaxed),
        CHECKPOINTS_ACCEPTED.load(Ordering::Relaxed)
    );
}

#[test]
fn hostile_values_and_paths_are_refused_with_messages() {
    let base = r#"(name: "ok", particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 16, phi: 0.5),
        box: LeesEdwards(strain_rate: 0.01), run: (duration: Steps(10)))"#;
    let parse = |text: &str| tumble::scene::parse(text, Path::new("h.ron"));
    assert!(parse(base).is_ok());
    for (from, to, needle) in [
        ("\"ok\"", "\"../../etc\"", "name"),
        ("\"ok\"", "\"a/b\"", "name"),
        ("\"ok\"", "\"..\"", "name"),
        ("count: 16", "count: 4000000000", "at most"),
        ("count: 16", "count: -16", ""),
        ("phi: 0.5", "phi: 1e400", ""),
        ("Steps(10)", "Steps(-1)", ""),
        // Found by the fuzzer: a strain so large the Lees-Edwards offset is not a number, which
        // once gave the cell grid zero cells and a panic.
        ("strain_rate: 0.01", "strain_rate: 1e300", "strain of"),
    ] {
        let err = parse(&base.replace(from, to)).expect_err(to).to_string();
        assert!(
            err.contains(needle) && err.starts_with("error: h.ron"),
            "{to}: {err}"
        );
    }
    // The broadphase itself survives a non-finite box (the all-pairs path takes it).
    // (Large enough that the y direction alone would take the cell grid.)
    let wide = base.replace("count: 16", "count: 400");
    let mut sim = match build(&parse(&wide).unwrap()).unwrap() {
        tumble::model::Model::Two(sim) => sim,
        _ => unreachable!("a 2D scene"),
    };
    let mut geom = sim.state.geometry();
    geom.le_offset = f64::NAN;
    sim.state.neighbors.build(&sim.state.bodies, &geom);
    // More particles than the machine has memory for: refused before anything is allocated.
    let huge = parse(&base.replace("count: 16", "count: 60000000")).expect("valid text");
    let err = build(&huge).err().expect("refused").to_string();
    assert!(err.contains("MB"), "{err}");
    // Paths that are not scene files.
    for path in ["/dev/zero", "/", "/nonexistent/scene.ron"] {
        let err = tumble::scene::load(Path::new(path))
            .expect_err(path)
            .to_string();
        assert!(err.contains("cannot read the scene file"), "{path}: {err}");
    }
}
