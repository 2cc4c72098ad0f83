//! Tests of the fused pass: bitwise agreement with the general pipeline, and its edge cases.

use crate::bodies::Bodies;
use crate::broadphase::NeighborList;
use crate::components::{
    AngularVelocity, Orientation, ParticleIndex, Position, Species, Spherocylinder, Velocity,
};
use crate::contact::ContactList;
use crate::error::SimError;
use crate::forces::{
    Accumulators, Configuration, ForcePipeline, HarmonicRepulsion, Narrowphase, Outputs,
};
use crate::narrowphase::spherocylinder::SpineContacts;
use crate::narrowphase::spine::closest_points;
use crate::sim_box::{Deformation, Geometry, SimBox};
use crate::space::{Angle2, Space2};
use glam::DVec2;

/// A small deterministic generator: the comparison needs variety, not statistics.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// `n` spherocylinders of asphericity `alpha` at random in box `geom`, no two spines
/// crossing (the normal is undefined there); `diameter(k)` sizes particle k.
fn world(
    n: usize,
    alpha: f64,
    geom: &Geometry<Space2>,
    seed: u64,
    diameter: impl Fn(usize) -> f64,
) -> hecs::World {
    let side = geom.sides.x;
    let mut rng = Lcg(seed);
    let mut world = hecs::World::new();
    let mut placed: Vec<(DVec2, DVec2, f64)> = Vec::new();
    while placed.len() < n {
        let k = placed.len();
        let pos = DVec2::new(side * (rng.next() - 0.5), side * (rng.next() - 0.5));
        let theta = std::f64::consts::TAU * rng.next();
        let shape = Spherocylinder::from_alpha(diameter(k), alpha);
        let orient = Angle2::new(theta);
        let half = 0.5 * shape.spine_length;
        let crosses = placed.iter().any(|&(c, u, h)| {
            let (d, _) = geom.min_image(pos - c);
            closest_points(DVec2::ZERO, orient.axis, half, -d, u, h).dist2 < 1e-6
        });
        if crosses {
            continue;
        }
        placed.push((pos, orient.axis, half));
        world.spawn((
            ParticleIndex(k as u32),
            shape,
            if k % 2 == 0 {
                Species::Small
            } else {
                Species::Big
            },
            Position::<Space2>(pos),
            Orientation::<Space2>(orient),
            Velocity::<Space2>(DVec2::ZERO),
            AngularVelocity::<Space2>(0.0),
        ));
    }
    world
}

/// `n` bidisperse spherocylinders (diameters 1 and 1.4) of asphericity `alpha` at random
/// at packing fraction `phi` in a sheared box, and their neighbor list.
pub fn packing(
    alpha: f64,
    n: usize,
    phi: f64,
    seed: u64,
) -> (
    hecs::World,
    Bodies<Space2>,
    Geometry<Space2>,
    NeighborList<Space2>,
) {
    let area = 0.5 * (1.0 + 1.96) * (std::f64::consts::PI / 4.0 + alpha);
    let side = (n as f64 * area / phi).sqrt();
    let sim_box = SimBox::<Space2> {
        sides: DVec2::splat(side),
        deformation: Deformation::SimpleShear { strain_rate: 1.0 },
    };
    let geom = sim_box.geometry(0.37);
    let world = world(
        n,
        alpha,
        &geom,
        seed,
        |k| if k % 2 == 0 { 1.0 } else { 1.4 },
    );
    let bodies = Bodies::<Space2>::from_world::<Spherocylinder>(&world).unwrap();
    let mut list = NeighborList::<Space2>::new(0.3);
    list.build(&bodies, &geom);
    (world, bodies, geom, list)
}

pub fn pipeline(world: &hecs::World) -> ForcePipeline<Space2> {
    let mut p = ForcePipeline {
        narrowphase: Box::new(SpineContacts::new()) as Box<dyn Narrowphase<Space2>>,
        laws: vec![Box::new(HarmonicRepulsion { stiffness: 1.3 })],
    };
    p.init(world).unwrap();
    p
}

fn bits(v: DVec2) -> [u64; 2] {
    [v.x.to_bits(), v.y.to_bits()]
}

