//! The inline executor: evaluates each job in the calling thread, in the
//! search's order. The reference semantics every other executor must match.

use std::time::Instant;

use super::evaluate::{Evaluator, Limits};
use super::sequence::{SearchStatus, SequenceSearch};

/// Why an executor stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    Solved,
    /// The open list ran empty.
    Exhausted,
    Timeout,
    EvaluationLimit,
}

/// Drives `search` to the end with `evaluator`, within `limits`.
pub fn run_inline<E: Evaluator + ?Sized>(
    search: &mut SequenceSearch,
    evaluator: &mut E,
    limits: &Limits,
) -> Termination {
    loop {
        if limits.deadline.is_some_and(|d| Instant::now() >= d) {
            return Termination::Timeout;
        }
        if limits
            .max_evaluations
            .is_some_and(|m| search.stats().evaluated >= m)
        {
            return Termination::EvaluationLimit;
        }
        let Some(job) = search.next_job() else {
            return match search.status() {
                SearchStatus::Solved => Termination::Solved,
                _ => Termination::Exhausted,
            };
        };
        let outcome = evaluator.evaluate(&job);
        search.complete(outcome);
        if search.status() == SearchStatus::Solved {
            return Termination::Solved;
        }
    }
}
