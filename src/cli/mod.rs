//! The command line, the binary's alone: argument syntax (clap), one file per command
//! family, the window (minifb, feature `window`). The library wires the parts (the display
//! session, the renderers); this module parses arguments, checks them, calls the library and
//! writes what it returns. Errors reach the user as one message with context and a non-zero
//! exit status, never a panic.

mod args;
mod commands;
mod output;
mod session;
mod stream;
#[cfg(feature = "window")]
mod view;

use std::process::ExitCode;

/// Entry point of the binary. A reader of stdout that went away (`radcast info | head -1`)
/// is normal use: the program ends quietly with status 0 (Rust ignores SIGPIPE, so the
/// write fails with `BrokenPipe` and reaches here as an error). Any other error is one
/// message and status 1.
pub fn main() -> ExitCode {
    match commands::run(<args::Cli as clap::Parser>::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if output::is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("radcast: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
