//! `tumble plot`: redraws a run's or a sweep's figures from its output folder.

use super::EXIT_OUTPUT;
use std::path::Path;
use std::process::ExitCode;

/// Draws the figures of the run or sweep in `outdir`, prints their paths (and a sweep's
/// fits) and returns the exit status.
pub fn plot(outdir: &Path) -> ExitCode {
    let drawn = if tumble::plot_sweep::is_sweep(outdir) {
        tumble::plot_sweep::figures(outdir)
    } else {
        tumble::plot::figures(outdir)
    };
    match drawn {
        Ok(files) => {
            for f in files {
                outln!("{}", f.display());
            }
            for line in tumble::plot_sweep::fit_lines(outdir) {
                outln!("{line}");
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(EXIT_OUTPUT)
        }
    }
}
