//! From a sweep section to points: the product of the lists, each point's key, and its
//! ordinary scene, validated like any single scene.

use super::spec::{Axis, BoxKind, Field, SweepSpec, Value};
use crate::scene::{self, BoxSpec, Particles, Resolved, Scene, SceneError, SceneErrors, ShapeSpec};
use std::path::{Path, PathBuf};

/// Most points one sweep may have.
pub const MAX_POINTS: usize = 100_000;

/// Where in the sweep section a field's list is written (for error positions).
#[derive(Clone, Debug, PartialEq)]
pub struct Origin {
    /// `over`, or `zip[k]`.
    pub section: String,
}

/// One factor of the product: a list of `over`, or a zip group (lists of equal length).
#[derive(Clone, Debug)]
struct Factor {
    axes: Vec<Axis>,
    section: String,
}

impl Factor {
    fn len(&self) -> usize {
        self.axes.first().map_or(0, |a| a.values.len())
    }
}

/// An error at `field` of the sweep section, located in the scene's text.
fn fail(file: &str, text: &str, field: &str, message: String) -> SceneError {
    SceneError {
        file: file.to_string(),
        position: scene::locate(text, field),
        field: field.to_string(),
        message,
    }
}

/// The factors of the product in point order: zip groups first (slowest), then the lists of
/// `over` in the order written (the last varies fastest).
fn factors(spec: &SweepSpec, file: &str, text: &str) -> Result<Vec<Factor>, SceneErrors> {
    let mut errors = Vec::new();
    let mut out = zip_factors(spec, file, text, &mut errors);
    for axis in &spec.over.0 {
        out.push(Factor {
            axes: vec![axis.clone()],
            section: "over".into(),
        });
    }
    check_swept_once(&out, file, text, &mut errors);
    if out.is_empty() && errors.is_empty() {
        errors.push(fail(
            file,
            text,
            "sweep",
            "the sweep varies nothing: give lists in `over: (phi: [0.82, 0.84])` or in `zip: [...]`"
                .into(),
        ));
    }
    let total = out
        .iter()
        .try_fold(1usize, |acc, f| acc.checked_mul(f.len()));
    if errors.is_empty() && total.is_none_or(|t| t > MAX_POINTS) {
        errors.push(fail(
            file,
            text,
            "sweep",
            format!("the sweep has more than {MAX_POINTS} points: split it into several sweeps"),
        ));
    }
    if errors.is_empty() {
        Ok(out)
    } else {
        Err(SceneErrors(errors))
    }
}

/// The zip groups as factors; an empty group, or one whose lists differ in length, is an
/// error (pushed to `errors`; an empty group gives no factor).
fn zip_factors(
    spec: &SweepSpec,
    file: &str,
    text: &str,
    errors: &mut Vec<SceneError>,
) -> Vec<Factor> {
    let mut out = Vec::new();
    for (k, group) in spec.zip.iter().enumerate() {
        let section = format!("zip[{k}]");
        let where_ = format!("sweep.zip[{k}]");
        if group.0.is_empty() {
            errors.push(fail(
                file,
                text,
                &where_,
                "the zip group is empty: give two or more lists of equal length, e.g. (alpha: [0.01, 1.0], strain_rate: [4e-7, 1e-5])".into(),
            ));
            continue;
        }
        let lens: Vec<String> = group
            .0
            .iter()
            .map(|a| format!("{} has {}", a.field.name(), a.values.len()))
            .collect();
        if group
            .0
            .iter()
            .any(|a| a.values.len() != group.0[0].values.len())
        {
            errors.push(fail(
                file,
                text,
                &where_,
                format!(
                    "the lists of a zip group vary together and need equal lengths: {}",
                    lens.join(", ")
                ),
            ));
        }
        out.push(Factor {
            axes: group.0.clone(),
            section,
        });
    }
    out
}

/// A field may be swept by one list only: each second list is an error.
fn check_swept_once(factors: &[Factor], file: &str, text: &str, errors: &mut Vec<SceneError>) {
    let mut seen: Vec<(Field, &str)> = Vec::new();
    for f in factors {
        for a in &f.axes {
            if let Some((_, first)) = seen.iter().find(|(g, _)| *g == a.field) {
                errors.push(fail(
                    file,
                    text,
                    &format!("sweep.{}.{}", f.section, a.field.name()),
                    format!(
                        "{} is swept twice (in {first} and in {}): give it one list",
                        a.field.name(),
                        f.section
                    ),
                ));
            } else {
                seen.push((a.field, &f.section));
            }
        }
    }
}

/// The values of one point, in key order, with the section each comes from.
pub type Assignment = Vec<(Field, Value, Origin)>;

