//! The observers a scene may list: those without parameters here, the others one file each.

pub mod contact_angles;
pub mod density;

use crate::dimension::Dimension;
use crate::registry::{BuildContext, Info, ObserverParams, Role, Table};
use serde::{Deserialize, Serialize};
use tumble_systems::observe::{self, Observer};

/// Defines a parameterless observer entry: a unit struct and its registration.
macro_rules! plain_observer {
    ($(#[$doc:meta])* $Name:ident, $help:literal, $tables:expr, $make:expr) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
        pub struct $Name;

        impl ObserverParams for $Name {
            const INFO: Info = Info {
                tables: $tables,
                ..Info::new(stringify!($Name), Role::Observer, $help)
            };
            fn build<S: Dimension>(&self, _ctx: &BuildContext) -> Box<dyn Observer<S>> {
                Box::new($make)
            }
        }
    };
}

plain_observer!(
    /// `Nematic`: nematic tensor, `S2` and `theta_2`.
    Nematic,
    "S2 and director angle theta2 (steady state from the run-averaged tensor)",
    &[],
    observe::nematic::Nematic::<S>::new()
);
plain_observer!(
    /// `Rotation`: the rotation rate.
    Rotation,
    "-<omega_z>/gammadot",
    &[],
    observe::rotation::Rotation::new()
);
plain_observer!(
    /// `Stress`: the contact virial.
    Stress,
    "virial pressure, shear stress, normal-stress difference, compressive-axis angle",
    &[],
    observe::stress::Stress::new()
);
plain_observer!(
    /// `Energy`: elastic energy and contact number.
    Energy,
    "elastic energy and contacts per particle",
    &[],
    observe::energy::Energy::new()
);
plain_observer!(
    /// `Spectrum`: periodograms of `S2(gamma)` and `theta_2(gamma)`.
    Spectrum,
    "Fourier spectra of S2 and theta2 vs omega/gammadot -> spectrum.csv",
    &[Table {
        name: "spectrum",
        x: "omega_over_strain_rate",
        x_label: "ω/γ̇",
        ys: &[("power_S2", "F[S₂]"), ("power_theta2", "F[θ₂]")],
        y_label: "power",
        title: "Spectra of S₂(γ) and θ₂(γ)",
        first: ("Spectrum of S₂(γ)", "F[S₂] (power of S₂(γ))"),
        log: true,
        uniform: None,
    }],
    observe::spectrum::Spectrum::<S>::new()
);
