//! The `radcast` binary: see `radcast --help`. The command line lives here, not in the
//! library: [`cli`] parses arguments and calls `radcast` the library.
mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
