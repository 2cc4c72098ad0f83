//! The inertial model's pipeline after the narrowphase, in 3D on lanes: harmonic repulsion,
//! contact damping, the per-particle sums, energy and virial in one sweep over the contacts.
//!
//! Each contact's pair force, its two torques, its energy and its virial dyad depend on that
//! contact alone, so they are computed several contacts at a time (four AVX lanes, two SSE2
//! lanes elsewhere), with the same operations in the same order as the general pipeline's
//! laws and sums (glam's formulas; no fused multiply-add). Only the additions into the
//! per-particle sums, the energy and the virial depend on the order: they are made one contact
//! after the other, in contact order, as the general pipeline makes them. So every pair
//! force, sum, energy and virial is bitwise the general pipeline's.

use super::{Accumulators, Configuration};
use crate::contact::Contact;
#[cfg(target_arch = "x86_64")]
use crate::lanes::F4;
use crate::lanes::{Lanes, F2, V3};
use crate::sim_box::Flow;
use crate::space::Space3;
use crate::system::{Deepest, Totals};
use glam::{DMat3, DVec3};

/// Each component's lanes.
#[inline(always)]
fn components<L: Lanes>(v: V3<L>) -> [[f64; 4]; 3] {
    [split(v.x), split(v.y), split(v.z)]
}

/// The lanes of `v` (zero past `L::N`).
#[inline(always)]
fn split<L: Lanes>(v: L) -> [f64; 4] {
    let mut out = [0.0; 4];
    for (l, o) in out.iter_mut().enumerate().take(L::N) {
        *o = v.lane(l);
    }
    out
}

#[inline(always)]
fn at(v: &[[f64; 4]; 3], l: usize) -> DVec3 {
    DVec3::new(v[0][l], v[1][l], v[2][l])
}

/// `Geometry::shift_velocity` of `shift` on lanes: the host flow's velocity at the lattice
/// vector, the same operations lane by lane (so the same bits, the zeros included).
#[inline(always)]
fn shift_velocity<L: Lanes>(flow: Flow, shift: V3<L>) -> V3<L> {
    let zero = L::zero();
    match flow {
        Flow::None => V3 {
            x: zero,
            y: zero,
            z: zero,
        },
        Flow::Simple(rate) => V3 {
            x: L::splat(rate) * shift.y,
            y: zero,
            z: zero,
        },
        // `0.5 * rate * r` is `(0.5 rate) r`.
        Flow::Pure(rate) => V3 {
            x: L::splat(0.5 * rate) * shift.x,
            y: L::splat(-0.5 * rate) * shift.y,
            z: zero,
        },
    }
}

/// [`HarmonicRepulsion`](super::HarmonicRepulsion) of stiffness `k_e`, then
/// [`ContactDamping`](crate::damping::ContactDamping) of coefficient `k_d`, then the sums of
/// [`ForcePipeline::evaluate_general`](super::ForcePipeline::evaluate_general) and its deepest
/// contact: the same numbers to the last bit. Energy and virial only if `totals` (else they
/// are left zero, and [`ForcePipeline::complete_totals`](super::ForcePipeline::complete_totals)
/// makes them from the contacts later, bitwise these). Every
/// contact's force must be zero on entry (as the narrowphase leaves it) and `acc` zeroed (as
/// `Accumulators::reset` leaves it).
pub(crate) fn harmonic_damping_sums(
    cfg: &Configuration<Space3>,
    k_e: f64,
    k_d: f64,
    contacts: &mut [Contact<Space3>],
    acc: &mut Accumulators<Space3>,
    totals: bool,
) {
    #[cfg(target_arch = "x86_64")]
    if crate::lanes::avx() {
        // SAFETY: the CPU runs AVX.
        unsafe { sums_avx(cfg, k_e, k_d, contacts, acc, totals) };
        return;
    }
    sums_at::<F2>(cfg, k_e, k_d, contacts, acc, totals)
}

/// [`sums_at`] on four lanes, compiled for AVX.
///
/// # Safety
/// The CPU runs AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn sums_avx(
    cfg: &Configuration<Space3>,
    k_e: f64,
    k_d: f64,
    contacts: &mut [Contact<Space3>],
    acc: &mut Accumulators<Space3>,
    totals: bool,
) {
    sums_at::<F4>(cfg, k_e, k_d, contacts, acc, totals)
}

