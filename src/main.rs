//! The `beltgrasp` binary: parse, run, and turn any error into one clear
//! message and a non-zero exit.
use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = beltgrasp::cli::Cli::parse();
    match beltgrasp::cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}
