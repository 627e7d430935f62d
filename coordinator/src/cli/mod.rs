//! The `filament` command line: every subcommand parses its arguments,
//! calls the library (or the coordinator and worker engines) and prints.
//! Exit codes: 0 success; 1 bad input or IO error; 2 usage error; 3 no valid
//! result (search failed or timed out, violations found); 130 interrupted.

mod bench;
mod explain;
mod export;
mod generate;
mod logging;
mod plan;
mod progress;
mod reach;
mod render;
mod robot;
mod robot_args;
mod sequence;
mod stiffness;
mod validate;
mod worker;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};

use filament::problem::LoadedProblem;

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
    /// More diagnostics on stderr (-v: debug, -vv: trace); `RUST_LOG` also works.
    #[arg(long, short, global = true, action = clap::ArgAction::Count)]
    verbose: u8,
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
    /// A worker process: joins run NAME and evaluates its jobs until the run ends.
    Worker(worker::WorkerArgs),
    /// Independently re-check a plan file: sequence, stiffness, kinematics, collisions, continuity.
    Validate(validate::ValidateArgs),
    /// Export a plan: the timed trajectory (CSV, ROS JointTrajectory JSON), a KUKA KRL program, its print time.
    Export(export::ExportArgs),
    /// Shorten a plan's transits (each proven clear against what is printed then); writes a new plan.
    Shorten(export::ShortenArgs),
    /// Why a failed run got stuck: stiffness, reach and which printed bars block the bars it could not add.
    Explain(explain::ExplainArgs),
    /// Draw a structure, sequence or plan as SVG or PNG (print order, a step, the deformation).
    Render(render::RenderArgs),
    /// Write a plan as one self-contained HTML file that plays it in 3D (works offline).
    View(render::ViewArgs),
    /// Can the robot extrude each element with nothing / everything else printed?
    Reach(reach::ReachArgs),
    /// Robot descriptions: fit a primitive envelope around meshes, check one encloses another.
    #[command(subcommand)]
    Robot(robot::RobotCommand),
    /// Benchmarks (release builds): stiffness, robot, sequence, plan, workers.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
}

/// Parses the command line and runs it.
pub fn main() -> ExitCode {
    let args = Cli::parse();
    // `filament validate … | head` closes stdout early: end as a Unix tool
    // does (by SIGPIPE), not with println!'s panic. Only for commands that
    // talk to no other process: Rust ignores SIGPIPE so that a closed
    // socket is an error to handle, which the coordinator and workers need.
    #[cfg(unix)]
    if !matches!(
        &args.command,
        Command::Plan(_) | Command::Coordinator(_) | Command::Worker(_) | Command::Bench(_)
    ) {
        // SAFETY: restoring the default disposition of one signal, before
        // any thread is started.
        unsafe {
            libc::signal(libc::SIGPIPE, libc::SIG_DFL);
        }
    }
    let worker_log = matches!(&args.command, Command::Worker(w) if !w.quiet);
    logging::init(args.verbose, worker_log);
    match run(args.command) {
        Ok(code) => code,
        Err(e) => {
            tracing::debug!("{e:?}");
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn run(command: Command) -> anyhow::Result<ExitCode> {
    match command {
        Command::Stiffness(a) => stiffness::run(a),
        Command::Sequence(a) => sequence::run(a),
        Command::CheckSequence(a) => sequence::check(a),
        Command::Generate(a) => generate::run(a),
        Command::Plan(a) => plan::run(a, false),
        Command::Coordinator(a) => plan::run(a, true),
        Command::Worker(a) => worker::run(a),
        Command::Validate(a) => validate::validate(a),
        Command::Export(a) => export::export(a),
        Command::Shorten(a) => export::shorten(a),
        Command::Reach(a) => reach::run(a),
        Command::Render(a) => render::render(a),
        Command::Explain(a) => explain::explain(a),
        Command::View(a) => render::view(a),
        Command::Robot(r) => robot::run(r),
        Command::Bench(b) => bench::run(b),
    }
}

/// Reads `path`, or the embedded default structure when `None`.
pub fn load_problem(path: Option<&Path>) -> anyhow::Result<LoadedProblem> {
    Ok(filament::problem::load_problem(path)?)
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

/// clap's parser for clearances and margins: a finite number ≥ 0.
pub fn non_negative(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(x) if x >= 0.0 && x.is_finite() => Ok(x),
        Ok(_) => Err(format!("must be a number ≥ 0, got {text}")),
        Err(_) => Err(format!("`{text}` is not a number")),
    }
}

/// clap's parser for lengths, tolerances and durations: a positive finite
/// number (a bad one is a usage error, exit 2, naming the option).
pub fn positive(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(x) if x > 0.0 && x.is_finite() => Ok(x),
        Ok(_) => Err(format!("must be a positive number, got {text}")),
        Err(_) => Err(format!("`{text}` is not a number")),
    }
}
