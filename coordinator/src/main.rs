//! `filament`: the one program for every command (planning, validation,
//! workers, benchmarks), a thin command line over the library and the
//! coordinator and worker engines.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