/// Fused and general passes agree bit for bit on forces, torques, energy, virial and
/// every field of every contact, for each choice of outputs.
fn compare(alpha: f64, diameter: impl Fn(usize) -> f64, seed: u64) {
    let (n, side) = (300, 18.0);
    let sim_box = SimBox::<Space2> {
        sides: DVec2::splat(side),
        deformation: Deformation::SimpleShear { strain_rate: 1.0 },
    };
    let geom = sim_box.geometry(0.37);
    let world = world(n, alpha, &geom, seed, diameter);
    let bodies = Bodies::<Space2>::from_world::<Spherocylinder>(&world).unwrap();
    let mut list = NeighborList::<Space2>::new(0.3);
    list.build(&bodies, &geom);
    let cfg = Configuration {
        kin: &bodies.kin,
        bodies: &bodies,
        geometry: &geom,
    };
    let mut p = pipeline(&world);
    let (mut general, mut c_general) = (Accumulators::default(), ContactList::new());
    p.evaluate_general(&cfg, &list.pairs, &mut c_general, &mut general)
        .unwrap();
    assert!(
        c_general.len() > n / 2,
        "a dense enough packing: {}",
        c_general.len()
    );
    assert!(
        c_general.len() < list.pairs.len(),
        "some candidates out of contact"
    );
    for outputs in [Outputs::ALL, Outputs::FORCES] {
        // Sums left over from an earlier evaluation: the pass must not read them.
        let (mut fused, mut c_fused) = (Accumulators::default(), ContactList::new());
        fused.force = vec![DVec2::NAN; n];
        fused.torque = vec![f64::NAN; n];
        fused.totals.virial = glam::DMat2::from_cols_array(&[f64::NAN; 4]);
        fused.totals.energy = f64::NAN;
        p.evaluate_for(&cfg, list.near(), &mut c_fused, &mut fused, outputs)
            .unwrap();
        for k in 0..n {
            assert_eq!(bits(fused.force[k]), bits(general.force[k]), "force {k}");
            assert_eq!(
                fused.torque[k].to_bits(),
                general.torque[k].to_bits(),
                "torque {k}"
            );
        }
        assert!(general.totals.deepest.is_some());
        assert_eq!(fused.totals.deepest, general.totals.deepest);
        if outputs.totals {
            assert_eq!(
                fused.totals.energy.to_bits(),
                general.totals.energy.to_bits()
            );
            let (a, b) = (fused.totals.virial, general.totals.virial);
            for (x, y) in a.to_cols_array().iter().zip(b.to_cols_array()) {
                assert_eq!(x.to_bits(), y.to_bits(), "virial");
            }
        }
        if outputs.contacts {
            assert_eq!(c_fused.len(), c_general.len());
            for (a, b) in c_fused.iter().zip(c_general.iter()) {
                assert_eq!((a.i, a.j), (b.i, b.j));
                assert_eq!(a.xi.to_bits(), b.xi.to_bits());
                assert_eq!(a.aux.to_bits(), b.aux.to_bits());
                for (u, v) in [
                    (a.grad, b.grad),
                    (a.normal, b.normal),
                    (a.arm_i, b.arm_i),
                    (a.arm_j, b.arm_j),
                    (a.shift, b.shift),
                    (a.force, b.force),
                ] {
                    assert_eq!(bits(u), bits(v), "contact {} {}", a.i, a.j);
                }
            }
        } else {
            assert!(c_fused.is_empty());
        }
    }
}

#[test]
fn fused_pass_is_bitwise_the_general_pipeline() {
    let bidisperse = |k: usize| if k % 2 == 0 { 1.0 } else { 1.4 };
    for (alpha, seed) in [(0.0, 1), (0.001, 2), (0.3, 3), (1.0, 4), (2.5, 5)] {
        compare(alpha, bidisperse, seed);
    }
    // Many sizes: past the table of pair constants.
    compare(0.5, |k| 0.8 + 0.01 * k as f64, 6);
    compare(0.0, |k| 0.8 + 0.01 * k as f64, 7);
}

#[test]
fn fused_pass_reports_the_first_crossing_like_the_general_one() {
    let geom = SimBox::<Space2> {
        sides: DVec2::splat(10.0),
        deformation: Deformation::Still,
    }
    .geometry(0.0);
    let world = world(3, 1.0, &geom, 9, |_| 1.0);
    let mut bodies = Bodies::<Space2>::from_world::<Spherocylinder>(&world).unwrap();
    // 0 and 2 cross exactly at their centers; 0 and 1 are apart.
    bodies.kin.pos = vec![DVec2::ZERO, DVec2::new(3.0, 0.0), DVec2::ZERO];
    bodies.kin.orient = vec![Angle2::new(0.0), Angle2::new(0.0), Angle2::new(1.0)];
    let cfg = Configuration {
        kin: &bodies.kin,
        bodies: &bodies,
        geometry: &geom,
    };
    let pairs = [(0, 1), (0, 2), (1, 2)];
    let mut p = pipeline(&world);
    let (mut acc, mut contacts) = (Accumulators::default(), ContactList::new());
    let general = p.evaluate_general(&cfg, &pairs, &mut contacts, &mut acc);
    assert_eq!(
        general,
        Err(SimError::SpinesCrossed {
            step: 0,
            pair: (0, 2)
        })
    );
    for outputs in [Outputs::ALL, Outputs::FORCES] {
        let fused = p.evaluate_for(&cfg, (&pairs[..]).into(), &mut contacts, &mut acc, outputs);
        assert_eq!(fused, general);
    }
}

