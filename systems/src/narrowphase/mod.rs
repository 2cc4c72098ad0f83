//! Narrowphase: from candidate pairs to contacts (overlap measure, normal, contact point).

pub mod ellipsoid;
pub mod ellipsoid_contacts;
pub mod spherocylinder;
pub mod spine;
