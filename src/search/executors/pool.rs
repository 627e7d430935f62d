//! The in-process thread-pool executor: a [`Backend`] whose evaluators are
//! threads of this process, driven by the same speculation loop as the
//! coordinator's worker processes. The plan is identical for any thread count.

use std::sync::mpsc;
use std::time::Instant;

use crate::search::core::job::{Task, TaskOutcome};
use crate::search::evaluators::Evaluator;
use crate::search::executors::Journal;
use crate::search::executors::Limits;
use crate::search::executors::{run_speculative, Backend, BackendEvent, PoolStats};
use crate::search::executors::{SearchCore, Termination};

struct ThreadBackend {
    /// Indices of the threads waiting for a task.
    idle: Vec<usize>,
    to_thread: Vec<mpsc::Sender<Task>>,
    from_threads: mpsc::Receiver<(usize, Task, TaskOutcome)>,
}

impl Backend for ThreadBackend {
    fn idle(&self) -> usize {
        self.idle.len()
    }

    fn connected(&self) -> usize {
        self.to_thread.len()
    }

    fn start(&mut self, task: Task) -> Result<(), Task> {
        let i = self.idle.pop().expect("start() needs an idle thread");
        self.to_thread[i].send(task).map_err(|e| {
            // Its thread is gone (it panicked): the slot stays out of use.
            e.0
        })
    }

    fn wait(&mut self, until: Instant, out: &mut Vec<BackendEvent>) {
        let left = until.saturating_duration_since(Instant::now());
        let first = match self.from_threads.recv_timeout(left) {
            Ok(r) => r,
            Err(mpsc::RecvTimeoutError::Timeout) => return,
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                unreachable!("the pool's threads outlive the search")
            }
        };
        for (i, task, outcome) in std::iter::once(first).chain(self.from_threads.try_iter()) {
            self.idle.push(i);
            out.push(BackendEvent::Done(task, outcome));
        }
    }
}

/// Drives `search` with `threads` worker threads, each with its own
/// evaluator built by `make(thread_index)`. Returns the evaluators (for
/// their statistics) with the termination.
pub fn run_pool<S, E, F>(
    search: &mut S,
    threads: usize,
    make: F,
    limits: &Limits,
    progress: &mut dyn FnMut(&S),
    journal: Option<&mut dyn Journal>,
) -> (Termination, Vec<E>, PoolStats)
where
    S: SearchCore + ?Sized,
    E: Evaluator + Send,
    F: Fn(usize) -> E + Sync,
{
    let threads = threads.max(1);
    let (done_tx, done_rx) = mpsc::channel();
    std::thread::scope(|scope| {
        let mut to_thread = Vec::with_capacity(threads);
        let handles: Vec<_> = (0..threads)
            .map(|i| {
                let (tx, rx) = mpsc::channel::<Task>();
                to_thread.push(tx);
                let (done, make) = (done_tx.clone(), &make);
                scope.spawn(move || {
                    let mut evaluator = make(i);
                    // Ends when the search drops its sender.
                    for task in rx {
                        let outcome = evaluator.run(&task);
                        if done.send((i, task, outcome)).is_err() {
                            break;
                        }
                    }
                    evaluator
                })
            })
            .collect();
        drop(done_tx);
        let mut backend = ThreadBackend {
            idle: (0..threads).rev().collect(),
            to_thread,
            from_threads: done_rx,
        };
        let (termination, stats) = run_speculative(search, &mut backend, limits, progress, journal);
        // Threads finish their current task and stop; late outcomes are dropped.
        backend.to_thread.clear();
        let evaluators = handles
            .into_iter()
            .map(|h| h.join().expect("an evaluator thread panicked"))
            .collect();
        (termination, evaluators, stats)
    })
}
