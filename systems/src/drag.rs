//! Mean-field (Durian) drag against the host flow, with the dissipative torque of the flow's
//! variation over the particle: the mobility that closes the overdamped 2D equations.
//!
//! With total elastic force `F_i` and torque `tau_i` and the overdamped balance
//! `F^dis + F = 0`, `tau^dis + tau = 0`:
//! `r_dot = v_host(r) + F / (k_d v_i)` and
//! `theta_dot = omega_host + C (E_xy cos 2 theta - E_xx sin 2 theta) + tau / (k_d v_i I_i)`,
//! which for simple shear is the paper's `-gammadot f(theta)`, `f = (1 - C cos 2 theta)/2`,
//! and for pure shear `-(gammadot/2) C sin 2 theta`.

use crate::bodies::KinematicsMut;
use crate::components::Spherocylinder;
use crate::error::SimError;
use crate::forces::{Accumulators, Configuration, Mobility, Records};
use crate::integrate::heun::{Corrected, Corrector, HeunSweeps, Predictor, Started};
use crate::par::{each, members, range, shared_out, split_mut};
#[cfg(target_arch = "x86_64")]
use crate::particle_lanes::drag_start4;
use crate::particle_lanes::DragCoefficients;
use crate::shapes::{shapes_in_order, Shape};
use crate::sim_box::{Flow, Geometry};
use crate::space::{Angle2, Space2};
use glam::DVec2;
use hecs::World;

/// Mean-field drag with coefficient `k_d` per unit area.
#[derive(Clone, Debug)]
pub struct MeanFieldDrag {
    /// Drag coefficient `k_d`.
    pub k_d: f64,
    inv_drag: Vec<f64>,
    inv_rot_drag: Vec<f64>,
    anisotropy: Vec<f64>,
}

impl MeanFieldDrag {
    /// Drag with coefficient `k_d`; [`Mobility::init`] reads the shapes.
    pub fn new(k_d: f64) -> Self {
        MeanFieldDrag {
            k_d,
            inv_drag: Vec::new(),
            inv_rot_drag: Vec::new(),
            anisotropy: Vec::new(),
        }
    }
}

impl Mobility<Space2> for MeanFieldDrag {
    fn name(&self) -> &'static str {
        "MeanFieldDrag"
    }

    fn init(&mut self, world: &World) -> Result<(), SimError> {
        let shapes = shapes_in_order::<Spherocylinder>(world);
        if shapes.is_empty() {
            return Err(SimError::Config(
                "MeanFieldDrag needs spherocylinder particles".into(),
            ));
        }
        self.inv_drag = shapes
            .iter()
            .map(|s| 1.0 / (self.k_d * s.measure()))
            .collect();
        self.inv_rot_drag = shapes
            .iter()
            .map(|s| 1.0 / (self.k_d * s.measure() * s.polar_moment_per_area()))
            .collect();
        self.anisotropy = shapes.iter().map(|s| s.moment_anisotropy()).collect();
        Ok(())
    }

    fn velocities(
        &self,
        cfg: &Configuration<Space2>,
        acc: &Accumulators<Space2>,
        vel: &mut [DVec2],
        omega: &mut [f64],
    ) {
        let n = vel.len().min(omega.len());
        if shared_out(n) {
            let m = members();
            let parts = split_mut(&mut vel[..n], m)
                .into_iter()
                .zip(split_mut(&mut omega[..n], m))
                .collect();
            each(parts, |t, (vel, omega)| {
                self.some(cfg, acc, range(n, t, m).start, vel, omega)
            });
        } else {
            self.some(cfg, acc, 0, &mut vel[..n], &mut omega[..n]);
        }
    }

    fn heun_sweeps(&self) -> Option<&dyn HeunSweeps<Space2>> {
        Some(self)
    }
}

impl HeunSweeps<Space2> for MeanFieldDrag {
    fn correct(&self, job: &Corrector<'_, Space2>, out: KinematicsMut<'_, Space2>) -> Corrected {
        crate::particle_lanes::heun_drag_correct(self.coefficients(), job, &mut [], None, out)
    }