/// The lanes of the vectors at `v(l)`, `x` and `y` loaded together.
///
/// # Safety
/// Every `v(l)` points to a vector.
#[inline(always)]
unsafe fn gather3<L: Lanes>(v: impl Fn(usize) -> *const DVec3) -> V3<L> {
    // SAFETY: `DVec3` is `#[repr(C)]` `x, y, z`: two adjacent numbers at each `v(l)`.
    let (x, y) = unsafe { L::load_pairs(|l| v(l).cast::<f64>()) };
    V3 {
        x,
        y,
        z: L::from_fn(|l| unsafe { (*v(l)).z }),
    }
}

/// [`harmonic_damping_sums`] on lanes `L`.
#[inline(always)]
fn sums_at<L: Lanes>(
    cfg: &Configuration<Space3>,
    k_e: f64,
    k_d: f64,
    contacts: &mut [Contact<Space3>],
    acc: &mut Accumulators<Space3>,
    totals: bool,
) {
    let law = Law::<L>::new(cfg, k_e, k_d);
    let n = contacts.len();
    // Every particle a contact names, checked once: the sweep reads and sums unchecked.
    let below = contacts.iter().fold(0, |m: u32, c| m.max(c.i).max(c.j)) as usize;
    assert!(
        n == 0
            || (below < acc.force.len()
                && below < acc.torque.len()
                && below < law.vel.len()
                && below < law.omega.len())
    );
    let mut sums = Sums::new(acc);
    let mut t = Terms::default();
    let base = contacts.as_mut_ptr();
    for start in (0..n).step_by(L::N) {
        let used = L::N.min(n - start);
        // SAFETY (here and below): `start + l.min(used - 1) < n`.
        let c = |l: usize| unsafe { &*base.add(start + l.min(used - 1)) };
        // The lanes' contacts and particles, each looked up once.
        let ij: [(usize, usize); 4] = std::array::from_fn(|l| (c(l).i as usize, c(l).j as usize));
        // SAFETY: pointers to the contacts' vectors.
        let (grad, arm_i, arm_j, shift) = unsafe {
            (
                gather3::<L>(|l| &c(l).grad),
                gather3::<L>(|l| &c(l).arm_i),
                gather3::<L>(|l| &c(l).arm_j),
                gather3::<L>(|l| &c(l).shift),
            )
        };
        // SAFETY: every index is below the velocities' lengths (checked above).
        unsafe {
            law.terms(
                L::from_fn(|l| c(l).xi),
                grad,
                arm_i,
                arm_j,
                shift,
                |l| ij[l],
                totals,
                &mut t,
            )
        };
        // In contact order, as the general pipeline adds them.
        for (l, &(i, j)) in ij.iter().enumerate().take(used) {
            // SAFETY: `start + l < n`; the indices are below the sums' lengths.
            unsafe { (*base.add(start + l)).force = sums.add(&t, l, i, j, totals) };
        }
    }
    sums.finish(totals);
}

/// The two laws of the inertial model on lanes, for one configuration.
pub(crate) struct Law<'a, L> {
    vel: &'a [DVec3],
    omega: &'a [DVec3],
    flow: Flow,
    ke: L,
    kd: L,
    // `0.5 * k_e * overlap * overlap` is `((0.5 k_e) overlap) overlap`.
    half_ke: L,
}

/// One contact per lane: its pair force, the two torques, the overlap, and (if the totals
/// are made) the virial dyad by columns and the energy, each component's lanes in an array.
#[derive(Default)]
pub(crate) struct Terms {
    force: [[f64; 4]; 3],
    torque_i: [[f64; 4]; 3],
    torque_j: [[f64; 4]; 3],
    overlap: [f64; 4],
    dyad: [[[f64; 4]; 3]; 3],
    energy: [f64; 4],
}