/// What one sweep of the fused pass leaves: the per-particle sums, the contacts and the
/// sums beside them, as bits.
#[cfg(target_arch = "x86_64")]
fn swept_bits(
    sums: (Vec<DVec2>, Vec<f64>),
    contacts: &ContactList<Space2>,
    swept: &super::Swept,
) -> Vec<u64> {
    let mut b: Vec<u64> = sums.0.iter().flat_map(|&f| bits(f)).collect();
    b.extend(sums.1.iter().map(|t| t.to_bits()));
    for c in contacts.iter() {
        b.extend([c.i as u64, c.j as u64, c.xi.to_bits(), c.aux.to_bits()]);
        for v in [c.grad, c.normal, c.arm_i, c.arm_j, c.shift, c.force] {
            b.extend(bits(v));
        }
    }
    b.extend([swept.found as u64, swept.energy.to_bits()]);
    b.extend(swept.virial.to_cols_array().map(f64::to_bits));
    b.extend([swept.deepest.0.to_bits(), swept.deepest.1 as u64]);
    let crossed = swept
        .crossed
        .map_or([u64::MAX; 2], |(i, j)| [i as u64, j as u64]);
    b.extend(crossed);
    b
}

/// One sweep over `pairs`, on four lanes (AVX) or two; observed (contacts, energy, virial)
/// or not.
///
/// # Safety
/// The CPU runs AVX.
#[cfg(target_arch = "x86_64")]
unsafe fn sweep_at(
    sc: &SpineContacts,
    cfg: &Configuration<Space2>,
    pairs: &[(u32, u32)],
    four: bool,
    observed: bool,
) -> Vec<u64> {
    use super::{Sink, Swept};
    let n = sc.packed.len();
    let (mut force, mut torque) = (vec![DVec2::ZERO; n], vec![0.0; n]);
    let mut contacts = ContactList::new();
    let slots = if observed {
        contacts.slots(pairs.len())
    } else {
        &mut []
    };
    let mut sink = Sink {
        force: &mut force,
        torque: &mut torque,
        slots,
        swept: Swept::new(glam::DMat2::ZERO),
    };
    let k = 1.3;
    // SAFETY: every pair names particles of `sc.packed`, with a slot for each when observed;
    // AVX is the caller's promise.
    unsafe {
        match (four, observed) {
            (true, true) => sc.dispatch_avx::<_, true>(cfg, pairs, k, &mut sink),
            (true, false) => sc.dispatch_avx::<_, false>(cfg, pairs, k, &mut sink),
            (false, true) => sc.dispatch_at::<crate::lanes::F2, _, true>(cfg, pairs, k, &mut sink),
            (false, false) => {
                sc.dispatch_at::<crate::lanes::F2, _, false>(cfg, pairs, k, &mut sink)
            }
        }
    }
    let swept = sink.swept;
    contacts.commit(swept.found);
    swept_bits((force, torque), &contacts, &swept)
}

/// Four lanes (AVX) and two give bitwise the same sweep: forces, torques, contacts, energy,
/// virial and deepest overlap, for disks and spherocylinders, with and without the table of
/// pair constants, on pair counts of every remainder by four (the last pairs of a sweep run
/// apart from the batches) and on sub-lists starting off a batch boundary.
#[cfg(target_arch = "x86_64")]
#[test]
fn four_lanes_are_bitwise_two_lanes() {
    if !std::is_x86_feature_detected!("avx") {
        eprintln!("no AVX on this CPU: only the two-lane path runs");
        return;
    }
    let bidisperse = |k: usize| if k % 2 == 0 { 1.0 } else { 1.4 };
    let many = |k: usize| 0.8 + 0.01 * k as f64;
    // Asphericity, diameter of particle k, and whether the narrowphase takes the disk path.
    type Case<'a> = (f64, &'a dyn Fn(usize) -> f64, bool);
    let cases: [Case; 5] = [
        (0.0, &bidisperse, true),
        (0.001, &bidisperse, false),
        (0.7, &bidisperse, false),
        (0.5, &many, false),
        (0.0, &many, true),
    ];
    for (seed, &(alpha, diameter, disks)) in cases.iter().enumerate() {
        let geom = SimBox::<Space2> {
            sides: DVec2::splat(18.0),
            deformation: Deformation::SimpleShear { strain_rate: 1.0 },
        }
        .geometry(0.37);
        let world = world(300, alpha, &geom, 20 + seed as u64, diameter);
        let bodies = Bodies::<Space2>::from_world::<Spherocylinder>(&world).unwrap();
        let mut list = NeighborList::<Space2>::new(0.3);
        list.build(&bodies, &geom);
        let cfg = Configuration {
            kin: &bodies.kin,
            bodies: &bodies,
            geometry: &geom,
        };
        let mut sc = SpineContacts::new();
        sc.init(&world).unwrap();
        assert_eq!(sc.disks, disks);
        sc.pack(&cfg);
        let all = &list.pairs[..];
        assert!(all.len() > 100, "{} pairs", all.len());
        let mut lists: Vec<&[(u32, u32)]> = (0..8).map(|cut| &all[..all.len() - cut]).collect();
        lists.extend((1..8).map(|m| &all[3..3 + m]));
        lists.push(&all[1..]);
        for pairs in lists {
            for observed in [false, true] {
                // SAFETY: AVX was detected above.
                let (two, four) = unsafe {
                    (
                        sweep_at(&sc, &cfg, pairs, false, observed),
                        sweep_at(&sc, &cfg, pairs, true, observed),
                    )
                };
                assert!(
                    two == four,
                    "alpha {alpha}, {} pairs, observed {observed}",
                    pairs.len()
                );
            }
        }
    }
}

