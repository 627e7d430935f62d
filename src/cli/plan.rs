//! `filament plan`: the full planner with the robot, writing a filament-plan/1 file.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Args;
use serde_json::{json, Value};

use filament::geometry::ElementBodySettings;
use filament::motion::TransitSettings;
use filament::plan::{MotionEntry, PlanFile, PlanSettings, RobotRef, PLAN_FORMAT};
use filament::search::{
    plan_extrusion, Algorithm, HeuristicKind, PlanError, PlanProgress, PlanReport, PlanRequest,
    SequenceError, Termination, TransitMode,
};
use filament::stiffness::DEFAULT_TOLERANCE_M;

use super::robot_args::RobotArgs;
use super::{load_problem, write_file, Loaded, EXIT_NO_RESULT};

#[derive(Args, Debug)]
pub struct PlanArgs {
    /// Problem file (assembly_instances JSON); the embedded default tower when omitted.
    pub problem: Option<PathBuf>,
    /// progression | forwardcheck | regression
    #[arg(long, default_value = "regression")]
    pub algorithm: Algorithm,
    /// random | euclidean | graph | stiffplan
    #[arg(long, default_value = "euclidean")]
    pub heuristic: HeuristicKind,
    #[command(flatten)]
    pub robot: RobotArgs,
    /// Evaluator threads; 0 evaluates inline in the search's thread. The
    /// plan is the same for every value. Default: the machine's cores.
    #[arg(long)]
    pub threads: Option<usize>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Give up after this many seconds (writes the partial result).
    #[arg(long)]
    pub timeout: Option<f64>,
    /// lazy: transits after the sequence is found (the reference's default);
    /// eager: during the search, inside each expansion.
    #[arg(long, default_value = "lazy")]
    pub transit: TransitMode,
    /// Max nodal translation in metres.
    #[arg(long, default_value_t = DEFAULT_TOLERANCE_M)]
    pub tolerance: f64,
    /// Plan file to write (default: NAME.plan.json in the current directory).
    #[arg(long, short)]
    pub output: Option<PathBuf>,
    /// No progress display.
    #[arg(long, short)]
    pub quiet: bool,
    /// Stop after this many evaluated search nodes (for tests and profiling).
    #[arg(long, hide = true)]
    pub max_evaluations: Option<u64>,
}

pub fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

pub fn run(a: PlanArgs) -> anyhow::Result<ExitCode> {
    if !(a.tolerance > 0.0) {
        anyhow::bail!(
            "--tolerance: must be a positive number of metres, got {}",
            a.tolerance
        );
    }
    if a.timeout.is_some_and(|t| !(t > 0.0) || !t.is_finite()) {
        anyhow::bail!("--timeout: must be a positive number of seconds");
    }
    let loaded = load_problem(a.problem.as_deref())?;
    let source = a
        .problem
        .as_ref()
        .map(|p| p.display().to_string())
        .unwrap_or_else(|| "(embedded default)".into());
    let planner = a.robot.extrusion_planner(&loaded.problem)?;
    let threads = a.threads.unwrap_or_else(default_threads);
    let req = PlanRequest {
        algorithm: a.algorithm,
        heuristic: a.heuristic,
        seed: a.seed,
        timeout: a.timeout.map(Duration::from_secs_f64),
        tolerance_m: a.tolerance,
        transit: a.transit,
        threads,
        max_evaluations: a.max_evaluations,
        transit_settings: TransitSettings::default(),
    };
    let show = !a.quiet && std::io::stderr().is_terminal();
    let mut progress = |p: &PlanProgress| {
        if show {
            print_progress(p);
        }
    };
    let report = match plan_extrusion(&loaded.problem, &planner, &req, &mut progress) {
        Ok(r) => r,
        Err(e @ PlanError::Sequence(SequenceError::CompleteStructureNotStiff(_)))
        | Err(e @ PlanError::Unreachable(_)) => {
            anyhow::bail!("{source}: {e}")
        }
        Err(e @ PlanError::Sequence(SequenceError::StiffPlanUnavailable(_))) => {
            eprintln!("error: {source}: {e}");
            return Ok(ExitCode::from(EXIT_NO_RESULT));
        }
    };
    if show {
        eprint!("\r\x1b[2K");
    }
    let robot = planner.checker().robot();
    let settings = plan_settings(
        a.algorithm,
        a.heuristic,
        a.seed,
        a.transit,
        threads,
        a.tolerance,
        &a.robot,
        a.timeout,
    );
    let file = plan_file(&loaded, &a.robot, robot, settings, &report);
    let output = a
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{}.plan.json", file_stem(&loaded, &a))));
    write_file(&output, &serde_json::to_string(&file)?)?;
    let m = loaded.problem.elements.len();
    if report.complete {
        eprintln!(
            "{}: {} {} planned {m} elements, {} motions in {:.2} s ({} evaluated, {} backtracks) → {}",
            loaded.problem.name,
            a.algorithm.name(),
            a.heuristic.name(),
            report.motions.len(),
            report.seconds,
            report.search.evaluated,
            report.search.backtracks,
            output.display()
        );
        Ok(ExitCode::SUCCESS)
    } else {
        let why = match report.termination {
            Termination::Timeout => "timed out".to_string(),
            Termination::Exhausted => "exhausted the search space".to_string(),
            Termination::EvaluationLimit => "reached --max-evaluations".to_string(),
            Termination::Solved => "found a sequence but not its transits".to_string(),
        };
        eprintln!(
            "error: {}: {} {} {why} after {:.2} s ({} evaluated, {} backtracks); the best partial plan has {} of {m} elements → {}",
            loaded.problem.name,
            a.algorithm.name(),
            a.heuristic.name(),
            report.seconds,
            report.search.evaluated,
            report.search.backtracks,
            report.sequence.len(),
            output.display()
        );
        for (e, f) in &report.blocking {
            eprintln!("  element {e}: {}", f.describe());
        }
        Ok(ExitCode::from(EXIT_NO_RESULT))
    }
}

