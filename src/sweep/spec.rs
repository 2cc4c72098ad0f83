//! The `sweep` section of a scene as written: which fields vary, over which values, and how
//! the lists combine.
//!
//! ```ron
//! sweep: (
//!     over: (phi: Linspace(0.80, 0.86, 13), seed: [1, 2]),       // a cartesian product
//!     zip: [(alpha: [0.01, 1.0], strain_rate: [4e-7, 1e-5])],     // lists that vary together
//! ),
//! ```
//!
//! Fields keep the order they are written in (it sets the point order and the keys), so the
//! lists are read by hand-written visitors rather than a derived struct; each list is an
//! explicit list (`[a, b, c]`) or a range (`Linspace`, `Logspace` for reals, `Range` for
//! integers), checked as it is read so that the parser's error carries the position.

use crate::scene::Span;
use serde::de::{self, MapAccess, Visitor};
use serde::ser::SerializeStruct;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

/// Most values one list may expand to.
pub const MAX_VALUES: usize = 100_000;

/// A scene field a sweep can vary.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Field {
    /// `particles.phi` (bidisperse fills).
    Phi,
    /// `particles.shape.alpha`.
    Alpha,
    /// `particles.count` (bidisperse fills).
    Count,
    /// `seed`.
    Seed,
    /// The box's `strain_rate`.
    StrainRate,
    /// The integrator's `dt`.
    Dt,
    /// The box kind: `LeesEdwards`, `PureShear` or `Still` (the strain rate is kept).
    Box,
    /// `run.duration`.
    Duration,
    /// `run.discard`.
    Discard,
}

/// Every field name a sweep accepts, as written in scenes.
pub const FIELD_NAMES: &[&str] = &[
    "phi",
    "alpha",
    "count",
    "seed",
    "strain_rate",
    "dt",
    "box",
    "duration",
    "discard",
];

impl Field {
    /// Every field, in the order of [`FIELD_NAMES`].
    pub const ALL: [Field; 9] = [
        Field::Phi,
        Field::Alpha,
        Field::Count,
        Field::Seed,
        Field::StrainRate,
        Field::Dt,
        Field::Box,
        Field::Duration,
        Field::Discard,
    ];

    /// The name written in a sweep section (and the column of the results table).
    pub fn name(self) -> &'static str {
        FIELD_NAMES[Field::ALL.iter().position(|f| *f == self).unwrap_or(0)]
    }

    /// The field with this name.
    pub fn from_name(name: &str) -> Option<Field> {
        FIELD_NAMES
            .iter()
            .position(|n| *n == name)
            .map(|k| Field::ALL[k])
    }

    /// The label of the field in point keys (`gammadot=1e-5`, `N=1024`).
    pub fn key_label(self) -> &'static str {
        match self {
            Field::Count => "N",
            Field::StrainRate => "gammadot",
            other => other.name(),
        }
    }

    /// The field of the resolved scene that single-point validation names for this one.
    pub fn scene_field(self) -> &'static str {
        match self {
            Field::Phi => "particles.phi",
            Field::Alpha => "particles.shape.alpha",
            Field::Count => "particles.count",
            Field::Seed => "seed",
            Field::StrainRate => "box.strain_rate",
            Field::Dt => "dt",
            Field::Box => "box",
            Field::Duration => "run.duration",
            Field::Discard => "run.discard",
        }
    }

    fn kind(self) -> Kind {
        match self {
            Field::Phi | Field::Alpha | Field::StrainRate | Field::Dt => Kind::Real,
            Field::Count | Field::Seed => Kind::Integer,
            Field::Box => Kind::Box,
            Field::Duration | Field::Discard => Kind::Span,
        }
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Real,
    Integer,
    Box,
    Span,
}

/// The kind of box a sweep can switch between; the base scene's strain rate is kept.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum BoxKind {
    /// Simple shear.
    LeesEdwards,
    /// Pure shear (2D), with the default initial aspect ratio.
    PureShear,
    /// No flow.
    Still,
}