/// The fused pass checks the particle indices of a list that does not vouch for them (plain
/// pairs, or a count it vouches for that is not this configuration's): a pair past the
/// particles is an error, not an unchecked read. The near list vouches for exactly its
/// particles and gives what its plain pairs give; and the sums alone (`Outputs::SUMS`) are
/// bitwise those of `Outputs::FORCES`, without the deepest contact.
#[test]
fn candidate_indices_are_checked_unless_the_list_vouches_for_them() {
    use crate::broadphase::Candidates;
    let (world, bodies, geom, mut list) = packing(0.5, 64, 0.8, 7);
    let cfg = Configuration {
        kin: &bodies.kin,
        bodies: &bodies,
        geometry: &geom,
    };
    let mut p = pipeline(&world);
    let (mut contacts, mut acc) = (ContactList::new(), Accumulators::default());
    let n = bodies.len();
    let bad = vec![(0u32, 1u32), (2, n as u32)];
    for below in [None, Some(n + 1)] {
        let candidates = Candidates {
            pairs: &bad,
            index: None,
            below,
            offsets: None,
            version: None,
        };
        let got = p.evaluate_for(&cfg, candidates, &mut contacts, &mut acc, Outputs::FORCES);
        assert!(
            matches!(got, Err(SimError::Config(_))),
            "{below:?}: {got:?}"
        );
    }
    assert_eq!(Candidates::from(&bad[..]).below(), None);
    list.update(&bodies, &geom, 0.0);
    let near = list.near();
    assert_eq!(near.below(), Some(n));
    assert!(!near.pairs.is_empty());
    assert!(near.pairs.iter().all(|&(i, j)| i < j && (j as usize) < n));
    let mut sums = |candidates: Candidates, outputs: Outputs| {
        p.evaluate_for(&cfg, candidates, &mut contacts, &mut acc, outputs)
            .unwrap();
        let b: Vec<u64> = acc.force.iter().flat_map(|&f| bits(f)).collect();
        (
            b,
            acc.torque.iter().map(|t| t.to_bits()).collect::<Vec<_>>(),
            acc.totals.deepest,
        )
    };
    let vouched = sums(near, Outputs::FORCES);
    let plain = sums(near.pairs.into(), Outputs::FORCES);
    assert!(vouched.2.is_some());
    assert_eq!(vouched, plain);
    let alone = sums(near, Outputs::SUMS);
    assert_eq!(
        (&alone.0, &alone.1, alone.2),
        (&vouched.0, &vouched.1, None)
    );
}

