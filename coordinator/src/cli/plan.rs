//! `filament plan`: the full planner with the robot, writing a filament-plan/1 file.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use clap::Args;

use filament::motion::{CoreProof, ExtrusionPlanner, TransitSettings};
use filament::plan::checkpoint::{CheckpointHeader, CheckpointWriter};
use filament::plan::{EngineStats, PlanFile, PlanSettings};
use filament::problem::LoadedProblem;
use filament::protocol::{Bounds, Setup};
use filament::search::{
    blocking_core_orientations, plan_extrusion_with, Algorithm, HeuristicKind, Journal, PlanError,
    PlanHooks, PlanReport, PlanRequest, SequenceError, Task, TaskOutcome, Termination, TransitMode,
};
use filament::stiffness::DEFAULT_TOLERANCE_M;
use filament::Named;
use filament_coordinator::{plan_on_workers, WorkerCommand, WorkerRun};

use super::progress::Progress;
use super::robot_args::RobotArgs;
use super::{load_problem, write_file, EXIT_NO_RESULT};

#[derive(Args, Debug)]
pub struct PlanArgs {
    /// Problem file (assembly_instances JSON); the embedded default tower when omitted.
    pub problem: Option<PathBuf>,
    /// auto | regression | forwardcheck | progression. `auto` (the default)
    /// is REGRESSION with the heuristic for as long as it makes progress:
    /// where REGRESSION alone plans, its plan is REGRESSION's; where it
    /// walks into a dead end it hands over (see `Algorithm::Auto`).
    #[arg(long, default_value = "auto")]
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
    #[arg(long, default_value_t = 5.0, value_parser = super::positive)]
    pub heartbeat_timeout: f64,
    /// Also let workers on other hosts join, over Zenoh, on this endpoint
    /// (`tcp/ADDR:PORT`, e.g. tcp/0.0.0.0:7447): `filament worker --connect
    /// tcp/THIS_HOST:PORT --run NAME --secret-file FILE`. Local workers keep
    /// using shared memory; one run can mix both.
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Option<String>,
    /// The run's secret for remote workers (first line of the file, at
    /// least 16 characters); default: a new one, printed once.
    #[arg(long, requires = "listen")]
    pub secret_file: Option<PathBuf>,
    /// Jobs in flight per remote worker: the next one travels while one is
    /// evaluated, hiding the link's latency (local workers hold one).
    #[arg(long, default_value_t = filament_coordinator::membership::REMOTE_IN_FLIGHT, requires = "listen")]
    pub remote_jobs: usize,
    /// Start searching only once this many workers (local and remote) are
    /// ready, so that a benchmark's clock starts with all of them (waits at
    /// most --timeout).
    #[arg(long, default_value_t = 0)]
    pub wait_for_workers: usize,
    /// Let Zenoh's multicast scouting find and announce peers (off by
    /// default: only the explicit endpoint is used).
    #[arg(long, requires = "listen")]
    pub scouting: bool,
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
    #[arg(long, value_parser = super::positive)]
    pub timeout: Option<f64>,
    /// lazy: transits after the sequence is found (the reference's default);
    /// eager: during the search, inside each expansion.
    #[arg(long, default_value = "lazy")]
    pub transit: TransitMode,
    /// Max nodal translation in metres.
    #[arg(long, default_value_t = DEFAULT_TOLERANCE_M, value_parser = super::positive)]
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
    /// When the run fails, also say why (what `filament explain` prints).
    #[arg(long)]
    pub explain: bool,
    /// After a failed REGRESSION, skip looking for bars that block one
    /// another in every order (peeling the bars still standing: print last
    /// what the others do not block, to a fixpoint): evidence that no plan
    /// exists, as far as sampled tool orientations can tell.
    #[arg(long)]
    pub no_blocking_check: bool,
    /// Seconds that check may run [default: a quarter of --timeout, at
    /// least 10; without --timeout, to the end]. Past them it reports nothing.
    #[arg(long, value_parser = super::positive)]
    pub blocking_check_timeout: Option<f64>,
}

/// The blocking check's share of `--timeout` by default, and its least
/// time: the duck's check after a PROGRESSION time-out peels all 909 bars
/// (50 s), which doubled a 60 s run; proving bunny_full_tri's 31-bar core
/// blocked for every orientation takes 54 s after its search on 2 cores.
const BLOCKING_CHECK_SHARE: f64 = 0.25;
const BLOCKING_CHECK_MIN_S: f64 = 10.0;