/// The swept fields and their values, in key order.
pub type SweptAxes = Vec<(Field, Vec<Value>)>;

/// Every point's values, in point order.
pub fn assignments(
    spec: &SweepSpec,
    file: &str,
    text: &str,
) -> Result<(SweptAxes, Vec<Assignment>), SceneErrors> {
    let factors = factors(spec, file, text)?;
    let axes = factors
        .iter()
        .flat_map(|f| f.axes.iter().map(|a| (a.field, a.values.clone())))
        .collect();
    let total: usize = factors.iter().map(Factor::len).product();
    let mut points = Vec::with_capacity(total);
    let mut digits = vec![0usize; factors.len()];
    for _ in 0..total {
        let mut values = Vec::new();
        for (f, &d) in factors.iter().zip(&digits) {
            for a in &f.axes {
                values.push((
                    a.field,
                    a.values[d],
                    Origin {
                        section: f.section.clone(),
                    },
                ));
            }
        }
        points.push(values);
        // Odometer: the last factor turns fastest.
        for k in (0..factors.len()).rev() {
            digits[k] += 1;
            if digits[k] < factors[k].len() {
                break;
            }
            digits[k] = 0;
        }
    }
    Ok((axes, points))
}

/// The readable key of a point: `alpha=1_phi=0.84_gammadot=1e-5_seed=1`.
pub fn key(values: &Assignment) -> String {
    values
        .iter()
        .map(|(f, v, _)| format!("{}={}", f.key_label(), v.key_text()))
        .collect::<Vec<_>>()
        .join("_")
}

/// Sets one swept value in a scene; says what is wrong when the scene has no such field.
pub fn apply(scene: &mut Scene, field: Field, value: Value) -> Result<(), String> {
    let explicit = "the scene's particles are Explicit (placed one by one), which fix the box and the count: sweep it over a Bidisperse fill";
    match (field, value) {
        (Field::Phi, Value::Real(x)) => match &mut scene.particles {
            Particles::Bidisperse { phi, .. } => *phi = x,
            Particles::Explicit { .. } => return Err(explicit.into()),
        },
        (Field::Count, Value::Integer(n)) => match &mut scene.particles {
            Particles::Bidisperse { count, .. } => {
                *count = usize::try_from(n).map_err(|_| format!("{n} particles are too many"))?
            }
            Particles::Explicit { .. } => return Err(explicit.into()),
        },
        (Field::Alpha, Value::Real(a)) => {
            let shape = match &mut scene.particles {
                Particles::Bidisperse { shape, .. } | Particles::Explicit { shape, .. } => shape,
            };
            *shape = match *shape {
                ShapeSpec::Spherocylinder { .. } => ShapeSpec::Spherocylinder { alpha: a },
                ShapeSpec::Ellipsoid { .. } => ShapeSpec::Ellipsoid { alpha: a },
            };
        }
        (Field::Seed, Value::Integer(n)) => scene.seed = n,
        (Field::StrainRate, Value::Real(r)) => match &mut scene.sim_box {
            BoxSpec::LeesEdwards { strain_rate } | BoxSpec::PureShear { strain_rate, .. } => {
                *strain_rate = r
            }
            BoxSpec::Still => {
                return Err(
                    "the box is Still, which has no strain rate: give the scene a LeesEdwards or PureShear box"
                        .into(),
                )
            }
        },
        (Field::Box, Value::Box(kind)) => {
            let rate = scene.sim_box.strain_rate();
            scene.sim_box = match kind {
                BoxKind::LeesEdwards => BoxSpec::LeesEdwards { strain_rate: rate },
                BoxKind::PureShear => BoxSpec::PureShear {
                    strain_rate: rate,
                    aspect: match scene.sim_box {
                        BoxSpec::PureShear { aspect, .. } => aspect,
                        _ => None,
                    },
                },
                BoxKind::Still => BoxSpec::Still,
            };
        }
        (Field::Dt, Value::Real(dt)) => {
            let shape = match &scene.particles {
                Particles::Bidisperse { shape, .. } | Particles::Explicit { shape, .. } => *shape,
            };
            let dynamics = scene
                .dynamics
                .get_or_insert_with(|| scene::default_dynamics(&shape));
            let mut found = false;
            for s in dynamics.iter_mut() {
                found |= s.set_time_step(dt);
            }
            if !found {
                return Err(
                    "the scene's dynamics has no integrator (Heun or VelocityVerlet) whose dt to set"
                        .into(),
                );
            }
        }
        (Field::Duration, Value::Span(s)) => scene.run.duration = s,
        (Field::Discard, Value::Span(s)) => scene.run.discard = Some(s),
        (f, v) => return Err(format!("{v:?} is not a value of {}", f.name())),
    }
    Ok(())
}

