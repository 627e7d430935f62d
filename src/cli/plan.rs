//! `filament plan`: the full planner with the robot, writing a filament-plan/1 file.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Args;
use serde_json::{json, Value};

use crate::geometry::ElementBodySettings;
use crate::motion::TransitSettings;
use crate::plan::checkpoint::{CheckpointHeader, CheckpointWriter, CHECKPOINT_FORMAT};
use crate::plan::{MotionEntry, PlanFile, PlanSettings, RobotRef, PLAN_FORMAT};
use crate::protocol::{Bounds, ProblemSource, Setup};
use crate::search::{
    plan_extrusion_with, Algorithm, HeuristicKind, Journal, PlanError, PlanHooks, PlanProgress,
    PlanReport, PlanRequest, SequenceError, Task, TaskOutcome, Termination, TransitMode,
};
use crate::sequence_file::sha256_hex;
use crate::stiffness::DEFAULT_TOLERANCE_M;
use anyhow::Context;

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
    /// Evaluate in N worker processes over iceoryx2 shared memory, driven by
    /// a coordinator in this process (instead of threads). Same plan as
    /// `--threads 1`.
    #[arg(long)]
    pub workers: Option<usize>,
    /// The run's name: its iceoryx2 services are named after it, so runs
    /// never cross; `filament worker --run NAME` joins it (default: unique).
    #[arg(long)]
    pub run: Option<String>,
    /// A worker silent for this many seconds is given up (its jobs re-issued).
    #[arg(long, default_value_t = 5.0)]
    pub heartbeat_timeout: f64,
    /// Record every consumed outcome here, so `--resume` can continue the
    /// run (default with --workers: the plan file's name with `.checkpoint`;
    /// removed when the plan completes).
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Continue the run recorded in this checkpoint (same problem and
    /// settings); the plan is the one the uninterrupted run would give.
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Write the run's statistics as JSON here at the end.
    #[arg(long)]
    pub stats_json: Option<PathBuf>,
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

/// Exit code of a run stopped by Ctrl-C (128 + SIGINT), after it wrote
/// its partial plan and checkpoint.
pub const EXIT_INTERRUPTED: u8 = 130;

/// A plan run on worker processes, as the coordinator binary executes it.
pub struct EngineRequest<'a> {
    pub problem: &'a crate::problem::Problem,
    pub planner: &'a crate::motion::ExtrusionPlanner,
    pub req: &'a PlanRequest,
    pub setup: Setup,
    /// Worker processes to start (and restart when they die); others may join.
    pub spawn: usize,
    pub heartbeat_timeout: Duration,
    pub show_progress: bool,
    pub journal: Option<&'a mut dyn Journal>,
    pub replay: Vec<(Task, TaskOutcome)>,
}

