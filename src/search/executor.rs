//! Executors drive a search core: they take its tasks, evaluate them and
//! hand the outcomes back in the search's own order. The inline executor
//! evaluates each task in the calling thread: the reference semantics every
//! other executor must match.

use std::time::Instant;

use super::evaluate::{Evaluator, Limits};
use super::job::{Task, TaskOutcome};
use super::sequence::{SearchStatus, SequenceSearch};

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
}

/// What an executor needs of a search: tasks out, outcomes in, and a
/// guess at what comes next (for speculation). No IO.
pub trait SearchCore {
    /// The task the search needs now; the same one until it is completed.
    fn next_task(&mut self) -> Option<Task>;
    /// The outcome of the task last returned by `next_task`.
    fn complete_task(&mut self, outcome: TaskOutcome);
    /// Tasks likely needed after the current one, most likely first.
    fn predict_tasks(
        &mut self,
        known: &dyn Fn(&Task) -> Option<TaskOutcome>,
        limit: usize,
    ) -> Vec<Task>;
    fn status(&self) -> SearchStatus;
    /// Tasks consumed so far.
    fn evaluated(&self) -> u64;
}

impl SearchCore for SequenceSearch {
    fn next_task(&mut self) -> Option<Task> {
        self.next_job().map(Task::Expand)
    }

    fn complete_task(&mut self, outcome: TaskOutcome) {
        match outcome {
            TaskOutcome::Expand(o) => self.complete(o),
            TaskOutcome::Transit(_) => debug_assert!(false, "a sequence search plans no transits"),
        }
    }

    fn predict_tasks(
        &mut self,
        known: &dyn Fn(&Task) -> Option<TaskOutcome>,
        limit: usize,
    ) -> Vec<Task> {
        let known = |j: &super::Job| match known(&Task::Expand(j.clone())) {
            Some(TaskOutcome::Expand(o)) => Some(o),
            _ => None,
        };
        self.predict(&known, limit)
            .into_iter()
            .map(Task::Expand)
            .collect()
    }

    fn status(&self) -> SearchStatus {
        SequenceSearch::status(self)
    }

    fn evaluated(&self) -> u64 {
        self.stats().evaluated
    }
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

/// Drives `search` to the end with `evaluator`, within `limits`, calling
/// `progress` after every consumed outcome and `journal` with it.
pub fn run_inline<S: SearchCore + ?Sized, E: Evaluator + ?Sized>(
    search: &mut S,
    evaluator: &mut E,
    limits: &Limits,
    progress: &mut dyn FnMut(&S),
    mut journal: Option<&mut dyn Journal>,
) -> Termination {
    loop {
        if let Some(t) = limit_reached(search, limits) {
            return t;
        }
        let Some(task) = search.next_task() else {
            return final_termination(search.status());
        };
        let outcome = evaluator.run(&task);
        if consume(search, &task, outcome, progress, &mut journal) {
            return Termination::Solved;
        }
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