impl<'a, L: Lanes> Law<'a, L> {
    /// [`HarmonicRepulsion`](super::HarmonicRepulsion) of stiffness `k_e` and
    /// [`ContactDamping`](crate::damping::ContactDamping) of coefficient `k_d` in `cfg`.
    #[inline(always)]
    pub(crate) fn new(cfg: &'a Configuration<Space3>, k_e: f64, k_d: f64) -> Self {
        Law {
            vel: &cfg.kin.vel,
            omega: &cfg.kin.omega,
            flow: cfg.geometry.flow,
            ke: L::splat(k_e),
            kd: L::splat(k_d),
            half_ke: L::splat(0.5 * k_e),
        }
    }

    /// The terms of the contacts in the lanes (`xi`, `grad`, the arms and the shift of
    /// each; `pair(l)` its particles) into `t`, with the general pipeline's operations: the
    /// harmonic force added to zero, then the damping subtracted, then the torques and (if
    /// `totals`) the dyad and the energy.
    ///
    /// # Safety
    /// Every index `pair(l)` gives is below the lengths of the velocities.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(crate) unsafe fn terms(
        &self,
        xi: L,
        grad: V3<L>,
        arm_i: V3<L>,
        arm_j: V3<L>,
        shift: V3<L>,
        pair: impl Fn(usize) -> (usize, usize),
        totals: bool,
        t: &mut Terms,
    ) {
        let (one, zero) = (L::splat(1.0), L::zero());
        // HarmonicRepulsion: `force += grad (k_e (1 - xi))` onto the zero the contact holds.
        let overlap = one - xi;
        let force = V3 {
            x: zero,
            y: zero,
            z: zero,
        }
        .add(grad.scale(self.ke * overlap));
        // ContactDamping: the contact-point velocities, j's image moving with the flow
        // difference over the shift.
        let (vel, omega) = (self.vel.as_ptr(), self.omega.as_ptr());
        // SAFETY: the caller's promise.
        let (vi, wi, vj, wj) = unsafe {
            (
                gather3::<L>(|l| vel.add(pair(l).0)),
                gather3::<L>(|l| omega.add(pair(l).0)),
                gather3::<L>(|l| vel.add(pair(l).1)),
                gather3::<L>(|l| omega.add(pair(l).1)),
            )
        };
        let at_i = vi.add(wi.cross(arm_i));
        let at_j = vj
            .add(wj.cross(arm_j))
            .sub(shift_velocity(self.flow, shift));
        let force = force.sub(at_i.sub(at_j).scale(self.kd));
        // The sums' terms: torques `s x F` and the dyad `(r_i - r_j) F^T` by columns.
        t.torque_i = components(arm_i.cross(force));
        t.torque_j = components(arm_j.cross(force));
        t.force = components(force);
        t.overlap = split(overlap);
        if totals {
            let sep = arm_j.sub(arm_i);
            t.dyad = [
                components(sep.scale(force.x)),
                components(sep.scale(force.y)),
                components(sep.scale(force.z)),
            ];
            t.energy = split(self.half_ke * overlap * overlap);
        }
    }
}

/// The per-particle sums, virial, energy and deepest contact being made, one contact after
/// the other.
pub(crate) struct Sums<'a> {
    acc: &'a mut Accumulators<Space3>,
    virial: DMat3,
    harmonic: f64,
    deepest: Option<Deepest>,
}

impl<'a> Sums<'a> {
    /// Sums into `acc` (zeroed, as `Accumulators::reset` leaves it).
    #[inline(always)]
    pub(crate) fn new(acc: &'a mut Accumulators<Space3>) -> Self {
        let virial = acc.totals.virial;
        Sums {
            acc,
            virial,
            harmonic: 0.0,
            deepest: None,
        }
    }