/// One sweep over `pairs` into the per-particle records ([`super::Rows`]), copied out as the
/// pass does (`take_sums`), on four lanes (AVX) or two, reading the particles at `offsets`
/// if given; as [`sweep_at`] gives them. The records are left zero, which is checked.
///
/// # Safety
/// The CPU runs AVX.
#[cfg(target_arch = "x86_64")]
unsafe fn sweep_rows(
    sc: &SpineContacts,
    cfg: &Configuration<Space2>,
    pairs: &[(u32, u32)],
    offsets: Option<&[[u32; 2]]>,
    four: bool,
    observed: bool,
) -> Vec<u64> {
    use super::{take_sums, Rows, SumRecord, Swept};
    let n = sc.packed.len();
    let mut records = vec![SumRecord::default(); n];
    let mut contacts = ContactList::new();
    let slots = if observed {
        contacts.slots(pairs.len())
    } else {
        &mut []
    };
    let mut sink = Rows {
        records: &mut records,
        slots,
        swept: Swept::new(glam::DMat2::ZERO),
    };
    let k = 1.3;
    // SAFETY: every pair names particles of `sc.packed` (and `offsets` are theirs), with a
    // slot for each when observed; AVX is the caller's promise.
    unsafe {
        match (four, observed) {
            (true, true) => {
                sc.dispatch_avx_with::<_, true, true>(cfg, pairs, offsets, k, &mut sink)
            }
            (true, false) => {
                sc.dispatch_avx_with::<_, false, true>(cfg, pairs, offsets, k, &mut sink)
            }
            (false, true) => sc.dispatch_at_with::<crate::lanes::F2, _, true, true>(
                cfg, pairs, offsets, k, &mut sink,
            ),
            (false, false) => sc.dispatch_at_with::<crate::lanes::F2, _, false, true>(
                cfg, pairs, offsets, k, &mut sink,
            ),
        }
    }
    let swept = sink.swept;
    contacts.commit(swept.found);
    let (mut force, mut torque) = (vec![DVec2::NAN; n], vec![f64::NAN; n]);
    take_sums(&mut records, &mut force, &mut torque);
    assert!(records
        .iter()
        .all(|r| r.0.iter().all(|&x| x.to_bits() == 0)));
    swept_bits((force, torque), &contacts, &swept)
}

/// The records of the one-thread pass, on four lanes and on two, with the list's offsets and
/// without, give bitwise the sweep of separate force and torque sums ([`super::Sink`], how
/// the pass summed before): forces, torques, contacts, energy, virial and deepest overlap,
/// for disks and spherocylinders, on a particle count that is not a multiple of four (the
/// records are copied out four at a time) and on pair counts of every remainder by four.
#[cfg(target_arch = "x86_64")]
#[test]
fn records_and_offsets_sum_bitwise_as_separate_sums() {
    if !std::is_x86_feature_detected!("avx") {
        eprintln!("no AVX on this CPU: only the two-lane path runs");
        return;
    }
    let bidisperse = |k: usize| if k % 2 == 0 { 1.0 } else { 1.4 };
    let many = |k: usize| 0.8 + 0.01 * k as f64;
    type Case<'a> = (f64, &'a dyn Fn(usize) -> f64);
    let cases: [Case; 4] = [
        (0.0, &bidisperse),
        (0.001, &bidisperse),
        (0.7, &bidisperse),
        (0.5, &many),
    ];
    for (seed, &(alpha, diameter)) in cases.iter().enumerate() {
        let geom = SimBox::<Space2> {
            sides: DVec2::splat(18.0),
            deformation: Deformation::SimpleShear { strain_rate: 1.0 },
        }
        .geometry(0.37);
        let world = world(301, alpha, &geom, 40 + seed as u64, diameter);
        let bodies = Bodies::<Space2>::from_world::<Spherocylinder>(&world).unwrap();
        let mut list = NeighborList::<Space2>::new(0.3);
        list.update(&bodies, &geom, 0.0);
        let cfg = Configuration {
            kin: &bodies.kin,
            bodies: &bodies,
            geometry: &geom,
        };
        let mut sc = SpineContacts::new();
        sc.init(&world).unwrap();
        sc.pack(&cfg);
        let near = list.near();
        let (all, offsets) = (near.pairs, near.offsets.unwrap());
        assert!(all.len() > 100, "{} pairs", all.len());
        for cut in 0..4 {
            let (pairs, at) = (&all[..all.len() - cut], &offsets[..all.len() - cut]);
            for observed in [false, true] {
                // SAFETY: AVX was detected above.
                let oracle = unsafe { sweep_at(&sc, &cfg, pairs, false, observed) };
                for four in [false, true] {
                    for offsets in [None, Some(at)] {
                        let rows = unsafe { sweep_rows(&sc, &cfg, pairs, offsets, four, observed) };
                        assert!(
                            rows == oracle,
                            "alpha {alpha}, {} pairs, four lanes {four}, offsets {}, observed {observed}",
                            pairs.len(),
                            offsets.is_some()
                        );
                    }
                }
            }
        }
    }
}

