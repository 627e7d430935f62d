//! The coordinator's membership and fault rules as a pure state machine:
//! who has joined, who is busy with which job, who is silent or gone, what
//! is re-issued and which started worker is restarted. Inputs are events
//! (a decoded message, a child that exited, a tick of the clock); outputs
//! are [`Action`]s for the IO layer (send, kill, spawn, log) and
//! [`BackendEvent`]s for the speculation loop. No IO, no clock of its own:
//! every input carries `now`.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use filament::plan::{EngineStats, WorkerTotals};
use filament::protocol::{Setup, ToCoordinator, ToWorker, WorkerStats};
use filament::search::{BackendEvent, Task, TaskOutcome};

/// Started workers that die before joining, per slot, before the run gives up.
const EARLY_DEATHS_PER_SLOT: usize = 3;

/// Malformed messages reported one by one before they are only counted.
const MALFORMED_WARNINGS: u64 = 5;

/// What happened, as the IO layer saw it.
#[derive(Debug)]
pub enum Input {
    /// A decoded message whose header names worker `from` and `session`;
    /// `remote`: it came over the network (Zenoh), not shared memory.
    Message {
        from: u64,
        session: u64,
        msg: ToCoordinator,
        remote: bool,
    },
    /// A message that did not decode.
    Malformed { from: u64, why: String },
    /// The process this coordinator started in `slot` exited.
    ChildExited { slot: usize },
    /// A joined worker's process is gone (it was started by someone else).
    ProcessGone { worker: u64 },
    /// Sending to `worker` failed: it cannot be reached.
    SendFailed { worker: u64 },
    /// Time passed: check heartbeats.
    Tick,
}

/// What the IO layer must do.
#[derive(Debug, PartialEq)]
pub enum Action {
    Send {
        to: u64,
        msg: ToWorker,
    },
    /// Kill and reap the process of `slot` (it is being given up).
    Kill {
        slot: usize,
    },
    /// Reap the process of `slot`, which refused the run and exits by itself.
    Reap {
        slot: usize,
    },
    /// Start a worker process in `slot`.
    Spawn {
        slot: usize,
    },
    Warn(String),
}

/// Checks an outcome against its task (the IO layer supplies the problem
/// and robot); `Err` says why it does not answer it.
pub type Verify = Box<dyn Fn(&Task, &TaskOutcome) -> Result<(), String>>;

struct Job {
    id: u64,
    task: Task,
    sent: Instant,
    /// Heartbeats sent well after the job that say the worker holds
    /// another (or none): [`LOST_AFTER_HEARTBEATS`] of them and it is sent again.
    not_held: u32,
}

/// A job is sent again when this many heartbeats, each sent later than
/// [`LOST_GRACE`] after the job, say the worker does not hold it: the
/// message never reached the worker (a transport that drops a message to
/// a full queue), and waiting longer would wait forever.
const LOST_AFTER_HEARTBEATS: u32 = 2;
const LOST_GRACE: Duration = Duration::from_secs(1);

/// Jobs in flight per remote worker by default: while it evaluates one,
/// the next is already on its way, so a link's latency is hidden behind
/// the work (a local worker, a few µs away, holds one).
pub const REMOTE_IN_FLIGHT: usize = 2;

struct Worker {
    pid: u32,
    /// Joined over the network: its pid says nothing on this host, and its
    /// messages must keep coming that way.
    remote: bool,
    /// Taken back after it was given up: its join is not counted again.
    rejoined: bool,
    ready: bool,
    /// Jobs sent and not answered, oldest first (see [`Worker::free`]).
    busy: Vec<Job>,
    /// The run's job count when it was last sent one (0: never): among
    /// equally busy workers the one that waited longest gets the next, so
    /// that a search that asks for one job at a time still spreads them
    /// over every worker in turn (not all to the lowest id).
    last_sent: u64,
    last_heard: Instant,
    stats: WorkerStats,
    /// The slot of the process this coordinator started, if it did.
    slot: Option<usize>,
}

