//! Search statistics, their own object (as Fast Downward keeps them).

use serde::Serialize;

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SearchStats {
    /// Search nodes evaluated (jobs completed).
    pub evaluated: u64,
    /// Nodes that produced a successor state.
    pub successes: u64,
    /// Nodes dropped for good (stiffness, connectivity).
    pub pruned: u64,
    /// Nodes that failed at their attempt and were re-queued (persistence).
    pub failed: u64,
    /// Times the search resumed from a shallower state than the one it last expanded.
    pub backtracks: u64,
    /// Successor states already visited (not expanded again).
    pub revisits: u64,
    /// Search nodes pushed on the open list.
    pub pushed: u64,
    /// Distinct states reached.
    pub states: u64,
    /// Most elements placed in any state (PROGRESSION: printed; REGRESSION: removed).
    pub best_depth: usize,
}
