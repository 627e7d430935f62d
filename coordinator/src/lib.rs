//! The coordinator of the coordinator/worker engine. It owns the search
//! (the library's sans-IO search core, driven by the same speculation loop
//! as the thread pool) and treats worker processes as its evaluators.
//!
//! - [`membership`]: who has joined, who holds which job, who is silent or
//!   gone, what is re-issued and restarted — a pure state machine.
//! - [`Workers`] (this file): the thin IO layer around it — the iceoryx2
//!   endpoint, the child processes, the clock — and the speculation
//!   loop's [`Backend`].
//! - [`plan_on_workers`]: a whole planning run on worker processes.

pub mod membership;

use std::cell::RefCell;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::rc::Rc;
use std::time::{Duration, Instant};

use filament::motion::ExtrusionPlanner;
use filament::plan::{EngineStats, WorkerTotals};
use filament::problem::Problem;
use filament::protocol::{FileRef, OutcomeVerifier, Setup, SetupFiles, ToCoordinator, ToWorker};
use filament::search::{
    plan_extrusion_with, Backend, BackendEvent, Journal, PlanError, PlanHooks, PlanProgress,
    PlanReport, PlanRequest, Task, TaskOutcome,
};
use filament_worker::ipc::{process_alive, Endpoint, Received, MAX_WORKERS};
use filament_worker::remote::{CoordinatorLink, ListenOptions};

use membership::{Action, Input, Membership};

/// How often dead children, vanished processes and heartbeats are checked.
const LIVENESS_INTERVAL: Duration = Duration::from_millis(200);

/// How a worker process is started: the program and its arguments before
/// `--run NAME` (the `filament` binary: `[worker]`).
#[derive(Clone, Debug)]
pub struct WorkerCommand {
    pub program: PathBuf,
    pub args: Vec<String>,
}

/// What the progress display shows of the workers.
#[derive(Clone, Debug, Default)]
pub struct EngineProgress {
    pub alive: usize,
    pub in_flight: usize,
    pub jobs_per_s: f64,
    /// Share of consumed outcomes that were ready before the search asked.
    pub hit_rate: f64,
    /// The workers' summed per-kind seconds.
    pub work: WorkerTotals,
}

/// A planning run on worker processes.
pub struct WorkerRun<'a> {
    pub problem: &'a Problem,
    pub planner: &'a ExtrusionPlanner,
    pub req: &'a PlanRequest,
    /// What workers are told (the session in it identifies this start).
    pub setup: Setup,
    /// Worker processes to start (and restart when they die); others may join.
    pub spawn: usize,
    pub worker_command: WorkerCommand,
    pub heartbeat_timeout: Duration,
    /// Also let workers on other hosts join, over Zenoh.
    pub listen: Option<ListenOptions>,
    /// Jobs in flight per remote worker.
    pub remote_jobs: usize,
    /// Start the search only once this many workers are ready (or `wait_limit` passed).
    pub wait_for_workers: usize,
    pub wait_limit: Option<Duration>,
    pub journal: Option<&'a mut dyn Journal>,
    pub replay: Vec<(Task, TaskOutcome)>,
    /// Called at most every 100 ms.
    pub progress: &'a mut dyn FnMut(&PlanProgress, &EngineProgress),
}

