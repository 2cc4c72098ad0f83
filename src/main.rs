//! The `tumble` command line: parses it and hands each subcommand to its module in `cli/`.

#[macro_use]
mod cli;

use clap::Parser;
use cli::args::{Cli, Command};
use std::process::ExitCode;

/// Parses the command line; `--help` and `--version` print and end with status 0, a
/// command line that cannot be understood with [`cli::EXIT_USAGE`].
fn parse_command_line() -> Result<Cli, ExitCode> {
    Cli::try_parse().map_err(|e| {
        let _ = e.print();
        if e.use_stderr() {
            ExitCode::from(cli::EXIT_USAGE)
        } else {
            ExitCode::SUCCESS
        }
    })
}

fn main() -> ExitCode {
    let cli = match parse_command_line() {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    match cli.command {
        Command::Run(args) => cli::run::run(args),
        Command::Contacts { scene } => cli::contacts::contacts(&scene),
        Command::Sweep(args) => ExitCode::from(tumble::sweep::cli::main(args)),
        Command::Check { scene } => cli::check::check(&scene),
        Command::Systems => {
            out!("{}", tumble::registry::help::systems_help());
            ExitCode::SUCCESS
        }
        Command::Plot { outdir } => cli::plot::plot(&outdir),
        Command::Inspect {
            file,
            json,
            recover,
        } => cli::inspect::inspect(&file, json, recover.as_deref()),
    }
}
