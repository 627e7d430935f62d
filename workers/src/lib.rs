//! The worker side of the coordinator/worker engine: a process that joins a
//! run, loads the announced problem and robot once (checked by hash), builds
//! its evaluator once, and then evaluates jobs until the run ends. Jobs and
//! outcomes travel over iceoryx2 shared memory ([`ipc`]).

pub mod ipc;

use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use filament::problem::load_problem;
use filament::protocol::{validate_task, Bounds, Setup, ToCoordinator, ToWorker, WorkerStats};
use filament::search::{plan_evaluator, Evaluator, RobotEvaluator};
use filament::stiffness::StiffnessModel;

use ipc::{process_alive, Endpoint, Side};

/// How often a worker says it is alive.
pub const HEARTBEAT_INTERVAL: Duration = Duration::from_millis(250);

/// What a worker is told on its command line.
#[derive(Clone, Debug)]
pub struct WorkerOptions {
    pub run: String,
    /// Give up if no coordinator answers within this time.
    pub join_timeout: Duration,
}

/// The evaluator a worker builds from a [`Setup`], and what it needs to
/// check incoming jobs.
pub struct LoadedSetup {
    pub setup: Setup,
    pub evaluator: RobotEvaluator,
    pub bounds: Bounds,
}

/// Loads the problem and robot a coordinator announced, refusing any file
/// whose content hash differs from the announced one.
pub fn load_setup(setup: &Setup) -> anyhow::Result<LoadedSetup> {
    let loaded = load_problem(setup.problem.path.as_deref())?;
    let name = setup
        .problem
        .path
        .as_ref()
        .map_or("the embedded default structure".to_string(), |p| {
            p.display().to_string()
        });
    if loaded.reference.sha256 != setup.problem.sha256 {
        anyhow::bail!(
            "{name}: content differs from the coordinator's (SHA-256 {} here, {} announced)",
            loaded.reference.sha256,
            setup.problem.sha256
        );
    }
    let here = setup.robot.urdf_sha256()?;
    if here != setup.robot_sha256 {
        anyhow::bail!(
            "{}: content differs from the coordinator's robot (SHA-256 {} here, {} announced)",
            setup
                .robot
                .urdf
                .as_ref()
                .map_or("the embedded robot".into(), |p| p.display().to_string()),
            here.as_deref().unwrap_or("none"),
            setup.robot_sha256.as_deref().unwrap_or("none")
        );
    }
    let problem = loaded.problem;
    let planner = setup.robot.extrusion_planner(&problem)?;
    let evaluator = plan_evaluator(
        &problem,
        Arc::new(StiffnessModel::new(&problem)),
        &planner,
        setup.tolerance_m,
        setup.transit_settings,
        setup.seed,
    );
    Ok(LoadedSetup {
        setup: setup.clone(),
        evaluator,
        bounds: Bounds {
            elements: problem.elements.len(),
            nodes: problem.nodes.len(),
        },
    })
}

fn worker_id() -> u64 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    ((std::process::id() as u64) << 32 ^ nanos) | 1
}

/// Peak resident memory of this process in KiB (Linux; 0 elsewhere).
pub fn peak_rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse().ok())
        })
        .unwrap_or(0)
}

/// Test hook: a worker that aborts (like `kill -9`) after this many jobs.
const DIE_AFTER_ENV: &str = "FILAMENT_TEST_WORKER_DIE_AFTER";

/// Joins run `opts.run` and serves it until shutdown, Ctrl-C, or the
/// coordinator's death.
pub fn run_worker(opts: &WorkerOptions) -> anyhow::Result<ExitCode> {
    let id = worker_id();
    let mut ep = Endpoint::open(&opts.run, Side::Worker)?;
    let log = |msg: &str| tracing::info!("worker {id:016x} (run {}): {msg}", opts.run);
    let die_after: Option<u64> = std::env::var(DIE_AFTER_ENV)
        .ok()
        .and_then(|v| v.parse().ok());
    if die_after == Some(0) {
        eprintln!("worker: {DIE_AFTER_ENV}=0: dying before joining");
        std::process::abort();
    }

    // Heartbeats come from a thread of their own, so that a long job does
    // not look like a hang.
    let stop = Arc::new(AtomicBool::new(false));
    // The session of the coordinator this worker serves (0 until its setup).
    let session = Arc::new(AtomicU64::new(0));
    // The job being evaluated (0: none), told in every heartbeat.
    let holding = Arc::new(AtomicU64::new(0));
    let heartbeat = {
        let (stop, session, run) = (stop.clone(), session.clone(), opts.run.clone());
        let holding = holding.clone();
        std::thread::spawn(move || -> anyhow::Result<()> {
            let mut hb = Endpoint::open(&run, Side::Worker)?;
            let mut sink = Vec::new();
            while !stop.load(Ordering::Relaxed) {
                // This endpoint only publishes: drop what reaches it.
                hb.receive::<ToWorker>(Some(u64::MAX), &mut sink)?;
                sink.clear();
                let s = session.load(Ordering::Relaxed);
                if s != 0 {
                    let job = holding.load(Ordering::Relaxed);
                    hb.send(id, s, &ToCoordinator::Heartbeat { job })?;
                }
                std::thread::sleep(HEARTBEAT_INTERVAL);
            }
            Ok(())
        })
    };

    let result = serve(&mut ep, id, &session, &holding, opts, &log, die_after);
    stop.store(true, Ordering::Relaxed);
    let _ = heartbeat.join();
    let _ = ep.send(id, session.load(Ordering::Relaxed), &ToCoordinator::Bye);
    result
}

