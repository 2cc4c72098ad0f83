//! The largest time step a scene can be integrated with: the stability limit of its
//! integrator on the stiffest single contact the scene can form.
//!
//! **One contact.** Harmonic repulsion `U = (k_e/2)(1 - xi)^2` with `xi = r/d` is linear in
//! the gap: along the contact normal its stiffness is `k_e / d^2`. A force `f` along the normal
//! at the contact point moves the gap by `f` times the pair's *generalised mobility*
//! `mu^-1 = sum_p (1/m_p)(1 + c_p^2 / g_p^2)`, summed over the two bodies: `m_p` the mass (in
//! the overdamped model the drag `k_d v_p`), `c_p` the lever arm of the normal about the center
//! (`|s x n|`) and `g_p` the radius of gyration for turning (`I_p = m_p g_p^2`). So one contact
//! is a linear system of a single mode:
//! - overdamped: the gap relaxes at the rate `lambda = k_e mu^-1 / d^2`;
//! - inertial: it oscillates at `omega = sqrt(k_e mu^-1) / d`, damped by `ContactDamping`
//!   at `gamma = k_d mu^-1`.
//!
//! The stiffest contact is the one between the two smallest particles (the rate falls with
//! size in every factor), touching where the lever arm is largest: at the end of the flat side
//! of a spherocylinder (`c = L/2`), or at the point of an ellipsoid's generating ellipse
//! that maximises `|s x n|`. `d` is `(D_i + D_j)/2` for spherocylinders and, for ellipsoids,
//! the center distance `(r_i - r_j).n` side by side (the sum of the semi-minor axes), which
//! sets the gradient `1/((r_i - r_j).n)` of the Perram-Wertheim `delta`.
//!
//! **The integrators.** Heun on `y' = -lambda y` multiplies `y` by `1 - x + x^2/2` per step
//! (`x = lambda dt`), which stays below 1 exactly for `x < 2`: `dt < 2/lambda`. The modified
//! velocity Verlet on `x'' = -omega^2 x - gamma v` (damping evaluated at the predicted
//! velocity, as the engine does) is a linear map of `(x, v, a)`; without damping it is stable
//! for `omega dt < 2`, and [`verlet_limit`] finds the limit with damping from the spectral
//! radius of that map.
//!
//! **A packing.** A particle with several contacts is stiffer than one contact (by up to
//! about its number of contacts: Gershgorin's bound on the stiffness matrix), so a dense
//! packing needs a time step below this bound: [`SAFETY`] gives the margin the checks ask for.

use crate::scene::{Particles, Scene, ShapeSpec, Size, SystemSpec};
use std::f64::consts::PI;

/// Factor between the single-contact limit and the time step a packing is expected to
/// tolerate: dense 2D packings at phi = 0.84 run at a quarter of the limit and fail above half
/// of it (measured with disks, alpha = 1 and alpha = 4 spherocylinders).
pub const SAFETY: f64 = 4.0;