impl Worker {
    /// Jobs it may hold: `remote_jobs` over the network, else one.
    fn free(&self, remote_jobs: usize) -> usize {
        let capacity = if self.remote { remote_jobs } else { 1 };
        if self.ready {
            capacity.saturating_sub(self.busy.len())
        } else {
            0
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Slot {
    /// Started (or restarted), process id known to the IO layer.
    Running { pid: u32 },
    /// Exited and not restarted (it refused the run, or the run is ending).
    Ended,
}

/// The membership of one run.
pub struct Membership {
    setup: Setup,
    heartbeat_timeout: Duration,
    verify: Verify,
    workers: BTreeMap<u64, Worker>,
    slots: Vec<Slot>,
    next_job: u64,
    stats: EngineStats,
    /// The last counters of each worker that left, by id (cumulative per
    /// worker process: a worker taken back resumes from them).
    departed: BTreeMap<u64, WorkerStats>,
    round_trip_s: f64,
    overhead_s: f64,
    timed_jobs: u64,
    refused: usize,
    early_deaths: usize,
    /// The run cannot go on (every started worker refused, or none can start).
    fatal: Option<String>,
    /// Ctrl-C reached this process: no restarts.
    ending: bool,
    /// Jobs in flight per remote worker.
    remote_jobs: usize,
    /// Workers given up for a wrong answer: never taken back.
    banned: std::collections::BTreeSet<u64>,
    /// Jobs of workers given up (re-issued): an answer that comes after all
    /// (a partition healed) is late, not malformed.
    lost_jobs: std::collections::BTreeSet<u64>,
    actions: Vec<Action>,
    events: Vec<BackendEvent>,
}

fn add(sum: &mut WorkerTotals, s: &WorkerStats) {
    sum.jobs += s.jobs;
    sum.busy_seconds += s.busy_seconds;
    sum.peak_rss_kib = sum.peak_rss_kib.max(s.peak_rss_kib);
    sum.stiffness_seconds += s.stiffness.stiffness_seconds;
    sum.extrusion_seconds += s.robot.extrusion_seconds;
    sum.transit_seconds += s.robot.transit_seconds;
    sum.forward_check_seconds += s.robot.forward_check_seconds;
}

impl Membership {
    /// A run announced with `setup`; `job_base`: the first job id (random,
    /// so that ids of another start of the coordinator do not fit).
    pub fn new(setup: Setup, heartbeat_timeout: Duration, job_base: u64, verify: Verify) -> Self {
        Membership {
            stats: EngineStats {
                run: setup.run.clone(),
                ..EngineStats::default()
            },
            setup,
            heartbeat_timeout,
            verify,
            workers: BTreeMap::new(),
            slots: Vec::new(),
            next_job: job_base | 1,
            departed: BTreeMap::new(),
            round_trip_s: 0.0,
            overhead_s: 0.0,
            timed_jobs: 0,
            refused: 0,
            early_deaths: 0,
            fatal: None,
            ending: false,
            remote_jobs: REMOTE_IN_FLIGHT,
            banned: Default::default(),
            lost_jobs: Default::default(),
            actions: Vec::new(),
            events: Vec::new(),
        }
    }

    /// Jobs in flight per remote worker (at least 1; default [`REMOTE_IN_FLIGHT`]).
    pub fn set_remote_jobs(&mut self, n: usize) {
        self.remote_jobs = n.max(1);
    }

    /// The IO layer started a worker process in a new slot.
    pub fn add_slot(&mut self, pid: u32) -> usize {
        self.slots.push(Slot::Running { pid });
        self.slots.len() - 1
    }

    /// The IO layer (re)started the process of `slot`.
    pub fn restarted(&mut self, slot: usize, pid: u32) {
        self.slots[slot] = Slot::Running { pid };
        self.stats.workers_respawned += 1;
    }

    /// Ctrl-C: workers that die now are not restarted.
    pub fn set_ending(&mut self) {
        self.ending = true;
    }

    pub fn session(&self) -> u64 {
        self.setup.session
    }

    /// Jobs the workers can take now (a remote worker takes several).
    pub fn idle(&self) -> usize {
        self.workers
            .values()
            .map(|w| w.free(self.remote_jobs))
            .sum()
    }

    /// Workers that joined (idle or busy).
    pub fn connected(&self) -> usize {
        self.workers.values().filter(|w| w.ready).count()
    }

    /// Whether worker `id` joined over the network.
    pub fn is_remote(&self, id: u64) -> bool {
        self.workers.get(&id).is_some_and(|w| w.remote)
    }

    pub fn in_flight(&self) -> usize {
        self.workers.values().map(|w| w.busy.len()).sum()
    }

    pub fn jobs_sent(&self) -> u64 {
        self.stats.jobs_sent
    }

    pub fn fatal(&self) -> Option<&str> {
        self.fatal.as_deref()
    }

    /// The pids of joined workers on this host that this coordinator did
    /// not start, for the IO layer's liveness check.
    pub fn foreign_workers(&self) -> Vec<(u64, u32)> {
        self.workers
            .iter()
            .filter(|(_, w)| w.slot.is_none() && !w.remote)
            .map(|(&id, w)| (id, w.pid))
            .collect()
    }

    pub fn take_actions(&mut self) -> Vec<Action> {
        std::mem::take(&mut self.actions)
    }

    pub fn drain_events(&mut self, out: &mut Vec<BackendEvent>) {
        out.append(&mut self.events);
    }

    /// Chooses a worker for `task` (one with nothing to do first, then one
    /// that can queue it) and the message to send it. The job counts as
    /// sent only once the IO layer reports [`Self::sent`].
    pub fn assign(&mut self, task: &Task) -> Option<(u64, ToWorker)> {
        let (&id, _) = self
            .workers
            .iter()
            .filter(|(_, w)| w.free(self.remote_jobs) > 0)
            .min_by_key(|(_, w)| (w.busy.len(), w.last_sent))?;
        let job = self.next_job;
        self.next_job = self.next_job.wrapping_add(2);
        Some((
            id,
            ToWorker::Job {
                id: job,
                task: task.clone(),
            },
        ))
    }

    /// The job `msg` (from [`Self::assign`]) reached worker `to`.
    pub fn sent(&mut self, now: Instant, to: u64, msg: ToWorker) {
        let ToWorker::Job { id, task } = msg else {
            return;
        };
        if let Some(w) = self.workers.get_mut(&to) {
            self.stats.jobs_sent += 1;
            w.last_sent = self.stats.jobs_sent;
            w.busy.push(Job {
                id,
                task,
                sent: now,
                not_held: 0,
            });
        }
    }

    pub fn handle(&mut self, now: Instant, input: Input) {
        match input {
            Input::Message {
                from,
                session,
                msg,
                remote,
            } => self.message(now, from, session, msg, remote),
            Input::Malformed { from, why } => self.malformed(from, &why),
            Input::ChildExited { slot } => self.child_exited(slot),
            Input::ProcessGone { worker } => self.drop_worker(worker, "exited"),
            Input::SendFailed { worker } => self.drop_worker(worker, "cannot be reached"),
            Input::Tick => {
                let silent: Vec<u64> = self
                    .workers
                    .iter()
                    .filter(|(_, w)| now.duration_since(w.last_heard) > self.heartbeat_timeout)
                    .map(|(&id, _)| id)
                    .collect();
                for id in silent {
                    self.drop_worker(id, "stopped answering (heartbeat timeout)");
                }
            }
        }
    }

    fn malformed(&mut self, from: u64, why: &str) {
        self.stats.malformed_messages += 1;
        // Say it a few times, not once per message of a flood.
        if self.stats.malformed_messages <= MALFORMED_WARNINGS {
            let more = if self.stats.malformed_messages == MALFORMED_WARNINGS {
                " (further ones are only counted)"
            } else {
                ""
            };
            self.warn(format!("dropped a message from {from:016x}: {why}{more}"));
        }
    }

    fn warn(&mut self, what: String) {
        self.actions
            .push(Action::Warn(format!("run {}: {what}", self.setup.run)));
    }

    fn message(&mut self, now: Instant, from: u64, session: u64, msg: ToCoordinator, remote: bool) {
        // Only a hello may come before the worker knows the session.
        let hello = matches!(msg, ToCoordinator::Hello { .. });
        if session != self.setup.session && !(hello && session == 0) {
            return self.malformed(from, "not of this coordinator's session");
        }
        if let Some(w) = self.workers.get(&from) {
            if w.remote != remote {
                return self.malformed(from, "came by another transport than its worker joined by");
            }
        }
        if !hello && !self.workers.contains_key(&from) {
            // A worker given up while a partition cut it off is heard
            // again: its heartbeat (it knows this session) takes it back,
            // through a setup it answers at once. Its late outcomes answer
            // jobs already re-issued and are dropped.
            if matches!(msg, ToCoordinator::Heartbeat { .. }) && !self.banned.contains(&from) {
                return self.rejoin(now, from, remote);
            }
            return match msg {
                ToCoordinator::Done { id, .. } => self.stray_outcome(from, id),
                ToCoordinator::Bye => {}
                _ => self.malformed(from, "from a worker that did not join this run"),
            };
        }
        if let Some(w) = self.workers.get_mut(&from) {
            w.last_heard = now;
        }
        match msg {
            ToCoordinator::Hello { pid } => {
                let slot = match remote {
                    false => self.slots.iter().position(|s| *s == Slot::Running { pid }),
                    true => None,
                };
                self.workers.entry(from).or_insert(Worker {
                    pid,
                    remote,
                    rejoined: false,
                    ready: false,
                    busy: Vec::new(),
                    last_sent: 0,
                    last_heard: now,
                    stats: WorkerStats::default(),
                    slot,
                });
                self.actions.push(Action::Send {
                    to: from,
                    msg: ToWorker::Setup(Box::new(self.setup.clone())),
                });
            }
            ToCoordinator::Ready => {
                let w = self.workers.get_mut(&from).expect("checked above");
                if !w.ready {
                    w.ready = true;
                    if !w.rejoined {
                        self.stats.workers_joined += 1;
                        self.stats.remote_workers_joined += w.remote as u64;
                    }
                }
            }
            ToCoordinator::Refused { reason } => self.refused(from, reason),
            ToCoordinator::Done { id, outcome, stats } => self.done(now, from, id, outcome, stats),
            ToCoordinator::Heartbeat { jobs } => self.heartbeat(now, from, &jobs),
            ToCoordinator::Bye => self.drop_worker(from, "left"),
        }
    }

    /// A worker heard again after it was given up: asked to be ready again.
    fn rejoin(&mut self, now: Instant, from: u64, remote: bool) {
        self.workers.insert(
            from,
            Worker {
                pid: 0,
                remote,
                rejoined: true,
                ready: false,
                busy: Vec::new(),
                last_sent: 0,
                last_heard: now,
                stats: self.departed.remove(&from).unwrap_or_default(),
                slot: None,
            },
        );
        self.stats.workers_rejoined += 1;
        self.warn(format!("worker {from:016x} is heard again; taking it back"));
        self.actions.push(Action::Send {
            to: from,
            msg: ToWorker::Setup(Box::new(self.setup.clone())),
        });
    }

    /// A heartbeat saying the worker holds `held` (evaluating or queued).
    /// A job it should hold but does not, heartbeat after heartbeat, never
    /// arrived: it is sent again, under the same id.
    fn heartbeat(&mut self, now: Instant, from: u64, held: &[u64]) {
        let w = self.workers.get_mut(&from).expect("checked above");
        let mut resend = Vec::new();
        for job in &mut w.busy {
            if held.contains(&job.id) || now.duration_since(job.sent) < LOST_GRACE {
                job.not_held = 0;
                continue;
            }
            job.not_held += 1;
            if job.not_held < LOST_AFTER_HEARTBEATS {
                continue;
            }
            job.not_held = 0;
            job.sent = now;
            resend.push((job.id, job.task.clone()));
        }
        for (id, task) in resend {
            self.stats.jobs_resent += 1;
            self.actions.push(Action::Send {
                to: from,
                msg: ToWorker::Job { id, task },
            });
            self.warn(format!(
                "worker {from:016x} never received job {id}; sent again"
            ));
        }
    }

    fn refused(&mut self, from: u64, reason: String) {
        self.warn(format!("a worker refused the run: {reason}"));
        self.refused += 1;
        if let Some(w) = self.workers.remove(&from) {
            if let Some(slot) = w.slot {
                // A started worker refuses for good (same files): not restarted.
                self.slots[slot] = Slot::Ended;
                self.actions.push(Action::Reap { slot });
            }
        }
        let started = self.slots.len();
        if started > 0 && self.refused >= started && self.connected() == 0 {
            self.fatal = Some(format!(
                "run {}: every worker refused the run: {reason}",
                self.setup.run
            ));
            self.events.push(BackendEvent::Interrupted);
        }
    }

    fn done(&mut self, now: Instant, from: u64, id: u64, outcome: TaskOutcome, stats: WorkerStats) {
        let w = self.workers.get_mut(&from).expect("checked above");
        // Only the answer to a job this worker holds counts.
        let Some(k) = w.busy.iter().position(|j| j.id == id) else {
            return self.stray_outcome(from, id);
        };
        let job = w.busy.remove(k);
        let eval_s = stats.busy_seconds - w.stats.busy_seconds;
        w.stats = stats;
        match (self.verify)(&job.task, &outcome) {
            Ok(()) => {
                let rt = now.duration_since(job.sent).as_secs_f64();
                self.round_trip_s += rt;
                self.overhead_s += (rt - eval_s).max(0.0);
                self.timed_jobs += 1;
                self.events.push(BackendEvent::Done(job.task, outcome));
            }
            Err(why) => {
                // The worker answered wrongly: give it up, so that a
                // deterministic bad answer is not asked for again.
                self.stats.rejected_outcomes += 1;
                self.warn(format!(
                    "rejected an outcome of worker {from:016x}: {why}; the job is re-issued"
                ));
                let w = self.workers.get_mut(&from).expect("present");
                w.busy.insert(0, job);
                self.banned.insert(from);
                self.drop_worker(from, "answered a job wrongly");
            }
        }
    }

    /// An outcome of job `id` that its sender does not hold now: late when
    /// the job was re-issued (its worker was given up), else malformed.
    fn stray_outcome(&mut self, from: u64, id: u64) {
        if self.lost_jobs.contains(&id) {
            self.stats.late_outcomes += 1;
        } else {
            self.malformed(from, "an outcome of a job it was not given");
        }
    }

    fn child_exited(&mut self, slot: usize) {
        if let Some((&id, _)) = self.workers.iter().find(|(_, w)| w.slot == Some(slot)) {
            return self.drop_worker(id, "exited");
        }
        if self.slots[slot] == Slot::Ended || self.fatal.is_some() {
            return;
        }
        // It died before joining. Retry a few times: a worker that cannot
        // start at all (a broken setup) must not be restarted forever.
        self.early_deaths += 1;
        if self.early_deaths >= EARLY_DEATHS_PER_SLOT * self.slots.len()
            && self.stats.workers_joined == 0
        {
            self.fatal = Some(format!(
                "run {}: the workers exit before joining ({} tries; their errors are above)",
                self.setup.run, self.early_deaths
            ));
            self.events.push(BackendEvent::Interrupted);
            return;
        }
        self.restart(slot);
    }

    fn restart(&mut self, slot: usize) {
        if self.ending {
            self.slots[slot] = Slot::Ended;
        } else {
            self.actions.push(Action::Spawn { slot });
        }
    }

    /// Forgets worker `id`: its job is lost (re-issued by the loop), and a
    /// worker this coordinator started is restarted.
    fn drop_worker(&mut self, id: u64, why: &str) {
        let Some(w) = self.workers.remove(&id) else {
            return;
        };
        self.departed.insert(id, w.stats.clone());
        for job in w.busy {
            self.lost_jobs.insert(job.id);
            self.stats.jobs_reissued += 1;
            self.events.push(BackendEvent::Lost(job.task));
        }
        if why != "left" {
            self.stats.workers_lost += 1;
            self.warn(format!(
                "worker {id:016x} (pid {}) {why}; its job is re-issued",
                w.pid
            ));
        }
        if let Some(slot) = w.slot {
            self.actions.push(Action::Kill { slot });
            self.restart(slot);
        }
    }

    /// The run's transport statistics; `peak_rss_kib` and `shm_bytes` are
    /// the IO layer's to fill.
    pub fn finish(&mut self) -> EngineStats {
        let mut stats = self.stats.clone();
        stats.workers_alive = self.connected();
        stats.workers = self.work();
        if self.timed_jobs > 0 {
            stats.mean_round_trip_us = 1e6 * self.round_trip_s / self.timed_jobs as f64;
            stats.mean_overhead_us = 1e6 * self.overhead_s / self.timed_jobs as f64;
        }
        stats
    }

    /// The workers' summed per-kind seconds so far (for the progress line).
    pub fn work(&self) -> WorkerTotals {
        let mut sum = WorkerTotals::default();
        for s in self.all_stats() {
            add(&mut sum, s);
        }
        sum
    }

    /// The last counters of every worker, gone or here.
    fn all_stats(&self) -> impl Iterator<Item = &WorkerStats> {
        self.departed
            .values()
            .chain(self.workers.values().map(|w| &w.stats))
    }

    /// The workers' counters, summed, in the evaluator's own types (for
    /// the plan report).
    pub fn summed_stats(&self) -> WorkerStats {
        let mut sum = WorkerStats::default();
        for s in self.all_stats() {
            sum.robot.add(&s.robot);
            sum.stiffness.add(&s.stiffness);
        }
        sum
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use filament::motion::{RobotSpec, TransitSettings};
    use filament::problem::PrintedSet;
    use filament::protocol::ProblemSource;
    use filament::search::{Joints, TransitJob};

    const SESSION: u64 = 0xabcd;
    const HEARTBEAT: Duration = Duration::from_secs(5);

    fn setup() -> Setup {
        Setup {
            run: "r".into(),
            session: SESSION,
            problem: ProblemSource {
                path: None,
                sha256: "00".into(),
            },
            robot: RobotSpec::default(),
            robot_sha256: None,
            tolerance_m: 1.5e-3,
            seed: 0,
            transit_settings: TransitSettings::default(),
            coordinator_pid: 1,
            files: Default::default(),
        }
    }

    fn task(k: u32) -> Task {
        Task::Transit(TransitJob {
            start: Joints([0.0; 6]),
            goal: Joints([k as f64; 6]),
            printed: PrintedSet::empty(3),
            attempt: 0,
        })
    }

    /// Accepts every outcome except a transit to `[9; 6]`.
    fn membership() -> Membership {
        let verify: Verify = Box::new(|t, _| match t {
            Task::Transit(j) if j.goal.0[0] == 9.0 => Err("a lie".into()),
            _ => Ok(()),
        });
        Membership::new(setup(), HEARTBEAT, 100, verify)
    }

    fn msg(m: &mut Membership, now: Instant, from: u64, session: u64, msg: ToCoordinator) {
        msg_via(m, now, from, session, msg, false);
    }

    fn msg_via(
        m: &mut Membership,
        now: Instant,
        from: u64,
        session: u64,
        msg: ToCoordinator,
        remote: bool,
    ) {
        m.handle(
            now,
            Input::Message {
                from,
                session,
                msg,
                remote,
            },
        );
    }

    /// Worker `id` (started in `slot`, pid 1000 + id) joins.
    fn join(m: &mut Membership, now: Instant, id: u64, pid: u32) {
        msg(m, now, id, 0, ToCoordinator::Hello { pid });
        msg(m, now, id, SESSION, ToCoordinator::Ready);
    }

    fn give(m: &mut Membership, now: Instant, t: &Task) -> (u64, u64) {
        let (to, job) = m.assign(t).expect("an idle worker");
        let ToWorker::Job { id, .. } = &job else {
            panic!("not a job")
        };
        let id = *id;
        m.sent(now, to, job);
        (to, id)
    }

    fn events(m: &mut Membership) -> Vec<BackendEvent> {
        let mut out = Vec::new();
        m.drain_events(&mut out);
        out
    }

    /// An answer to job `id` (a transit that found nothing).
    fn answer(id: u64) -> ToCoordinator {
        ToCoordinator::Done {
            id,
            outcome: TaskOutcome::Transit(None),
            stats: WorkerStats::default(),
        }
    }

    #[test]
    fn a_worker_joins_gets_the_setup_and_its_answer_is_delivered() {
        let (mut m, now) = (membership(), Instant::now());
        msg(&mut m, now, 7, 0, ToCoordinator::Hello { pid: 42 });
        assert!(matches!(
            m.take_actions().as_slice(),
            [Action::Send { to: 7, msg: ToWorker::Setup(s) }] if s.session == SESSION
        ));
        assert_eq!(m.connected(), 0, "not ready yet");
        msg(&mut m, now, 7, SESSION, ToCoordinator::Ready);
        assert_eq!((m.connected(), m.idle()), (1, 1));
        let (to, id) = give(&mut m, now, &task(1));
        assert_eq!((to, m.idle(), m.in_flight()), (7, 0, 1));
        msg(&mut m, now, 7, SESSION, answer(id));
        assert!(matches!(events(&mut m).as_slice(), [BackendEvent::Done(t, _)] if *t == task(1)));
        assert_eq!(m.idle(), 1);
    }

    #[test]
    fn jobs_asked_for_one_at_a_time_go_to_every_worker_in_turn() {
        let (mut m, now) = (membership(), Instant::now());
        for id in [3, 9, 5] {
            join(&mut m, now, id, 1000 + id as u32);
        }
        let mut order = Vec::new();
        for k in 0..6 {
            let (to, id) = give(&mut m, now, &task(k));
            msg(&mut m, now, to, SESSION, answer(id));
            order.push(to);
        }
        assert_eq!(order, [3, 5, 9, 3, 5, 9]);
        // A busy worker is passed over; the idle one waiting longest is next.
        let (busy, _) = give(&mut m, now, &task(7));
        assert_eq!(busy, 3);
        assert_eq!(give(&mut m, now, &task(8)).0, 5);
    }

    #[test]
    fn only_the_answer_to_the_job_held_in_this_session_counts() {
        let (mut m, now) = (membership(), Instant::now());
        join(&mut m, now, 7, 42);
        let (_, id) = give(&mut m, now, &task(1));
        // Another job id, another session, a worker that never joined.
        msg(&mut m, now, 7, SESSION, answer(id + 2));
        msg(&mut m, now, 7, SESSION ^ 1, answer(id));
        msg(&mut m, now, 8, SESSION, answer(id));
        msg(&mut m, now, 8, 0, ToCoordinator::Ready);
        assert!(events(&mut m).is_empty());
        assert_eq!(m.finish().malformed_messages, 4);
        assert_eq!(m.in_flight(), 1, "still waiting for the real answer");
        msg(&mut m, now, 7, SESSION, answer(id));
        assert_eq!(events(&mut m).len(), 1);
    }

    #[test]
    fn a_wrong_answer_gives_the_worker_up_and_its_job_is_lost() {
        let (mut m, now) = (membership(), Instant::now());
        let slot = m.add_slot(42);
        join(&mut m, now, 7, 42);
        m.take_actions();
        let (_, id) = give(&mut m, now, &task(9));
        msg(&mut m, now, 7, SESSION, answer(id));
        assert!(matches!(events(&mut m).as_slice(), [BackendEvent::Lost(t)] if *t == task(9)));
        let actions = m.take_actions();
        assert!(actions.contains(&Action::Kill { slot }));
        assert!(actions.contains(&Action::Spawn { slot }));
        let s = m.finish();
        assert_eq!(
            (s.rejected_outcomes, s.workers_lost, s.jobs_reissued),
            (1, 1, 1)
        );
        assert_eq!(m.connected(), 0);
    }

    #[test]
    fn a_silent_worker_loses_its_job_and_is_restarted() {
        let (mut m, t0) = (membership(), Instant::now());
        let slot = m.add_slot(42);
        join(&mut m, t0, 7, 42);
        join(&mut m, t0, 8, 43);
        let (busy, _) = give(&mut m, t0, &task(1));
        m.take_actions();
        // The other one keeps sending heartbeats.
        let idle = if busy == 7 { 8 } else { 7 };
        let later = t0 + HEARTBEAT + Duration::from_secs(1);
        msg(
            &mut m,
            later,
            idle,
            SESSION,
            ToCoordinator::Heartbeat { jobs: vec![] },
        );
        m.handle(later, Input::Tick);
        assert!(matches!(events(&mut m).as_slice(), [BackendEvent::Lost(t)] if *t == task(1)));
        assert_eq!(m.connected(), 1);
        if busy == 7 {
            assert_eq!(
                m.take_actions()
                    .iter()
                    .filter(|a| matches!(a, Action::Spawn { .. }))
                    .count(),
                1
            );
        }
        m.restarted(slot, 44);
        assert_eq!(m.finish().workers_respawned, 1);
    }

    #[test]
    fn a_job_the_worker_never_received_is_sent_again_once_its_heartbeats_say_so() {
        let (mut m, t0) = (membership(), Instant::now());
        join(&mut m, t0, 7, 42);
        let (_, id) = give(&mut m, t0, &task(1));
        m.take_actions();
        let beat = |m: &mut Membership, at: Instant, job: u64| {
            msg(
                m,
                at,
                7,
                SESSION,
                ToCoordinator::Heartbeat { jobs: vec![job] },
            );
            m.take_actions()
        };
        // Holding it, or too soon after sending to tell: nothing happens.
        assert!(beat(&mut m, t0 + LOST_GRACE * 3, id).is_empty());
        assert!(beat(&mut m, t0, 0).is_empty());
        assert!(beat(&mut m, t0 + LOST_GRACE / 2, 0).is_empty());
        // Heartbeat after heartbeat without it: the same job, same id, again.
        let later = t0 + LOST_GRACE * 2;
        assert!(
            beat(&mut m, later, 0).is_empty(),
            "one heartbeat is not enough"
        );
        let resent = beat(&mut m, later, 0);
        assert!(
            matches!(resent.as_slice(), [Action::Send { to: 7, msg: ToWorker::Job { id: j, task: t } }, Action::Warn(_)] if *j == id && *t == task(1)),
            "{resent:?}"
        );
        assert_eq!(m.in_flight(), 1);
        assert_eq!(m.finish().jobs_resent, 1);
        // Its answer is delivered as usual.
        msg(&mut m, later, 7, SESSION, answer(id));
        assert!(matches!(events(&mut m).as_slice(), [BackendEvent::Done(t, _)] if *t == task(1)));
    }

    #[test]
    fn a_failed_send_drops_the_worker_without_losing_a_task() {
        let (mut m, now) = (membership(), Instant::now());
        join(&mut m, now, 7, 42);
        let (to, _job) = m.assign(&task(1)).unwrap();
        m.handle(now, Input::SendFailed { worker: to });
        // The job was never held: the caller gets the task back from start().
        assert!(events(&mut m).is_empty());
        assert_eq!(m.connected(), 0);
        assert_eq!(m.finish().workers_lost, 1);
    }

    #[test]
    fn workers_that_keep_dying_before_joining_end_the_run() {
        let (mut m, now) = (membership(), Instant::now());
        let slots = [m.add_slot(1), m.add_slot(2)];
        for round in 0..EARLY_DEATHS_PER_SLOT {
            for &slot in &slots {
                m.handle(now, Input::ChildExited { slot });
                if m.fatal().is_none() {
                    assert!(
                        m.take_actions().contains(&Action::Spawn { slot }),
                        "round {round}"
                    );
                    m.restarted(slot, 100 + slot as u32);
                }
            }
        }
        assert!(m.fatal().unwrap().contains("exit before joining"));
        assert!(matches!(
            events(&mut m).as_slice(),
            [BackendEvent::Interrupted]
        ));
    }

    #[test]
    fn a_run_every_started_worker_refuses_ends_with_the_reason() {
        let (mut m, now) = (membership(), Instant::now());
        let slot = m.add_slot(42);
        msg(&mut m, now, 7, 0, ToCoordinator::Hello { pid: 42 });
        msg(
            &mut m,
            now,
            7,
            SESSION,
            ToCoordinator::Refused {
                reason: "hash differs".into(),
            },
        );
        assert!(m.take_actions().contains(&Action::Reap { slot }));
        assert!(m.fatal().unwrap().contains("hash differs"));
        assert!(matches!(
            events(&mut m).as_slice(),
            [BackendEvent::Interrupted]
        ));
    }

    #[test]
    fn no_restarts_once_the_run_is_ending() {
        let (mut m, now) = (membership(), Instant::now());
        let slot = m.add_slot(42);
        join(&mut m, now, 7, 42);
        m.take_actions();
        m.set_ending();
        m.handle(now, Input::ChildExited { slot });
        let actions = m.take_actions();
        assert!(
            !actions.iter().any(|a| matches!(a, Action::Spawn { .. })),
            "{actions:?}"
        );
    }

    fn remote_msg(m: &mut Membership, now: Instant, from: u64, session: u64, msg: ToCoordinator) {
        msg_via(m, now, from, session, msg, true);
    }

    #[test]
    fn a_remote_worker_is_watched_by_heartbeat_only_and_keeps_its_transport() {
        let (mut m, now) = (membership(), Instant::now());
        // Its pid names a process on another host: no slot, no pid check.
        let _slot = m.add_slot(42);
        remote_msg(&mut m, now, 7, 0, ToCoordinator::Hello { pid: 42 });
        remote_msg(&mut m, now, 7, SESSION, ToCoordinator::Ready);
        join(&mut m, now, 8, 43);
        assert!(m.is_remote(7) && !m.is_remote(8));
        assert_eq!(m.foreign_workers(), vec![(8, 43)]);
        assert_eq!(m.finish().remote_workers_joined, 1);
        // A message for a worker over the other transport is not its own.
        let (to, id) = give(&mut m, now, &task(1));
        assert_eq!(to, 7);
        msg(&mut m, now, 7, SESSION, answer(id));
        assert!(events(&mut m).is_empty());
        assert_eq!(m.finish().malformed_messages, 1);
        remote_msg(&mut m, now, 7, SESSION, answer(id));
        assert_eq!(events(&mut m).len(), 1);
    }

    #[test]
    fn a_worker_cut_off_and_heard_again_is_taken_back_and_its_late_answer_dropped() {
        let (mut m, t0) = (membership(), Instant::now());
        remote_msg(&mut m, t0, 7, 0, ToCoordinator::Hello { pid: 1 });
        remote_msg(&mut m, t0, 7, SESSION, ToCoordinator::Ready);
        let (_, id) = give(&mut m, t0, &task(1));
        m.take_actions();
        // A partition: silent past the timeout, given up, its job lost.
        let later = t0 + HEARTBEAT + Duration::from_secs(1);
        m.handle(later, Input::Tick);
        assert!(matches!(events(&mut m).as_slice(), [BackendEvent::Lost(t)] if *t == task(1)));
        assert_eq!(m.connected(), 0);
        m.take_actions();
        // The partition heals: its heartbeat brings the setup again…
        remote_msg(
            &mut m,
            later,
            7,
            SESSION,
            ToCoordinator::Heartbeat { jobs: vec![id] },
        );
        assert!(matches!(
            m.take_actions().as_slice(),
            [
                Action::Warn(_),
                Action::Send {
                    to: 7,
                    msg: ToWorker::Setup(_)
                }
            ]
        ));
        remote_msg(&mut m, later, 7, SESSION, ToCoordinator::Ready);
        assert_eq!((m.connected(), m.idle()), (1, REMOTE_IN_FLIGHT));
        // …and the answer to the re-issued job, arriving now, is late.
        remote_msg(&mut m, later, 7, SESSION, answer(id));
        assert!(events(&mut m).is_empty());
        let s = m.finish();
        assert_eq!(
            (
                s.workers_lost,
                s.workers_rejoined,
                s.late_outcomes,
                s.malformed_messages
            ),
            (1, 1, 1, 0)
        );
        // It is counted once however often it came back.
        assert_eq!(s.workers_joined, 1);
    }

    #[test]
    fn a_worker_given_up_for_a_wrong_answer_is_never_taken_back() {
        let (mut m, now) = (membership(), Instant::now());
        remote_msg(&mut m, now, 7, 0, ToCoordinator::Hello { pid: 1 });
        remote_msg(&mut m, now, 7, SESSION, ToCoordinator::Ready);
        let (_, id) = give(&mut m, now, &task(9));
        remote_msg(&mut m, now, 7, SESSION, answer(id));
        m.take_actions();
        remote_msg(
            &mut m,
            now,
            7,
            SESSION,
            ToCoordinator::Heartbeat { jobs: vec![] },
        );
        assert!(m
            .take_actions()
            .iter()
            .all(|a| !matches!(a, Action::Send { .. })));
        assert_eq!(m.connected(), 0);
        assert_eq!(m.finish().workers_rejoined, 0);
    }

    #[test]
    fn a_remote_worker_holds_two_jobs_and_its_queued_one_is_not_sent_again() {
        let (mut m, t0) = (membership(), Instant::now());
        join(&mut m, t0, 5, 40);
        remote_msg(&mut m, t0, 7, 0, ToCoordinator::Hello { pid: 1 });
        remote_msg(&mut m, t0, 7, SESSION, ToCoordinator::Ready);
        assert_eq!(m.idle(), 1 + REMOTE_IN_FLIGHT);
        // Workers with nothing to do come first, then the remote queue.
        let (a, _) = give(&mut m, t0, &task(1));
        let (b, first) = give(&mut m, t0, &task(2));
        let (c, second) = give(&mut m, t0, &task(3));
        assert_eq!((a, b, c), (5, 7, 7));
        assert!(m.assign(&task(4)).is_none());
        assert_eq!((m.idle(), m.in_flight()), (0, 3));
        m.take_actions();
        // Long after: the remote worker evaluates one and has the other queued.
        let later = t0 + Duration::from_secs(3);
        for k in 0..3 {
            let at = later + Duration::from_millis(250 * k);
            remote_msg(
                &mut m,
                at,
                7,
                SESSION,
                ToCoordinator::Heartbeat {
                    jobs: vec![first, second],
                },
            );
            msg(
                &mut m,
                at,
                5,
                SESSION,
                ToCoordinator::Heartbeat { jobs: vec![] },
            );
        }
        // The local one never got its job: sent again; the remote ones stay.
        let resent: Vec<u64> = m
            .take_actions()
            .into_iter()
            .filter_map(|a| match a {
                Action::Send {
                    to,
                    msg: ToWorker::Job { .. },
                } => Some(to),
                _ => None,
            })
            .collect();
        assert_eq!(resent, vec![5]);
        // Answers in any order; each frees its place.
        remote_msg(&mut m, later, 7, SESSION, answer(second));
        remote_msg(&mut m, later, 7, SESSION, answer(first));
        assert_eq!(events(&mut m).len(), 2);
        assert_eq!(m.idle(), REMOTE_IN_FLIGHT);
        // A remote worker lost with two jobs loses both.
        let (_, _) = give(&mut m, later, &task(5));
        let (_, _) = give(&mut m, later, &task(6));
        m.handle(later + HEARTBEAT * 2, Input::Tick);
        let lost = events(&mut m)
            .into_iter()
            .filter(|e| matches!(e, BackendEvent::Lost(_)))
            .count();
        assert_eq!(lost, 3, "both remote jobs and the local one");
    }
}