/// One value of a swept field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    /// A real number (`phi`, `alpha`, `strain_rate`, `dt`).
    Real(f64),
    /// An integer (`count`, `seed`).
    Integer(u64),
    /// A box kind.
    Box(BoxKind),
    /// A span of run (`duration`, `discard`).
    Span(Span),
}

impl Value {
    /// The value as it appears in a point's key: shortest form (`1e-5`, `0.84`, `1024`,
    /// `LeesEdwards`, `20` for `Strain(20.0)`, `5000steps` for `Steps(5000)`).
    pub fn key_text(&self) -> String {
        match *self {
            Value::Real(x) => short_number(x),
            Value::Integer(n) => n.to_string(),
            Value::Box(b) => format!("{b:?}"),
            Value::Span(Span::Strain(g)) => short_number(g),
            Value::Span(Span::Steps(n)) => format!("{n}steps"),
        }
    }

    /// The value as JSON (numbers as numbers, the others as their RON text).
    pub fn to_json(&self) -> serde_json::Value {
        match *self {
            Value::Real(x) => serde_json::json!(x),
            Value::Integer(n) => serde_json::json!(n),
            Value::Box(b) => serde_json::json!(format!("{b:?}")),
            Value::Span(Span::Strain(g)) => serde_json::json!(format!("Strain({g:?})")),
            Value::Span(Span::Steps(n)) => serde_json::json!(format!("Steps({n})")),
        }
    }
}

/// The shorter of the plain and the scientific round-trip forms: `0.84`, `1e-5`, `1024`.
pub fn short_number(x: f64) -> String {
    let plain = format!("{x}");
    let sci = format!("{x:e}");
    if sci.len() < plain.len() {
        sci
    } else {
        plain
    }
}

impl Serialize for Value {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Value::Real(x) => s.serialize_f64(*x),
            Value::Integer(n) => s.serialize_u64(*n),
            Value::Box(b) => b.serialize(s),
            Value::Span(span) => span.serialize(s),
        }
    }
}

/// One swept field and its values (ranges expanded).
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// The field.
    pub field: Field,
    /// Its values, in order.
    pub values: Vec<Value>,
}

/// Swept fields in the order written.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Axes(pub Vec<Axis>);

/// The `sweep` section of a scene.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Lists combined as a cartesian product: every combination is a point.
    #[serde(default)]
    pub over: Axes,
    /// Groups of lists of equal length that vary together (the k-th values of each list make
    /// one combination); each group is one more factor of the product.
    #[serde(default)]
    pub zip: Vec<Axes>,
}

/// A list of values as written: explicit, or a range.
#[derive(Deserialize)]
#[serde(
    untagged,
    expecting = "a list of values such as [0.80, 0.82], or a range: Linspace(first, last, count) or Logspace(first, last, count) for real numbers, Range(first, last) for integers"
)]
enum Written<T> {
    List(Vec<T>),
    Range(RangeSpec),
}

/// A range of values.
#[derive(Deserialize)]
enum RangeSpec {
    /// `count` evenly spaced values from `first` to `last`, both included.
    Linspace(f64, f64, u64),
    /// `count` values from `first` to `last` (both > 0, both included), evenly spaced in log.
    Logspace(f64, f64, u64),
    /// The integers from `first` to `last`, both included.
    Range(u64, u64),
}

/// Rounds to 12 significant digits, so that `Linspace(0.80, 0.86, 13)` gives 0.815, not
/// 0.8150000000000001 (the keys and the table read as written).
fn tidy(x: f64) -> f64 {
    format!("{x:.11e}").parse().unwrap_or(x)
}

