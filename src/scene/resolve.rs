//! Validation: a parsed scene's defaults filled in and its values checked, each problem
//! located in the scene's text by its field ([`Checker`](super::Checker)).

use super::*;
use std::path::Path;

/// Fills in a scene's defaults and checks its values; `text` (the scene's source, for the
/// positions of errors) and `path` name it in errors, and the path gives the default name.
pub fn resolve(mut scene: Scene, text: &str, path: &Path) -> Result<Resolved, SceneErrors> {
    let mut c = Checker {
        text,
        file: path.display().to_string(),
        errors: Vec::new(),
    };
    if scene.sweep.is_some() {
        c.fail(
            "sweep",
            format!("this scene is a sweep of many points: run it with `tumble sweep {}` (`tumble sweep {} --list` shows its points)", path.display(), path.display()),
        );
        return Err(SceneErrors(c.errors));
    }
    let shape = match &scene.particles {
        Particles::Bidisperse { shape, .. } | Particles::Explicit { shape, .. } => *shape,
    };
    let dim = shape.dim();
    check_particles(&mut c, &scene, dim);
    let rate = resolve_box(&mut c, &mut scene, dim);
    let dynamics = resolve_systems(&mut c, &mut scene, &shape);
    let dt = SystemSpec::time_step_of(&dynamics).unwrap_or(f64::NAN);
    let spans = Spans {
        rate,
        dt,
        strain_per_step: rate.abs() * dt,
    };
    let run = resolve_run(&mut c, &mut scene, &spans);
    let trajectory_steps = resolve_trajectory(&mut c, &scene, &spans, run.steps);
    let checkpoint = resolve_checkpoint(&mut c, &scene, &spans);
    let warnings = if c.errors.is_empty() {
        check_time_step(&mut c, &scene)
    } else {
        Vec::new()
    };
    resolve_name(&mut c, &mut scene, path);
    let RunSteps {
        steps,
        sample_steps,
        discard_steps,
    } = run;
    if c.errors.is_empty() {
        Ok(Resolved {
            scene,
            source: path.to_path_buf(),
            steps,
            sample_steps,
            discard_steps,
            trajectory_steps,
            checkpoint,
            warnings,
        })
    } else {
        Err(SceneErrors(c.errors))
    }
}

/// Checks the particles: shape, sizes, and the fill or the explicit list.
fn check_particles(c: &mut Checker, scene: &Scene, dim: usize) {
    let shape = match &scene.particles {
        Particles::Bidisperse { shape, .. } | Particles::Explicit { shape, .. } => *shape,
    };
    let alpha = shape.alpha();
    if !(alpha.is_finite() && alpha >= 0.0) {
        c.fail(
            "particles.shape.alpha",
            format!("{alpha} is not accepted: the asphericity must be finite and >= 0 (0 gives disks or spheres)"),
        );
    }
    let size_ratio = match &scene.particles {
        Particles::Bidisperse { size_ratio, .. } | Particles::Explicit { size_ratio, .. } => {
            *size_ratio
        }
    };
    if !(size_ratio.is_finite() && size_ratio >= 1.0) {
        c.fail(
            "particles.size_ratio",
            format!("{size_ratio} is not accepted: the big/small size ratio must be finite and >= 1 (the paper uses 1.4)"),
        );
    }
    match &scene.particles {
        Particles::Bidisperse { count, phi, .. } => {
            if *count > MAX_PARTICLES {
                c.fail(
                    "particles.count",
                    format!("{count} is not accepted: at most {MAX_PARTICLES} particles (particle indices are 32-bit and every particle costs about {} bytes)", crate::model::BYTES_PER_PARTICLE),
                );
            } else if *count == 0 || count % 2 == 1 {
                c.fail(
                    "particles.count",
                    format!("{count} is not accepted: a bidisperse fill needs an even number > 0 of particles (equal numbers of small and big), e.g. 1024"),
                );
            }
            if !(phi.is_finite() && *phi > 0.0 && *phi < 1.0) {
                c.fail(
                    "particles.phi",
                    format!("{phi} is not accepted: the packing fraction must lie strictly between 0 and 1, e.g. 0.84"),
                );
            }
        }
        Particles::Explicit {
            box_size,
            particles,
            ..
        } => {
            if box_size.len() != dim || box_size.iter().any(|l| !(l.is_finite() && *l > 0.0)) {
                c.fail(
                    "particles.box_size",
                    format!("{box_size:?} is not accepted: give {dim} finite side lengths > 0 for a {dim}D shape"),
                );
            }
            if particles.is_empty() {
                c.fail(
                    "particles.particles",
                    "the list is empty: place at least one particle",
                );
            }
            for (k, p) in particles.iter().enumerate() {
                check_placed(c, k, p, dim);
            }
        }
    }
}

