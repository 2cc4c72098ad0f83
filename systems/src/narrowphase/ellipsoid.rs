//! Perram-Wertheim.