    /// Adds the contact of lane `l` between `i` and `j`, as the general pipeline adds it
    /// (the virial and energy only if `totals`), and keeps the deepest as [`deepest`] picks
    /// it (the last of equals); returns its pair force.
    ///
    /// # Safety
    /// `i` and `j` are below the lengths of the sums.
    #[inline(always)]
    pub(crate) unsafe fn add(
        &mut self,
        t: &Terms,
        l: usize,
        i: usize,
        j: usize,
        totals: bool,
    ) -> DVec3 {
        let f = at(&t.force, l);
        let (force, torque) = (self.acc.force.as_mut_ptr(), self.acc.torque.as_mut_ptr());
        // SAFETY: the caller's promise.
        unsafe {
            *force.add(i) += f;
            *force.add(j) -= f;
            *torque.add(i) += at(&t.torque_i, l);
            *torque.add(j) -= at(&t.torque_j, l);
        }
        if totals {
            self.virial +=
                DMat3::from_cols(at(&t.dyad[0], l), at(&t.dyad[1], l), at(&t.dyad[2], l));
            self.harmonic += t.energy[l];
        }
        // `deepest`'s `max_by` of `1 - xi` under `total_cmp`: a later contact replaces an
        // equal one.
        let overlap = t.overlap[l];
        if self
            .deepest
            .is_none_or(|d| overlap.total_cmp(&d.overlap).is_ge())
        {
            self.deepest = Some(Deepest {
                overlap,
                i: i as u32,
                j: j as u32,
            });
        }
        f
    }

