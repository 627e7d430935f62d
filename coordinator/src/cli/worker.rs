//! `filament worker`: joins a coordinator's run and evaluates its jobs.

use std::process::ExitCode;
use std::time::Duration;

use clap::Args;

/// Joins run NAME, loads the problem and robot the coordinator announces
/// (checked by SHA-256), and evaluates jobs until the run ends. Start a
/// coordinator with `filament coordinator PROBLEM --run NAME`.
#[derive(Args, Debug)]
pub struct WorkerArgs {
    /// The run to join (the coordinator's --run).
    #[arg(long)]
    run: String,
    /// Give up if no coordinator answers within this many seconds.
    #[arg(long, default_value_t = 600.0, value_parser = super::positive)]
    join_timeout: f64,
    /// No log lines on stderr (errors still are).
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(a: WorkerArgs) -> anyhow::Result<ExitCode> {
    let opts = filament_worker::WorkerOptions {
        run: a.run,
        join_timeout: Duration::from_secs_f64(a.join_timeout),
    };
    filament_worker::run_worker(&opts).map_err(|e| e.context("worker"))
}
