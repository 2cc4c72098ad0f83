//! Where a scene's problems are: the [`Checker`] that collects them, and the search of a
//! field's line and column in the scene's text.

use super::SceneError;

/// Collects the problems of a scene, each located in its text by its field.
pub struct Checker<'a> {
    pub(super) text: &'a str,
    pub(super) file: String,
    /// The problems found so far.
    pub errors: Vec<SceneError>,
}

impl Checker<'_> {
    /// Records a problem with `field` (a dotted path, located in the text).
    pub fn fail(&mut self, field: &str, message: impl Into<String>) {
        self.errors.push(SceneError {
            file: self.file.clone(),
            position: locate(self.text, field),
            field: field.to_string(),
            message: message.into(),
        });
    }

    /// Records a problem unless `value` is finite and > 0 (`hint` says what it is).
    pub fn positive(&mut self, field: &str, value: f64, hint: &str) {
        if !(value.is_finite() && value > 0.0) {
            self.fail(
                field,
                format!("{value} is not accepted: it must be a finite number > 0 ({hint})"),
            );
        }
    }
}

/// Line and column of the field at a dotted path, found by searching the keys in order.
pub fn locate(text: &str, path: &str) -> Option<(usize, usize)> {
    let mut from = 0usize;
    let mut found = None;
    for key in path.split('.') {
        let key = key.split('[').next().unwrap_or(key);
        let at = find_key(&text[from..], key)? + from;
        from = at + key.len();
        found = Some(at);
    }
    let at = found?;
    let line = text[..at].matches('\n').count() + 1;
    let col = at - text[..at].rfind('\n').map(|p| p + 1).unwrap_or(0) + 1;
    Some((line, col))
}

/// Offset of `key` used as a field name (`key:`) or variant (`Key(`), skipping comments.
fn find_key(text: &str, key: &str) -> Option<usize> {
    let bytes = text.as_bytes();
    let mut search = 0;
    while let Some(p) = text[search..].find(key) {
        let at = search + p;
        search = at + key.len();
        let before_ok =
            at == 0 || !(bytes[at - 1].is_ascii_alphanumeric() || bytes[at - 1] == b'_');
        let rest = text[at + key.len()..].trim_start();
        let after_ok = rest.starts_with(':') || rest.starts_with('(');
        let line_start = text[..at].rfind('\n').map(|p| p + 1).unwrap_or(0);
        let in_comment = text[line_start..at].contains("//");
        if before_ok && after_ok && !in_comment {
            return Some(at);
        }
    }
    None
}
