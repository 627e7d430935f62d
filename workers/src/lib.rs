//! The worker side of the coordinator/worker engine: a process that joins a
//! run, loads the announced problem and robot once (checked by hash), builds
//! its evaluator once, and then evaluates jobs until the run ends. Jobs and
//! outcomes travel over iceoryx2 shared memory ([`ipc`]) on the
//! coordinator's host, or over Zenoh ([`remote`]) from another one.

pub mod ipc;
pub mod remote;

use std::collections::VecDeque;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use filament::problem::{load_problem, read_problem_str, Problem};
use filament::protocol::{
    validate_task, Bounds, FileRef, Setup, ToCoordinator, ToWorker, WorkerStats,
};
use filament::robot::{MeshSource, Robot, DEFAULT_TCP_LINK};
use filament::search::{plan_evaluator, Evaluator, RobotEvaluator};
use filament::stiffness::StiffnessModel;

use ipc::{process_alive, Endpoint, Received, Side, Terminate};
use remote::{ConnectOptions, WorkerLink, WorkerSender};

/// How often a worker says it is alive.
pub const HEARTBEAT_INTERVAL: Duration = Duration::from_millis(250);

/// What a worker is told on its command line.
#[derive(Clone, Debug)]
pub struct WorkerOptions {
    pub run: String,
    /// Give up if no coordinator answers within this time.
    pub join_timeout: Duration,
    /// Join a coordinator on another host over Zenoh (else: iceoryx2, this host).
    pub remote: Option<ConnectOptions>,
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
    let robot = setup.robot.load_robot()?;
    evaluator_for(setup, &problem, robot)
}