fn file_stem(loaded: &Loaded, a: &PlanArgs) -> String {
    a.problem
        .as_ref()
        .and_then(|p| p.file_stem())
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| loaded.problem.name.clone())
}

fn print_progress(p: &PlanProgress) {
    let rate = p.evaluated as f64 / p.seconds.max(1e-9);
    let line = match p.transits {
        Some((done, all)) => format!(
            "[{:6.1} s] sequence found · transits {done}/{all} · {} evaluated · {} backtracks",
            p.seconds, p.evaluated, p.backtracks
        ),
        None => format!(
            "[{:6.1} s] placed {}/{} (remaining {}) · {} evaluated ({rate:.0}/s) · {} backtracks",
            p.seconds,
            p.best_depth,
            p.elements,
            p.elements - p.best_depth,
            p.evaluated,
            p.backtracks
        ),
    };
    let mut err = std::io::stderr();
    let _ = write!(err, "\r\x1b[2K{line}");
    let _ = err.flush();
}

pub fn stats_json(r: &PlanReport) -> Value {
    json!({
        "seconds": r.seconds,
        "termination": r.termination,
        "evaluated_nodes": r.search.evaluated,
        "backtracks": r.search.backtracks,
        "states": r.search.states,
        "best_depth": r.search.best_depth,
        "stiffness_failures": r.search.stiffness_failures,
        "extrusion_failures": r.search.extrusion_failures,
        "transit_failures": r.search.transit_failures + r.transit_phase.transit_failures,
        "forward_check_failures": r.search.forward_check_failures,
        "rejected_sequences": r.transit_phase.rejections,
        "lazy_transit_tasks": r.transit_phase.transit_tasks,
        "stiffness_checks": r.stiffness.stiffness_checks,
        "stiffness_cache_hits": r.stiffness.stiffness_cache_hits,
        "extrusion_samples": r.evaluator.extrusion_samples,
        "transits_planned": r.evaluator.transits,
        "forward_check_cache_hits": r.evaluator.forward_check_cache_hits,
        // Summed over evaluator threads: with speculation these include
        // work the search never consumed.
        "phase_seconds": {
            "reach_check": r.reach_seconds,
            "heuristic": r.heuristic_seconds,
            "stiffness": r.stiffness.stiffness_seconds,
            "extrusion": r.evaluator.extrusion_seconds,
            "transit": r.evaluator.transit_seconds,
            "forward_check": r.evaluator.forward_check_seconds,
        },
        "pool": r.pool.as_ref().map(|p| json!({
            "threads": p.threads,
            "tasks_evaluated": p.evaluated,
            "outcomes_consumed": p.consumed,
            "speculation_hit_rate": p.hit_rate(),
            "wait_seconds": p.wait_seconds,
        })),
    })
}

/// The settings a plan records, from the command line.
pub(crate) fn plan_settings(
    algorithm: Algorithm,
    heuristic: HeuristicKind,
    seed: u64,
    transit: TransitMode,
    threads: usize,
    tolerance_m: f64,
    robot: &RobotArgs,
    timeout_s: Option<f64>,
) -> PlanSettings {
    PlanSettings {
        algorithm: algorithm.name().into(),
        heuristic: heuristic.name().into(),
        seed,
        transit: transit.name().into(),
        threads,
        tolerance_m,
        element_diameter_m: robot.element_diameter_mm * 1e-3,
        element_shrink_m: ElementBodySettings::default().shrink_m,
        floor_z_m: robot.floor_z_mm * 1e-3,
        timeout_s,
    }
}

/// The plan file of a run (complete or partial).
pub(crate) fn plan_file(
    loaded: &Loaded,
    robot_args: &RobotArgs,
    robot: &filament::robot::Robot,
    settings: PlanSettings,
    r: &PlanReport,
) -> PlanFile {
    PlanFile {
        format: PLAN_FORMAT.into(),
        problem: loaded.reference.clone(),
        robot: RobotRef {
            name: robot.name.clone(),
            joints: robot.joint_names.clone(),
            initial_configuration: robot.initial_configuration.to_vec(),
            urdf: robot_args.robot.as_ref().map(|p| {
                std::fs::canonicalize(p)
                    .unwrap_or_else(|_| p.clone())
                    .display()
                    .to_string()
            }),
        },
        settings,
        complete: r.complete,
        sequence: r.sequence.iter().map(|&d| d.into()).collect(),
        motions: r.motions.iter().map(MotionEntry::from).collect(),
        stats: stats_json(r),
    }
}