/// The blocking check's time limit for `filament plan`'s arguments.
fn blocking_check_timeout(a: &PlanArgs) -> Option<Duration> {
    a.blocking_check_timeout
        .or(a
            .timeout
            .map(|t| (t * BLOCKING_CHECK_SHARE).max(BLOCKING_CHECK_MIN_S)))
        .map(Duration::from_secs_f64)
}

pub fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Exit code of a run stopped by Ctrl-C (128 + SIGINT), after it wrote
/// its partial plan and checkpoint.
pub const EXIT_INTERRUPTED: u8 = 130;

/// A plan run, ready to execute: everything `plan` derives from its arguments.
struct Prepared {
    loaded: LoadedProblem,
    /// How the problem is named in messages.
    source: String,
    planner: ExtrusionPlanner,
    req: PlanRequest,
    output: PathBuf,
    checkpoint: Option<CheckpointWriter>,
    replay: Vec<(Task, TaskOutcome)>,
    /// The default checkpoint of a run on workers goes when the plan is complete.
    remove_checkpoint_when_complete: bool,
}

/// `plan` (threads or `--workers N`) and `coordinator` (workers join by hand).
pub fn run(a: PlanArgs, coordinator: bool) -> anyhow::Result<ExitCode> {
    check_args(&a, coordinator)?;
    let distributed = coordinator || a.workers.is_some() || a.listen.is_some();
    let mut a = a;
    if distributed && a.run.is_none() {
        a.run = Some(unique_run_name());
    }
    if distributed && a.workers.unwrap_or(0) == 0 && a.listen.is_none() {
        let run = a.run.as_deref().unwrap_or_default();
        eprintln!(
            "waiting for workers: start them with `filament worker --run {run}` (in other terminals, any time){}",
            if a.timeout.is_none() { "; there is no --timeout, so this waits until they come or Ctrl-C" } else { "" }
        );
    }
    let mut p = prepare(&a, distributed)?;
    let progress = Progress::new(p.loaded.problem.elements.len(), !a.quiet);
    let (result, engine) = execute(&a, &mut p, distributed, &progress)?;
    progress.finish();
    let report = match result {
        Ok(r) => r,
        Err(e @ PlanError::Sequence(SequenceError::CompleteStructureNotStiff(_)))
        | Err(e @ PlanError::Unreachable(_))
        | Err(e @ PlanError::InitialConfiguration { .. }) => anyhow::bail!("{}: {e}", p.source),
        Err(e @ PlanError::Resume(_)) => anyhow::bail!(
            "{}: {e}",
            a.resume
                .as_ref()
                .map_or(p.source.clone(), |r| r.display().to_string())
        ),
        Err(e @ PlanError::Sequence(SequenceError::StiffPlanUnavailable(_))) => {
            eprintln!("error: {}: {e}", p.source);
            return Ok(ExitCode::from(EXIT_NO_RESULT));
        }
    };
    finish(&a, p, report, engine)
}

fn check_args(a: &PlanArgs, coordinator: bool) -> anyhow::Result<()> {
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
    Ok(())
}