/// The near list keeps `[8 i, 8 j]` of each of its pairs, made again with them at every
/// refresh and rebuild; other lists keep none. A list that does not vouch for its indices
/// has its offsets ignored (its indices are checked, and a bad one is an error), as are
/// offsets that are not as many as the pairs; a pass after an error sums afresh.
#[test]
fn near_list_offsets_are_its_pairs_and_checked_lists_ignore_them() {
    use crate::broadphase::Candidates;
    let (world, bodies, geom, mut list) = packing(0.5, 64, 0.8, 7);
    assert!(list.near().offsets.is_none(), "the Verlet list keeps none");
    let n = bodies.len();
    let check = |list: &NeighborList<Space2>| {
        let near = list.near();
        let offsets = near.offsets.expect("the near list keeps offsets");
        assert_eq!(offsets.len(), near.pairs.len());
        for (&(i, j), &[a, b]) in near.pairs.iter().zip(offsets) {
            assert_eq!((a, b), (8 * i, 8 * j));
        }
        assert!(!near.pairs.is_empty());
    };
    list.update(&bodies, &geom, 0.0);
    check(&list);
    assert!(Candidates::from(list.near().pairs).offsets.is_none());
    // A rebuild for other particles: other pairs, their offsets; and back.
    let (_, other, other_geom, _) = packing(0.5, 64, 0.8, 8);
    for (bodies, geom) in [(&other, &other_geom), (&bodies, &geom)] {
        let before = list.near().pairs.to_vec();
        list.invalidate();
        list.update(bodies, geom, 0.0);
        assert_ne!(list.near().pairs, &before[..]);
        check(&list);
    }

    let cfg = Configuration {
        kin: &bodies.kin,
        bodies: &bodies,
        geometry: &geom,
    };
    let mut p = pipeline(&world);
    let (mut contacts, mut acc) = (ContactList::new(), Accumulators::default());
    let bad = vec![(0u32, 1u32), (2, n as u32)];
    let bad_offsets: Vec<[u32; 2]> = bad.iter().map(|&(i, j)| [8 * i, 8 * j]).collect();
    for below in [None, Some(n + 1)] {
        let candidates = Candidates {
            pairs: &bad,
            index: None,
            below,
            offsets: Some(&bad_offsets),
            version: None,
        };
        let got = p.evaluate_for(&cfg, candidates, &mut contacts, &mut acc, Outputs::FORCES);
        assert!(
            matches!(got, Err(SimError::Config(_))),
            "{below:?}: {got:?}"
        );
    }
    let mut sums = |candidates: Candidates| {
        p.evaluate_for(&cfg, candidates, &mut contacts, &mut acc, Outputs::FORCES)
            .unwrap();
        let b: Vec<u64> = acc.force.iter().flat_map(|&f| bits(f)).collect();
        (
            b,
            acc.torque.iter().map(|t| t.to_bits()).collect::<Vec<_>>(),
        )
    };
    let near = list.near();
    let with = sums(near);
    let short = &near.offsets.unwrap()[1..];
    let mismatched = sums(Candidates {
        offsets: Some(short),
        ..near
    });
    let plain = sums(near.pairs.into());
    assert_eq!(with, plain);
    assert_eq!(mismatched, plain);
}

/// One sweep over `pairs` as [`sweep_rows`] with the list's offsets, reading the pair
/// constants from a [`PairTable`](super::super::pair_lanes::PairTable) of the pairs when
/// `table`, finding the deepest overlap if `deepest` (always when observed).
///
/// # Safety
/// The CPU runs AVX when `four`.
#[cfg(target_arch = "x86_64")]
unsafe fn sweep_table(
    sc: &SpineContacts,
    cfg: &Configuration<Space2>,
    pairs: &[(u32, u32)],
    offsets: &[[u32; 2]],
    (four, observed, deepest, table): (bool, bool, bool, bool),
) -> Vec<u64> {
    use super::super::pair_lanes::PairTable;
    use super::{take_sums, Rows, SumRecord, Swept};
    use crate::lanes::F2;
    let n = sc.packed.len();
    let mut consts = PairTable::default();
    consts.extend(&sc.packed, !sc.disks, pairs);
    let consts = table.then(|| consts.view());
    let offsets = Some(offsets);
    let mut records = vec![SumRecord::default(); n];
    let mut contacts = ContactList::new();
    let slots = if observed {
        contacts.slots(pairs.len())
    } else {
        &mut []
    };
    let mut sink = Rows {
        records: &mut records,
        slots,
        swept: Swept::new(glam::DMat2::ZERO),
    };
    let k = 1.3;
    let s = &mut sink;
    // SAFETY: every pair names particles of `sc.packed` (and `offsets` are theirs), with a
    // slot for each when observed; AVX is the caller's promise.
    unsafe {
        match (four, observed, deepest) {
            (true, true, _) => {
                sc.dispatch_avx_table::<_, true, true>(cfg, pairs, offsets, consts, k, s)
            }
            (true, false, true) => {
                sc.dispatch_avx_table::<_, false, true>(cfg, pairs, offsets, consts, k, s)
            }
            (true, false, false) => {
                sc.dispatch_avx_table::<_, false, false>(cfg, pairs, offsets, consts, k, s)
            }
            (false, true, _) => {
                sc.dispatch_at_table::<F2, _, true, true>(cfg, pairs, offsets, consts, k, s)
            }
            (false, false, true) => {
                sc.dispatch_at_table::<F2, _, false, true>(cfg, pairs, offsets, consts, k, s)
            }
            (false, false, false) => {
                sc.dispatch_at_table::<F2, _, false, false>(cfg, pairs, offsets, consts, k, s)
            }
        }
    }
    let swept = sink.swept;
    contacts.commit(swept.found);
    let (mut force, mut torque) = (vec![DVec2::NAN; n], vec![f64::NAN; n]);
    take_sums(&mut records, &mut force, &mut torque);
    let mut b = swept_bits((force, torque), &contacts, &swept);
    b.push(swept.deepest.1 as u64);
    b
}

