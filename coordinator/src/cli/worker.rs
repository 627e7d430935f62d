//! `filament worker`: joins a coordinator's run and evaluates its jobs.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Args;

/// Joins run NAME, loads the problem and robot the coordinator announces
/// (checked by SHA-256), and evaluates jobs until the run ends. Start a
/// coordinator with `filament coordinator PROBLEM --run NAME`; from another
/// host, join one started with `--listen` by `--connect`.
#[derive(Args, Debug)]
pub struct WorkerArgs {
    /// The run to join (the coordinator's --run).
    #[arg(long)]
    run: String,
    /// Give up if no coordinator answers within this many seconds.
    #[arg(long, default_value_t = 600.0, value_parser = super::positive)]
    join_timeout: f64,
    /// Join a coordinator on another host over Zenoh (`tcp/HOST:PORT`, its
    /// `--listen`); the problem and robot files come from it, by SHA-256.
    #[arg(long, value_name = "ENDPOINT")]
    connect: Option<String>,
    /// The run's secret (with --connect): the first line of this file.
    /// Default: the FILAMENT_SECRET environment variable.
    #[arg(long, requires = "connect")]
    secret_file: Option<PathBuf>,
    /// Where files fetched from a coordinator are kept, by SHA-256
    /// (default: $XDG_CACHE_HOME/filament or ~/.cache/filament).
    #[arg(long, requires = "connect")]
    cache_dir: Option<PathBuf>,
    /// Let Zenoh's multicast scouting find peers (off by default).
    #[arg(long, requires = "connect")]
    scouting: bool,
    /// No log lines on stderr (errors still are).
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(a: WorkerArgs) -> anyhow::Result<ExitCode> {
    let remote = match &a.connect {
        None => None,
        Some(endpoint) => {
            filament_worker::remote::check_endpoint(endpoint, "--connect")?;
            let secret = match &a.secret_file {
                Some(f) => filament_worker::remote::read_secret(f)?,
                None => std::env::var("FILAMENT_SECRET")
                    .ok()
                    .map(|s| s.trim().to_string())
                    .filter(|s| s.len() >= 16)
                    .ok_or_else(|| {
                        anyhow::anyhow!(
                            "--connect: give the run's secret with --secret-file FILE or FILAMENT_SECRET (at least 16 characters)"
                        )
                    })?,
            };
            Some(filament_worker::remote::ConnectOptions {
                endpoint: endpoint.clone(),
                secret,
                scouting: a.scouting,
                cache_dir: a
                    .cache_dir
                    .clone()
                    .unwrap_or_else(filament_worker::remote::default_cache_dir),
            })
        }
    };
    let opts = filament_worker::WorkerOptions {
        run: a.run,
        join_timeout: Duration::from_secs_f64(a.join_timeout),
        remote,
    };
    filament_worker::run_worker(&opts).map_err(|e| e.context("worker"))
}