/// One point of a sweep: its values, its key and its ordinary scene.
#[derive(Clone, Debug)]
pub struct Point {
    /// Position in point order, from 0 (what `--point I` and array tasks count).
    pub index: usize,
    /// The readable key, also the folder name under `points/`.
    pub key: String,
    /// The swept values, in key order.
    pub values: Vec<(Field, Value)>,
    /// The point's scene, resolved and validated.
    pub resolved: Resolved,
}

/// The problems of a sweep's points, each problem once with the points that have it.
#[derive(Default)]
struct Problems(Vec<(SceneError, Vec<String>)>);

impl Problems {
    /// Notes `e` at `point`; the same field and message at another point joins its list.
    fn report(&mut self, e: SceneError, point: String) {
        match self
            .0
            .iter_mut()
            .find(|(f, _)| f.field == e.field && f.message == e.message)
        {
            Some((_, at)) => at.push(point),
            None => self.0.push((e, vec![point])),
        }
    }

    /// The errors, each message led by the points it concerns (the first few of them).
    fn into_errors(self) -> SceneErrors {
        SceneErrors(
            self.0
                .into_iter()
                .map(|(mut e, at)| {
                    let which = if at.len() == 1 {
                        at[0].clone()
                    } else if at.len() > 3 {
                        format!("{}, {} and {} more points", at[0], at[1], at.len() - 2)
                    } else {
                        at.join(", ")
                    };
                    e.message = format!("{which}: {}", e.message);
                    e
                })
                .collect(),
        )
    }
}

/// Expands a parsed sweep scene into its points, each validated by the single-scene rules;
/// every problem is reported with the point and the field (nothing has run yet).
pub fn points(
    base: &Scene,
    spec: &SweepSpec,
    text: &str,
    path: &Path,
    dir: &Path,
    name: &str,
) -> Result<(SweptAxes, Vec<Point>), SceneErrors> {
    let file = path.display().to_string();
    let (axes, assignments) = assignments(spec, &file, text)?;
    let mut problems = Problems::default();
    let mut points = Vec::with_capacity(assignments.len());
    let mut keys = std::collections::HashMap::new();
    for (index, values) in assignments.into_iter().enumerate() {
        let key = key(&values);
        let label = format!("point {index} ({key})");
        if let Some(other) = keys.insert(key.clone(), index) {
            let m =
                format!("points {other} and {index} have the same key {key}: give distinct values");
            problems.report(fail(&file, text, "sweep", m), label.clone());
            continue;
        }
        let mut scene = base.clone();
        scene.sweep = None;
        scene.name = Some(format!("{name}-{key}"));
        scene.output.dir = Some(dir.join("points").join(&key).display().to_string());
        let mut ok = true;
        for (field, value, origin) in &values {
            if let Err(m) = apply(&mut scene, *field, *value) {
                let at = format!("sweep.{}.{}", origin.section, field.name());
                problems.report(fail(&file, text, &at, m), label.clone());
                ok = false;
            }
        }
        if !ok {
            continue;
        }
        match scene::resolve(scene, text, path) {
            Ok(resolved) => points.push(Point {
                index,
                key,
                values: values.iter().map(|(f, v, _)| (*f, *v)).collect(),
                resolved,
            }),
            Err(SceneErrors(list)) => {
                for e in list {
                    problems.report(at_sweep(e, &values, text), label.clone());
                }
            }
        }
    }
    if problems.0.is_empty() {
        return Ok((axes, points));
    }
    Err(problems.into_errors())
}

/// A problem with a swept value is shown where the sweep sets it, naming the value.
fn at_sweep(mut e: SceneError, values: &Assignment, text: &str) -> SceneError {
    if let Some((f, v, origin)) = values.iter().find(|(f, _, _)| e.field == f.scene_field()) {
        let at = format!("sweep.{}.{}", origin.section, f.name());
        e.position = scene::locate(text, &at).or(e.position);
        e.message = format!("{}={} set by {at}: {}", f.name(), v.key_text(), e.message);
    }
    e
}

/// The folder a sweep writes to: `--output`, else the scene's `output.dir`, else
/// `out/<name>`.
pub fn sweep_dir(base: &Scene, name: &str, output: Option<&Path>) -> PathBuf {
    match (output, &base.output.dir) {
        (Some(o), _) => o.to_path_buf(),
        (None, Some(d)) => PathBuf::from(d),
        (None, None) => PathBuf::from(format!("out/{name}")),
    }
}
