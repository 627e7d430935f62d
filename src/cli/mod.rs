//! Subcommands. Exit codes: 0 success; 1 bad input or IO error; 2 usage
//! error; 3 no valid result (search failed or timed out, violations found).

mod bench;
mod bench_plan;
mod bench_robot;
mod generate;
mod plan;
mod reach;
mod robot_args;
mod sequence;
mod stiffness;
mod validate;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};

use filament::problem::{generate::default_problem, problem_to_json, read_problem_str, Problem};
use filament::sequence_file::{sha256_hex, ProblemRef};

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
}

pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Stiffness(a) => stiffness::run(a),
        Command::Sequence(a) => sequence::run(a),
        Command::CheckSequence(a) => sequence::check(a),
        Command::Generate(a) => generate::run(a),
        Command::Plan(a) => plan::run(a),
        Command::Validate(a) => validate::validate(a),
        Command::Export(a) => validate::export(a),
        Command::Reach(a) => reach::run(a),
        Command::BenchStiffness(a) => bench::stiffness(a),
        Command::BenchRobot(a) => bench_robot::run(a),
        Command::BenchSequence(a) => bench::sequence(a),
        Command::BenchPlan(a) => bench_plan::run(a),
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
