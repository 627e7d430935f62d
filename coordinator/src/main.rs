//! `filament-coordinator`: the `filament` command line with the distributed
//! engine. `filament plan --workers N`, `filament coordinator …` and
//! `filament worker …` hand themselves over to this binary and the worker's.

fn main() -> std::process::ExitCode {
    filament::cli::main(Some(&filament_coordinator::IpcEngine))
}
