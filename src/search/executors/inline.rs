//! The inline executor: every task evaluated in the calling thread, in the
//! search's order.

use super::{consume, final_termination, limit_reached, Journal, Limits, SearchCore, Termination};
use crate::search::evaluators::Evaluator;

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