/// Checks particle `k` of an explicit list in `dim` dimensions.
fn check_placed(c: &mut Checker, k: usize, p: &Placed, dim: usize) {
    if p.position.len() != dim || p.position.iter().any(|x| !x.is_finite()) {
        c.fail(
            "particles.particles",
            format!(
                "particle {k}: position {:?} is not accepted: give {dim} finite coordinates",
                p.position
            ),
        );
    }
    if let Size::Diameter(d) = p.size {
        if !(d.is_finite() && d > 0.0) {
            c.fail(
                "particles.particles",
                format!("particle {k}: Diameter({d}) must be finite and > 0"),
            );
        }
    }
    if !p.angle.is_finite() {
        c.fail(
            "particles.particles",
            format!("particle {k}: angle must be finite"),
        );
    }
    if dim == 3 && p.angle != 0.0 {
        c.fail(
            "particles.particles",
            format!("particle {k}: `angle` is for 2D shapes; give `axis: [x, y, z]` in 3D"),
        );
    }
    if dim == 2 && p.axis.is_some() {
        c.fail(
            "particles.particles",
            format!("particle {k}: `axis` is for 3D shapes; give `angle` in 2D"),
        );
    }
    if let Some(a) = &p.axis {
        let n: f64 = a.iter().map(|x| x * x).sum();
        if a.len() != 3 || !(n.is_finite() && n > 0.0) {
            c.fail(
                "particles.particles",
                format!("particle {k}: axis {a:?} must be 3 finite numbers, not all zero"),
            );
        }
    }
}

/// Checks the box and fills in a pure-shear box's aspect; returns the strain rate.
fn resolve_box(c: &mut Checker, scene: &mut Scene, dim: usize) -> f64 {
    let rate = scene.sim_box.strain_rate();
    if !rate.is_finite() {
        c.fail(
            "box.strain_rate",
            format!("{rate} is not accepted: the strain rate must be finite"),
        );
    }
    if let BoxSpec::PureShear {
        aspect,
        strain_rate,
    } = scene.sim_box
    {
        match (&scene.particles, aspect) {
            (Particles::Explicit { .. }, Some(_)) => c.fail(
                "box.aspect",
                "explicit particles take their box from `box_size`: remove `aspect` or give the sides you want",
            ),
            (Particles::Explicit { .. }, None) => {}
            (Particles::Bidisperse { .. }, a) => {
                let a = a.unwrap_or(DEFAULT_ASPECT);
                c.positive("box.aspect", a, "the initial L_y/L_x, e.g. 8");
                scene.sim_box = BoxSpec::PureShear {
                    strain_rate,
                    aspect: Some(a),
                };
            }
        }
        if dim != 2 {
            c.fail(
                "box",
                "PureShear is available for 2D shapes only; use LeesEdwards or Still",
            );
        }
    }

    rate
}

/// Fills in and checks the dynamics and the observers; returns the dynamics.
fn resolve_systems(c: &mut Checker, scene: &mut Scene, shape: &ShapeSpec) -> Vec<SystemSpec> {
    let mut dynamics = scene
        .dynamics
        .clone()
        .unwrap_or_else(|| default_dynamics(shape));
    let written = dynamics.clone();
    for s in dynamics.iter_mut() {
        s.resolve(&written, c);
    }
    crate::registry::checks::check_dynamics(c, &dynamics, shape);
    scene.dynamics = Some(dynamics.clone());
    if scene.observers.is_none() {
        scene.observers = Some(default_observers());
    }
    for o in scene.observers.iter().flatten() {
        o.params().validate(scene, c);
    }

    dynamics
}