fn check_count(n: u64) -> Result<usize, String> {
    if n == 0 {
        return Err("a range of 0 values is empty: give a count of at least 1".into());
    }
    if n as usize > MAX_VALUES {
        return Err(format!(
            "{n} values are more than the {MAX_VALUES} a list may have"
        ));
    }
    Ok(n as usize)
}

fn spaced(first: f64, last: f64, n: usize, map: impl Fn(f64) -> f64) -> Vec<f64> {
    if n == 1 {
        return vec![map(first)];
    }
    (0..n)
        .map(|k| {
            let x = if k == n - 1 {
                last
            } else {
                first + (last - first) * k as f64 / (n - 1) as f64
            };
            tidy(map(x))
        })
        .collect()
}

fn reals(w: Written<f64>) -> Result<Vec<f64>, String> {
    let values = match w {
        Written::List(v) => v,
        Written::Range(RangeSpec::Linspace(a, b, n)) => {
            if !(a.is_finite() && b.is_finite()) {
                return Err(format!("Linspace({a}, {b}, {n}) needs finite ends"));
            }
            spaced(a, b, check_count(n)?, |x| x)
        }
        Written::Range(RangeSpec::Logspace(a, b, n)) => {
            if !(a.is_finite() && b.is_finite() && a > 0.0 && b > 0.0) {
                return Err(format!("Logspace({a}, {b}, {n}) takes the first and last values themselves, both finite and > 0 (Logspace(1e-6, 1e-4, 3) gives 1e-6, 1e-5, 1e-4)"));
            }
            let mut v = spaced(a.ln(), b.ln(), check_count(n)?, f64::exp);
            // The ends are the values written, not their exp(ln(.)) round trip.
            v[0] = a;
            if v.len() > 1 {
                let last = v.len() - 1;
                v[last] = b;
            }
            v
        }
        Written::Range(RangeSpec::Range(a, b)) => {
            return Err(format!(
                "Range({a}, {b}) is for integer fields (count, seed): use Linspace(first, last, count) or a list"
            ))
        }
    };
    if let Some(x) = values.iter().find(|x| !x.is_finite()) {
        return Err(format!("{x} is not a finite number"));
    }
    Ok(values)
}

fn integers(w: Written<u64>) -> Result<Vec<u64>, String> {
    match w {
        Written::List(v) => Ok(v),
        Written::Range(RangeSpec::Range(a, b)) => {
            if b < a {
                return Err(format!(
                    "Range({a}, {b}) is empty: the first value must not exceed the last"
                ));
            }
            check_count((b - a).saturating_add(1))?;
            Ok((a..=b).collect())
        }
        Written::Range(_) => Err(
            "Linspace and Logspace give real numbers; this field takes integers: give a list such as [1, 2, 3] or Range(first, last)"
                .into(),
        ),
    }
}

struct AxesVisitor;

impl<'de> Visitor<'de> for AxesVisitor {
    type Value = Axes;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(
            f,
            "swept fields and their values, e.g. (phi: [0.82, 0.84], seed: Range(1, 4)); fields: {}",
            FIELD_NAMES.join(", ")
        )
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Axes, A::Error> {
        let mut axes: Vec<Axis> = Vec::new();
        while let Some(name) = map.next_key::<String>()? {
            let Some(field) = Field::from_name(&name) else {
                return Err(de::Error::unknown_field(&name, FIELD_NAMES));
            };
            if axes.iter().any(|a| a.field == field) {
                return Err(de::Error::duplicate_field(field.name()));
            }
            let fail = |m: String| de::Error::custom(format!("{name}: {m}"));
            let values: Vec<Value> = match field.kind() {
                Kind::Real => reals(map.next_value()?)
                    .map_err(fail)?
                    .into_iter()
                    .map(Value::Real)
                    .collect(),
                Kind::Integer => integers(map.next_value()?)
                    .map_err(fail)?
                    .into_iter()
                    .map(Value::Integer)
                    .collect(),
                Kind::Box => map
                    .next_value::<Vec<BoxKind>>()?
                    .into_iter()
                    .map(Value::Box)
                    .collect(),
                Kind::Span => map
                    .next_value::<Vec<Span>>()?
                    .into_iter()
                    .map(Value::Span)
                    .collect(),
            };
            if values.is_empty() {
                return Err(de::Error::custom(format!(
                    "{name}: the list is empty: give at least one value"
                )));
            }
            if values.len() > MAX_VALUES {
                return Err(de::Error::custom(format!(
                    "{name}: {} values are more than the {MAX_VALUES} a list may have",
                    values.len()
                )));
            }
            axes.push(Axis { field, values });
        }
        Ok(Axes(axes))
    }
}