/// The pair constants read from a table of the list's pairs give bitwise what the kernel
/// forms from the two diameters: forces, torques, contacts, energy, virial, the deepest
/// overlap and its pair, on four lanes and two, observed or not, with the deepest overlap
/// or without, for disks and spherocylinders of two sizes and of many (more than the
/// scalar routine's table of size classes holds), on pair counts of every remainder by
/// four; and a table that is not the pairs' (one pair short) is refused.
#[cfg(target_arch = "x86_64")]
#[test]
fn pair_tables_give_the_bits_of_the_diameters() {
    let avx = std::is_x86_feature_detected!("avx");
    let bidisperse = |k: usize| if k % 2 == 0 { 1.0 } else { 1.4 };
    let many = |k: usize| 0.8 + 0.01 * k as f64;
    type Case<'a> = (f64, &'a dyn Fn(usize) -> f64);
    let cases: [Case; 5] = [
        (0.0, &bidisperse),
        (0.0, &many),
        (0.001, &bidisperse),
        (0.7, &bidisperse),
        (0.5, &many),
    ];
    for (seed, &(alpha, diameter)) in cases.iter().enumerate() {
        let geom = SimBox::<Space2> {
            sides: DVec2::splat(18.0),
            deformation: Deformation::SimpleShear { strain_rate: 1.0 },
        }
        .geometry(0.37);
        let world = world(301, alpha, &geom, 70 + seed as u64, diameter);
        let bodies = Bodies::<Space2>::from_world::<Spherocylinder>(&world).unwrap();
        let mut list = NeighborList::<Space2>::new(0.3);
        list.update(&bodies, &geom, 0.0);
        let cfg = Configuration {
            kin: &bodies.kin,
            bodies: &bodies,
            geometry: &geom,
        };
        let mut sc = SpineContacts::new();
        sc.init(&world).unwrap();
        sc.pack(&cfg);
        let near = list.near();
        let (all, offsets) = (near.pairs, near.offsets.unwrap());
        assert!(all.len() > 100, "{} pairs", all.len());
        let mut touching = 0;
        for cut in 0..4 {
            let (pairs, at) = (&all[..all.len() - cut], &offsets[..all.len() - cut]);
            for four in [false, true].into_iter().filter(|&f| !f || avx) {
                for observed in [false, true] {
                    for deepest in [false, true] {
                        let case = (four, observed, deepest, false);
                        // SAFETY: AVX was detected when `four`.
                        let formed = unsafe { sweep_table(&sc, &cfg, pairs, at, case) };
                        let case = (four, observed, deepest, true);
                        let read = unsafe { sweep_table(&sc, &cfg, pairs, at, case) };
                        assert!(
                            read == formed,
                            "alpha {alpha}, {} pairs, four lanes {four}, observed {observed}, deepest {deepest}",
                            pairs.len()
                        );
                        touching += formed.iter().filter(|&&b| b != 0).count();
                    }
                }
            }
        }
        assert!(touching > 0);
        // A table of other pairs is refused before any is read.
        let short = std::panic::catch_unwind(|| {
            let mut consts = super::super::pair_lanes::PairTable::default();
            consts.extend(&sc.packed, !sc.disks, &all[1..]);
            let mut records = vec![super::SumRecord::default(); sc.packed.len()];
            let mut sink = super::Rows {
                records: &mut records,
                slots: &mut [],
                swept: super::Swept::new(glam::DMat2::ZERO),
            };
            // SAFETY: as in `sweep_table`; the table's length is checked.
            unsafe {
                sc.dispatch_with::<_, false, false>(
                    &cfg,
                    all,
                    Some(offsets),
                    Some(consts.view()),
                    1.0,
                    &mut sink,
                )
            }
        });
        assert!(short.is_err(), "a table one pair short was read");
    }
}

