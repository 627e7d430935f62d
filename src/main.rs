//! `filament`: a thin command line over the library.

fn main() -> std::process::ExitCode {
    filament::cli::main(None)
}