    fn start_predicting(
        &self,
        cfg: &Configuration<Space2>,
        acc: &mut Accumulators<Space2>,
        vel: &mut [DVec2],
        omega: &mut [f64],
        job: &Predictor<'_, Space2>,
        end: &Geometry<Space2>,
        pos: &mut [DVec2],
        orient: &mut [Angle2],
        rates: (&mut [f64], &mut [f64]),
    ) -> Option<Started> {
        #[cfg(target_arch = "x86_64")]
        if crate::lanes::avx() && !shared_out(vel.len()) {
            let held = acc.records.held;
            let mut records = std::mem::take(&mut acc.records.rows);
            let rows = if held { &mut records[..] } else { &mut [] };
            let coefficients = self.coefficients();
            // SAFETY: the CPU runs AVX.
            let done = unsafe {
                crate::particle_lanes::drag_start_predict(
                    coefficients,
                    cfg,
                    acc,
                    rows,
                    vel,
                    omega,
                    job,
                    end,
                    pos,
                    orient,
                    rates,
                )
            };
            acc.records.rows = records;
            if done.is_some() && held {
                (acc.records.held, acc.records.zero) = (false, true);
            }
            if done.is_some() {
                return done;
            }
        }
        // The separate passes read the arrays.
        crate::particle_lanes::settle(acc);
        None
    }

    fn takes_records(&self) -> bool {
        // The four-lane corrector reads them; two lanes would take them out one at a time.
        crate::lanes::avx()
    }

    fn correct_taking(
        &self,
        job: &Corrector<'_, Space2>,
        sums: &mut Records,
        rates: Option<(&[f64], &[f64])>,
        out: KinematicsMut<'_, Space2>,
    ) -> Corrected {
        let records = if sums.held {
            &mut sums.rows[..]
        } else {
            &mut []
        };
        let coefficients = self.coefficients();
        let done = crate::particle_lanes::heun_drag_correct(coefficients, job, records, rates, out);
        if sums.held {
            (sums.held, sums.zero) = (false, true);
        }
        done
    }

    fn predict(
        &self,
        job: &Predictor<'_, Space2>,
        pos: &mut [DVec2],
        orient: &mut [Angle2],
    ) -> Option<f64> {
        crate::particle_lanes::heun_predict(job, pos, orient)
    }

    fn start(
        &self,
        cfg: &Configuration<Space2>,
        acc: &Accumulators<Space2>,
        vel: &mut [DVec2],
        omega: &mut [f64],
    ) -> bool {
        let n = vel.len().min(omega.len());
        if shared_out(n) {
            let m = members();
            let parts = split_mut(&mut vel[..n], m)
                .into_iter()
                .zip(split_mut(&mut omega[..n], m))
                .collect();
            // Each member checks the sums of its own particles.
            return each(parts, |t, (vel, omega)| {
                self.start_some(cfg, acc, range(n, t, m).start, vel, omega)
            })
            .into_iter()
            .all(|finite| finite);
        }
        self.start_some(cfg, acc, 0, &mut vel[..n], &mut omega[..n])
    }
}

impl MeanFieldDrag {
    /// Drag with these per-particle coefficients, as [`Mobility::init`] would set them.
    #[cfg(test)]
    pub(crate) fn with_coefficients(
        inv_drag: Vec<f64>,
        inv_rot_drag: Vec<f64>,
        anisotropy: Vec<f64>,
    ) -> Self {
        MeanFieldDrag {
            k_d: 1.0,
            inv_drag,
            inv_rot_drag,
            anisotropy,
        }
    }