fn serve(
    ep: &mut Endpoint,
    id: u64,
    session: &AtomicU64,
    holding: &AtomicU64,
    opts: &WorkerOptions,
    log: &dyn Fn(&str),
    die_after: Option<u64>,
) -> anyhow::Result<ExitCode> {
    let mut loaded: Option<LoadedSetup> = None;
    let mut stats = WorkerStats::default();
    let mut inbox = Vec::new();
    let mut pending = Vec::new();
    let started = Instant::now();
    let mut last_hello = None::<Instant>;
    let mut last_liveness = Instant::now();
    let mut malformed = 0u64;
    loop {
        if loaded.is_none() && last_hello.is_none_or(|t| t.elapsed() >= Duration::from_secs(1)) {
            if started.elapsed() > opts.join_timeout {
                anyhow::bail!(
                    "run `{}`: no coordinator answered within {:.0} s",
                    opts.run,
                    opts.join_timeout.as_secs_f64()
                );
            }
            ep.send(
                id,
                0,
                &ToCoordinator::Hello {
                    pid: std::process::id(),
                },
            )?;
            last_hello = Some(Instant::now());
        }
        // Messages read while answering the last job are served at once.
        if inbox.is_empty() && ep.wait(Duration::from_millis(100)).is_err() {
            log("interrupted");
            return Ok(ExitCode::SUCCESS);
        }
        if last_liveness.elapsed() >= Duration::from_secs(1) {
            last_liveness = Instant::now();
            if let Some(l) = &loaded {
                if !process_alive(l.setup.coordinator_pid) {
                    log("the coordinator is gone; leaving");
                    return Ok(ExitCode::SUCCESS);
                }
            }
        }
        ep.receive::<ToWorker>(Some(id), &mut inbox)?;
        for received in inbox.drain(..) {
            // Once it serves a coordinator, a worker hears nobody else
            // (another start under the same run name, a forger).
            let mine = session.load(Ordering::Relaxed);
            if mine != 0 && received.session != mine {
                continue;
            }
            let msg = match received.body {
                Ok(m) => m,
                Err(e) => {
                    malformed += 1;
                    if malformed <= 5 {
                        log(&format!("dropped a malformed message: {e}"));
                    }
                    continue;
                }
            };
            match msg {
                ToWorker::Setup(setup) => {
                    // Only a setup addressed to this worker, in the session
                    // its header names, starts the service.
                    if loaded.is_some()
                        || received.worker != id
                        || received.session != setup.session
                    {
                        continue;
                    }
                    // Heartbeats go out from now on: loading a large
                    // problem or mesh robot may take longer than the
                    // coordinator's heartbeat timeout.
                    session.store(setup.session, Ordering::Relaxed);
                    match load_setup(&setup) {
                        Ok(l) => {
                            loaded = Some(l);
                            ep.send(id, setup.session, &ToCoordinator::Ready)?;
                        }
                        Err(e) => {
                            let reason = format!("{e:#}");
                            ep.send(
                                id,
                                setup.session,
                                &ToCoordinator::Refused {
                                    reason: reason.clone(),
                                },
                            )?;
                            anyhow::bail!("refused the run's setup: {reason}");
                        }
                    }
                }
                ToWorker::Job { id: job, task } => {
                    let Some(l) = loaded.as_mut() else {
                        log("dropped a job that came before the setup");
                        continue;
                    };
                    if let Err(e) = validate_task(&task, l.bounds) {
                        log(&format!("dropped job {job}: {e}"));
                        continue;
                    }
                    holding.store(job, Ordering::Relaxed);
                    let t0 = Instant::now();
                    let outcome = l.evaluator.run(&task);
                    stats.jobs += 1;
                    stats.busy_seconds += t0.elapsed().as_secs_f64();
                    stats.robot = l.evaluator.stats().clone();
                    stats.stiffness = l.evaluator.stiffness_stats().clone();
                    stats.peak_rss_kib = peak_rss_kib();
                    if die_after.is_some_and(|n| stats.jobs >= n) {
                        // Dies without a word, as under kill -9.
                        std::process::abort();
                    }
                    // Empty the queue before answering: the coordinator sends
                    // the next job at once, and while this one ran the
                    // queue filled with jobs for other workers; one that
                    // finds it full is dropped.
                    ep.receive::<ToWorker>(Some(id), &mut pending)?;
                    ep.send(
                        id,
                        l.setup.session,
                        &ToCoordinator::Done {
                            id: job,
                            outcome,
                            stats: stats.clone(),
                        },
                    )?;
                    holding.store(0, Ordering::Relaxed);
                }
                ToWorker::Shutdown => {
                    log(&format!("shut down after {} jobs", stats.jobs));
                    return Ok(ExitCode::SUCCESS);
                }
            }
        }
        inbox.append(&mut pending);
    }
}
