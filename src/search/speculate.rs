//! Speculative execution of a search over any set of evaluators (threads of
//! this process, or worker processes behind a coordinator). Evaluators work
//! on the task the search needs now and on the tasks it will likely need
//! next (its predictions); outcomes are memoised and handed to the search in
//! its own order. Every outcome is a pure function of its task, so the
//! search takes exactly the path it takes with the inline executor: the
//! plan is the same for any number of evaluators, and an evaluator that
//! disappears with its tasks changes nothing but the time.

use std::collections::{HashMap, HashSet};
use std::time::{Duration, Instant};

use serde::Serialize;

use super::evaluate::Limits;
use super::executor::{
    consume, final_termination, limit_reached, Journal, SearchCore, Termination,
};
use super::job::{Task, TaskOutcome};

/// What happened at the evaluators.
#[derive(Debug)]
pub enum BackendEvent {
    /// A task's outcome.
    Done(Task, TaskOutcome),
    /// A task that will not come back (its evaluator died or was dropped).
    Lost(Task),
    /// The user asked to stop (Ctrl-C): end the run, keep what was found.
    Interrupted,
}

/// A set of evaluators that each take one task at a time. IO lives here,
/// never in the search.
pub trait Backend {
    /// Evaluators that can take a task now.
    fn idle(&self) -> usize;
    /// Evaluators connected (idle or busy): bounds speculation.
    fn connected(&self) -> usize;
    /// Hands `task` to an idle evaluator (only called when `idle() > 0`).
    fn start(&mut self, task: Task);
    /// Blocks until at least one event or `until`, pushing events to `out`.
    fn wait(&mut self, until: Instant, out: &mut Vec<BackendEvent>);
    /// The search consumed an outcome; `speculated`: it was ready before
    /// the search asked (for a live hit rate).
    fn consumed(&mut self, _speculated: bool) {}
}

/// What speculation did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PoolStats {
    /// Evaluators (threads or workers) at the end.
    pub threads: usize,
    /// Tasks evaluated, speculative ones included.
    pub evaluated: u64,
    /// Outcomes the search consumed.
    pub consumed: u64,
    /// Of those, ready (speculated) before the search asked for them.
    pub ready_when_needed: u64,
    /// Tasks handed out again because their evaluator was lost.
    pub reissued: u64,
    /// Seconds the search waited for an outcome.
    pub wait_seconds: f64,
}

impl PoolStats {
    /// Share of consumed outcomes that speculation had ready.
    pub fn hit_rate(&self) -> f64 {
        if self.consumed == 0 {
            0.0
        } else {
            self.ready_when_needed as f64 / self.consumed as f64
        }
    }
}

/// Memo entries kept before speculative outcomes are dropped.
const MEMO_LIMIT: usize = 50_000;

/// Longest single wait, so that deadlines and progress stay responsive.
const TICK: Duration = Duration::from_millis(100);

struct Scheduler {
    memo: HashMap<Task, TaskOutcome>,
    /// Tasks handed to an evaluator whose outcome has not come back.
    running: HashSet<Task>,
    stats: PoolStats,
    events: Vec<BackendEvent>,
}

impl Scheduler {
    /// Starts `needed` (if not done or running) and then the search's
    /// predictions on the idle evaluators. A single evaluator gets no
    /// speculation: whatever it computed ahead would delay the needed task.
    fn schedule<S: SearchCore + ?Sized>(
        &mut self,
        search: &mut S,
        backend: &mut dyn Backend,
        needed: Option<&Task>,
    ) {
        if let Some(t) = needed {
            if backend.idle() > 0 && !self.memo.contains_key(t) && self.running.insert(t.clone()) {
                backend.start(t.clone());
            }
        }
        if backend.connected() <= 1 || backend.idle() == 0 {
            return;
        }
        let memo = &self.memo;
        let known = |t: &Task| memo.get(t).cloned();
        let predicted = search.predict_tasks(&known, 2 * backend.connected());
        for t in predicted {
            if backend.idle() == 0 {
                break;
            }
            if self.memo.contains_key(&t) || self.running.contains(&t) {
                continue;
            }
            self.running.insert(t.clone());
            backend.start(t);
        }
    }

