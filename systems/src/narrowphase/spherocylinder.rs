//! Spherocylinder contacts.
