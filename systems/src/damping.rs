//! Collisional dissipation ("CD"): a viscous force on the relative velocity of the two bodies at
//! their contact point, the only dissipation of the inertial model.
//!
//! On i: `F_ij^dis = -k_d (v_i + w_i x s_ij - v_j - w_j x s_ji)`, with `s_ij` and `s_ji` the
//! moment arms from each center to the common contact point. Across a Lees-Edwards boundary the
//! image of j used by the contact moves with j's velocity plus the host-flow difference over the
//! lattice shift: the image sits at `r_j - shift`, so its velocity is `v_j - G.shift`, and
//! a pair carried along affinely by the flow feels only the flow's own velocity difference over
//! the (short) separation, exactly as it would in the middle of the box.

use crate::contact::Contact;
use crate::forces::{Configuration, PairLaw};
use crate::space::Space;

/// Viscous damping of the contact-point relative velocity, coefficient `k_d`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactDamping {
    /// Damping coefficient `k_d` (`Q = sqrt(m_s k_e) / (k_d D_s)`; the paper's `Q = 2` is
    /// `k_d = 0.5`).
    pub k_d: f64,
}

impl<S: Space> PairLaw<S> for ContactDamping {
    fn name(&self) -> &'static str {
        "ContactDamping"
    }

    fn damping_coefficient(&self) -> Option<f64> {
        Some(self.k_d)
    }

    fn apply(&self, cfg: &Configuration<S>, contacts: &mut [Contact<S>]) -> f64 {
        let vel = &cfg.kin.vel;
        let omega = &cfg.kin.omega;
        let geom = cfg.geometry;
        for c in contacts.iter_mut() {
            let (i, j) = (c.i as usize, c.j as usize);
            let at_i = vel[i] + S::angular_cross(omega[i], c.arm_i);
            let at_j = vel[j] + S::angular_cross(omega[j], c.arm_j) - geom.shift_velocity(c.shift);
            c.force -= (at_i - at_j) * self.k_d;
        }
        // Dissipative: no potential energy.
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bodies::{Bodies, Kinematics};
    use crate::components::Species;
    use crate::sim_box::{Deformation, SimBox};
    use crate::space::Space2;
    use glam::DVec2;

    #[test]
    fn damps_the_contact_point_velocity_difference() {
        let bodies = Bodies::<Space2> {
            kin: Kinematics {
                pos: vec![DVec2::ZERO, DVec2::new(1.0, 0.0)],
                orient: vec![Default::default(); 2],
                vel: vec![DVec2::new(0.3, 0.1), DVec2::new(-0.2, 0.0)],
                omega: vec![0.5, -1.0],
            },
            species: vec![Species::Small; 2],
            reach: vec![0.5; 2],
            measure: vec![1.0; 2],
            spines: Vec::new(),
        };
        let geom = SimBox::<Space2> {
            sides: DVec2::splat(10.0),
            deformation: Deformation::Still,
        }
        .geometry(0.0);
        let cfg = Configuration {
            kin: &bodies.kin,
            bodies: &bodies,
            geometry: &geom,
        };
        let mut c = [Contact::<Space2> {
            i: 0,
            j: 1,
            xi: 0.9,
            grad: DVec2::new(-1.0, 0.0),
            normal: DVec2::new(-1.0, 0.0),
            arm_i: DVec2::new(0.5, 0.0),
            arm_j: DVec2::new(-0.5, 0.0),
            shift: DVec2::ZERO,
            aux: 1.0,
            force: DVec2::ZERO,
        }];
        let e = PairLaw::<Space2>::apply(&ContactDamping { k_d: 2.0 }, &cfg, &mut c);
        assert_eq!(e, 0.0);
        // Contact point on i: (0.3, 0.1 + 0.5*0.5); on j: (-0.2, 0 + (-1)(-0.5)).
        let rel = DVec2::new(0.3, 0.35) - DVec2::new(-0.2, 0.5);
        assert!((c[0].force + rel * 2.0).length() < 1e-15);
    }
}
