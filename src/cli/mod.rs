//! The subcommands of the `tumble` command line, one module each, and what they share: the
//! exit statuses, the scene loading and writing to standard output.

use std::path::Path;
use std::process::ExitCode;
use tumble::scene::{self, Resolved, SceneErrors};

/// Exit status of a command line that could not be understood (sysexits `EX_USAGE`).
pub const EXIT_USAGE: u8 = tumble::exit::USAGE;
/// Exit status of a scene (or an input file) that could not be accepted.
pub const EXIT_BAD_SCENE: u8 = tumble::exit::BAD_SCENE;
/// Exit status of a run that failed part way (its last good state was kept).
pub const EXIT_RUN_FAILED: u8 = tumble::exit::RUN_FAILED;
/// Exit status of an output folder or file that could not be used.
pub const EXIT_OUTPUT: u8 = tumble::exit::OUTPUT;
/// Exit status of a run stopped by a signal with a checkpoint written: `--resume` continues it.
pub const EXIT_STOPPED: u8 = tumble::exit::STOPPED;
/// Exit status of a `--resume` that found nothing it could continue from.
pub const EXIT_CANNOT_RESUME: u8 = tumble::exit::CANNOT_RESUME;
/// Exit status of a run refused because another run is writing to its output folder.
pub const EXIT_IN_USE: u8 = tumble::exit::IN_USE;

/// Writes to standard output; a closed pipe (`tumble contacts x.ron | head`) ends the program
/// quietly instead of panicking, any other write error is reported.
pub fn write_stdout(text: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        eprintln!("error: cannot write to standard output: {e}");
        std::process::exit(EXIT_OUTPUT as i32);
    }
}

/// `print!` through [`write_stdout`].
macro_rules! out {
    ($($t:tt)*) => { $crate::cli::write_stdout(&format!($($t)*)) };
}

/// `println!` through [`write_stdout`].
macro_rules! outln {
    ($($t:tt)*) => { $crate::cli::write_stdout(&format!("{}\n", format_args!($($t)*))) };
}

pub mod args;
pub mod check;
pub mod contacts;
pub mod inspect;
pub mod plot;
pub mod run;

/// The scene at `path`, or the built-in quickstart when there is none.
pub fn load(path: Option<&Path>) -> Result<Resolved, SceneErrors> {
    match path {
        Some(p) => scene::load(p),
        None => scene::parse(tumble::QUICKSTART, Path::new("<built-in quickstart>")),
    }
}

/// Reports a scene that could not be accepted (every error, with its place in the file).
pub fn scene_failure(e: SceneErrors) -> ExitCode {
    eprintln!("{e}");
    ExitCode::from(EXIT_BAD_SCENE)
}