/// The evaluator of `setup` on `problem` with `robot`, however they were loaded.
fn evaluator_for(setup: &Setup, problem: &Problem, robot: Robot) -> anyhow::Result<LoadedSetup> {
    let planner = setup.robot.extrusion_planner_with(problem, robot)?;
    let evaluator = plan_evaluator(
        problem,
        Arc::new(StiffnessModel::new(problem)),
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

/// Loads the problem and robot of `setup` from files fetched by hash (a
/// worker on another host): `fetch` returns a file's bytes, already checked
/// against its SHA-256.
pub fn load_remote_setup(
    setup: &Setup,
    fetch: &dyn Fn(&FileRef) -> anyhow::Result<Vec<u8>>,
) -> anyhow::Result<LoadedSetup> {
    let files = &setup.files;
    let text = |f: &FileRef| -> anyhow::Result<String> {
        String::from_utf8(fetch(f)?).map_err(|_| anyhow::anyhow!("{}: not UTF-8 text", f.name))
    };
    let problem: Problem = match &files.problem {
        Some(f) => {
            if f.sha256 != setup.problem.sha256 {
                anyhow::bail!(
                    "{}: the setup names two different hashes for the problem",
                    f.name
                );
            }
            read_problem_str(&text(f)?, std::path::Path::new(&f.name))?
        }
        None => {
            let loaded = load_problem(None)?;
            if loaded.reference.sha256 != setup.problem.sha256 {
                anyhow::bail!(
                    "the embedded default structure differs from the coordinator's (another filament version?)"
                );
            }
            loaded.problem
        }
    };
    let robot = match &files.urdf {
        Some(urdf) => {
            let urdf_text = text(urdf)?;
            if Some(&urdf.sha256) != setup.robot_sha256.as_ref() {
                anyhow::bail!(
                    "{}: the setup names two different hashes for the URDF",
                    urdf.name
                );
            }
            let srdf = files
                .srdf
                .as_ref()
                .map(|f| text(f).map(|t| (t, f.name.clone())))
                .transpose()?;
            let meshes = files
                .meshes
                .iter()
                .map(|f| fetch(f).map(|b| (f.name.clone(), b)))
                .collect::<anyhow::Result<Vec<_>>>()?;
            let named: Vec<(&str, &[u8])> = meshes
                .iter()
                .map(|(n, b)| (n.as_str(), b.as_slice()))
                .collect();
            Robot::from_urdf_parts(
                &urdf_text,
                std::path::Path::new(&urdf.name),
                MeshSource::Embedded(&named),
                srdf.as_ref()
                    .map(|(t, n)| (t.as_str(), std::path::Path::new(n.as_str()))),
                DEFAULT_TCP_LINK,
            )?
        }
        None => {
            let here = filament::robot::urdf_sha256(None)?;
            if setup.robot_sha256.as_ref().is_some_and(|s| *s != here) {
                anyhow::bail!("the setup names a URDF robot but sends no URDF");
            }
            Robot::default_robot()?
        }
    };
    evaluator_for(setup, &problem, robot)
}

/// A worker's connection to its run: iceoryx2 on the coordinator's host,
/// Zenoh from another.
enum Link {
    Local(Endpoint),
    Remote(Box<WorkerLink>),
}

impl Link {
    fn send(&mut self, id: u64, session: u64, msg: &ToCoordinator) -> anyhow::Result<()> {
        match self {
            Link::Local(ep) => ep.send(id, session, msg),
            Link::Remote(r) => r.send(id, session, msg),
        }
    }

    fn wait(&mut self, timeout: Duration) -> Result<(), Terminate> {
        match self {
            Link::Local(ep) => ep.wait(timeout),
            Link::Remote(r) => r.wait(timeout),
        }
    }

    fn receive(&mut self, me: u64, out: &mut Vec<Received<ToWorker>>) -> anyhow::Result<()> {
        match self {
            Link::Local(ep) => ep.receive(Some(me), out),
            Link::Remote(r) => {
                r.receive(out);
                Ok(())
            }
        }
    }

    fn coordinator_alive(&self, setup: &Setup) -> bool {
        match self {
            Link::Local(_) => process_alive(setup.coordinator_pid),
            Link::Remote(r) => r.coordinator_alive(),
        }
    }

    fn load(&self, setup: &Setup) -> anyhow::Result<LoadedSetup> {
        match self {
            Link::Local(_) => load_setup(setup),
            Link::Remote(r) => load_remote_setup(setup, &|f| r.fetch(f)),
        }
    }
}

/// What the heartbeat thread is handed: iceoryx2 ports stay in the thread
/// that made them, so a local one opens its own endpoint there.
enum Heartbeat {
    Local(String),
    Remote(WorkerSender),
}

/// The heartbeat thread's sender, once opened.
enum HeartbeatPort {
    Local(Endpoint),
    Remote(WorkerSender),
}

/// Records the jobs this worker holds for its heartbeats: `current`, then
/// the jobs waiting in `queue`.
fn set_held(holding: &Mutex<Vec<u64>>, current: Option<u64>, queue: &VecDeque<Received<ToWorker>>) {
    let queued = queue.iter().filter_map(|r| match &r.body {
        Ok(ToWorker::Job { id, .. }) => Some(*id),
        _ => None,
    });
    if let Ok(mut h) = holding.lock() {
        h.clear();
        h.extend(current.into_iter().chain(queued));
    }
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
    let mut link = match &opts.remote {
        None => Link::Local(Endpoint::open(&opts.run, Side::Worker)?),
        Some(c) => Link::Remote(Box::new(WorkerLink::connect(
            &opts.run,
            id,
            c,
            opts.join_timeout,
        )?)),
    };
    let beat = match &link {
        Link::Local(_) => Heartbeat::Local(opts.run.clone()),
        Link::Remote(r) => Heartbeat::Remote(r.sender()),
    };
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
    // The jobs this worker holds (the one it evaluates, then those queued),
    // told in every heartbeat.
    let holding: Arc<Mutex<Vec<u64>>> = Arc::default();
    let heartbeat = {
        let (stop, session) = (stop.clone(), session.clone());
        let holding = holding.clone();
        std::thread::spawn(move || -> anyhow::Result<()> {
            let mut port = match beat {
                Heartbeat::Local(run) => HeartbeatPort::Local(Endpoint::open(&run, Side::Worker)?),
                Heartbeat::Remote(s) => HeartbeatPort::Remote(s),
            };
            let mut sink = Vec::new();
            while !stop.load(Ordering::Relaxed) {
                let s = session.load(Ordering::Relaxed);
                let jobs = holding.lock().map(|h| h.clone()).unwrap_or_default();
                let beat = ToCoordinator::Heartbeat { jobs };
                match &mut port {
                    HeartbeatPort::Local(hb) => {
                        // This endpoint only publishes: drop what reaches it.
                        hb.receive::<ToWorker>(Some(u64::MAX), &mut sink)?;
                        sink.clear();
                        if s != 0 {
                            hb.send(id, s, &beat)?;
                        }
                    }
                    // A link that is down (a partition) is not fatal: the
                    // beats resume when it heals.
                    HeartbeatPort::Remote(hb) if s != 0 => {
                        let _ = hb.send(id, s, &beat);
                    }
                    HeartbeatPort::Remote(_) => {}
                }
                std::thread::sleep(HEARTBEAT_INTERVAL);
            }
            Ok(())
        })
    };

    let result = serve(&mut link, id, &session, &holding, opts, &log, die_after);
    stop.store(true, Ordering::Relaxed);
    let _ = heartbeat.join();
    let _ = link.send(id, session.load(Ordering::Relaxed), &ToCoordinator::Bye);
    result
}

fn serve(
    ep: &mut Link,
    id: u64,
    session: &AtomicU64,
    holding: &Mutex<Vec<u64>>,
    opts: &WorkerOptions,
    log: &dyn Fn(&str),
    die_after: Option<u64>,
) -> anyhow::Result<ExitCode> {
    let mut loaded: Option<LoadedSetup> = None;
    let mut stats = WorkerStats::default();
    let mut inbox = Vec::new();
    // Received and not yet served, in order (a remote worker is sent its
    // next job while it evaluates one).
    let mut queue: VecDeque<Received<ToWorker>> = VecDeque::new();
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
        if queue.is_empty() && ep.wait(Duration::from_millis(100)).is_err() {
            log("interrupted");
            return Ok(ExitCode::SUCCESS);
        }
        if last_liveness.elapsed() >= Duration::from_secs(1) {
            last_liveness = Instant::now();
            if let Some(l) = &loaded {
                if !ep.coordinator_alive(&l.setup) {
                    log("the coordinator is gone; leaving");
                    return Ok(ExitCode::SUCCESS);
                }
            }
        }
        ep.receive(id, &mut inbox)?;
        queue.extend(inbox.drain(..));
        set_held(holding, None, &queue);
        while let Some(received) = queue.pop_front() {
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
                    if received.worker != id || received.session != setup.session {
                        continue;
                    }
                    if let Some(l) = &loaded {
                        // The coordinator gave this worker up (a partition,
                        // a stall) and takes it back: it is ready as before.
                        if l.setup.session == setup.session {
                            ep.send(id, setup.session, &ToCoordinator::Ready)?;
                        }
                        continue;
                    }
                    // Heartbeats go out from now on: loading a large
                    // problem or mesh robot may take longer than the
                    // coordinator's heartbeat timeout.
                    session.store(setup.session, Ordering::Relaxed);
                    match ep.load(&setup) {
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
                    set_held(holding, Some(job), &queue);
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
                    ep.receive(id, &mut inbox)?;
                    queue.extend(inbox.drain(..));
                    set_held(holding, Some(job), &queue);
                    ep.send(
                        id,
                        l.setup.session,
                        &ToCoordinator::Done {
                            id: job,
                            outcome,
                            stats: stats.clone(),
                        },
                    )?;
                    set_held(holding, None, &queue);
                }
                ToWorker::Shutdown => {
                    log(&format!("shut down after {} jobs", stats.jobs));
                    return Ok(ExitCode::SUCCESS);
                }
            }
        }
    }
}
