//! The `arthro` command line: parses arguments, calls the library, renders
//! errors once and returns an exit code.

use arthro::cli;
use std::process::ExitCode;

fn main() -> ExitCode {
    cli::main()
}
