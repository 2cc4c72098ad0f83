//! The registry is the one list of what a scene may name: the scene enums, `tumble systems`,
//! the README's table and the role checks all follow it.

mod common;

use std::path::Path;
use tumble::registry::{help, ObserverSpec, Role, SystemSpec};
use tumble::scene::{parse, Resolved};

/// A small 2D scene with the given dynamics (and optional observers).
fn scene_2d(dynamics: &str, observers: &str) -> String {
    format!(
        "(particles: Bidisperse(shape: Spherocylinder(alpha: 1.0), count: 16, phi: 0.5, \
         start: Overlapping), box: LeesEdwards(strain_rate: 1e-3), dynamics: {dynamics}, \
         {observers} run: (duration: Steps(4)))"
    )
}

/// The same in 3D.
fn scene_3d(dynamics: &str) -> String {
    format!(
        "(particles: Bidisperse(shape: Ellipsoid(alpha: 0.2), count: 16, phi: 0.3, \
         start: Overlapping), box: LeesEdwards(strain_rate: 1e-3), dynamics: {dynamics}, \
         run: (duration: Steps(4)))"
    )
}

fn errors(text: &str) -> String {
    match parse(text, Path::new("r.ron")) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn accepted(text: &str) -> Resolved {
    parse(text, Path::new("r.ron")).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

/// Every registered system's example is valid scene syntax that parses to that entry, and
/// every observer's example builds and runs in a scene of each dimension it fits.
#[test]
fn every_example_parses_to_its_entry() {
    for e in SystemSpec::ENTRIES {
        let spec: SystemSpec = tumble::scene::ron_options()
            .from_str(e.example)
            .unwrap_or_else(|err| panic!("{}: {err}", e.example));
        assert_eq!(spec.name(), e.name, "{}", e.example);
        assert_eq!(spec.params().info().role, e.role, "{}", e.name);
    }
    for e in ObserverSpec::ENTRIES {
        let spec: ObserverSpec = tumble::scene::ron_options()
            .from_str(e.example)
            .unwrap_or_else(|err| panic!("{}: {err}", e.example));
        assert_eq!(spec.name(), e.name);
        let text = scene_2d(
            "[CellList(), SpineContacts, HarmonicRepulsion(), MeanFieldDrag(), Heun()]",
            &format!("observers: [{}],", e.example),
        );
        let mut sim = tumble::model::build(&accepted(&text)).unwrap();
        sim.step().unwrap();
    }
}

/// `tumble systems` names every entry with its role; the README's table is the registry's.
#[test]
fn the_listings_and_the_readme_table_follow_the_registry() {
    let listing = help::systems_help();
    for e in SystemSpec::ENTRIES {
        let line = format!("{}: {}", e.role.noun(), e.help);
        assert!(listing.contains(e.example), "{} not listed", e.name);
        assert!(listing.contains(&line), "{line} not listed");
    }
    for e in ObserverSpec::ENTRIES {
        assert!(listing.contains(e.example), "{} not listed", e.name);
    }
    let out = common::tumble().arg("systems").output().unwrap();
    assert_eq!(
        String::from_utf8(out.stdout).unwrap().trim_end(),
        listing.trim_end()
    );

    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let table = help::readme_table();
    assert!(
        readme.contains(&table),
        "README.md must hold the registry's table (from tumble::registry::help::readme_table):\n{table}"
    );
    // Every table an observer writes is listed in `run --help`.
    let out = common::tumble().args(["run", "--help"]).output().unwrap();
    let run_help = String::from_utf8(out.stdout).unwrap();
    for t in ObserverSpec::all_tables() {
        assert!(
            run_help.contains(&format!("{t}.csv")),
            "{t} not in run --help"
        );
    }
}

/// The resolved scene prints systems in the syntax a user writes (newtype variants around
/// parameter structs print unwrapped), and reads back to the same scene.
#[test]
fn resolved_scenes_print_the_written_syntax_and_read_back() {
    let r = accepted(&scene_2d(
        "[CellList(skin: 0.25), SpineContacts, HertzianRepulsion(k_e: 2.0), HarmonicRepulsion(), MeanFieldDrag(), Heun(dt: 0.01)]",
        "observers: [Nematic, ContactAngles(bins: 12)],",
    ));
    let text = r.to_ron();
    for s in [
        "CellList(\n",
        "skin: 0.25",
        "SpineContacts,",
        "HertzianRepulsion(\n",
        "ContactAngles(\n",
        "bins: 12",
    ] {
        assert!(text.contains(s), "{s:?} not in\n{text}");
    }
    assert!(
        !text.contains("CellList((") && !text.contains("Some("),
        "{text}"
    );
    let again = accepted(&text);
    assert_eq!(again.scene, r.scene);
}

/// The role checks read the entries: any elastic force law counts, the order written is
/// the order that runs, and each entry's requirements are enforced with its own message.
#[test]
fn role_checks_come_from_the_entries() {
    // A Hertzian law alone is a force law (the old checks knew only HarmonicRepulsion).
    accepted(&scene_2d(
        "[CellList(), SpineContacts, HertzianRepulsion(), MeanFieldDrag(), Heun()]",
        "",
    ));
    // Pair laws run in the order written: both orders are accepted.
    accepted(&scene_2d(
        "[CellList(), SpineContacts, HertzianRepulsion(), HarmonicRepulsion(), MeanFieldDrag(), Heun()]",
        "",
    ));
    accepted(&scene_2d(
        "[CellList(), SpineContacts, HarmonicRepulsion(), HertzianRepulsion(), MeanFieldDrag(), Heun()]",
        "",
    ));
    // A force law before its narrowphase cannot run in that order.
    let e = errors(&scene_2d(
        "[CellList(), HarmonicRepulsion(), SpineContacts, MeanFieldDrag(), Heun()]",
        "",
    ));
    assert!(
        e.contains("SpineContacts finds the contacts the force laws act on: list it before HarmonicRepulsion"),
        "{e}"
    );
    assert!(e.contains("r.ron:1:"), "positioned: {e}");
    let e = errors(&scene_2d(
        "[Heun(), CellList(), SpineContacts, HarmonicRepulsion(), MeanFieldDrag()]",
        "",
    ));
    assert!(e.contains("list it before Heun"), "{e}");
    // Requirements of single entries.
    let e = errors(&scene_2d(
        "[CellList(), SpineContacts, HarmonicRepulsion(), Heun()]",
        "",
    ));
    assert!(
        e.contains("Heun integrates overdamped dynamics and needs exactly one mobility, found 0"),
        "{e}"
    );
    let e = errors(&scene_2d(
        "[CellList(), SpineContacts, HarmonicRepulsion(), ContactDamping(), MeanFieldDrag(), Heun()]",
        "",
    ));
    assert!(
        e.contains("ContactDamping acts on velocities that only inertial dynamics has"),
        "{e}"
    );
    let e = errors(&scene_3d(
        "[CellList(), SpineContacts, HarmonicRepulsion(), ContactDamping(), VelocityVerlet()]",
    ));
    assert!(e.contains("Spherocylinder"), "{e}");
    let e = errors(&scene_2d(
        "[CellList(), SpineContacts, ContactDamping(), MeanFieldDrag(), Heun()]",
        "",
    ));
    assert!(
        e.contains("no force law: add HarmonicRepulsion(k_e: 1.0)"),
        "{e}"
    );
    assert!(
        e.contains("HertzianRepulsion(k_e: 1.0)"),
        "every elastic law is offered: {e}"
    );
    let e = errors(&scene_2d(
        "[CellList(), CellList(), SpineContacts, HarmonicRepulsion(), MeanFieldDrag(), Heun()]",
        "",
    ));
    assert!(e.contains("found 2 broadphase systems"), "{e}");
}

/// A system of one dimension asked for in the other is refused by its build, naming both.
#[test]
fn a_system_of_one_dimension_is_refused_in_the_other() {
    use tumble::registry::{only_in, Part};
    use tumble_systems::space::{Space2, Space3};
    let part = Part::<Space2>::Mobility(Box::new(tumble_systems::drag::MeanFieldDrag::new(1.0)));
    let err = match only_in::<Space2, Space3>("MeanFieldDrag", part) {
        Ok(_) => panic!("a 2D mobility was handed to a 3D simulation"),
        Err(e) => e,
    };
    assert_eq!(
        err,
        "MeanFieldDrag exists in 2D only, and this is a 3D simulation"
    );
    let part = Part::<Space2>::Mobility(Box::new(tumble_systems::drag::MeanFieldDrag::new(1.0)));
    assert!(only_in::<Space2, Space2>("MeanFieldDrag", part).is_ok());
}

/// Roles are listed in the order the step runs them.
#[test]
fn roles_are_ordered_as_the_step_runs_them() {
    assert!(Role::Broadphase < Role::Narrowphase);
    assert!(Role::Narrowphase < Role::PairLaw);
    assert!(Role::PairLaw < Role::Mobility);
    assert!(Role::Mobility < Role::Integrator);
    // Exactly one integrator per dynamics kind is registered with a time step.
    for e in SystemSpec::ENTRIES
        .iter()
        .filter(|e| e.role == Role::Integrator)
    {
        assert!(e.dynamics.is_some(), "{} says what it integrates", e.name);
        let spec: SystemSpec = tumble::scene::ron_options().from_str(e.example).unwrap();
        assert!(spec.params().time_step().is_some(), "{} has a dt", e.name);
    }
}
