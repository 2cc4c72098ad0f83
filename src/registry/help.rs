//! `tumble systems` and the lists in `tumble run --help`, generated from the registry.

use super::kinds::{Kind, BOXES, PARTICLES, SHAPES, STARTS};
use super::{Info, ObserverSpec, Role, SystemSpec};
use crate::scene::{default_dynamics, ShapeSpec};
use std::fmt::Write;

/// Width of the example column.
const COLUMN: usize = 34;

fn entry(out: &mut String, example: &str, help: &str, more: &[&str]) {
    if example.len() + 2 < COLUMN {
        let _ = writeln!(out, "  {example:<width$}{help}", width = COLUMN - 2);
    } else {
        let _ = writeln!(out, "  {example}");
        let _ = writeln!(out, "  {:<width$}{help}", "", width = COLUMN - 2);
    }
    for line in more {
        let _ = writeln!(out, "  {:<width$}{line}", "", width = COLUMN - 2);
    }
}

fn kinds(out: &mut String, title: &str, list: &[Kind]) {
    let _ = writeln!(out, "\n{title}");
    for k in list {
        entry(out, k.example, k.help, &[]);
    }
}

/// A system's help line: its role, then what it is.
fn system_help(e: &Info) -> String {
    format!("{}: {}", e.role.noun(), e.help)
}

/// The default dynamics of a shape, as names.
fn defaults(shape: ShapeSpec) -> String {
    default_dynamics(&shape)
        .iter()
        .map(|s| s.name())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Everything a scene may name: systems, observers, boxes, particles.
pub fn systems_help() -> String {
    let mut out = String::from(
        "Systems (scene field `dynamics`; they run in the order listed, which must be: broadphase,\n\
         narrowphase, force laws (their forces add up in the order written), mobility, integrator;\n\
         defaults shown):\n",
    );
    for role in [
        Role::Broadphase,
        Role::Narrowphase,
        Role::PairLaw,
        Role::Mobility,
        Role::Integrator,
    ] {
        for e in SystemSpec::ENTRIES.iter().filter(|e| e.role == role) {
            entry(&mut out, e.example, &system_help(e), e.more);
        }
    }
    let _ = writeln!(
        out,
        "Defaults: Spherocylinder -> {};\n          Ellipsoid      -> {}.",
        defaults(ShapeSpec::Spherocylinder { alpha: 1.0 }),
        defaults(ShapeSpec::Ellipsoid { alpha: 0.2 })
    );
    out.push_str("\nObservers (scene field `observers`):\n");
    out.push_str(&observers_help());
    kinds(&mut out, "Boxes (scene field `box`):", BOXES);
    kinds(&mut out, "Particles (scene field `particles`):", PARTICLES);
    kinds(&mut out, "Shapes (`shape` of `particles`):", SHAPES);
    kinds(&mut out, "Starts of a bidisperse fill (`start`):", STARTS);
    out
}

/// The observers, one entry each (also in `tumble run --help`).
pub fn observers_help() -> String {
    let mut out = String::new();
    for e in ObserverSpec::ENTRIES {
        entry(&mut out, e.example, e.help, e.more);
    }
    out
}

/// The tables the observers write, one line each (`<table>.csv`, what it holds, which
/// observer), for `tumble run --help`; every line but the first indented by two spaces.
pub fn tables_help() -> String {
    let mut lines = Vec::new();
    for e in ObserverSpec::ENTRIES {
        for t in e.tables {
            // At least one space after the name, however long (`density_correlation.csv`).
            lines.push(format!(
                "{:<19} {} (observer {})",
                format!("{}.csv", t.name),
                e.help,
                e.name
            ));
        }
    }
    let mut out = lines.join("\n  ");
    out.push('\n');
    out
}

/// The figures drawn from the observers' tables, one line each, for `tumble plot --help`.
pub fn figures_help() -> String {
    let mut out = String::new();
    for e in ObserverSpec::ENTRIES {
        for t in e.tables {
            let _ = write!(
                out,
                "\n  {:<21}if the run had the {} observer",
                t.name, e.name
            );
        }
    }
    out
}

/// The README's table of systems and observers, in the order `tumble systems` lists them (a
/// test checks that the README holds it verbatim).
pub fn readme_table() -> String {
    let mut out =
        String::from("| scene syntax (defaults) | role | what it is |\n| --- | --- | --- |\n");
    let roles = [
        Role::Broadphase,
        Role::Narrowphase,
        Role::PairLaw,
        Role::Mobility,
        Role::Integrator,
    ];
    let systems = roles
        .into_iter()
        .flat_map(|role| SystemSpec::ENTRIES.iter().filter(move |e| e.role == role));
    for e in systems.chain(ObserverSpec::ENTRIES.iter()) {
        let text = std::iter::once(e.help)
            .chain(e.more.iter().copied())
            .collect::<Vec<_>>()
            .join(" ")
            .replace('<', "&lt;")
            .replace('>', "&gt;");
        let _ = writeln!(out, "| `{}` | {} | {text} |", e.example, e.role.noun());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_table_line_keeps_its_file_name_apart_from_its_text() {
        let help = tables_help();
        let mut names = 0;
        for e in ObserverSpec::ENTRIES {
            for t in e.tables {
                let name = format!("{}.csv ", t.name);
                assert!(
                    help.lines().any(|l| l.trim_start().starts_with(&name)),
                    "{name:?} is not followed by a space in:\n{help}"
                );
                names += 1;
            }
        }
        assert!(names >= 3, "the registry lists {names} tables");
    }
}
