//! The dynamics systems a scene may list, one file each (its parameters, checks and build).

pub mod cell_list;
pub mod contact_damping;
pub mod harmonic;
pub mod hertzian;
pub mod heun;
pub mod mean_field_drag;
pub mod perram_wertheim;
pub mod spine_contacts;
pub mod velocity_verlet;

/// Serde default of parameters whose default is 1.
pub(crate) fn one() -> f64 {
    1.0
}