/// Plans on worker processes; returns the plan report (or why planning
/// could not start) and the transport's statistics. `Err`: the run could
/// not be set up, or no worker could serve it.
pub fn plan_on_workers(
    r: WorkerRun<'_>,
) -> anyhow::Result<(Result<PlanReport, PlanError>, EngineStats)> {
    let verifier = OutcomeVerifier::new(r.problem, r.planner.checker().robot().clone());
    let verify: membership::Verify =
        Box::new(move |t, o| verifier.verify(t, o).map_err(|e| e.to_string()));
    let live = Rc::new(RefCell::new(Live::new()));
    let mut setup = r.setup;
    let remote = match &r.listen {
        None => None,
        Some(opts) => {
            let files = run_files(&mut setup)?;
            let link = CoordinatorLink::listen(&setup.run, opts, files)?;
            tracing::info!(
                "run {}: remote workers join on {}",
                setup.run,
                opts.endpoint
            );
            Some(link)
        }
    };
    let mut workers = Workers::start(
        setup,
        r.spawn,
        r.worker_command,
        r.heartbeat_timeout,
        verify,
        live.clone(),
        remote,
    )?;
    workers.m.set_remote_jobs(r.remote_jobs);
    if r.wait_for_workers > 0 {
        let t0 = Instant::now();
        let mut events = Vec::new();
        while workers.m.connected() < r.wait_for_workers
            && workers.m.fatal().is_none()
            && r.wait_limit.is_none_or(|l| t0.elapsed() < l)
        {
            workers.wait(Instant::now() + Duration::from_millis(100), &mut events);
            if events
                .iter()
                .any(|e| matches!(e, BackendEvent::Interrupted))
            {
                break;
            }
            // Nothing was asked yet: whatever else came is not an answer.
            events.clear();
        }
    }
    let mut last = Instant::now();
    let progress = r.progress;
    let mut on_step = |p: &PlanProgress| {
        if last.elapsed() < Duration::from_millis(100) {
            return;
        }
        last = Instant::now();
        let l = live.borrow();
        let e = EngineProgress {
            alive: l.alive,
            in_flight: l.in_flight,
            jobs_per_s: l.jobs_sent as f64 / l.started.elapsed().as_secs_f64().max(1e-9),
            hit_rate: l.speculated as f64 / l.consumed.max(1) as f64,
            work: l.work.clone(),
        };
        drop(l);
        progress(p, &e);
    };
    let mut journal = r.journal;
    let result = plan_extrusion_with(
        r.problem,
        r.planner,
        r.req,
        &mut on_step,
        PlanHooks {
            backend: Some(&mut workers),
            journal: journal.as_mut().map(|j| &mut **j as &mut dyn Journal),
            replay: r.replay,
        },
    );
    let fatal = workers.m.fatal().map(str::to_owned);
    let summed = workers.m.summed_stats();
    let stats = workers.shut_down();
    if let Some(why) = fatal {
        anyhow::bail!("{why}");
    }
    Ok((
        result.map(|mut report| {
            report.evaluator = summed.robot;
            report.stiffness.add(&summed.stiffness);
            report
        }),
        stats,
    ))
}

/// Reads every file behind `setup`'s problem and robot, checks each against
/// the hash the setup announces, fills in `setup.files`, and returns their
/// bytes by SHA-256: what remote workers may fetch, and nothing else.
pub fn run_files(
    setup: &mut Setup,
) -> anyhow::Result<std::collections::HashMap<String, std::sync::Arc<Vec<u8>>>> {
    use std::collections::HashMap;
    use std::sync::Arc;
    let mut store: HashMap<String, Arc<Vec<u8>>> = HashMap::new();
    let mut add =
        |name: String, path: &std::path::Path, expect: Option<&str>| -> anyhow::Result<FileRef> {
            let bytes = std::fs::read(path)
                .map_err(|e| anyhow::anyhow!("{}: cannot read: {e}", path.display()))?;
            let sha256 = filament::problem::sha256_hex(&bytes);
            if let Some(x) = expect {
                if x != sha256 {
                    anyhow::bail!(
                        "{}: changed since it was loaded (SHA-256 {sha256}, was {x})",
                        path.display()
                    );
                }
            }
            let f = FileRef {
                name,
                sha256: sha256.clone(),
                bytes: bytes.len() as u64,
            };
            store.insert(sha256, Arc::new(bytes));
            Ok(f)
        };
    let mut files = SetupFiles::default();
    if let Some(p) = setup.problem.path.clone() {
        files.problem = Some(add(file_name(&p), &p, Some(&setup.problem.sha256))?);
    }
    if let Some(urdf) = setup.robot.urdf.clone() {
        files.urdf = Some(add(file_name(&urdf), &urdf, setup.robot_sha256.as_deref())?);
        let (srdf, meshes) = filament::robot::urdf_files(&urdf, setup.robot.srdf.as_deref())?;
        if let Some(s) = srdf {
            files.srdf = Some(add(file_name(&s), &s, None)?);
        }
        for (reference, path) in meshes {
            files.meshes.push(add(reference, &path, None)?);
        }
    }
    setup.files = files;
    Ok(store)
}