/// What converts a span of the run into steps: the strain rate and the time step.
struct Spans {
    rate: f64,
    dt: f64,
    strain_per_step: f64,
}

impl Spans {
    /// The steps of `span` (0, with the problem recorded, when it cannot be converted).
    fn steps(&self, c: &mut Checker, field: &str, span: &Span) -> u64 {
        match *span {
            Span::Steps(n) => n,
            Span::Strain(g) => {
                if !(g.is_finite() && g >= 0.0) {
                    c.fail(
                        field,
                        format!("Strain({g}) is not accepted: give a finite strain >= 0"),
                    );
                    0
                } else if !(self.rate.is_finite() && self.dt.is_finite() && self.dt > 0.0) {
                    // The strain rate or the time step is invalid and already reported: a
                    // span in strain cannot be converted, and saying so would only mislead.
                    0
                } else if !self.strain_per_step.is_finite() {
                    c.fail(field, format!("the strain per step, strain rate times dt, overflows ({}): lower the strain rate or the time step", self.strain_per_step));
                    0
                } else if self.strain_per_step == 0.0 {
                    if g > 0.0 {
                        c.fail(field, "a span in strain needs a box with a non-zero strain rate: use Steps(n) instead");
                    }
                    0
                } else {
                    span.steps(self.strain_per_step)
                }
            }
        }
    }
}

/// The run's lengths in steps.
struct RunSteps {
    steps: u64,
    sample_steps: u64,
    discard_steps: u64,
}

/// Checks the run's duration, sampling, transient and blocks, filling in their defaults.
fn resolve_run(c: &mut Checker, scene: &mut Scene, spans: &Spans) -> RunSteps {
    let run = scene.run.clone();
    let steps = spans.steps(c, "run.duration", &run.duration);
    // Past this the Lees-Edwards offset, strain times box height, keeps no digit below the
    // particle size: the run would be meaningless (and beyond ~1e308 not even a number).
    let total_strain = spans.strain_per_step * steps as f64;
    if total_strain > MAX_STRAIN {
        c.fail(
            "run.duration",
            format!(
                "the run reaches a strain of {total_strain:.3e}, beyond the {MAX_STRAIN:.0e} that double precision resolves: lower the strain rate or the number of steps"
            ),
        );
    }
    if steps == 0 && c.errors.is_empty() {
        c.fail(
            "run.duration",
            "the run is empty: give a duration of at least one step",
        );
    }
    let sample_every = run
        .sample_every
        .unwrap_or(Span::Steps((steps / 1000).max(1)));
    let sample_steps = spans.steps(c, "run.sample_every", &sample_every);
    if sample_steps == 0 && c.errors.is_empty() {
        c.fail(
            "run.sample_every",
            "the sampling interval is shorter than one step: give at least Steps(1)",
        );
    }
    let discard = run.discard.unwrap_or(Span::Steps(steps / 5));
    let discard_steps = spans.steps(c, "run.discard", &discard);
    if discard_steps >= steps && c.errors.is_empty() {
        c.fail(
            "run.discard",
            "the discarded transient covers the whole run: leave some steady state to average",
        );
    }
    if run.blocks == 0 {
        c.fail(
            "run.blocks",
            "0 is not accepted: give at least 1 block (2 or more for error bars), e.g. 10",
        );
    }
    scene.run.sample_every = Some(sample_every);
    scene.run.discard = Some(discard);
    RunSteps {
        steps,
        sample_steps,
        discard_steps,
    }
}

