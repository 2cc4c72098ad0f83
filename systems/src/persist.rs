//! What a stateful part carries across a step boundary, for a checkpoint.
//!
//! Every part that keeps something from one step to the next that the state's kinematics do
//! not hold (an integrator's cached evaluation, a narrowphase's warm starts, an observer's
//! accumulated samples) says so with [`Persist`]: a serde-derived state struct, what
//! [`save`](Persist::save) returns and [`restore`](Persist::restore) takes back, so that a
//! resumed run continues bit for bit. The checkpoint assembles the parts' states in one place;
//! the physics traits carry no checkpoint methods of their own.
//!
//! Parts held as trait objects of no fixed state type (observers) are saved through
//! [`PersistDyn`], which every [`Persist`] implements: the state as a JSON value.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// A part's state across a step boundary.
pub trait Persist {
    /// Everything the part needs to continue as if the run had never stopped.
    type State: Serialize + DeserializeOwned;
    /// The state now (at a step boundary: after a move, before the next step is prepared).
    fn save(&self) -> Self::State;
    /// Takes back a state [`save`](Self::save) returned; refuses, and keeps its own, a state
    /// of the wrong shape or with values this part never holds.
    fn restore(&mut self, state: Self::State) -> Result<(), RestoreError>;
}

/// [`Persist`] with the state as a JSON value, for parts held as trait objects.
pub trait PersistDyn {
    /// The saved state as JSON.
    fn save_value(&self) -> serde_json::Value;
    /// Takes back a state [`save_value`](Self::save_value) returned.
    fn restore_value(&mut self, state: serde_json::Value) -> Result<(), RestoreError>;
}

impl<T: Persist> PersistDyn for T {
    fn save_value(&self) -> serde_json::Value {
        serde_json::to_value(self.save()).expect("a part's state serialises")
    }

    fn restore_value(&mut self, state: serde_json::Value) -> Result<(), RestoreError> {
        let state =
            serde_json::from_value(state).map_err(|e| RestoreError::Layout(e.to_string()))?;
        self.restore(state)
    }
}

/// Why a part refuses a saved state (the checkpoint names the part).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum RestoreError {
    /// The saved state does not read as this part's: another layout (what serde found).
    #[error("the saved state is not laid out as this part keeps it ({0})")]
    Layout(String),
    /// The state reads, but holds values this part never keeps (what is wrong with it).
    #[error("{0}")]
    Invalid(String),
}

impl RestoreError {
    /// A state that reads but cannot be taken back, because of `what`.
    pub fn invalid(what: impl Into<String>) -> Self {
        RestoreError::Invalid(what.into())
    }
}

/// A series of doubles, saved as the IEEE-754 bit pattern of each (any value round-trips,
/// a NaN sample included, which JSON numbers cannot hold).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series(pub Vec<f64>);

impl Serialize for Series {
    fn serialize<Z: Serializer>(&self, s: Z) -> Result<Z::Ok, Z::Error> {
        s.collect_seq(self.0.iter().map(|v| v.to_bits()))
    }
}

impl<'de> Deserialize<'de> for Series {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let bits = Vec::<u64>::deserialize(d)?;
        Ok(Series(bits.into_iter().map(f64::from_bits).collect()))
    }
}

impl Series {
    /// A copy of `values`.
    pub fn of(values: &[f64]) -> Self {
        Series(values.to_vec())
    }
}

/// Checks that `series` are all of one length (what scalar observers save).
pub fn same_length(series: &[&Series]) -> Result<(), RestoreError> {
    if series.iter().any(|s| s.0.len() != series[0].0.len()) {
        return Err(RestoreError::invalid("the saved series differ in length"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_keep_every_bit() {
        let s = Series(vec![0.1, -0.0, f64::NAN, f64::INFINITY, 5e-324]);
        let json = serde_json::to_string(&s).unwrap();
        let back: Series = serde_json::from_str(&json).unwrap();
        let bits = |s: &Series| s.0.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back), bits(&s));
    }

    struct Counter(u32);

    impl Persist for Counter {
        type State = (u32,);
        fn save(&self) -> (u32,) {
            (self.0,)
        }
        fn restore(&mut self, state: (u32,)) -> Result<(), RestoreError> {
            if state.0 > 9 {
                return Err(RestoreError::invalid("more than 9"));
            }
            self.0 = state.0;
            Ok(())
        }
    }

    #[test]
    fn the_dynamic_form_round_trips_and_refuses_another_layout() {
        let mut c = Counter(3);
        let saved = c.save_value();
        c.0 = 7;
        c.restore_value(saved).unwrap();
        assert_eq!(c.0, 3);
        let err = c.restore_value(serde_json::json!("three")).unwrap_err();
        assert!(matches!(err, RestoreError::Layout { .. }), "{err:?}");
        let err = c.restore_value(serde_json::json!([12])).unwrap_err();
        assert_eq!(err.to_string(), "more than 9");
        assert_eq!(c.0, 3);
    }
}
