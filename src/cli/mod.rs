//! The command line, the binary's alone: argument syntax (clap), one file per command
//! family, the window (minifb, feature `window`). The library wires the parts (the display
//! session, the renderers); this module parses arguments, checks them, calls the library and
//! writes what it returns. Errors reach the user as one message with context and a non-zero
//! exit status, never a panic.

mod args;
mod commands;
mod session;
mod stream;
#[cfg(feature = "window")]
mod view;

use std::process::ExitCode;

/// Entry point of the binary.
pub fn main() -> ExitCode {
    match commands::run(<args::Cli as clap::Parser>::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("radcast: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