/// Checks the trajectory's cadence and flush interval; returns its steps between frames.
fn resolve_trajectory(c: &mut Checker, scene: &Scene, spans: &Spans, steps: u64) -> Option<u64> {
    scene.output.trajectory.map(|t| {
        let field = "output.trajectory.every";
        let n = spans.steps(c, field, &t.every);
        if n == 0 && c.errors.is_empty() {
            c.fail(field, "the interval is shorter than one step: give at least Steps(1), e.g. Strain(0.01)");
        }
        let flush = t.flush_seconds;
        if !(flush.is_finite() && flush > 0.0 && flush <= 3600.0) {
            c.fail("output.trajectory.flush_seconds", format!("{flush} is not accepted: give a wall time in seconds, > 0 and at most 3600, e.g. 2"));
        }
        // Log times are simulated time in ns (one time unit as one second) and must fit in u64.
        if steps as f64 * spans.dt * 1e9 >= u64::MAX as f64 {
            c.fail("output.trajectory", format!("the run ends at time {:e}, past what MCAP timestamps hold (1.8e10 time units at 1 ns each): shorten the run or record no trajectory", steps as f64 * spans.dt));
        }
        n
    })
}

/// Checks the checkpoint cadence.
fn resolve_checkpoint(c: &mut Checker, scene: &Scene, spans: &Spans) -> Option<CheckpointCadence> {
    scene.output.checkpoint.map(|cp| {
        let field = "output.checkpoint.every";
        match cp.every {
            CheckpointEvery::Steps(n) => {
                if n == 0 {
                    c.fail(field, "Steps(0) is not accepted: give at least Steps(1), e.g. Strain(0.5) or Seconds(600)");
                }
                CheckpointCadence::Steps(n.max(1))
            }
            CheckpointEvery::Strain(g) => {
                let n = spans.steps(c, field, &Span::Strain(g));
                if n == 0 && c.errors.is_empty() {
                    c.fail(field, "the interval is shorter than one step: give a longer strain, or Steps(n)");
                }
                CheckpointCadence::Steps(n.max(1))
            }
            CheckpointEvery::Seconds(t) => {
                if !(t.is_finite() && t > 0.0 && t <= 1e7) {
                    c.fail(field, format!("Seconds({t}) is not accepted: give a wall time in seconds, > 0 and at most 1e7, e.g. Seconds(600)"));
                }
                CheckpointCadence::Seconds(t)
            }
        }
    })
}

/// Fills in the name (from the file's) and the output folder, refusing a name that would
/// lead out of `out/`.
fn resolve_name(c: &mut Checker, scene: &mut Scene, path: &Path) {
    let name = scene.name.clone().unwrap_or_else(|| {
        path.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scene".into())
    });
    // The name becomes a folder under out/: it must not lead anywhere else.
    if name.is_empty()
        || name == "."
        || name == ".."
        || name.len() > 200
        || name
            .chars()
            .any(|ch| matches!(ch, '/' | '\\' | ':') || ch.is_control())
    {
        c.fail(
            "name",
            format!("{name:?} is not accepted: a scene name becomes the folder out/<name>; use letters, digits, '-', '_' or '.', without '/', '\\' or '..', at most 200 characters"),
        );
    }
    scene.name = Some(name.clone());
    if scene.output.dir.is_none() {
        scene.output.dir = Some(format!("out/{name}"));
    }
}

/// Refuses a time step beyond the stability limit of one contact (see [`crate::stability`]);
/// returns a warning for one above the limit a packing is expected to tolerate.
fn check_time_step(c: &mut Checker, scene: &Scene) -> Vec<String> {
    use crate::stability::{num, SAFETY};
    let Some(b) = crate::stability::bound(scene) else {
        return Vec::new();
    };
    let paper = format!("the paper uses dt = {} with {}", b.paper_dt, b.integrator);
    if b.dt > b.dt_max {
        c.fail(
            "dt",
            format!(
                "{} is beyond the stability limit of this scene: {}; in a packing, where a particle has several contacts, keep dt below about {} (the limit over {SAFETY}); {paper}",
                num(b.dt),
                b.explain(),
                num(b.advised()),
            ),
        );
        return Vec::new();
    }
    if b.dt > b.advised() {
        return vec![format!(
            "dt = {} is within the stability limit of one contact ({}) but above {}, the limit over {SAFETY}: a dense packing, where a particle has several contacts, is stiffer and may blow up ({}); {paper}",
            num(b.dt),
            num(b.dt_max),
            num(b.advised()),
            b.explain(),
        )];
    }
    Vec::new()
}
