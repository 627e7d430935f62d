//! The in-process thread-pool executor. Worker threads evaluate the task the
//! search needs now and the tasks it will likely need next (its
//! predictions); outcomes are memoised and handed to the search in its own
//! order. Because every outcome is a pure function of its task, the search
//! takes exactly the same path as with the inline executor: the plan is
//! identical for any thread count.

use std::collections::{HashMap, HashSet, VecDeque};
use std::sync::{mpsc, Condvar, Mutex};
use std::time::Instant;

use serde::Serialize;

use super::evaluate::{Evaluator, Limits};
use super::executor::{final_termination, limit_reached, SearchCore, Termination};
use super::job::{Task, TaskOutcome};
use super::sequence::SearchStatus;

/// What the pool did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PoolStats {
    pub threads: usize,
    /// Tasks evaluated by the threads, speculative ones included.
    pub evaluated: u64,
    /// Outcomes the search consumed.
    pub consumed: u64,
    /// Of those, ready (speculated) before the search asked for them.
    pub ready_when_needed: u64,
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

struct Queue {
    pending: VecDeque<Task>,
    shutdown: bool,
}

/// Memo entries kept before speculative outcomes are dropped.
const MEMO_LIMIT: usize = 50_000;

/// Drives `search` with `threads` worker threads, each with its own
/// evaluator built by `make(thread_index)`. Returns the evaluators (for
/// their statistics) with the termination.
pub fn run_pool<S, E, F>(
    search: &mut S,
    threads: usize,
    make: F,
    limits: &Limits,
    progress: &mut dyn FnMut(&S),
) -> (Termination, Vec<E>, PoolStats)
where
    S: SearchCore + ?Sized,
    E: Evaluator + Send,
    F: Fn(usize) -> E + Sync,
{
    let threads = threads.max(1);
    // Tasks queued or running. One thread gets no speculation: whatever it
    // computed ahead would only delay the task the search waits for.
    let window = if threads == 1 { 1 } else { 2 * threads };
    let queue = Mutex::new(Queue {
        pending: VecDeque::new(),
        shutdown: false,
    });
    let wake = Condvar::new();
    let (tx, rx) = mpsc::channel::<(Task, TaskOutcome)>();
    let mut stats = PoolStats {
        threads,
        ..PoolStats::default()
    };

    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|i| {
                let (queue, wake, tx, make) = (&queue, &wake, tx.clone(), &make);
                scope.spawn(move || {
                    let mut evaluator = make(i);
                    loop {
                        let task = {
                            let mut q = queue.lock().expect("queue lock");
                            loop {
                                if q.shutdown {
                                    return evaluator;
                                }
                                if let Some(t) = q.pending.pop_front() {
                                    break t;
                                }
                                q = wake.wait(q).expect("queue lock");
                            }
                        };
                        let outcome = evaluator.run(&task);
                        if tx.send((task, outcome)).is_err() {
                            return evaluator;
                        }
                    }
                })
            })
            .collect();
        drop(tx);

        let mut memo: HashMap<Task, TaskOutcome> = HashMap::new();
        // Tasks queued or running.
        let mut in_flight: HashSet<Task> = HashSet::new();
        let mut queued: HashSet<Task> = HashSet::new();

        // Replaces the queued (not yet started) tasks with `needed` and the
        // search's current predictions, keeping at most `window` in flight.
        let refill = |search: &mut S,
                      needed: Option<&Task>,
                      memo: &HashMap<Task, TaskOutcome>,
                      in_flight: &mut HashSet<Task>,
                      queued: &mut HashSet<Task>| {
            let mut q = queue.lock().expect("queue lock");
            for t in q.pending.drain(..) {
                in_flight.remove(&t);
            }
            queued.clear();
            let known = |t: &Task| memo.get(t).cloned();
            let predicted = search.predict_tasks(&known, window);
            // The task the search waits for goes first and always: the
            // window bounds speculation only (finished tasks whose outcome is
            // not received yet still count as in flight).
            if let Some(t) = needed {
                if !memo.contains_key(t) && in_flight.insert(t.clone()) {
                    queued.insert(t.clone());
                    q.pending.push_back(t.clone());
                }
            }
            for t in predicted {
                if in_flight.len() >= window {
                    break;
                }
                if memo.contains_key(&t) || in_flight.contains(&t) {
                    continue;
                }
                in_flight.insert(t.clone());
                queued.insert(t.clone());
                q.pending.push_back(t);
            }
            drop(q);
            wake.notify_all();
        };

        // An outcome arrived: memoise it.
        let record = |(t, o): (Task, TaskOutcome),
                      stats: &mut PoolStats,
                      memo: &mut HashMap<Task, TaskOutcome>,
                      in_flight: &mut HashSet<Task>,
                      queued: &mut HashSet<Task>| {
            stats.evaluated += 1;
            in_flight.remove(&t);
            queued.remove(&t);
            if memo.len() >= MEMO_LIMIT {
                memo.clear();
            }
            memo.insert(t, o);
        };

        let termination = loop {
            if let Some(t) = limit_reached(search, limits) {
                break t;
            }
            while let Ok(r) = rx.try_recv() {
                record(r, &mut stats, &mut memo, &mut in_flight, &mut queued);
            }
            let Some(task) = search.next_task() else {
                break final_termination(search.status());
            };
            if let Some(outcome) = memo.remove(&task) {
                stats.consumed += 1;
                stats.ready_when_needed += 1;
                search.complete_task(outcome);
                progress(search);
                if search.status() == SearchStatus::Solved {
                    break Termination::Solved;
                }
                if queued.len() < threads {
                    refill(search, None, &memo, &mut in_flight, &mut queued);
                }
                continue;
            }
            refill(search, Some(&task), &memo, &mut in_flight, &mut queued);
            let t0 = Instant::now();
            let mut timed_out = false;
            while !memo.contains_key(&task) {
                if !in_flight.contains(&task) {
                    // Its outcome was dropped with the memo: evaluate it again.
                    refill(search, Some(&task), &memo, &mut in_flight, &mut queued);
                }
                let received = match limits.deadline {
                    Some(d) => {
                        let left = d.saturating_duration_since(Instant::now());
                        match rx.recv_timeout(left) {
                            Ok(r) => Some(r),
                            Err(mpsc::RecvTimeoutError::Timeout) => None,
                            Err(mpsc::RecvTimeoutError::Disconnected) => {
                                unreachable!("the pool's threads outlive the loop")
                            }
                        }
                    }
                    None => Some(rx.recv().expect("the pool's threads outlive the loop")),
                };
                let Some(r) = received else {
                    timed_out = true;
                    break;
                };
                record(r, &mut stats, &mut memo, &mut in_flight, &mut queued);
            }
            stats.wait_seconds += t0.elapsed().as_secs_f64();
            if timed_out {
                break Termination::Timeout;
            }
            let outcome = memo.remove(&task).expect("just received");
            stats.consumed += 1;
            search.complete_task(outcome);
            progress(search);
            if search.status() == SearchStatus::Solved {
                break Termination::Solved;
            }
            refill(search, None, &memo, &mut in_flight, &mut queued);
        };

        {
            let mut q = queue.lock().expect("queue lock");
            q.shutdown = true;
            q.pending.clear();
        }
        wake.notify_all();
        // Outcomes still arriving are dropped with the receiver.
        let evaluators = handles
            .into_iter()
            .map(|h| h.join().expect("an evaluator thread panicked"))
            .collect();
        drop(rx);
        (termination, evaluators, stats)
    })
}
