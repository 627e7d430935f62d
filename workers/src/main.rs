//! `filament-worker`: placeholder binary until the iceoryx2 transport lands.

fn main() -> std::process::ExitCode {
    eprintln!(
        "filament-worker: the coordinator/worker transport is not built yet; \
         plan in one process with `filament sequence` for now"
    );
    std::process::ExitCode::from(2)
}