impl<'de> Deserialize<'de> for Axes {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Axes, D::Error> {
        d.deserialize_struct("Axes", FIELD_NAMES, AxesVisitor)
    }
}

impl Serialize for Axes {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("Axes", self.0.len())?;
        for axis in &self.0 {
            st.serialize_field(axis.field.name(), &axis.values)?;
        }
        st.end()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<SweepSpec, String> {
        let options = ron::Options::default()
            .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
        options.from_str(text).map_err(|e| e.to_string())
    }

    #[test]
    fn lists_and_ranges_expand_in_the_order_written() {
        let s = parse(
            "(over: (phi: Linspace(0.80, 0.86, 13), seed: Range(1, 3), strain_rate: Logspace(1e-6, 1e-4, 3), box: [LeesEdwards, PureShear], duration: [Strain(2.0), Steps(10)]))",
        )
        .unwrap();
        let fields: Vec<Field> = s.over.0.iter().map(|a| a.field).collect();
        assert_eq!(
            fields,
            [
                Field::Phi,
                Field::Seed,
                Field::StrainRate,
                Field::Box,
                Field::Duration
            ]
        );
        let phi: Vec<String> = s.over.0[0].values.iter().map(|v| v.key_text()).collect();
        assert_eq!(phi.len(), 13);
        assert_eq!(phi[0], "0.8");
        assert_eq!(phi[3], "0.815");
        assert_eq!(phi[12], "0.86");
        assert_eq!(
            s.over.0[1].values,
            [Value::Integer(1), Value::Integer(2), Value::Integer(3)]
        );
        let rates: Vec<String> = s.over.0[2].values.iter().map(|v| v.key_text()).collect();
        assert_eq!(rates, ["1e-6", "1e-5", "1e-4"]);
        assert_eq!(s.over.0[4].values[1].key_text(), "10steps");
    }

    #[test]
    fn bad_lists_are_refused_with_the_field_named() {
        for (text, expect) in [
            ("(over: (phi: []))", "phi: the list is empty"),
            ("(over: (phj: [0.8]))", "phj"),
            ("(over: (count: Linspace(1.0, 2.0, 2)))", "integers"),
            ("(over: (phi: Range(1, 2)))", "integer fields"),
            ("(over: (strain_rate: Logspace(-6.0, -4.0, 3)))", "> 0"),
            ("(over: (phi: Linspace(0.8, 0.9, 0)))", "at least 1"),
            ("(over: (phi: [0.8], phi: [0.9]))", "duplicate"),
            ("(over: (seed: Range(5, 1)))", "empty"),
            ("(over: (phi: \"0.8\"))", "a list of values"),
        ] {
            let e = parse(text).expect_err(text);
            assert!(e.contains(expect), "{text}: {e}");
        }
    }

    #[test]
    fn short_numbers_read_as_written() {
        assert_eq!(short_number(1e-5), "1e-5");
        assert_eq!(short_number(4e-7), "4e-7");
        assert_eq!(short_number(0.84), "0.84");
        assert_eq!(short_number(1.0), "1");
        assert_eq!(short_number(1024.0), "1024");
        assert_eq!(short_number(0.01), "0.01");
        assert_eq!(short_number(0.001), "1e-3");
    }
}
