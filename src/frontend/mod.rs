//! The command line: the one place that wires the parts together.
//!
//! Each subcommand loads a scene (the loaders), builds what it needs (accelerator, solver,
//! renderer) and writes its outputs. Errors reach the user as one message with context and a
//! non-zero exit status, never a panic.

mod cli;
mod commands;
pub mod display;
pub mod stream;
#[cfg(feature = "window")]
pub mod view;

use std::process::ExitCode;

/// Entry point of the binary.
pub fn main() -> ExitCode {
    match commands::run(<cli::Cli as clap::Parser>::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("radcast: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
