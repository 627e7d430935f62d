//! `filament bench …`: the benchmarks, off the product path. They use only
//! the library's public API and time release builds; nothing here is
//! asserted in a test.

mod plan;
mod robot;
mod sequence;
mod stiffness;
mod workers;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Subcommand};

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// STIFF on one problem: the complete structure, a sweep of subsets, a search's calls replayed.
    Stiffness(stiffness::BenchStiffnessArgs),
    /// FK, IK, collision checks, SAMPLEEXTRUSION and PLANMOTION on one structure.
    Robot(robot::BenchRobotArgs),
    /// Stiffness-only sequencing over a directory of problems (the paper's Fig. 7, left).
    Sequence(sequence::BenchSequenceArgs),
    /// The full planners with the robot over a directory of problems (Fig. 7 centre and right).
    Plan(plan::BenchPlanArgs),
    /// `plan --workers N` for several worker counts, in one run (ratios, hit rate, round trip).
    Workers(workers::BenchWorkersArgs),
}

pub fn run(command: BenchCommand) -> anyhow::Result<ExitCode> {
    match command {
        BenchCommand::Stiffness(a) => stiffness::run(a),
        BenchCommand::Robot(a) => robot::run(a),
        BenchCommand::Sequence(a) => sequence::run(a),
        BenchCommand::Plan(a) => plan::run(a),
        BenchCommand::Workers(a) => workers::run(a),
    }
}

pub(crate) fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[v.len() / 2]
}

/// The problems × trials of a benchmark suite.
#[derive(Args, Debug)]
pub struct SuiteArgs {
    /// Directory of problem files.
    #[arg(long, default_value = "../shared/problems/extrusion")]
    pub problems: PathBuf,
    /// Per-run timeout, seconds.
    #[arg(long, default_value_t = 60.0)]
    pub timeout: f64,
    /// Trials per cell (seeds 0..trials).
    #[arg(long, default_value_t = 1)]
    pub trials: u64,
    /// Skip problems whose file stem contains this (repeatable).
    #[arg(long)]
    pub skip: Vec<String>,
    /// Only problems whose file stem contains this (repeatable).
    #[arg(long)]
    pub only: Vec<String>,
}

impl SuiteArgs {
    /// The selected problem files, sorted.
    pub fn files(&self) -> anyhow::Result<Vec<PathBuf>> {
        let mut files: Vec<PathBuf> = std::fs::read_dir(&self.problems)
            .map_err(|e| anyhow::anyhow!("{}: cannot list problems: {e}", self.problems.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "json"))
            .filter(|p| {
                let stem = p.file_stem().unwrap().to_string_lossy().to_string();
                !self.skip.iter().any(|s| stem.contains(s.as_str()))
                    && (self.only.is_empty() || self.only.iter().any(|s| stem.contains(s.as_str())))
            })
            .collect();
        files.sort();
        Ok(files)
    }
}
