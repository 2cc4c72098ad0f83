//! Spine distance.