/// The distributed engine: implemented by the coordinator crate, which the
/// library cannot depend on. The `filament` binary has none and hands runs
/// that need one to the `filament-coordinator` binary beside it.
pub trait Engine {
    fn plan(&self, r: EngineRequest<'_>) -> anyhow::Result<Result<PlanReport, PlanError>>;
}

/// `coordinator`: wait for workers that join by hand (or spawn some).
pub fn run(
    a: PlanArgs,
    engine: Option<&dyn Engine>,
    coordinator: bool,
) -> anyhow::Result<ExitCode> {
    let distributed = coordinator || a.workers.is_some();
    if distributed && engine.is_none() {
        return super::exec_sibling("filament-coordinator", std::env::args_os().skip(1));
    }
    if !(a.tolerance > 0.0) {
        anyhow::bail!(
            "--tolerance: must be a positive number of metres, got {}",
            a.tolerance
        );
    }
    if a.timeout.is_some_and(|t| !(t > 0.0) || !t.is_finite()) {
        anyhow::bail!("--timeout: must be a positive number of seconds");
    }
    if !(a.heartbeat_timeout > 0.0 && a.heartbeat_timeout.is_finite()) {
        anyhow::bail!("--heartbeat-timeout: must be a positive number of seconds");
    }
    if coordinator && a.run.is_none() {
        anyhow::bail!("coordinator: give the run a name with --run NAME, so workers can join it with `filament worker --run NAME`");
    }
    if let Some(run) = &a.run {
        if run.is_empty()
            || run.len() > 64
            || !run
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
        {
            anyhow::bail!("--run: `{run}` must be 1 to 64 letters, digits, `-` or `_`");
        }
    }
    let loaded = load_problem(a.problem.as_deref())?;
    let source = a
        .problem
        .as_ref()
        .map(|p| p.display().to_string())
        .unwrap_or_else(|| "(embedded default)".into());
    let planner = a.robot.extrusion_planner(&loaded.problem)?;
    let threads = if distributed {
        1
    } else {
        a.threads.unwrap_or_else(default_threads)
    };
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
    let output = a
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{}.plan.json", file_stem(&loaded, &a))));

    // The checkpoint: continued (--resume), started (--checkpoint, or by
    // default on workers), or none.
    let header = checkpoint_header(&loaded, &a);
    let bounds = Bounds {
        elements: loaded.problem.elements.len(),
        nodes: loaded.problem.nodes.len(),
    };
    let default_checkpoint = output.with_extension("").with_extension("checkpoint");
    let (mut checkpoint, replay, remove_when_complete) = match (&a.resume, &a.checkpoint) {
        (Some(path), _) => {
            let (w, records) = CheckpointWriter::resume(path, &header, bounds)?;
            eprintln!(
                "{}: resuming from {} recorded outcomes",
                path.display(),
                records.len()
            );
            (Some(w), records, false)
        }
        (None, Some(path)) => (
            Some(CheckpointWriter::create(path, &header)?),
            Vec::new(),
            false,
        ),
        (None, None) if distributed => (
            Some(CheckpointWriter::create(&default_checkpoint, &header)?),
            Vec::new(),
            true,
        ),
        (None, None) => (None, Vec::new(), false),
    };

    let show = !a.quiet && std::io::stderr().is_terminal();
    let mut progress = |p: &PlanProgress| {
        if show {
            print_progress(p, "");
        }
    };
    let journal = checkpoint.as_mut().map(|w| w as &mut dyn Journal);
    let result = match engine.filter(|_| distributed) {
        Some(engine) => {
            let setup = Setup {
                run: a.run.clone().unwrap_or_else(unique_run_name),
                problem: ProblemSource {
                    path: loaded.reference.path.as_ref().map(PathBuf::from),
                    sha256: loaded.reference.sha256.clone(),
                },
                robot: a.robot.spec(),
                robot_sha256: a
                    .robot
                    .spec()
                    .urdf
                    .as_deref()
                    .map(file_sha256)
                    .transpose()?,
                tolerance_m: a.tolerance,
                seed: a.seed,
                forward_check: a.algorithm == Algorithm::ForwardCheck,
                transit_settings: req.transit_settings,
                coordinator_pid: std::process::id(),
            };
            engine.plan(EngineRequest {
                problem: &loaded.problem,
                planner: &planner,
                req: &req,
                setup,
                spawn: a.workers.unwrap_or(0),
                heartbeat_timeout: Duration::from_secs_f64(a.heartbeat_timeout),
                show_progress: show,
                journal,
                replay,
            })?
        }
        None => plan_extrusion_with(
            &loaded.problem,
            &planner,
            &req,
            &mut progress,
            PlanHooks {
                backend: None,
                journal,
                replay,
            },
        ),
    };
    let report = match result {
        Ok(r) => r,
        Err(e @ PlanError::Sequence(SequenceError::CompleteStructureNotStiff(_)))
        | Err(e @ PlanError::Unreachable(_)) => {
            anyhow::bail!("{source}: {e}")
        }
        Err(e @ PlanError::Resume(_)) => {
            anyhow::bail!(
                "{}: {e}",
                a.resume
                    .as_ref()
                    .map_or(source.clone(), |p| p.display().to_string())
            )
        }
        Err(e @ PlanError::Sequence(SequenceError::StiffPlanUnavailable(_))) => {
            eprintln!("error: {source}: {e}");
            return Ok(ExitCode::from(EXIT_NO_RESULT));
        }
    };
    if show {
        eprint!("\r\x1b[2K");
    }
    let checkpoint_path = checkpoint.as_ref().map(|w| w.path().to_path_buf());
    if let Some(w) = checkpoint.as_mut() {
        w.flush()?;
    }
    drop(checkpoint);
    let robot = planner.checker().robot();
    let mut settings = plan_settings(
        a.algorithm,
        a.heuristic,
        a.seed,
        a.transit,
        threads,
        a.tolerance,
        &a.robot,
        a.timeout,
    );
    settings.workers = report.engine.as_ref().map(|_| a.workers.unwrap_or(0));
    let file = plan_file(&loaded, &a.robot, robot, settings, &report);
    write_file(&output, &serde_json::to_string(&file)?)?;
    if let Some(path) = &a.stats_json {
        write_file(path, &serde_json::to_string_pretty(&file.stats)?)?;
    }
    let m = loaded.problem.elements.len();
    if report.complete {
        if remove_when_complete {
            if let Some(p) = &checkpoint_path {
                let _ = std::fs::remove_file(p);
            }
        }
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
            Termination::Interrupted => "was interrupted".to_string(),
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
        if let Some(p) = &checkpoint_path {
            eprintln!(
                "  checkpoint: {} (continue with the same command and `--resume {}`)",
                p.display(),
                p.display()
            );
        }
        if report.termination == Termination::Interrupted {
            return Ok(ExitCode::from(EXIT_INTERRUPTED));
        }
        Ok(ExitCode::from(EXIT_NO_RESULT))
    }
}

/// A run name unique on this machine.
fn unique_run_name() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    format!("filament-{}-{nanos:08x}", std::process::id())
}

