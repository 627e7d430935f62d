//! Diagnostics through `tracing`, written to stderr: warnings by default
//! (`info` for a worker, whose joins and leaves are its output), more with
//! `-v` (debug) or `-vv` (trace), or whatever `RUST_LOG` says.

use tracing_subscriber::EnvFilter;

/// Installs the stderr subscriber; `verbose` counts `-v`.
pub fn init(verbose: u8, info: bool) {
    let default = match (verbose, info) {
        (0, false) => "warn",
        (0, true) => "info",
        (1, _) => "debug",
        _ => "trace",
    };
    // Zenoh's own log lines (session ids, refused links) are its business:
    // filament says what failed in its own words; -v or RUST_LOG show them.
    let zenoh = if verbose == 0 {
        ",zenoh=off,zenoh_transport=off,zenoh_link_tcp=off"
    } else {
        ""
    };
    let filter = EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| EnvFilter::new(format!("{default}{zenoh}")));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .without_time()
        .try_init();
}