/// A number with about three significant digits, in exponent form only when very large or
/// small: `0.261`, `1.04`, `2.61e-4`, `1e9`.
pub fn num(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() {
        format!("{x}")
    } else if !(1e-3..1e5).contains(&a) {
        let s = format!("{x:.2e}");
        // 1.00e9 -> 1e9, 2.50e-4 -> 2.5e-4
        match s.split_once('e') {
            Some((m, e)) => format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.')),
            None => s,
        }
    } else {
        let digits = (2 - a.log10().floor() as i32).max(0) as usize;
        let s = format!("{x:.digits$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    }
}

/// The time-step limit of one scene.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeStepBound {
    /// The integrator's name.
    pub integrator: &'static str,
    /// The scene's time step.
    pub dt: f64,
    /// Largest stable time step of one contact between the two smallest particles.
    pub dt_max: f64,
    /// Relaxation rate `lambda` (overdamped) or angular frequency `omega` (inertial) of that
    /// contact.
    pub rate: f64,
    /// The damping rate `gamma` of that contact (inertial with `ContactDamping`), else 0.
    pub damping: f64,
    /// The time step of the paper's model for this integrator.
    pub paper_dt: f64,
}

impl TimeStepBound {
    /// How the limit comes about, for messages.
    pub fn explain(&self) -> String {
        match self.integrator {
            "Heun" => format!(
                "one contact between the two smallest particles relaxes at the rate lambda = k_e mu^-1 / d^2 = {}, and Heun is stable only for lambda dt < 2, so dt < {}",
                num(self.rate), num(self.dt_max)
            ),
            _ => format!(
                "one contact between the two smallest particles oscillates at omega = sqrt(k_e mu^-1) / d = {} (damping rate {}), and velocity Verlet is stable only below dt = {} (omega dt < 2 without damping)",
                num(self.rate), num(self.damping), num(self.dt_max)
            ),
        }
    }

    /// The time step the checks advise for a packing: the limit over [`SAFETY`].
    pub fn advised(&self) -> f64 {
        self.dt_max / SAFETY
    }
}

/// The diameters of the two smallest particles, if the scene has two.
fn two_smallest(particles: &Particles) -> Option<(f64, f64)> {
    match particles {
        Particles::Bidisperse {
            count, size_ratio, ..
        } => match *count {
            0 | 1 => None,
            2 => Some((1.0, *size_ratio)),
            _ => Some((1.0, 1.0)),
        },
        Particles::Explicit {
            particles,
            size_ratio,
            ..
        } => {
            let mut d: Vec<f64> = particles
                .iter()
                .map(|p| match p.size {
                    Size::Small => 1.0,
                    Size::Big => *size_ratio,
                    Size::Diameter(d) => d,
                })
                .collect();
            d.sort_by(f64::total_cmp);
            (d.len() >= 2).then(|| (d[0], d[1]))
        }
    }
}

/// Points a contact can sit at on a particle of diameter `D`, each as `(1 + c^2/g^2, h)`:
/// the factor the lever arm `c` adds to the mobility (`g` the radius of gyration), and the
/// support distance `h` from the center to the tangent plane there.
fn contact_points(shape: &ShapeSpec, diameter: f64) -> Vec<(f64, f64)> {
    match *shape {
        ShapeSpec::Spherocylinder { alpha } => {
            // The distance between spines sets the gap: its gradient is the normal whatever
            // the point, so h = D/2; the arm is largest, c = L/2 = alpha D/2, at the end of the
            // flat side. g^2 is the polar moment per unit area.
            let polar = 0.25
                * (3.0 * PI + 24.0 * alpha + 6.0 * PI * alpha * alpha + 8.0 * alpha.powi(3))
                / (6.0 * PI + 24.0 * alpha);
            vec![(1.0 + 0.25 * alpha * alpha / polar, 0.5 * diameter)]
        }
        ShapeSpec::Ellipsoid { alpha } => {
            // The generating ellipse (a cos t, b sin t) of a unit particle: normal along
            // (cos t / a, sin t / b) of length N, support h = 1/N and arm
            // c = (a^2 - b^2) cos t sin t / (a b N). Turning across the axis: g^2 = (a^2 + b^2)/5.
            let a = 0.5 * (1.0 + alpha).powf(2.0 / 3.0);
            let b = 0.5 * (1.0 + alpha).powf(-1.0 / 3.0);
            let g2 = 0.2 * (a * a + b * b);
            (0..=200)
                .map(|k| {
                    let t = 0.5 * PI * k as f64 / 200.0;
                    let (s, c) = t.sin_cos();
                    let norm = ((c / a).powi(2) + (s / b).powi(2)).sqrt();
                    let arm = (a * a - b * b) * c * s / (a * b * norm);
                    (1.0 + arm * arm / g2, diameter / norm)
                })
                .collect()
        }
    }
}

/// The stiffest contact of the two smallest particles: the largest `mu^-1 / d^2` over the
/// points each can touch at (each particle can turn any of its points toward the other), with
/// the particles' "masses" given by `mass(D)`. Returns `(mu^-1, d)` of that contact.
fn stiffest_pair(scene: &Scene, mass: impl Fn(f64) -> f64) -> Option<(f64, f64)> {
    let shape = match &scene.particles {
        Particles::Bidisperse { shape, .. } | Particles::Explicit { shape, .. } => *shape,
    };
    let (da, db) = two_smallest(&scene.particles)?;
    let (pa, pb) = (contact_points(&shape, da), contact_points(&shape, db));
    let (ma, mb) = (mass(da), mass(db));
    let mut best: Option<(f64, f64)> = None;
    for &(wa, ha) in &pa {
        for &(wb, hb) in &pb {
            let inv_mu = wa / ma + wb / mb;
            let d = ha + hb;
            if best.is_none_or(|(m, e)| inv_mu / (d * d) > m / (e * e)) {
                best = Some((inv_mu, d));
            }
        }
    }
    best
}

/// The largest stable time step of the modified velocity Verlet on
/// `x'' = -omega^2 x - gamma v`, found by bisection on the spectral radius of its step map.
pub fn verlet_limit(omega: f64, gamma: f64) -> f64 {
    let stable = |h: f64| {
        let w2 = omega * omega;
        // (x, v, a) -> (x', v', a'), with a' = -w2 x' - gamma v_p and v_p = v + a h.
        let x = [1.0, h, 0.5 * h * h];
        let vp = [0.0, 1.0, h];
        let a: [f64; 3] = std::array::from_fn(|k| -w2 * x[k] - gamma * vp[k]);
        let v: [f64; 3] =
            std::array::from_fn(|k| [0.0, 1.0, 0.0][k] + 0.5 * h * ([0.0, 0.0, 1.0][k] + a[k]));
        let mut m = [x, v, a];
        // 2^12 steps: a spectral radius of 1 + 2e-3 grows a norm of 1 past 1e3.
        for _ in 0..12 {
            let mut sq = [[0.0; 3]; 3];
            for (i, row) in sq.iter_mut().enumerate() {
                for (j, cell) in row.iter_mut().enumerate() {
                    *cell = (0..3).map(|k| m[i][k] * m[k][j]).sum();
                }
            }
            m = sq;
        }
        m.iter().flatten().all(|v| v.is_finite() && v.abs() < 1e3)
    };
    let (mut lo, mut hi) = (0.0, 2.0 / omega.max(0.5 * gamma).max(1e-300));
    while stable(hi) {
        lo = hi;
        hi *= 2.0;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if stable(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// The time-step limit of a scene (`None` when it has fewer than two particles, no force
/// law or no integrator: nothing to bound, or reported elsewhere).
pub fn bound(scene: &Scene) -> Option<TimeStepBound> {
    let systems = scene.dynamics.as_deref()?;
    let k_e: f64 = systems
        .iter()
        .filter_map(|s| match s {
            SystemSpec::HarmonicRepulsion { k_e } => Some(*k_e),
            _ => None,
        })
        .sum();
    let dim = match &scene.particles {
        Particles::Bidisperse { shape, .. } | Particles::Explicit { shape, .. } => shape.dim(),
    };
    let alpha = match &scene.particles {
        Particles::Bidisperse { shape, .. } | Particles::Explicit { shape, .. } => shape.alpha(),
    };
    let find = |f: &dyn Fn(&SystemSpec) -> Option<f64>| systems.iter().find_map(f);
    let heun = find(&|s| match s {
        SystemSpec::Heun { dt } => Some(*dt),
        _ => None,
    });
    let verlet = find(&|s| match s {
        SystemSpec::VelocityVerlet { dt } => Some(*dt),
        _ => None,
    });
    if !(k_e.is_finite() && k_e > 0.0) {
        return None;
    }
    let out = if let Some(dt) = heun {
        let k_d = find(&|s| match s {
            SystemSpec::MeanFieldDrag { k_d } => Some(*k_d),
            _ => None,
        })?;
        // The drag of a particle of diameter D: k_d times its area.
        let area = |d: f64| k_d * d * d * (PI / 4.0 + alpha);
        let (inv_mu, d) = stiffest_pair(scene, area)?;
        let rate = k_e * inv_mu / (d * d);
        TimeStepBound {
            integrator: "Heun",
            dt,
            dt_max: 2.0 / rate,
            rate,
            damping: 0.0,
            paper_dt: 0.02,
        }
    } else {
        let dt = verlet?;
        let k_d = find(&|s| match s {
            SystemSpec::ContactDamping { k_d, .. } => *k_d,
            _ => None,
        })
        .unwrap_or(0.0);
        // Masses proportional to area (volume), a unit-diameter particle of mass 1.
        let (inv_mu, d) = stiffest_pair(scene, |d: f64| d.powi(dim as i32))?;
        let omega = (k_e * inv_mu).sqrt() / d;
        let gamma = k_d * inv_mu;
        TimeStepBound {
            integrator: "VelocityVerlet",
            dt,
            dt_max: verlet_limit(omega, gamma),
            rate: omega,
            damping: gamma,
            paper_dt: 0.05,
        }
    };
    (out.dt_max.is_finite() && out.dt_max > 0.0).then_some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_well() {
        assert_eq!(num(0.2609), "0.261");
        assert_eq!(num(1.0435), "1.04");
        assert_eq!(num(1e9), "1e9");
        assert_eq!(num(2.609e-4), "2.61e-4");
        assert_eq!(num(0.02), "0.02");
        assert_eq!(num(153.2), "153");
    }

    #[test]
    fn undamped_verlet_is_stable_below_omega_dt_2() {
        for omega in [0.3, 1.0, 7.0] {
            let h = verlet_limit(omega, 0.0);
            // Just below 2: at the limit the two eigenvalues meet at -1 and the map's powers
            // grow linearly, which the search counts as unstable a little early.
            assert!(h * omega < 2.0 && h * omega > 1.995, "omega {omega}: {h}");
        }
    }

    #[test]
    fn damping_lowers_the_verlet_limit() {
        let free = verlet_limit(1.0, 0.0);
        let damped = verlet_limit(1.0, 1.0);
        assert!(damped < free && damped > 0.3 * free, "{damped} vs {free}");
    }

    #[test]
    fn disks_relax_at_the_rate_of_their_two_drags() {
        // Two unit disks: lambda = (k_e/d^2) (2 / (k_d pi/4)), d = 1.
        let text =
            "(particles: Bidisperse(shape: Spherocylinder(alpha: 0.0), count: 16, phi: 0.5), \
                    box: Still, run: (duration: Steps(10)))";
        let r = crate::scene::parse(text, std::path::Path::new("t.ron")).unwrap();
        let b = bound(&r.scene).unwrap();
        let lambda = 2.0 / (PI / 4.0);
        assert!((b.rate - lambda).abs() < 1e-12 * lambda, "{b:?}");
        assert!((b.dt_max - 2.0 / lambda).abs() < 1e-12, "{b:?}");
    }
}
