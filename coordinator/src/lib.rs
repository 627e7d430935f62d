//! The coordinator of the coordinator/worker engine. It owns the search (the
//! library's sans-IO search core, driven by the same speculation loop as the
//! thread pool) and treats worker processes as its evaluators: it announces
//! the problem, hands out one job per worker over iceoryx2, memoises the
//! outcomes, notices dead or silent workers (their jobs are re-issued, the
//! ones it started are restarted) and shuts everything down at the end.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::rc::Rc;
use std::time::{Duration, Instant};

use filament::cli::{print_progress, Engine, EngineRequest};
use filament::protocol::{
    validate_outcome, Bounds, EngineStats, Setup, ToCoordinator, ToWorker, WorkerStats,
};
use filament::search::{
    plan_extrusion_with, Backend, BackendEvent, Journal, PlanError, PlanHooks, PlanProgress,
    PlanReport, Task,
};
use filament_worker::ipc::{process_alive, Endpoint, Side};

/// Malformed messages reported one by one before they are only counted.
const MALFORMED_WARNINGS: u64 = 5;

/// The engine the `filament-coordinator` binary gives the CLI.
pub struct IpcEngine;

impl Engine for IpcEngine {
    fn plan(&self, r: EngineRequest<'_>) -> anyhow::Result<Result<PlanReport, PlanError>> {
        let bounds = Bounds {
            elements: r.problem.elements.len(),
            nodes: r.problem.nodes.len(),
        };
        let live = Rc::new(RefCell::new(Live::default()));
        let mut workers =
            Workers::start(r.setup, r.spawn, r.heartbeat_timeout, bounds, live.clone())?;
        let show = r.show_progress;
        let mut last = Instant::now();
        let mut progress = |p: &PlanProgress| {
            if !show || last.elapsed() < Duration::from_millis(100) {
                return;
            }
            last = Instant::now();
            let l = live.borrow();
            let rate = l.jobs_done as f64 / l.started.elapsed().as_secs_f64().max(1e-9);
            let hit = l.speculated as f64 / l.consumed.max(1) as f64;
            let (r, st) = (&l.work.robot, &l.work.stiffness);
            print_progress(
                p,
                &format!(
                    " · workers {} · in flight {} · {rate:.0} jobs/s · hit {hit:.2} · s: stiff {:.1} extr {:.1} transit {:.1} fc {:.1}",
                    l.alive,
                    l.in_flight,
                    st.stiffness_seconds,
                    r.extrusion_seconds,
                    r.transit_seconds,
                    r.forward_check_seconds
                ),
            );
        };
        let mut journal = r.journal;
        let result = plan_extrusion_with(
            r.problem,
            r.planner,
            r.req,
            &mut progress,
            PlanHooks {
                backend: Some(&mut workers),
                journal: journal.as_mut().map(|j| &mut **j as &mut dyn Journal),
                replay: r.replay,
            },
        );
        let fatal = workers.fatal.take();
        let (stats, summed) = workers.shut_down();
        if let Some(why) = fatal {
            anyhow::bail!("{why}");
        }
        Ok(result.map(|mut report| {
            report.evaluator = summed.robot.clone();
            report.stiffness.add(&summed.stiffness);
            report.engine = Some(stats);
            report
        }))
    }
}

/// What the progress display shows, updated by the backend.
struct Live {
    alive: usize,
    in_flight: usize,
    jobs_done: u64,
    consumed: u64,
    speculated: u64,
    /// The workers' summed counters (per-kind time).
    work: WorkerStats,
    started: Instant,
}

impl Default for Live {
    fn default() -> Self {
        Live {
            alive: 0,
            in_flight: 0,
            jobs_done: 0,
            consumed: 0,
            speculated: 0,
            work: WorkerStats::default(),
            started: Instant::now(),
        }
    }
}

struct Worker {
    pid: u32,
    ready: bool,
    /// The job it works on: id, task, when it was sent.
    busy: Option<(u64, Task, Instant)>,
    last_heard: Instant,
    stats: WorkerStats,
    /// Index into `children` when this coordinator started it.
    child: Option<usize>,
}

