//! How the systems of a scene fit together, checked from the registry's entries alone: counts
//! per role, each entry's shape and requirements, and the order written (which is the order
//! that runs).
//!
//! The step runs the broadphase, then the integrator, which evaluates the force pipeline as
//! its scheme needs: the narrowphase, the pair laws in the order written (their pair forces
//! add up in that order), and the mobility. So a scene lists them in that order:
//! broadphase, narrowphase, pair laws, mobility, integrator; any other order is refused with
//! what to move where.

use super::{Dynamics, Info, Need, Role, SystemSpec};
use crate::scene::{Checker, ShapeSpec};

/// The name of a shape as scenes write it.
fn shape_name(shape: &ShapeSpec) -> &'static str {
    match shape {
        ShapeSpec::Spherocylinder { .. } => "Spherocylinder",
        ShapeSpec::Ellipsoid { .. } => "Ellipsoid",
    }
}

/// What a scene could list for `role`: the examples, each with what it is for.
fn options(role: Role) -> String {
    SystemSpec::ENTRIES
        .iter()
        .filter(|e| e.role == role)
        .filter(|e| e.role != Role::PairLaw || e.elastic)
        .map(|e| match (e.shape, e.dynamics) {
            (_, Some(Dynamics::Overdamped)) => format!("{} for overdamped dynamics", e.example),
            (_, Some(Dynamics::Inertial)) => format!("{} for inertial dynamics", e.example),
            (Some((shape, _)), None) => format!("{} ({shape} particles)", e.example),
            (None, None) => e.example.to_string(),
        })
        .collect::<Vec<_>>()
        .join(" or ")
}

/// Checks the dynamics of a scene whose particles have `shape`.
pub fn check_dynamics(c: &mut Checker, systems: &[SystemSpec], shape: &ShapeSpec) {
    let infos: Vec<&'static Info> = systems.iter().map(|s| s.params().info()).collect();
    let count = |role: Role| infos.iter().filter(|e| e.role == role).count();
    let counts_ok = check_counts(c, &infos, &count);
    let integrator = infos.iter().find(|e| e.role == Role::Integrator);
    for e in &infos {
        for r in e.requires {
            let (ok, found) = match r.need {
                Need::One(role) => (count(role) == 1, count(role)),
                Need::No(role) => (count(role) == 0, count(role)),
                Need::Integrator(d) => (integrator.is_none_or(|i| i.dynamics == Some(d)), 0),
            };
            if !ok {
                c.fail("dynamics", r.message.replace("{found}", &found.to_string()));
            }
        }
        if let Some((s, message)) = e.shape {
            if s != shape_name(shape) {
                c.fail("dynamics", message);
            }
        }
    }
    for s in systems {
        s.params().validate(c);
    }
    if counts_ok {
        check_order(c, &infos);
    }
}

/// Exactly one broadphase, narrowphase and integrator, an elastic force law, at most one of
/// an entry that says so; true if all hold.
fn check_counts(c: &mut Checker, infos: &[&'static Info], count: &dyn Fn(Role) -> usize) -> bool {
    let before = c.errors.len();
    for (role, what) in [
        (Role::Broadphase, "broadphase systems"),
        (Role::Narrowphase, "narrowphase systems"),
        (Role::Integrator, "integrators"),
    ] {
        let n = count(role);
        if n != 1 {
            c.fail(
                "dynamics",
                format!("found {n} {what}; exactly one is needed: {}", options(role)),
            );
        }
    }
    if !infos.iter().any(|e| e.role == Role::PairLaw && e.elastic) {
        c.fail(
            "dynamics",
            format!("no force law: add {}", options(Role::PairLaw)),
        );
    }
    for e in SystemSpec::ENTRIES.iter().filter(|e| e.at_most_one) {
        let n = infos.iter().filter(|o| o.name == e.name).count();
        if n > 1 {
            c.fail(
                "dynamics",
                format!("found {n} {} systems; give at most one", e.name),
            );
        }
    }
    c.errors.len() == before
}

/// The written order must be the order that runs (see the module docs).
fn check_order(c: &mut Checker, infos: &[&'static Info]) {
    for (k, e) in infos.iter().enumerate() {
        // The first earlier entry whose role runs later than this one's.
        let Some(late) = infos[..k].iter().find(|o| o.role > e.role) else {
            continue;
        };
        let what = match e.role {
            Role::Broadphase => "keeps the candidate pairs every later system reads",
            Role::Narrowphase => "finds the contacts the force laws act on",
            Role::PairLaw => "adds pair forces the mobility and the integrator read",
            Role::Mobility => "turns the total forces into velocities for the integrator",
            Role::Integrator | Role::Observer => "closes the step",
        };
        c.fail(
            "dynamics",
            format!(
                "{} {what}: list it before {} (the dynamics run in the order written: broadphase, narrowphase, force laws, mobility, integrator)",
                e.name, late.name
            ),
        );
    }
}
