//! `tumble contacts`: every contact of a scene's initial configuration, as JSON.

use super::{load, scene_failure, EXIT_RUN_FAILED};
use std::path::Path;
use std::process::ExitCode;
use tumble::model::build;

/// Prints the contacts of the scene at `scene` and returns the exit status.
pub fn contacts(scene: &Path) -> ExitCode {
    let resolved = match load(Some(scene)) {
        Ok(r) => r,
        Err(e) => return scene_failure(e),
    };
    let mut model = match build(&resolved) {
        Ok(m) => m,
        Err(e) => return scene_failure(e),
    };
    match model.contacts() {
        Ok(v) => {
            outln!("{}", serde_json::to_string_pretty(&v).expect("json"));
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(EXIT_RUN_FAILED)
        }
    }
}