    /// The per-particle coefficients, for the fused sweeps.
    fn coefficients(&self) -> DragCoefficients<'_> {
        DragCoefficients {
            inv_drag: &self.inv_drag,
            inv_rot_drag: &self.inv_rot_drag,
            anisotropy: &self.anisotropy,
        }
    }

    /// [`HeunSweeps::start`] of particles `from..from + vel.len()`: on four lanes where the
    /// CPU runs AVX (the last few by the drag's own loops), elsewhere the drag's loops and
    /// the finite check's own pass.
    fn start_some(
        &self,
        cfg: &Configuration<Space2>,
        acc: &Accumulators<Space2>,
        from: usize,
        vel: &mut [DVec2],
        omega: &mut [f64],
    ) -> bool {
        #[cfg(target_arch = "x86_64")]
        if crate::lanes::avx() {
            // SAFETY: the CPU runs AVX.
            return unsafe { self.start_avx(cfg, acc, from, vel, omega) };
        }
        self.some(cfg, acc, from, vel, omega);
        let to = from + vel.len();
        crate::particle_lanes::all_finite(&acc.force[from..to], &acc.torque[from..to])
    }

    /// [`Self::start_some`] on AVX.
    ///
    /// # Safety
    /// The CPU runs AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn start_avx(
        &self,
        cfg: &Configuration<Space2>,
        acc: &Accumulators<Space2>,
        from: usize,
        vel: &mut [DVec2],
        omega: &mut [f64],
    ) -> bool {
        let n = vel.len().min(omega.len());
        let bulk = n - n % 4;
        let (vel, vel_tail) = vel[..n].split_at_mut(bulk);
        let (omega, omega_tail) = omega[..n].split_at_mut(bulk);
        let coefficients = self.coefficients();
        // SAFETY: AVX, as this function is compiled for.
        let finite = unsafe { drag_start4(coefficients, cfg, acc, from, vel, omega) };
        let tail = from + bulk;
        self.some_at(cfg, acc, tail, vel_tail, omega_tail);
        let (force, torque) = (&acc.force[tail..from + n], &acc.torque[tail..from + n]);
        finite && crate::particle_lanes::all_finite(force, torque)
    }

    /// The velocities of particles `from..from + vel.len()`, compiled for AVX where the
    /// CPU runs it (as `particle_lanes::correct_flow`: the same operations, so the same bits,
    /// in fewer instructions).
    fn some(
        &self,
        cfg: &Configuration<Space2>,
        acc: &Accumulators<Space2>,
        from: usize,
        vel: &mut [DVec2],
        omega: &mut [f64],
    ) {
        #[cfg(target_arch = "x86_64")]
        if crate::lanes::avx() {
            // SAFETY: the CPU runs AVX.
            return unsafe { self.some_avx(cfg, acc, from, vel, omega) };
        }
        self.some_at(cfg, acc, from, vel, omega)
    }

    /// [`Self::some`] compiled for AVX.
    ///
    /// # Safety
    /// The CPU runs AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn some_avx(
        &self,
        cfg: &Configuration<Space2>,
        acc: &Accumulators<Space2>,
        from: usize,
        vel: &mut [DVec2],
        omega: &mut [f64],
    ) {
        self.some_at(cfg, acc, from, vel, omega)
    }

    /// The body of [`Self::some`].
    #[inline(always)]
    fn some_at(
        &self,
        cfg: &Configuration<Space2>,
        acc: &Accumulators<Space2>,
        from: usize,
        vel: &mut [DVec2],
        omega: &mut [f64],
    ) {
        let sums = (&acc.force[..], &acc.torque[..]);
        velocities_of(self.coefficients(), cfg, sums, from, vel, omega)
    }
}

/// The drag's velocities of particles `from..from + vel.len()` under the sums `force` and
/// `torque` (of every particle), with coefficients `drag`: the body of
/// [`MeanFieldDrag::velocities`].
#[inline(always)]
pub(crate) fn velocities_of(
    drag: DragCoefficients<'_>,
    cfg: &Configuration<Space2>,
    (force, torque): (&[DVec2], &[f64]),
    from: usize,
    vel: &mut [DVec2],
    omega: &mut [f64],
) {
    {
        let geom = cfg.geometry;
        let to = from + vel.len();
        let (pos, force, inv_drag) = (
            &cfg.kin.pos[from..to],
            &force[from..to],
            &drag.inv_drag[from..to],
        );
        // One loop per kind of flow, so that the loop body has no branch and vectorises;
        // each forms the host velocity exactly as `Geometry::flow_velocity` does.
        match geom.flow {
            Flow::None => translations(vel, pos, force, inv_drag, |_| DVec2::ZERO),
            Flow::Simple(rate) => {
                translations(vel, pos, force, inv_drag, |r| DVec2::new(rate * r.y, 0.0))
            }
            Flow::Pure(rate) => translations(vel, pos, force, inv_drag, |r| {
                DVec2::new(0.5 * rate * r.x, -0.5 * rate * r.y)
            }),
        }
        let (vorticity, exx, exy) = geom.plane_rates();
        for (((w, q), tau), (c, inv)) in omega
            .iter_mut()
            .zip(&cfg.kin.orient[from..to])
            .zip(&torque[from..to])
            .zip(
                drag.anisotropy[from..to]
                    .iter()
                    .zip(&drag.inv_rot_drag[from..to]),
            )
        {
            let u = q.axis;
            let cos2 = u.x * u.x - u.y * u.y;
            let sin2 = 2.0 * u.x * u.y;
            *w = vorticity + c * (exy * cos2 - exx * sin2) + tau * inv;
        }
    }
}

/// `vel = host(r) + F / (k_d v)` for every particle.
#[inline(always)]
fn translations(
    vel: &mut [DVec2],
    pos: &[DVec2],
    force: &[DVec2],
    inv_drag: &[f64],
    host: impl Fn(DVec2) -> DVec2,
) {
    for (((v, r), f), inv) in vel.iter_mut().zip(pos).zip(force).zip(inv_drag) {
        *v = host(*r) + *f * *inv;
    }
}
