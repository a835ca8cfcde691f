//! The `gaincert` binary: parses arguments, runs the library, maps the outcome to the exit
//! code (0 pass, 1 certificate/check failed, 2 bad input or error).

use clap::Parser;
use gaincert::cli::{Cli, Outcome, run};
use std::process::ExitCode;

fn main() -> ExitCode {
    // First, before any thread: SIGINT/SIGTERM/SIGHUP then remove the temporary files.
    gaincert::output::temporary::remove_temporaries_on_signals();
    // Rust ignores SIGPIPE, so printing into a closed pipe (`gaincert audit … | head`) would
    // panic; the default action ends the process quietly, as for any Unix filter.
    #[cfg(unix)]
    // SAFETY: called before any other thread exists; SIG_DFL is a valid disposition.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse_from(gaincert::cli::plain_negative_numbers(std::env::args_os()));
    match run(cli) {
        Ok(Outcome::Pass) => ExitCode::SUCCESS,
        Ok(Outcome::Fail) => ExitCode::from(1),
        Err(e) => {
            eprintln!("gaincert: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
