//! The `radcast` binary: see `radcast --help`.
fn main() -> std::process::ExitCode {
    radcast::frontend::main()
}