fn file_sha256(path: &std::path::Path) -> anyhow::Result<String> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    Ok(sha256_hex(&bytes))
}

/// What a checkpoint must agree on with the run that resumes it: every
/// setting that changes which tasks the search asks for or their outcomes.
fn checkpoint_header(loaded: &Loaded, a: &PlanArgs) -> CheckpointHeader {
    let robot = a.robot.spec();
    CheckpointHeader {
        format: CHECKPOINT_FORMAT.into(),
        problem_sha256: loaded.reference.sha256.clone(),
        settings: vec![
            ("filament version".into(), env!("CARGO_PKG_VERSION").into()),
            ("algorithm".into(), a.algorithm.name().into()),
            ("heuristic".into(), a.heuristic.name().into()),
            ("seed".into(), a.seed.to_string()),
            ("transit".into(), a.transit.name().into()),
            ("tolerance".into(), format!("{:e}", a.tolerance)),
            (
                "robot".into(),
                serde_json::to_string(&robot).unwrap_or_default(),
            ),
            (
                "robot URDF (SHA-256)".into(),
                robot
                    .urdf
                    .as_deref()
                    .map_or(Ok("embedded".to_string()), file_sha256)
                    .unwrap_or_else(|e| e.to_string()),
            ),
        ],
    }
}

fn file_stem(loaded: &Loaded, a: &PlanArgs) -> String {
    a.problem
        .as_ref()
        .and_then(|p| p.file_stem())
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| loaded.problem.name.clone())
}

/// One progress line on stderr; `extra` is appended (the engine's state).
pub fn print_progress(p: &PlanProgress, extra: &str) {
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
    let _ = write!(err, "\r\x1b[2K{line}{extra}");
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
            "tasks_reissued": p.reissued,
            "wait_seconds": p.wait_seconds,
        })),
        "engine": r.engine,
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
        workers: None,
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
    robot: &crate::robot::Robot,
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
