//! `Heun(dt: 0.02)`: the integrator of overdamped dynamics.

use crate::dimension::Dimension;
use crate::registry::SystemParams;
use crate::registry::{BuildContext, Dynamics, Info, Need, Part, Requirement, Role};
use crate::scene::Checker;
use serde::{Deserialize, Serialize};

/// Heun (explicit trapezoid), the second force evaluation at the strain of the step's end.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Heun {
    /// Time step (default 0.02, the paper's).
    #[serde(default = "default_dt")]
    pub dt: f64,
}

fn default_dt() -> f64 {
    0.02
}

impl Default for Heun {
    fn default() -> Self {
        Heun { dt: default_dt() }
    }
}

impl SystemParams for Heun {
    const INFO: Info = Info {
        example: "Heun(dt: 0.02)",
        dynamics: Some(Dynamics::Overdamped),
        requires: &[Requirement {
            need: Need::One(Role::Mobility),
            message: "Heun integrates overdamped dynamics and needs exactly one mobility, found {found}: add MeanFieldDrag(k_d: 1.0)",
        }],
        ..Info::new(
            "Heun",
            Role::Integrator,
            "Heun (explicit trapezoid) for overdamped dynamics (needs a mobility)",
        )
    };
    fn validate(&self, c: &mut Checker) {
        c.positive("dt", self.dt, "the time step, 0.02 in the paper");
    }
    fn build<S: Dimension>(&self, _ctx: &BuildContext) -> Result<Part<S>, String> {
        // It steps by the clock's time step, which the assembly sets from `time_step`.
        Ok(Part::Integrator(Box::new(
            move |pipeline, mobility, world| {
                let mobility =
                    mobility.ok_or("Heun needs a mobility (validation should have caught this)")?;
                let mut heun = tumble_systems::integrate::heun::Heun::new(pipeline, mobility);
                heun.init(world).map_err(|e| e.to_string())?;
                Ok(Box::new(heun) as _)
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
