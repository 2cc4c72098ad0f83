//! The sweep's tables as read for its figures, and how their rows are grouped into curves:
//! one curve per combination of the parameters that vary, labelled by their values.

use crate::figure::PlotError;
use std::fs;
use std::path::Path;

/// A CSV table with text cells.
pub struct Table {
    /// Column names.
    pub names: Vec<String>,
    /// Rows of cells.
    pub rows: Vec<Vec<String>>,
}

/// Splits one CSV line, honouring double quotes.
fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

impl Table {
    /// Reads a CSV file.
    pub fn read(path: &Path) -> Result<Table, PlotError> {
        let text = fs::read_to_string(path).map_err(|e| PlotError::io("read", path, e))?;
        let mut lines = text.lines();
        let names = split_csv(lines.next().unwrap_or(""));
        let rows = lines
            .filter(|l| !l.is_empty())
            .map(split_csv)
            .filter(|r| r.len() == names.len())
            .collect();
        Ok(Table { names, rows })
    }
    /// The index of a column, if the table has it.
    pub(super) fn col(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }
    /// A cell as a number (NaN if empty or absent).
    pub fn num(&self, row: usize, name: &str) -> f64 {
        self.col(name)
            .and_then(|k| self.rows[row][k].parse().ok())
            .unwrap_or(f64::NAN)
    }
    /// A cell as text (empty if absent).
    pub fn text(&self, row: usize, name: &str) -> &str {
        self.col(name).map_or("", |k| self.rows[row][k].as_str())
    }
}

/// Parameters that may vary between curves, and how they are labelled.
const PARAMS: [(&str, &str); 6] = [
    ("alpha", "α"),
    ("strain_rate", "γ̇"),
    ("phi", "φ"),
    ("count", "N"),
    ("dt", "Δt"),
    ("box", ""),
];

/// The parameters of [`PARAMS`] that take more than one value over `rows`.
pub(super) fn varying(t: &Table, rows: &[usize]) -> Vec<&'static str> {
    PARAMS
        .iter()
        .map(|(p, _)| *p)
        .filter(|p| {
            let mut vals: Vec<&str> = rows.iter().map(|r| t.text(*r, p)).collect();
            vals.sort();
            vals.dedup();
            vals.len() > 1
        })
        .collect()
}

/// A parameter's value as the sweep's file names write it (numbers short).
pub(super) fn short(v: &str) -> String {
    v.parse::<f64>()
        .map(crate::sweep::spec::short_number)
        .unwrap_or_else(|_| v.to_string())
}

/// The legend text of a curve: its values of the parameters that vary between curves.
pub(super) fn curve_label(t: &Table, row: usize, params: &[&str]) -> String {
    params
        .iter()
        .map(|p| {
            let sym = PARAMS.iter().find(|(n, _)| n == p).map_or("", |(_, s)| *s);
            if sym.is_empty() {
                t.text(row, p).to_string()
            } else {
                format!("{sym} = {}", short(t.text(row, p)))
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Rows grouped into curves by their values of `params`, each sorted by `x`.
pub(super) fn curves(t: &Table, rows: &[usize], params: &[&str], x: &str) -> Vec<Vec<usize>> {
    let mut groups: Vec<(Vec<String>, Vec<usize>)> = Vec::new();
    for &r in rows {
        let id: Vec<String> = params.iter().map(|p| t.text(r, p).to_string()).collect();
        match groups.iter_mut().find(|(g, _)| *g == id) {
            Some((_, m)) => m.push(r),
            None => groups.push((id, vec![r])),
        }
    }
    // Curves ordered by their parameter values (numerically where they are numbers).
    groups.sort_by(|a, b| {
        a.0.iter()
            .zip(&b.0)
            .map(|(x, y)| match (x.parse::<f64>(), y.parse::<f64>()) {
                (Ok(p), Ok(q)) => p.total_cmp(&q),
                _ => x.cmp(y),
            })
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    groups
        .into_iter()
        .map(|(_, mut m)| {
            m.sort_by(|a, b| t.num(*a, x).total_cmp(&t.num(*b, x)));
            m
        })
        .collect()
}
