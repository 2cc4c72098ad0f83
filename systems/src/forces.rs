//! Force laws.