    /// Energy, virial (zero unless `totals`) and the deepest contact into the sums.
    #[inline(always)]
    pub(crate) fn finish(self, totals: bool) {
        let (energy, virial) = if totals {
            // The general pipeline's energy: each law's added to 0 in order (damping's is 0).
            let mut energy = 0.0;
            energy += self.harmonic;
            energy += 0.0;
            (energy, self.virial)
        } else {
            (0.0, self.acc.totals.virial)
        };
        self.acc.totals = Totals {
            energy,
            virial,
            deepest: self.deepest,
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bodies::{Bodies, Kinematics};
    use crate::components::Species;
    use crate::damping::ContactDamping;
    use crate::forces::{deepest, HarmonicRepulsion, PairLaw};
    use crate::particle_lanes::tests::uniform;
    use crate::sim_box::{Deformation, SimBox};
    use crate::space::Space;

    /// Random contacts among random bodies in a sheared box (some across the sheared boundary,
    /// some equally deep): the lane sweep is bitwise the two laws applied one after the other
    /// and the general pipeline's sums, for every count up to a few lane widths.
    #[test]
    fn lanes_are_bitwise_the_general_pipeline() {
        let mut u = uniform(0xfeed);
        let mut v3 = |s: f64| DVec3::new(u() - 0.5, u() - 0.5, u() - 0.5) * s;
        let n = 20;
        let bodies = Bodies::<Space3> {
            kin: Kinematics {
                pos: (0..n).map(|_| v3(8.0)).collect(),
                orient: vec![Default::default(); n],
                vel: (0..n).map(|_| v3(0.1)).collect(),
                omega: (0..n).map(|_| v3(0.3)).collect(),
            },
            species: vec![Species::Small; n],
            reach: vec![0.6; n],
            measure: vec![1.0; n],
            spines: Vec::new(),
        };
        // Every flow, so every form of the shift velocity.
        let deformations = [
            Deformation::SimpleShear { strain_rate: 0.03 },
            Deformation::Still,
            Deformation::PureShear { strain_rate: 0.03 },
        ];
        for (deformation, count) in deformations
            .into_iter()
            .flat_map(|d| (0..12).chain([37]).map(move |c| (d, c)))
        {
            let geom = SimBox::<Space3> {
                sides: DVec3::splat(8.0),
                deformation,
            }
            .geometry(0.37);
            let cfg = Configuration {
                kin: &bodies.kin,
                bodies: &bodies,
                geometry: &geom,
            };
            let mut contacts: Vec<Contact<Space3>> = (0..count)
                .map(|k| {
                    let i = (k * 7) % n;
                    let j = (i + 1 + (k * 3) % (n - 1)) % n;
                    let arm_i = v3(1.0);
                    let shift = [
                        DVec3::ZERO,
                        DVec3::new(8.0, -8.0, 0.0),
                        DVec3::new(-3.0, 8.0, 8.0),
                    ][k % 3];
                    Contact {
                        i: i as u32,
                        j: j as u32,
                        // Two pairs of equally deep contacts: the deepest is the last of equals.
                        xi: if k % 5 == 1 {
                            0.75
                        } else {
                            0.7 + 0.3 * v3(1.0).x.abs()
                        },
                        grad: v3(2.0),
                        normal: v3(1.0),
                        arm_i,
                        arm_j: arm_i + v3(1.0),
                        shift,
                        aux: 0.5,
                        force: DVec3::ZERO,
                    }
                })
                .collect();
            // The general pipeline: the laws in turn, then the sums.
            let mut expect = contacts.clone();
            let mut energy = 0.0;
            energy +=
                PairLaw::<Space3>::apply(&HarmonicRepulsion { stiffness: 1.3 }, &cfg, &mut expect);
            energy += PairLaw::<Space3>::apply(&ContactDamping { k_d: 0.45 }, &cfg, &mut expect);
            let mut want = Accumulators::<Space3>::default();
            want.reset(n);
            let mut virial = want.totals.virial;
            for c in &expect {
                let (i, j) = (c.i as usize, c.j as usize);
                want.force[i] += c.force;
                want.force[j] -= c.force;
                want.torque[i] += Space3::cross(c.arm_i, c.force);
                want.torque[j] -= Space3::cross(c.arm_j, c.force);
                virial = Space3::tensor_add(virial, Space3::outer(c.separation(), c.force));
            }
            let mut got = Accumulators::<Space3>::default();
            got.reset(n);
            let fresh = contacts.clone();
            harmonic_damping_sums(&cfg, 1.3, 0.45, &mut contacts, &mut got, true);
            let bits = |v: &[DVec3]| {
                v.iter()
                    .flat_map(|v| v.to_array())
                    .map(f64::to_bits)
                    .collect::<Vec<_>>()
            };
            let forces = |c: &[Contact<Space3>]| c.iter().map(|c| c.force).collect::<Vec<_>>();
            assert_eq!(bits(&forces(&contacts)), bits(&forces(&expect)), "{count}");
            assert_eq!(bits(&got.force), bits(&want.force), "{count}");
            assert_eq!(bits(&got.torque), bits(&want.torque), "{count}");
            assert_eq!(got.totals.energy.to_bits(), energy.to_bits(), "{count}");
            let m = |t: DMat3| t.to_cols_array().map(f64::to_bits);
            assert_eq!(m(got.totals.virial), m(virial), "{count}");
            assert_eq!(got.totals.deepest, deepest(&expect), "{count}");
            // The two-lane sweep gives the same bits as the dispatched one.
            let mut two = Accumulators::<Space3>::default();
            two.reset(n);
            let mut again: Vec<Contact<Space3>> = expect
                .iter()
                .map(|c| Contact {
                    force: DVec3::ZERO,
                    ..*c
                })
                .collect();
            sums_at::<F2>(&cfg, 1.3, 0.45, &mut again, &mut two, true);
            assert_eq!(bits(&two.force), bits(&want.force), "{count}");
            assert_eq!(bits(&two.torque), bits(&want.torque), "{count}");
            assert_eq!(m(two.totals.virial), m(virial), "{count}");
            // Without the totals: the same forces, torques and deepest, energy and virial
            // zero and pending; made afterwards from the contacts, the same bits.
            let mut later = Accumulators::<Space3>::default();
            later.reset(n);
            let mut listed = fresh.clone();
            harmonic_damping_sums(&cfg, 1.3, 0.45, &mut listed, &mut later, false);
            assert_eq!(bits(&later.force), bits(&want.force), "{count}");
            assert_eq!(bits(&later.torque), bits(&want.torque), "{count}");
            assert_eq!(later.totals.deepest, deepest(&expect), "{count}");
            assert_eq!(later.totals.energy.to_bits(), 0.0f64.to_bits());
            assert_eq!(m(later.totals.virial), m(DMat3::ZERO));
            later.totals_pending = true;
            let pipeline = crate::forces::ForcePipeline::<Space3> {
                narrowphase: Box::new(crate::narrowphase::ellipsoid_contacts::PerramWertheim::new()),
                laws: vec![
                    Box::new(HarmonicRepulsion { stiffness: 1.3 }),
                    Box::new(ContactDamping { k_d: 0.45 }),
                ],
            };
            let mut list = crate::contact::ContactList::new();
            for c in &listed {
                list.push(*c);
            }
            pipeline.complete_totals(&list, &mut later);
            assert!(!later.totals_pending);
            assert_eq!(later.totals.energy.to_bits(), energy.to_bits(), "{count}");
            assert_eq!(m(later.totals.virial), m(virial), "{count}");
        }
    }
}