fn prepare(a: &PlanArgs, distributed: bool) -> anyhow::Result<Prepared> {
    let loaded = load_problem(a.problem.as_deref())?;
    let source = a
        .problem
        .as_ref()
        .map(|p| p.display().to_string())
        .unwrap_or_else(|| "(embedded default)".into());
    let planner = a.robot.extrusion_planner(&loaded.problem)?;
    let req = PlanRequest {
        algorithm: a.algorithm,
        heuristic: a.heuristic,
        seed: a.seed,
        timeout: a.timeout.map(Duration::from_secs_f64),
        tolerance_m: a.tolerance,
        transit: a.transit,
        threads: if distributed {
            1
        } else {
            a.threads.unwrap_or_else(default_threads)
        },
        max_evaluations: a.max_evaluations,
        transit_settings: TransitSettings::default(),
        blocking_check: !a.no_blocking_check,
        blocking_check_timeout: blocking_check_timeout(a),
    };
    let output = a
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{}.plan.json", file_stem(&loaded, a))));

    // The checkpoint: continued (--resume), started (--checkpoint, or by
    // default on workers), or none.
    let header = CheckpointHeader::for_plan(&loaded.reference.sha256, &req, &a.robot.spec())?;
    let bounds = Bounds {
        elements: loaded.problem.elements.len(),
        nodes: loaded.problem.nodes.len(),
    };
    let default_checkpoint = output.with_extension("").with_extension("checkpoint");
    let (checkpoint, replay, remove) = match (&a.resume, &a.checkpoint) {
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
    Ok(Prepared {
        loaded,
        source,
        planner,
        req,
        output,
        checkpoint,
        replay,
        remove_checkpoint_when_complete: remove,
    })
}

/// Runs the search on threads, or on worker processes behind a coordinator.
fn execute(
    a: &PlanArgs,
    p: &mut Prepared,
    distributed: bool,
    progress: &Progress,
) -> anyhow::Result<(Result<PlanReport, PlanError>, Option<EngineStats>)> {
    let journal = p.checkpoint.as_mut().map(|w| w as &mut dyn Journal);
    let replay = std::mem::take(&mut p.replay);
    if !distributed {
        let result = plan_extrusion_with(
            &p.loaded.problem,
            &p.planner,
            &p.req,
            &mut |s| progress.update(s, None),
            PlanHooks {
                backend: None,
                journal,
                replay,
            },
        );
        return Ok((result, None));
    }
    let run = a.run.clone().expect("named in run()");
    let session = rand::random::<u64>() | 1;
    let setup = Setup::new(&run, session, &p.loaded.reference, a.robot.spec(), &p.req)?;
    let program = std::env::current_exe()
        .map_err(|e| anyhow::anyhow!("cannot locate the running executable: {e}"))?;
    let listen = match &a.listen {
        None => None,
        Some(endpoint) => {
            filament_worker::remote::check_endpoint(endpoint, "--listen")?;
            let (secret, how) = match &a.secret_file {
                Some(f) => (
                    filament_worker::remote::read_secret(f)?,
                    format!("--secret-file {}", f.display()),
                ),
                None => {
                    let s = filament_worker::remote::generate_secret();
                    eprintln!("the run's secret (shown once; give it to remote workers in a file or FILAMENT_SECRET): {s}");
                    (s, "--secret-file FILE".to_string())
                }
            };
            eprintln!(
                "remote workers: filament worker --connect {} --run {run} {how}{}",
                endpoint.replace("0.0.0.0", "THIS_HOST"),
                if a.workers.unwrap_or(0) == 0 && a.timeout.is_none() {
                    " (there is no --timeout, so this waits until they come or Ctrl-C)"
                } else {
                    ""
                }
            );
            Some(filament_worker::remote::ListenOptions {
                endpoint: endpoint.clone(),
                secret,
                scouting: a.scouting,
            })
        }
    };
    let (result, stats) = plan_on_workers(WorkerRun {
        problem: &p.loaded.problem,
        planner: &p.planner,
        req: &p.req,
        setup,
        spawn: a.workers.unwrap_or(0),
        worker_command: WorkerCommand {
            program,
            args: vec!["worker".into()],
        },
        heartbeat_timeout: Duration::from_secs_f64(a.heartbeat_timeout),
        listen,
        remote_jobs: a.remote_jobs,
        wait_for_workers: a.wait_for_workers,
        wait_limit: a.timeout.map(Duration::from_secs_f64),
        journal,
        replay,
        progress: &mut |s, e| progress.update(s, Some(e)),
    })?;
    Ok((result, Some(stats)))
}

/// Writes the plan file (and statistics), says what happened, and picks the exit code.
fn finish(
    a: &PlanArgs,
    mut p: Prepared,
    report: PlanReport,
    engine: Option<EngineStats>,
) -> anyhow::Result<ExitCode> {
    let checkpoint_path = p.checkpoint.as_ref().map(|w| w.path().to_path_buf());
    if let Some(w) = p.checkpoint.as_mut() {
        w.flush()?;
    }
    drop(p.checkpoint.take());
    let robot = p.planner.checker().robot();
    let mut settings = PlanSettings::new(&p.req, &a.robot.spec(), a.timeout);
    settings.workers = engine.as_ref().map(|_| a.workers.unwrap_or(0));
    if p.req.algorithm == Algorithm::Auto {
        settings.planner = Some(report.planner.clone());
    }
    let file = PlanFile::new(
        &p.loaded.reference,
        robot,
        a.robot.robot.as_deref(),
        settings,
        &report,
        engine,
    );
    let output = &p.output;
    write_file(output, &serde_json::to_string(&file)?)?;
    if let Some(path) = &a.stats_json {
        write_file(path, &serde_json::to_string_pretty(&file.stats)?)?;
    }
    let m = p.loaded.problem.elements.len();
    let what = if a.algorithm == Algorithm::Auto {
        format!("auto ({})", report.planner)
    } else {
        format!("{} {}", a.algorithm.name(), a.heuristic.name())
    };
    let name = &p.loaded.problem.name;
    if report.complete {
        if p.remove_checkpoint_when_complete {
            if let Some(c) = &checkpoint_path {
                let _ = std::fs::remove_file(c);
            }
        }
        eprintln!(
            "{name}: {what} planned {m} elements, {} motions in {:.2} s ({} evaluated, {} backtracks) → {}",
            report.motions.len(),
            report.seconds,
            report.search.evaluated,
            report.search.backtracks,
            output.display()
        );
        if !a.quiet {
            print_next_steps(output);
        }
        return Ok(ExitCode::SUCCESS);
    }
    let why = match report.termination {
        Termination::Timeout => "timed out",
        Termination::Exhausted => "exhausted the search space",
        Termination::EvaluationLimit => "reached --max-evaluations",
        Termination::Solved => "found a sequence but not its transits",
        Termination::Interrupted => "was interrupted",
        Termination::NoPlan => "stopped early, as no plan exists (proven, below)",
    };
    eprintln!(
        "error: {name}: {what} {why} after {:.2} s ({} evaluated, {} backtracks); the best partial plan has {} of {m} elements → {}",
        report.seconds,
        report.search.evaluated,
        report.search.backtracks,
        report.sequence.len(),
        output.display()
    );
    for (e, f) in &report.blocking {
        eprintln!("  element {e}: {}", f.describe());
    }
    if !report.blocking_core.is_empty() {
        let proven = matches!(report.blocking_core_proof, Some(CoreProof::Proven { .. }));
        if proven {
            eprintln!(
                "  no plan exists (proven): {} bars block one another: whichever of them is printed last collides with the others standing in every tool orientation ({:.1} s to check):",
                report.blocking_core.len(),
                report.blocking_check_seconds
            );
        } else {
            eprintln!(
                "  likely no plan: {} bars block one another: whichever of them is printed last collides with the others standing in every one of the {} tool orientations sampled for it ({:.1} s to check; a narrow free cone can escape sampling):",
                report.blocking_core.len(),
                blocking_core_orientations(&p.planner),
                report.blocking_check_seconds
            );
        }
        for (e, by) in report.blocking_core.iter().take(12) {
            let by: Vec<String> = by.iter().map(|x| x.to_string()).collect();
            eprintln!("    element {e} is blocked by {}", by.join(", "));
        }
        if report.blocking_core.len() > 12 {
            eprintln!("    … and {} more", report.blocking_core.len() - 12);
        }
        if let Some(CoreProof::Unproven { element, outcome }) = &report.blocking_core_proof {
            eprintln!(
                "  not proven for every orientation: {}",
                super::reach::describe_unproven(*element, outcome)
            );
        }
    }
    if report.blocking_check_stopped {
        eprintln!(
            "  the check for bars that block one another in every order stopped at its time limit after {:.1} s and found nothing yet; --blocking-check-timeout SECONDS gives it longer",
            report.blocking_check_seconds,
        );
    }
    if a.algorithm != Algorithm::Auto && report.blocking_core.is_empty() {
        eprintln!(
            "  try: --algorithm auto (REGRESSION, REGRESSION with StiffPlan, FORWARDCHECK and PROGRESSION in turns; a search stuck in a dead end hands over)"
        );
    }
    if a.explain {
        super::explain::explain(super::explain::ExplainArgs::for_plan(
            output.clone(),
            p.loaded.reference.path.as_ref().map(PathBuf::from),
        ))?;
    }
    eprintln!(
        "  why: filament explain {} --render {}   (stiffness, reach and the printed bars that block)",
        output.display(),
        output.to_string_lossy().trim_end_matches(".json").trim_end_matches(".plan").to_string() + "_explain.png"
    );
    if let Some(c) = &checkpoint_path {
        eprintln!(
            "  checkpoint: {} (continue with the same command and `--resume {}`)",
            c.display(),
            c.display()
        );
    }
    Ok(ExitCode::from(
        if report.termination == Termination::Interrupted {
            EXIT_INTERRUPTED
        } else {
            EXIT_NO_RESULT
        },
    ))
}

/// How to look at what was just written.
fn print_next_steps(plan: &Path) {
    let stem = plan
        .to_string_lossy()
        .trim_end_matches(".json")
        .trim_end_matches(".plan")
        .to_string();
    eprintln!(
        "  look at it: filament render {p} -o {stem}.png   (--step K, --deformation)\n  play it:    filament view {p} -o {stem}.html   (open in a browser; #step=K)\n  check it:   filament validate {p}\n  run it:     filament export {p} --krl {stem}_krl   (KUKA KRL; --csv, --trajectory-json; print time)",
        p = plan.display()
    );
}

/// A run name unique on this machine.
fn unique_run_name() -> String {
    format!(
        "filament-{}-{:08x}",
        std::process::id(),
        rand::random::<u32>()
    )
}

fn file_stem(loaded: &LoadedProblem, a: &PlanArgs) -> String {
    a.problem
        .as_ref()
        .and_then(|p| p.file_stem())
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| loaded.problem.name.clone())
}
