//! Executors drive a search core: they take its tasks, evaluate them and
//! hand the outcomes back in the search's own order. The inline executor
//! ([`run_inline`]) evaluates each task in the calling thread: the
//! reference semantics every other executor must match. The thread pool
//! ([`run_pool`]) and worker processes (a [`Backend`]) run the same
//! speculation loop ([`run_speculative`]).

mod inline;
mod pool;
mod speculate;

pub use inline::run_inline;
pub use pool::run_pool;
pub use speculate::{replay, run_speculative, Backend, BackendEvent, PoolStats, ReplayError};

use std::time::{Duration, Instant};

use super::core::{SearchCore, SearchStatus, Task, TaskOutcome};

/// Why an executor stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, strum::Display)]
#[serde(rename_all = "snake_case")]
#[strum(serialize_all = "snake_case")]
pub enum Termination {
    Solved,
    /// The open list ran empty.
    Exhausted,
    Timeout,
    EvaluationLimit,
    /// Stopped by the user (Ctrl-C); what was found is kept.
    Interrupted,
    /// Stopped early: bars were proven to block one another in every
    /// order, so no plan exists.
    NoPlan,
}

/// Checks the limits before a task is taken.
pub(crate) fn limit_reached<S: SearchCore + ?Sized>(
    search: &S,
    limits: &Limits,
) -> Option<Termination> {
    if limits.deadline.is_some_and(|d| Instant::now() >= d) {
        return Some(Termination::Timeout);
    }
    if limits
        .max_evaluations
        .is_some_and(|m| search.evaluated() >= m)
    {
        return Some(Termination::EvaluationLimit);
    }
    None
}

pub(crate) fn final_termination(status: SearchStatus) -> Termination {
    match status {
        SearchStatus::Solved => Termination::Solved,
        _ => Termination::Exhausted,
    }
}

/// Called with every outcome the search consumes, in its order (the
/// checkpoint journal records them).
pub trait Journal {
    fn record(&mut self, task: &Task, outcome: &TaskOutcome);
}

/// Hands `outcome` (of `task`) to the search, as every executor does:
/// journal first, then the search, then progress. Returns whether solved.
pub(crate) fn consume<S: SearchCore + ?Sized>(
    search: &mut S,
    task: &Task,
    outcome: TaskOutcome,
    progress: &mut dyn FnMut(&S),
    journal: &mut Option<&mut dyn Journal>,
) -> bool {
    if let Some(j) = journal {
        j.record(task, &outcome);
    }
    search.complete_task(outcome);
    progress(search);
    search.status() == SearchStatus::Solved
}

/// Time limit and evaluation budget for an executor run.
#[derive(Clone, Copy, Debug, Default)]
pub struct Limits {
    pub deadline: Option<Instant>,
    pub max_evaluations: Option<u64>,
}

impl Limits {
    pub fn with_timeout(timeout: Option<Duration>) -> Self {
        Limits {
            deadline: timeout.map(|t| Instant::now() + t),
            max_evaluations: None,
        }
    }
}