/// How a file is named to remote workers: its last component.
fn file_name(p: &std::path::Path) -> String {
    p.file_name().map_or_else(
        || p.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// What the progress display shows, updated by the backend.
struct Live {
    alive: usize,
    in_flight: usize,
    jobs_sent: u64,
    consumed: u64,
    speculated: u64,
    work: WorkerTotals,
    started: Instant,
}

impl Live {
    fn new() -> Self {
        Live {
            alive: 0,
            in_flight: 0,
            jobs_sent: 0,
            consumed: 0,
            speculated: 0,
            work: WorkerTotals::default(),
            started: Instant::now(),
        }
    }
}

/// Bytes of shared memory iceoryx2 holds on this machine (all runs).
fn shm_bytes() -> u64 {
    use std::os::unix::fs::MetadataExt;
    std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.filter_map(|e| e.ok())
                .filter(|e| e.file_name().to_string_lossy().starts_with("iox2"))
                .filter_map(|e| e.metadata().ok())
                .map(|m| m.blocks() * 512)
                .sum()
        })
        .unwrap_or(0)
}

/// The worker processes of one run: the IO around [`Membership`].
pub struct Workers {
    ep: Endpoint,
    /// Workers on other hosts (Zenoh), when the run listens for them.
    remote: Option<CoordinatorLink>,
    remote_inbox: Vec<Received<ToCoordinator>>,
    m: Membership,
    /// Processes this coordinator started, by slot (`None`: exited).
    children: Vec<Option<Child>>,
    command: WorkerCommand,
    run: String,
    inbox: Vec<Received<ToCoordinator>>,
    last_check: Instant,
    live: Rc<RefCell<Live>>,
}

impl Workers {
    fn start(
        setup: Setup,
        spawn: usize,
        command: WorkerCommand,
        heartbeat_timeout: Duration,
        verify: membership::Verify,
        live: Rc<RefCell<Live>>,
        remote: Option<CoordinatorLink>,
    ) -> anyhow::Result<Self> {
        if spawn > MAX_WORKERS {
            anyhow::bail!("--workers: at most {MAX_WORKERS} workers per run");
        }
        let ep = Endpoint::open_coordinator(&setup.run)?;
        ep.cleanup_dead_nodes();
        let run = setup.run.clone();
        let job_base = rand::random::<u64>();
        let mut w = Workers {
            ep,
            remote,
            remote_inbox: Vec::new(),
            m: Membership::new(setup, heartbeat_timeout, job_base, verify),
            children: Vec::new(),
            command,
            run,
            inbox: Vec::new(),
            last_check: Instant::now(),
            live,
        };
        for _ in 0..spawn {
            let c = w.spawn()?;
            w.m.add_slot(c.id());
            w.children.push(Some(c));
        }
        Ok(w)
    }

    fn spawn(&self) -> anyhow::Result<Child> {
        Command::new(&self.command.program)
            .args(&self.command.args)
            .args(["--run", &self.run, "--quiet", "--join-timeout", "60"])
            .stdin(Stdio::null())
            .spawn()
            .map_err(|e| {
                anyhow::anyhow!(
                    "{}: cannot start a worker: {e}",
                    self.command.program.display()
                )
            })
    }

    fn send(&mut self, to: u64, msg: &ToWorker) -> anyhow::Result<()> {
        let session = self.m.session();
        match (&mut self.remote, to) {
            (Some(r), 0) => {
                r.send(0, session, msg)?;
                self.ep.send(0, session, msg)
            }
            // Membership records how each worker joined: replies go back that way.
            (Some(r), _) if self.m.is_remote(to) => r.send(to, session, msg),
            _ => self.ep.send(to, session, msg),
        }
    }

    /// Carries out what the membership decided.
    fn apply(&mut self) {
        for action in self.m.take_actions() {
            match action {
                Action::Send { to, msg } => {
                    if let Err(e) = self.send(to, &msg) {
                        tracing::warn!(
                            "run {}: cannot announce the run to a worker: {e:#}",
                            self.run
                        );
                    }
                }
                Action::Kill { slot } => {
                    if let Some(mut c) = self.children[slot].take() {
                        let _ = c.kill();
                        let _ = c.wait();
                    }
                    self.ep.cleanup_dead_nodes();
                }
                Action::Reap { slot } => {
                    if let Some(mut c) = self.children[slot].take() {
                        let _ = c.wait();
                    }
                }
                Action::Spawn { slot } => {
                    if self.ep.check_signals().is_err() {
                        // Ctrl-C reached the workers too: the run is ending.
                        self.m.set_ending();
                        continue;
                    }
                    match self.spawn() {
                        Ok(c) => {
                            self.m.restarted(slot, c.id());
                            self.children[slot] = Some(c);
                        }
                        Err(e) => tracing::warn!("cannot restart a worker: {e:#}"),
                    }
                }
                Action::Warn(what) => tracing::warn!("{what}"),
            }
        }
    }