/// The worker processes of one run, as the speculation loop's [`Backend`].
pub struct Workers {
    ep: Endpoint,
    setup: Setup,
    bounds: Bounds,
    heartbeat_timeout: Duration,
    workers: BTreeMap<u64, Worker>,
    /// Processes this coordinator started (`None`: exited, being replaced).
    children: Vec<Option<Child>>,
    worker_exe: PathBuf,
    next_job: u64,
    inbox: Vec<(u64, Result<ToCoordinator, filament::protocol::DecodeError>)>,
    last_check: Instant,
    stats: EngineStats,
    /// Final stats of workers that left (their last report).
    departed: WorkerStats,
    round_trip_s: f64,
    overhead_s: f64,
    timed_jobs: u64,
    live: Rc<RefCell<Live>>,
    /// A reason the run cannot go on (every started worker refused the setup).
    fatal: Option<String>,
    refused: usize,
    /// Started workers that died before they joined.
    early_deaths: usize,
}

fn add(sum: &mut WorkerStats, s: &WorkerStats) {
    sum.jobs += s.jobs;
    sum.busy_seconds += s.busy_seconds;
    sum.peak_rss_kib = sum.peak_rss_kib.max(s.peak_rss_kib);
    sum.robot.add(&s.robot);
    sum.stiffness.add(&s.stiffness);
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

/// Where the worker binary is: beside this executable.
fn worker_exe() -> anyhow::Result<PathBuf> {
    let me = std::env::current_exe()?;
    let exe = me.with_file_name("filament-worker");
    if !exe.exists() {
        anyhow::bail!(
            "{}: not found beside {} (build the whole workspace: `cargo build --release --workspace`)",
            exe.display(),
            me.display()
        );
    }
    Ok(exe)
}

impl Workers {
    fn start(
        setup: Setup,
        spawn: usize,
        heartbeat_timeout: Duration,
        bounds: Bounds,
        live: Rc<RefCell<Live>>,
    ) -> anyhow::Result<Self> {
        if spawn > filament_worker::ipc::MAX_WORKERS {
            anyhow::bail!(
                "--workers: at most {} workers per run",
                filament_worker::ipc::MAX_WORKERS
            );
        }
        let ep = Endpoint::open(&setup.run, Side::Coordinator)?;
        ep.cleanup_dead_nodes();
        let mut w = Workers {
            ep,
            stats: EngineStats {
                run: setup.run.clone(),
                ..EngineStats::default()
            },
            setup,
            bounds,
            heartbeat_timeout,
            workers: BTreeMap::new(),
            children: Vec::new(),
            worker_exe: if spawn > 0 {
                worker_exe()?
            } else {
                PathBuf::new()
            },
            next_job: 1,
            inbox: Vec::new(),
            last_check: Instant::now(),
            departed: WorkerStats::default(),
            round_trip_s: 0.0,
            overhead_s: 0.0,
            timed_jobs: 0,
            live,
            fatal: None,
            refused: 0,
            early_deaths: 0,
        };
        for _ in 0..spawn {
            let c = w.spawn()?;
            w.children.push(Some(c));
        }
        Ok(w)
    }

    fn spawn(&self) -> anyhow::Result<Child> {
        Command::new(&self.worker_exe)
            .args(["--run", &self.setup.run, "--quiet", "--join-timeout", "60"])
            .stdin(Stdio::null())
            .spawn()
            .map_err(|e| anyhow::anyhow!("{}: cannot start: {e}", self.worker_exe.display()))
    }

    fn update_live(&self) {
        let mut l = self.live.borrow_mut();
        l.alive = self.workers.values().filter(|w| w.ready).count();
        l.in_flight = self.workers.values().filter(|w| w.busy.is_some()).count();
        l.jobs_done = self.stats.jobs_sent;
        l.work = self.summed();
    }

    /// The counters of every worker of the run, departed ones included.
    fn summed(&self) -> WorkerStats {
        let mut sum = self.departed.clone();
        for w in self.workers.values() {
            add(&mut sum, &w.stats);
        }
        sum
    }

    /// Forgets worker `id`: its job is lost (re-issued by the loop), and a
    /// worker this coordinator started is restarted.
    fn drop_worker(&mut self, id: u64, why: &str, out: &mut Vec<BackendEvent>) {
        let Some(w) = self.workers.remove(&id) else {
            return;
        };
        add(&mut self.departed, &w.stats);
        if let Some((_, task, _)) = w.busy {
            self.stats.jobs_reissued += 1;
            out.push(BackendEvent::Lost(task));
        }
        if why != "left" {
            self.stats.workers_lost += 1;
            eprintln!(
                "warning: run {}: worker {id:016x} (pid {}) {why}; its job is re-issued",
                self.setup.run, w.pid
            );
        }
        if let Some(slot) = w.child {
            if let Some(mut c) = self.children[slot].take() {
                let _ = c.kill();
                let _ = c.wait();
            }
            if self.ep.check_signals().is_err() {
                // Ctrl-C reached the workers too: the run is ending.
                return;
            }
            self.restart(slot);
        }
        self.ep.cleanup_dead_nodes();
    }

    /// Starts a new worker process in `slot`.
    fn restart(&mut self, slot: usize) {
        match self.spawn() {
            Ok(c) => {
                self.children[slot] = Some(c);
                self.stats.workers_respawned += 1;
            }
            Err(e) => eprintln!("warning: cannot restart a worker: {e:#}"),
        }
    }

    /// Dead or silent workers, and started ones that exited before joining.
    fn check_liveness(&mut self, out: &mut Vec<BackendEvent>) {
        let now = Instant::now();
        let mut gone = Vec::new();
        for (&id, w) in &self.workers {
            let exited = match w.child {
                Some(slot) => self.children[slot].is_none(),
                None => !process_alive(w.pid),
            };
            if exited {
                gone.push((id, "exited"));
            } else if now.duration_since(w.last_heard) > self.heartbeat_timeout {
                gone.push((id, "stopped answering (heartbeat timeout)"));
            }
        }
        // Children that exited: the worker entry (if it joined) goes too.
        for slot in 0..self.children.len() {
            let exited = match &mut self.children[slot] {
                Some(c) => !matches!(c.try_wait(), Ok(None)),
                None => false,
            };
            if exited {
                self.children[slot] = None;
                match self.workers.iter().find(|(_, w)| w.child == Some(slot)) {
                    Some((&id, _)) => gone.push((id, "exited")),
                    None if self.fatal.is_none() => {
                        // It died before joining. Retry a few times; a
                        // worker that cannot start at all (a stale binary,
                        // a broken setup) must not be restarted forever.
                        self.early_deaths += 1;
                        if self.early_deaths >= 3 * self.children.len()
                            && self.stats.workers_joined == 0
                        {
                            self.fatal = Some(format!(
                                "run {}: the workers exit before joining ({} tries; their errors are above)",
                                self.setup.run, self.early_deaths
                            ));
                            out.push(BackendEvent::Interrupted);
                            continue;
                        }
                        self.restart(slot);
                    }
                    None => {}
                }
            }
        }
        gone.sort();
        gone.dedup_by_key(|g| g.0);
        for (id, why) in gone {
            self.drop_worker(id, why, out);
        }
    }

    fn handle(&mut self, from: u64, msg: ToCoordinator, out: &mut Vec<BackendEvent>) {
        if let Some(w) = self.workers.get_mut(&from) {
            w.last_heard = Instant::now();
        }
        match msg {
            ToCoordinator::Hello { pid } => {
                if !self.workers.contains_key(&from) {
                    let child = self
                        .children
                        .iter()
                        .position(|c| c.as_ref().is_some_and(|c| c.id() == pid));
                    self.workers.insert(
                        from,
                        Worker {
                            pid,
                            ready: false,
                            busy: None,
                            last_heard: Instant::now(),
                            stats: WorkerStats::default(),
                            child,
                        },
                    );
                }
                let setup = ToWorker::Setup(Box::new(self.setup.clone()));
                if let Err(e) = self.ep.send(from, &setup) {
                    eprintln!("warning: cannot announce the run to a worker: {e:#}");
                }
            }
            ToCoordinator::Ready => {
                if let Some(w) = self.workers.get_mut(&from) {
                    if !w.ready {
                        w.ready = true;
                        self.stats.workers_joined += 1;
                    }
                }
            }
            ToCoordinator::Refused { reason } => {
                eprintln!(
                    "error: run {}: a worker refused the run: {reason}",
                    self.setup.run
                );
                self.refused += 1;
                if let Some(w) = self.workers.remove(&from) {
                    if let Some(slot) = w.child {
                        // A started worker refuses for good (same files): do not restart it.
                        if let Some(mut c) = self.children[slot].take() {
                            let _ = c.wait();
                        }
                    }
                }
                let started = self.children.len();
                if started > 0 && self.refused >= started && !self.workers.values().any(|w| w.ready)
                {
                    self.fatal = Some(format!(
                        "run {}: every worker refused the run: {reason}",
                        self.setup.run
                    ));
                    out.push(BackendEvent::Interrupted);
                }
            }
            ToCoordinator::Done { id, outcome, stats } => {
                let Some(w) = self.workers.get_mut(&from) else {
                    return;
                };
                let Some((job, task, sent)) = w.busy.take() else {
                    return;
                };
                if job != id {
                    // Not the job it holds: ignore the message, keep waiting.
                    w.busy = Some((job, task, sent));
                    return;
                }
                let eval_s = stats.busy_seconds - w.stats.busy_seconds;
                w.stats = stats;
                match validate_outcome(&task, &outcome, self.bounds) {
                    Ok(()) => {
                        let rt = sent.elapsed().as_secs_f64();
                        self.round_trip_s += rt;
                        self.overhead_s += (rt - eval_s).max(0.0);
                        self.timed_jobs += 1;
                        out.push(BackendEvent::Done(task, outcome));
                    }
                    Err(e) => {
                        self.stats.malformed_messages += 1;
                        eprintln!("warning: run {}: dropped an outcome of worker {from:016x}: {e}; the job is re-issued", self.setup.run);
                        self.stats.jobs_reissued += 1;
                        out.push(BackendEvent::Lost(task));
                    }
                }
            }
            ToCoordinator::Heartbeat => {}
            ToCoordinator::Bye => self.drop_worker(from, "left", out),
        }
    }

    /// Tells every worker the run is over, reaps the started ones, and
    /// returns the transport's statistics and the workers' summed counters.
    fn shut_down(mut self) -> (EngineStats, WorkerStats) {
        self.stats.workers_alive = self.workers.values().filter(|w| w.ready).count();
        let summed = self.summed();
        self.stats.workers = summed.clone();
        if self.timed_jobs > 0 {
            self.stats.mean_round_trip_us = 1e6 * self.round_trip_s / self.timed_jobs as f64;
            self.stats.mean_overhead_us = 1e6 * self.overhead_s / self.timed_jobs as f64;
        }
        self.stats.coordinator_peak_rss_kib = filament_worker::peak_rss_kib();
        self.stats.shm_bytes = shm_bytes();
        let _ = self.ep.send(0, &ToWorker::Shutdown);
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
        (self.stats, summed)
    }
}

impl Backend for Workers {
    fn consumed(&mut self, speculated: bool) {
        let mut l = self.live.borrow_mut();
        l.consumed += 1;
        l.speculated += speculated as u64;
    }

    fn idle(&self) -> usize {
        self.workers
            .values()
            .filter(|w| w.ready && w.busy.is_none())
            .count()
    }

    fn connected(&self) -> usize {
        self.workers.values().filter(|w| w.ready).count()
    }

    fn start(&mut self, task: Task) {
        let Some((&id, _)) = self
            .workers
            .iter()
            .find(|(_, w)| w.ready && w.busy.is_none())
        else {
            return;
        };
        let job = self.next_job;
        self.next_job += 1;
        let msg = ToWorker::Job {
            id: job,
            task: task.clone(),
        };
        match self.ep.send(id, &msg) {
            Ok(()) => {
                self.stats.jobs_sent += 1;
                if let Some(w) = self.workers.get_mut(&id) {
                    w.busy = Some((job, task, Instant::now()));
                }
            }
            Err(e) => {
                eprintln!("warning: run {}: cannot send a job: {e:#}", self.setup.run);
                let mut out = Vec::new();
                self.drop_worker(id, "cannot be reached", &mut out);
            }
        }
        self.update_live();
    }

    fn wait(&mut self, until: Instant, out: &mut Vec<BackendEvent>) {
        let before = out.len();
        loop {
            if self.last_check.elapsed() >= Duration::from_millis(200) {
                self.last_check = Instant::now();
                self.check_liveness(out);
            }
            let mut inbox = std::mem::take(&mut self.inbox);
            if let Err(e) = self.ep.receive::<ToCoordinator>(None, &mut inbox) {
                eprintln!("warning: run {}: {e:#}", self.setup.run);
            }
            for (from, msg) in inbox.drain(..) {
                match msg {
                    Ok(m) => self.handle(from, m, out),
                    Err(e) => {
                        self.stats.malformed_messages += 1;
                        // Say it a few times, not once per message of a flood.
                        if self.stats.malformed_messages <= MALFORMED_WARNINGS {
                            eprintln!(
                                "warning: run {}: dropped a malformed message from {from:016x}: {e}{}",
                                self.setup.run,
                                if self.stats.malformed_messages == MALFORMED_WARNINGS {
                                    " (further ones are only counted)"
                                } else {
                                    ""
                                }
                            );
                        }
                    }
                }
            }
            self.inbox = inbox;
            self.update_live();
            let now = Instant::now();
            if out.len() > before || now >= until {
                return;
            }
            let step = (until - now).min(Duration::from_millis(50));
            if self.ep.wait(step).is_err() {
                out.push(BackendEvent::Interrupted);
                return;
            }
        }
    }
}
