//! Reading scene files: the file itself (bounded, UTF-8), its RON syntax, and then the
//! checks of [`super::resolve`].

use super::{resolve, Resolved, Scene, SceneError, SceneErrors};
use std::path::Path;

/// The RON options scenes are read and written with: optional fields written plainly
/// (`dir: "out/x"`, not `dir: Some("out/x")`), and a system's parameters written as its own
/// (`CellList(skin: 0.3)`, a newtype variant around the parameter struct).
pub fn ron_options() -> ron::Options {
    ron::Options::default()
        .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
        .with_default_extension(ron::extensions::Extensions::UNWRAP_VARIANT_NEWTYPES)
}

/// Largest scene file read: far above any hand-written scene or explicit list of particles
/// the engine can run, and a bound on what a wrong path (a device, a huge file) can cost.
pub const MAX_SCENE_BYTES: u64 = 256 << 20;

/// Reads, parses and validates a scene file.
pub fn load(path: &Path) -> Result<Resolved, SceneErrors> {
    parse(&read(path)?, path)
}

/// Reads a scene file's text: a regular file or a pipe, UTF-8, at most [`MAX_SCENE_BYTES`].
pub fn read(path: &Path) -> Result<String, SceneErrors> {
    let file = path.display().to_string();
    let fail = |message: String| {
        SceneErrors(vec![SceneError {
            file: file.clone(),
            position: None,
            field: String::new(),
            message,
        }])
    };
    let meta =
        std::fs::metadata(path).map_err(|e| fail(format!("cannot read the scene file: {e}")))?;
    // A pipe ends (`tumble run <(generate-scene)`); a device such as /dev/zero need not.
    #[cfg(unix)]
    let device = {
        use std::os::unix::fs::FileTypeExt;
        let t = meta.file_type();
        t.is_char_device() || t.is_block_device()
    };
    #[cfg(not(unix))]
    let device = false;
    if meta.is_dir() || device {
        return Err(fail(
            "cannot read the scene file: it is a folder or a device, not a file".into(),
        ));
    }
    if meta.len() > MAX_SCENE_BYTES {
        return Err(fail(format!(
            "the scene file is {} MB, more than the {} MB a scene may have",
            meta.len() >> 20,
            MAX_SCENE_BYTES >> 20
        )));
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| {
            std::io::Read::read_to_end(&mut std::io::Read::take(f, MAX_SCENE_BYTES), &mut bytes)
        })
        .map_err(|e| fail(format!("cannot read the scene file: {e}")))?;
    String::from_utf8(bytes).map_err(|e| fail(format!("the scene file is not UTF-8 text: {e}")))
}

/// Parses and validates scene text; `path` names it in errors and gives the default name.
pub fn parse(text: &str, path: &Path) -> Result<Resolved, SceneErrors> {
    resolve(parse_scene(text, path)?, text, path)
}

/// Parses scene text without validating its values (see [`resolve`]).
pub fn parse_scene(text: &str, path: &Path) -> Result<Scene, SceneErrors> {
    let file = path.display().to_string();
    let scene: Scene = ron_options().from_str(text).map_err(|e| {
        SceneErrors(vec![SceneError {
            file: file.clone(),
            position: Some((e.span.start.line, e.span.start.col)),
            field: String::new(),
            message: explain_parse_error(&e.code),
        }])
    })?;
    Ok(scene)
}

/// What a parse error means to someone writing a scene: where the names it misses are listed.
fn explain_parse_error(code: &ron::Error) -> String {
    let base = code.to_string();
    match code {
        ron::Error::NoSuchStructField { .. } | ron::Error::MissingStructField { .. } => base,
        ron::Error::NoSuchEnumVariant { outer, .. } if outer.as_deref() == Some("Start") => {
            format!("{base} (`start` of a bidisperse fill; see `tumble systems`)")
        }
        ron::Error::NoSuchEnumVariant { .. } => format!(
            "{base} (systems are listed in `dynamics`, observers in `observers`; see `tumble systems`)"
        ),
        _ => base,
    }
}
