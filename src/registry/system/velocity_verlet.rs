//! `VelocityVerlet(dt: 0.05)`: the integrator of inertial dynamics.

use crate::dimension::Dimension;
use crate::registry::SystemParams;
use crate::registry::{BuildContext, Dynamics, Info, Need, Part, Requirement, Role};
use crate::scene::Checker;
use serde::{Deserialize, Serialize};

/// Velocity Verlet for rigid bodies, modified for velocity-dependent forces.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VelocityVerlet {
    /// Time step (default 0.05, the paper's 3D model).
    #[serde(default = "default_dt")]
    pub dt: f64,
}

fn default_dt() -> f64 {
    0.05
}

impl Default for VelocityVerlet {
    fn default() -> Self {
        VelocityVerlet { dt: default_dt() }
    }
}

impl SystemParams for VelocityVerlet {
    const INFO: Info = Info {
        example: "VelocityVerlet(dt: 0.05)",
        more: &["forces (no mobility); masses proportional to area/volume, small species mass 1"],
        dynamics: Some(Dynamics::Inertial),
        requires: &[Requirement {
            need: Need::No(Role::Mobility),
            message: "VelocityVerlet integrates Newton's equations and takes no mobility: remove MeanFieldDrag (use ContactDamping(k_d: 0.5) for dissipation), or integrate overdamped dynamics with Heun(dt: 0.02)",
        }],
        ..Info::new(
            "VelocityVerlet",
            Role::Integrator,
            "velocity Verlet for inertial rigid bodies, modified for velocity-dependent",
        )
    };
    fn validate(&self, c: &mut Checker) {
        c.positive("dt", self.dt, "the time step, 0.05 in the paper's 3D model");
    }
    fn build<S: Dimension>(&self, _ctx: &BuildContext) -> Result<Part<S>, String> {
        // It steps by the clock's time step, which the assembly sets from `time_step`.
        Ok(Part::Integrator(Box::new(
            move |pipeline, _mobility, world| {
                let mut verlet = tumble_systems::integrate::verlet::VelocityVerlet::new(pipeline);
                verlet.init(world).map_err(|e| e.to_string())?;
                Ok(Box::new(verlet) as _)
            },
        )))
    }
    fn time_step(&self) -> Option<f64> {
        Some(self.dt)
    }
    fn set_time_step(&mut self, dt: f64) -> bool {
        self.dt = dt;
        true
    }
}
