//! `sdf-view`: render baked assets or the reference pattern, and compare images.
//! See the library documentation (`sdf_view`) for the scene-file format.
//!
//! The binary's own modules are in `src/cli/`: [`cli::args`] (the command line as clap
//! parses it), [`cli::render`] (validated settings, then a pipeline of named steps) and
//! [`cli::compare`]. `main` only dispatches and turns the result into the exit code.

use std::process::ExitCode;

use clap::Parser;

mod cli;

use cli::args::{Cli, Command};

fn main() -> ExitCode {
    let cli = Cli::parse();
    sdf_io::clean_up_on_interrupt("sdf-view");
    let result = match cli.command {
        Command::Render(args) => cli::render::run(*args),
        Command::Compare(args) => cli::compare::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!(
                "sdf-view: error: {}",
                sdf_core::report::one_line(e.as_ref())
            );
            ExitCode::FAILURE
        }
    }
}