    /// Children that exited, hand-started workers whose process is gone,
    /// and silent ones.
    fn check_liveness(&mut self, now: Instant) {
        for slot in 0..self.children.len() {
            let exited = self.children[slot]
                .as_mut()
                .is_some_and(|c| !matches!(c.try_wait(), Ok(None)));
            if exited {
                self.children[slot] = None;
                self.m.handle(now, Input::ChildExited { slot });
            }
        }
        for (worker, pid) in self.m.foreign_workers() {
            if !process_alive(pid) {
                self.m.handle(now, Input::ProcessGone { worker });
            }
        }
        self.m.handle(now, Input::Tick);
    }

    fn update_live(&self) {
        let mut l = self.live.borrow_mut();
        l.alive = self.m.connected();
        l.in_flight = self.m.in_flight();
        l.jobs_sent = self.m.jobs_sent();
        l.work = self.m.work();
    }

    /// Tells every worker the run is over, reaps the started ones, and
    /// returns the transport's statistics.
    fn shut_down(mut self) -> EngineStats {
        let mut stats = self.m.finish();
        stats.coordinator_peak_rss_kib = filament_worker::peak_rss_kib();
        stats.shm_bytes = shm_bytes();
        let _ = self.send(0, &ToWorker::Shutdown);
        let deadline = Instant::now() + Duration::from_secs(3);
        for c in self.children.iter_mut().flatten() {
            while Instant::now() < deadline && matches!(c.try_wait(), Ok(None)) {
                std::thread::sleep(Duration::from_millis(5));
            }
            if matches!(c.try_wait(), Ok(None)) {
                let _ = c.kill();
            }
            let _ = c.wait();
        }
        self.ep.cleanup_dead_nodes();
        stats
    }
}

impl Backend for Workers {
    fn consumed(&mut self, speculated: bool) {
        let mut l = self.live.borrow_mut();
        l.consumed += 1;
        l.speculated += speculated as u64;
    }

    fn idle(&self) -> usize {
        self.m.idle()
    }

    fn connected(&self) -> usize {
        self.m.connected()
    }

    fn start(&mut self, task: Task) -> Result<(), Task> {
        let Some((to, msg)) = self.m.assign(&task) else {
            return Err(task);
        };
        let now = Instant::now();
        let r = match self.send(to, &msg) {
            Ok(()) => {
                self.m.sent(now, to, msg);
                Ok(())
            }
            Err(e) => {
                tracing::warn!("run {}: cannot send a job: {e:#}", self.run);
                self.m.handle(now, Input::SendFailed { worker: to });
                self.apply();
                Err(task)
            }
        };
        self.update_live();
        r
    }

    fn wait(&mut self, until: Instant, out: &mut Vec<BackendEvent>) {
        let before = out.len();
        loop {
            let now = Instant::now();
            if now.duration_since(self.last_check) >= LIVENESS_INTERVAL {
                self.last_check = now;
                self.check_liveness(now);
            }
            let mut inbox = std::mem::take(&mut self.inbox);
            if let Err(e) = self.ep.receive::<ToCoordinator>(None, &mut inbox) {
                tracing::warn!("run {}: {e:#}", self.run);
            }
            let mut remote_inbox = std::mem::take(&mut self.remote_inbox);
            if let Some(r) = self.remote.as_mut() {
                r.receive(&mut remote_inbox);
            }
            for (r, remote) in inbox
                .drain(..)
                .map(|r| (r, false))
                .chain(remote_inbox.drain(..).map(|r| (r, true)))
            {
                let input = match r.body {
                    Ok(msg) => Input::Message {
                        from: r.worker,
                        session: r.session,
                        msg,
                        remote,
                    },
                    Err(e) => Input::Malformed {
                        from: r.worker,
                        why: e.to_string(),
                    },
                };
                self.m.handle(now, input);
            }
            self.inbox = inbox;
            self.remote_inbox = remote_inbox;
            self.apply();
            self.m.drain_events(out);
            self.update_live();
            let now = Instant::now();
            if out.len() > before || now >= until {
                return;
            }
            let step = (until - now).min(Duration::from_millis(50));
            if self.ep.wait(step).is_err() {
                self.m.set_ending();
                out.push(BackendEvent::Interrupted);
                return;
            }
        }
    }
}
