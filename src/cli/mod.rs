//! The command line, as a library module so that the `filament-coordinator`
//! binary runs exactly the same commands with its distributed [`Engine`].
//! Exit codes: 0 success; 1 bad input or IO error; 2 usage error; 3 no valid
//! result (search failed or timed out, violations found); 130 interrupted.

mod bench;
mod bench_plan;
mod bench_robot;
mod bench_workers;
mod generate;
pub mod plan;
mod reach;
pub mod robot_args;
mod sequence;
mod stiffness;
mod validate;

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};

pub use plan::{print_progress, Engine, EngineRequest, PlanArgs, EXIT_INTERRUPTED};

use crate::problem::{generate::default_problem, problem_to_json, read_problem_str, Problem};
use crate::sequence_file::{sha256_hex, ProblemRef};

/// Exit code for "ran correctly but found no valid result".
pub const EXIT_NO_RESULT: u8 = 3;

#[derive(Parser, Debug)]
#[command(
    name = "filament",
    version,
    about = "Planner for robotic spatial extrusion of frame structures"
)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// STIFF(G, P): self-weight deflection of the whole structure or a subset.
    Stiffness(stiffness::StiffnessArgs),
    /// Stiffness-only sequence planning (PLANSTIFFNESS): PROGRESSION or REGRESSION.
    Sequence(sequence::SequenceArgs),
    /// Re-verify every prefix of a sequence file.
    CheckSequence(sequence::CheckArgs),
    /// Write a generated structure (tower, dome, cantilever) as assembly_instances JSON.
    Generate(generate::GenerateArgs),
    /// Plan the extrusion with the robot (PROGRESSION, FORWARDCHECK, REGRESSION) and write a plan file.
    Plan(plan::PlanArgs),
    /// Plan as a coordinator that workers join by hand (`filament worker --run NAME`);
    /// takes every `plan` option, `--run NAME` required, `--workers N` spawns N more.
    Coordinator(plan::PlanArgs),
    /// A worker process: joins run NAME and evaluates its jobs (runs `filament-worker`).
    #[command(disable_help_flag = true)]
    Worker {
        /// Arguments for filament-worker (`--run NAME`; `--help` lists them).
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<OsString>,
    },
    /// Independently re-check a plan file: sequence, stiffness, kinematics, collisions, continuity.
    Validate(validate::ValidateArgs),
    /// Export a plan's joint trajectory (CSV).
    Export(validate::ExportArgs),
    /// Can the robot extrude each element with nothing / everything else printed?
    Reach(reach::ReachArgs),
    /// Benchmark STIFF on one problem: full structure and a sweep of subsets.
    BenchStiffness(bench::BenchStiffnessArgs),
    /// Benchmark FK, IK, collision checks, SAMPLEEXTRUSION and PLANMOTION on one structure.
    BenchRobot(bench_robot::BenchRobotArgs),
    /// Benchmark stiffness-only sequencing over a directory of problems.
    BenchSequence(bench::BenchSequenceArgs),
    /// Benchmark the full planners with the robot over a directory of problems.
    BenchPlan(bench_plan::BenchPlanArgs),
    /// Benchmark `plan --workers N` for several worker counts (wall-time ratios, hit rate, round trip).
    BenchWorkers(bench_workers::BenchWorkersArgs),
}

/// Parses the command line and runs it; `engine` is the coordinator's.
pub fn main(engine: Option<&dyn Engine>) -> ExitCode {
    let args = Cli::parse();
    match run(args, engine) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

/// Replaces this process with the binary `name` installed beside it (the
/// coordinator and the worker are binaries of their own crates).
pub fn exec_sibling(
    name: &str,
    args: impl IntoIterator<Item = OsString>,
) -> anyhow::Result<ExitCode> {
    let me = std::env::current_exe().context("cannot locate the running executable")?;
    let path = me.with_file_name(name);
    if !path.exists() {
        anyhow::bail!(
            "{}: not found beside {} (build the whole workspace: `cargo build --release --workspace`)",
            path.display(),
            me.display()
        );
    }
    let mut cmd = std::process::Command::new(&path);
    cmd.args(args);
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        let e = cmd.exec();
        Err(anyhow::anyhow!("{}: cannot start: {e}", path.display()))
    }
    #[cfg(not(unix))]
    {
        let status = cmd
            .status()
            .with_context(|| format!("{}: cannot start", path.display()))?;
        Ok(ExitCode::from(status.code().unwrap_or(1) as u8))
    }
}

pub fn run(cli: Cli, engine: Option<&dyn Engine>) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Stiffness(a) => stiffness::run(a),
        Command::Sequence(a) => sequence::run(a),
        Command::CheckSequence(a) => sequence::check(a),
        Command::Generate(a) => generate::run(a),
        Command::Plan(a) => plan::run(a, engine, false),
        Command::Coordinator(a) => plan::run(a, engine, true),
        Command::Worker { args } => exec_sibling("filament-worker", args),
        Command::Validate(a) => validate::validate(a),
        Command::Export(a) => validate::export(a),
        Command::Reach(a) => reach::run(a),
        Command::BenchStiffness(a) => bench::stiffness(a),
        Command::BenchRobot(a) => bench_robot::run(a),
        Command::BenchSequence(a) => bench::sequence(a),
        Command::BenchPlan(a) => bench_plan::run(a),
        Command::BenchWorkers(a) => bench_workers::run(a),
    }
}

/// A loaded problem and how to refer to it.
pub struct Loaded {
    pub problem: Problem,
    pub reference: ProblemRef,
}

/// Reads `path`, or the embedded default structure when `None`.
pub fn load_problem(path: Option<&Path>) -> anyhow::Result<Loaded> {
    match path {
        Some(p) => {
            let bytes =
                std::fs::read(p).with_context(|| format!("{}: cannot read", p.display()))?;
            let text = String::from_utf8(bytes.clone())
                .map_err(|_| anyhow::anyhow!("{}: not UTF-8 text", p.display()))?;
            let problem = read_problem_str(&text, p)?;
            let path = std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
            let reference = ProblemRef {
                name: problem.name.clone(),
                sha256: sha256_hex(&bytes),
                path: Some(path.display().to_string()),
            };
            Ok(Loaded { problem, reference })
        }
        None => {
            let problem = default_problem();
            let text = serde_json::to_string(&problem_to_json(&problem))?;
            let reference = ProblemRef {
                name: problem.name.clone(),
                sha256: sha256_hex(text.as_bytes()),
                path: None,
            };
            Ok(Loaded { problem, reference })
        }
    }
}

/// Writes `text` to `path`, naming the file on failure.
pub fn write_file(path: &PathBuf, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("{}: cannot write", path.display()))
}

/// Parses a list of element indices separated by commas, spaces or newlines.
pub fn parse_indices(text: &str, source: &str, element_count: usize) -> anyhow::Result<Vec<usize>> {
    let mut out = Vec::new();
    let mut seen = vec![false; element_count];
    for tok in text
        .split(|c: char| c == ',' || c.is_whitespace())
        .filter(|t| !t.is_empty())
    {
        let i: usize = tok
            .parse()
            .map_err(|_| anyhow::anyhow!("{source}: `{tok}` is not an element index"))?;
        if i >= element_count {
            anyhow::bail!("{source}: element {i} does not exist (the problem has {element_count} elements, 0..{})", element_count.saturating_sub(1));
        }
        if seen[i] {
            anyhow::bail!("{source}: element {i} is listed twice");
        }
        seen[i] = true;
        out.push(i);
    }
    Ok(out)
}
