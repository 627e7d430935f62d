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

use crate::search::core::job::{Task, TaskOutcome};
use crate::search::executors::Limits;
use crate::search::executors::{
    consume, final_termination, limit_reached, Journal, SearchCore, Termination,
};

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
    /// A task that could not be handed over (the send failed, the
    /// evaluator is gone) comes back as `Err`: never silently dropped.
    fn start(&mut self, task: Task) -> Result<(), Task>;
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
                self.start(backend, t.clone());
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
            self.start(backend, t);
        }
    }

    /// Hands `task` (already in `running`) to the backend; one it refuses
    /// is no longer running, so the loop starts it again when it needs it.
    fn start(&mut self, backend: &mut dyn Backend, task: Task) {
        if let Err(task) = backend.start(task) {
            self.running.remove(&task);
            self.stats.reissued += 1;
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

#[cfg(test)]
mod tests {
    //! The speculation loop driven by a fake backend: evaluators are slots
    //! evaluated in this thread, and the test decides which sends fail,
    //! which tasks are lost, when the user interrupts, and when nothing
    //! ever comes back.
    use super::*;
    use crate::problem::{generate::lattice_tower, DirectedElement, Problem};
    use crate::search::core::job::Direction;
    use crate::search::core::sequence::{SearchConfig, SequenceSearch};
    use crate::search::evaluators::{Evaluator, StiffnessEvaluator};
    use crate::search::executors::run_inline;
    use crate::search::heuristic::Heuristic;
    use crate::stiffness::checker_for;

    #[derive(Default)]
    struct Script {
        /// Calls of `start` (counted from 0) whose send fails: the
        /// evaluator is gone, as when a worker cannot be reached.
        fail_starts: Vec<usize>,
        /// Waits (counted from 0) at which every running task is lost
        /// with its evaluator, which then comes back empty.
        lose_at_waits: Vec<usize>,
        /// Wait at which the user presses Ctrl-C.
        interrupt_at_wait: Option<usize>,
        /// Nothing ever comes back.
        stalled: bool,
    }

    struct Fake {
        slots: Vec<Option<Task>>,
        evaluator: StiffnessEvaluator,
        script: Script,
        starts: usize,
        waits: usize,
    }

    impl Fake {
        fn new(problem: &Problem, evaluators: usize, script: Script) -> Self {
            Fake {
                slots: vec![None; evaluators],
                evaluator: StiffnessEvaluator::new(problem, checker_for(problem, 1.5e-3)),
                script,
                starts: 0,
                waits: 0,
            }
        }
    }

    impl Backend for Fake {
        fn idle(&self) -> usize {
            self.slots.iter().filter(|s| s.is_none()).count()
        }
        fn connected(&self) -> usize {
            self.slots.len()
        }
        fn start(&mut self, task: Task) -> Result<(), Task> {
            let n = self.starts;
            self.starts += 1;
            let slot = self.slots.iter().position(|s| s.is_none()).expect("idle");
            if self.script.fail_starts.contains(&n) {
                self.slots.remove(slot);
                return Err(task);
            }
            self.slots[slot] = Some(task);
            Ok(())
        }
        fn wait(&mut self, until: Instant, out: &mut Vec<BackendEvent>) {
            let n = self.waits;
            self.waits += 1;
            if self.script.interrupt_at_wait == Some(n) {
                out.push(BackendEvent::Interrupted);
                return;
            }
            if self.script.stalled {
                std::thread::sleep(until.saturating_duration_since(Instant::now()));
                return;
            }
            let lose = self.script.lose_at_waits.contains(&n);
            for slot in &mut self.slots {
                if let Some(t) = slot.take() {
                    if lose {
                        out.push(BackendEvent::Lost(t));
                    } else {
                        let o = self.evaluator.run(&t);
                        out.push(BackendEvent::Done(t, o));
                    }
                }
            }
        }
    }

    fn problem() -> Problem {
        lattice_tower(3, 60.0, 40.0)
    }

    fn search(p: &Problem) -> SequenceSearch {
        let h = Heuristic::euclidean(p);
        SequenceSearch::new(
            p,
            &h.values,
            SearchConfig::stiffness_only(Direction::Regression),
        )
    }

    fn reference(p: &Problem) -> Vec<DirectedElement> {
        let mut s = search(p);
        let mut ev = StiffnessEvaluator::new(p, checker_for(p, 1.5e-3));
        let t = run_inline(&mut s, &mut ev, &Limits::default(), &mut |_| {}, None);
        assert_eq!(t, Termination::Solved);
        s.solution().unwrap()
    }

    /// Runs the loop with a 20 s deadline, which only a lost task reaches.
    fn drive(p: &Problem, fake: &mut Fake) -> (Termination, PoolStats, SequenceSearch) {
        let mut s = search(p);
        let limits = Limits::with_timeout(Some(Duration::from_secs(20)));
        let (t, stats) = run_speculative(&mut s, fake, &limits, &mut |_| {}, None);
        (t, stats, s)
    }

    #[test]
    fn a_task_whose_send_fails_is_started_again() {
        let p = problem();
        // The very first start is the task the search waits for: before
        // `start` could refuse, it stayed "running" and the loop spun to
        // the deadline.
        for fail in [vec![0], vec![0, 1], vec![3, 7]] {
            let mut fake = Fake::new(
                &p,
                4,
                Script {
                    fail_starts: fail.clone(),
                    ..Script::default()
                },
            );
            let (t, _, s) = drive(&p, &mut fake);
            assert_eq!(t, Termination::Solved, "failed starts {fail:?}");
            assert_eq!(s.solution().unwrap(), reference(&p));
        }
    }

    #[test]
    fn lost_tasks_are_reissued_and_change_nothing() {
        let p = problem();
        let mut fake = Fake::new(
            &p,
            3,
            Script {
                lose_at_waits: vec![0, 2, 5, 6],
                ..Script::default()
            },
        );
        let (t, stats, s) = drive(&p, &mut fake);
        assert_eq!(t, Termination::Solved);
        assert!(stats.reissued >= 1, "{stats:?}");
        assert_eq!(s.solution().unwrap(), reference(&p));
    }

    #[test]
    fn the_only_evaluator_dying_with_the_needed_task_is_recovered() {
        let p = problem();
        // One evaluator: every task it holds is the needed one.
        let mut fake = Fake::new(
            &p,
            1,
            Script {
                lose_at_waits: vec![0, 1, 4],
                ..Script::default()
            },
        );
        let (t, _, s) = drive(&p, &mut fake);
        assert_eq!(t, Termination::Solved);
        assert_eq!(s.solution().unwrap(), reference(&p));
    }

    #[test]
    fn an_interrupt_ends_the_run_and_keeps_what_was_consumed() {
        let p = problem();
        let mut fake = Fake::new(
            &p,
            2,
            Script {
                interrupt_at_wait: Some(6),
                ..Script::default()
            },
        );
        let (t, stats, s) = drive(&p, &mut fake);
        assert_eq!(t, Termination::Interrupted);
        assert!(stats.consumed > 0 && s.stats().evaluated == stats.consumed);
    }

    #[test]
    fn a_deadline_ends_a_run_whose_evaluators_never_answer() {
        let p = problem();
        let mut fake = Fake::new(
            &p,
            2,
            Script {
                stalled: true,
                ..Script::default()
            },
        );
        let mut s = search(&p);
        let t0 = Instant::now();
        let limits = Limits::with_timeout(Some(Duration::from_millis(300)));
        let (t, stats) = run_speculative(&mut s, &mut fake, &limits, &mut |_| {}, None);
        assert_eq!(t, Termination::Timeout);
        assert_eq!(stats.consumed, 0);
        assert!(t0.elapsed() < Duration::from_secs(5));
    }
}