/// The near list's version names one refresh: a new one at every refresh (and rebuild),
/// the same for a clone of the list (the same pairs), none for other lists; the one-thread
/// pass keeps the pair constants of a version and makes them again for another, so a pass
/// that goes from one list to another and back sums bitwise as a pass that never saw the
/// others.
#[test]
fn near_list_versions_name_their_pairs() {
    use crate::broadphase::Candidates;
    let (world, bodies, geom, mut wide) = packing(0.5, 96, 0.85, 3);
    wide.update(&bodies, &geom, 0.0);
    let mut narrow = NeighborList::<Space2>::new(0.05);
    narrow.update(&bodies, &geom, 0.0);
    let (vw, vn) = (wide.near().version, narrow.near().version);
    assert!(vw.is_some() && vn.is_some() && vw != vn);
    assert_ne!(wide.near().pairs, narrow.near().pairs);
    assert_eq!(wide.clone().near().version, vw);
    assert_eq!(Candidates::from(wide.near().pairs).version, None);
    let cfg = Configuration {
        kin: &bodies.kin,
        bodies: &bodies,
        geometry: &geom,
    };
    let sums = |p: &mut ForcePipeline<Space2>, c: Candidates| {
        let (mut contacts, mut acc) = (ContactList::new(), Accumulators::default());
        p.evaluate_for(&cfg, c, &mut contacts, &mut acc, Outputs::FORCES)
            .unwrap();
        let f: Vec<u64> = acc.force.iter().flat_map(|&f| bits(f)).collect();
        (
            f,
            acc.torque.iter().map(|t| t.to_bits()).collect::<Vec<_>>(),
        )
    };
    let mut kept = pipeline(&world);
    let mut seen = vec![vw, vn];
    for step in 0..5 {
        let list = if step % 2 == 0 {
            &mut wide
        } else {
            &mut narrow
        };
        if step == 4 {
            // A refresh of the same pairs: a new version all the same.
            list.invalidate();
            list.update(&bodies, &geom, 0.0);
            let v = list.near().version;
            assert!(v.is_some() && !seen.contains(&v), "version {v:?} again");
            seen.push(v);
        }
        let got = sums(&mut kept, list.near());
        let mut fresh = pipeline(&world);
        assert_eq!(
            got,
            sums(&mut fresh, list.near().pairs.into()),
            "step {step}"
        );
    }
}

/// Disks' contact torques are exactly zero, in the fused pass (observed or not, on the list
/// with its offsets and table or without) and in the general pipeline, while their forces
/// are the general pipeline's and the contacts keep their arms; spherocylinders' torques
/// are not zero.
#[test]
fn disk_contact_torques_are_exactly_zero() {
    use crate::forces::Narrowphase;
    for alpha in [0.0, 0.3] {
        let (world, bodies, geom, mut list) = packing(alpha, 200, 0.85, 11);
        list.update(&bodies, &geom, 0.0);
        let cfg = Configuration {
            kin: &bodies.kin,
            bodies: &bodies,
            geometry: &geom,
        };
        let mut p = pipeline(&world);
        let (mut general, mut c_general) = (Accumulators::default(), ContactList::new());
        p.evaluate_general(&cfg, list.near().pairs, &mut c_general, &mut general)
            .unwrap();
        assert!(c_general.len() > 100, "{} contacts", c_general.len());
        let mut sc = SpineContacts::new();
        sc.init(&world).unwrap();
        assert_eq!(sc.central(), alpha == 0.0);
        if alpha == 0.0 {
            assert!(general.torque.iter().all(|t| t.to_bits() == 0));
            assert!(c_general.iter().all(|c| c.arm_i.length() > 0.0));
        } else {
            assert!(general.torque.iter().filter(|t| t.abs() > 1e-6).count() > 50);
        }
        for candidates in [list.near(), list.near().pairs.into()] {
            for outputs in [Outputs::ALL, Outputs::FORCES, Outputs::SUMS] {
                let (mut fused, mut c_fused) = (Accumulators::default(), ContactList::new());
                fused.torque = vec![f64::NAN; bodies.len()];
                p.evaluate_for(&cfg, candidates, &mut c_fused, &mut fused, outputs)
                    .unwrap();
                for k in 0..bodies.len() {
                    assert_eq!(bits(fused.force[k]), bits(general.force[k]), "force {k}");
                    assert_eq!(fused.torque[k].to_bits(), general.torque[k].to_bits());
                }
                if outputs.contacts {
                    assert_eq!(c_fused.len(), c_general.len());
                    for (a, b) in c_fused.iter().zip(c_general.iter()) {
                        assert_eq!(bits(a.arm_i), bits(b.arm_i));
                        assert_eq!(bits(a.arm_j), bits(b.arm_j));
                    }
                }
            }
        }
    }
}