    /// Waits once and files what came back; `true` if interrupted.
    fn wait(&mut self, backend: &mut dyn Backend, until: Instant) -> bool {
        backend.wait(until, &mut self.events);
        let mut interrupted = false;
        for e in self.events.drain(..) {
            match e {
                BackendEvent::Done(t, o) => {
                    self.stats.evaluated += 1;
                    self.running.remove(&t);
                    if self.memo.len() >= MEMO_LIMIT {
                        self.memo.clear();
                    }
                    self.memo.insert(t, o);
                }
                BackendEvent::Lost(t) => {
                    if self.running.remove(&t) {
                        self.stats.reissued += 1;
                    }
                }
                BackendEvent::Interrupted => interrupted = true,
            }
        }
        interrupted
    }
}

/// Drives `search` with the evaluators of `backend`, within `limits`,
/// calling `progress` after every consumed outcome and `journal` with it.
pub fn run_speculative<S: SearchCore + ?Sized>(
    search: &mut S,
    backend: &mut dyn Backend,
    limits: &Limits,
    progress: &mut dyn FnMut(&S),
    mut journal: Option<&mut dyn Journal>,
) -> (Termination, PoolStats) {
    let mut s = Scheduler {
        memo: HashMap::new(),
        running: HashSet::new(),
        stats: PoolStats::default(),
        events: Vec::new(),
    };
    let termination = 'run: loop {
        if let Some(t) = limit_reached(search, limits) {
            break t;
        }
        let Some(task) = search.next_task() else {
            break final_termination(search.status());
        };
        let ready = s.memo.remove(&task);
        backend.consumed(ready.is_some());
        let outcome = match ready {
            Some(o) => {
                s.stats.ready_when_needed += 1;
                o
            }
            None => {
                let t0 = Instant::now();
                while !s.memo.contains_key(&task) {
                    s.schedule(search, backend, Some(&task));
                    let now = Instant::now();
                    let until = limits.deadline.map_or(now + TICK, |d| d.min(now + TICK));
                    if s.wait(backend, until) {
                        s.stats.wait_seconds += t0.elapsed().as_secs_f64();
                        break 'run Termination::Interrupted;
                    }
                    if limits.deadline.is_some_and(|d| Instant::now() >= d)
                        && !s.memo.contains_key(&task)
                    {
                        s.stats.wait_seconds += t0.elapsed().as_secs_f64();
                        break 'run Termination::Timeout;
                    }
                }
                s.stats.wait_seconds += t0.elapsed().as_secs_f64();
                s.memo.remove(&task).expect("just received")
            }
        };
        s.stats.consumed += 1;
        if consume(search, &task, outcome, progress, &mut journal) {
            break Termination::Solved;
        }
        // Collect whatever finished meanwhile, then keep the evaluators busy.
        if s.wait(backend, Instant::now()) {
            break Termination::Interrupted;
        }
        s.schedule(search, backend, None);
    };
    s.stats.threads = backend.connected();
    (termination, s.stats)
}

/// Why a journal could not be replayed onto a search.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum ReplayError {
    #[error("step {step}: the search asks for a different task than the checkpoint recorded (other problem, settings or version)")]
    Diverged { step: usize },
    #[error("step {step}: the search ended before the checkpoint did")]
    Ended { step: usize },
}

/// Feeds recorded outcomes to a fresh search, which must ask for exactly
/// the recorded tasks: afterwards it stands where the recorded run stood.
pub fn replay<S: SearchCore + ?Sized>(
    search: &mut S,
    entries: impl IntoIterator<Item = (Task, TaskOutcome)>,
) -> Result<usize, ReplayError> {
    let mut step = 0;
    for (task, outcome) in entries {
        match search.next_task() {
            Some(t) if t == task => search.complete_task(outcome),
            Some(_) => return Err(ReplayError::Diverged { step }),
            None => return Err(ReplayError::Ended { step }),
        }
        step += 1;
    }
    Ok(step)
}
