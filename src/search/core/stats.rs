//! Search statistics, their own object (as Fast Downward keeps them).

use serde::Serialize;

use super::job::Failure;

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
    /// Nodes that failed STIFF (or left a part disconnected from ground).
    pub stiffness_failures: u64,
    /// Nodes whose SAMPLEEXTRUSION found nothing.
    pub extrusion_failures: u64,
    /// Nodes whose transit (eager) found nothing.
    pub transit_failures: u64,
    /// Nodes that FORWARDCHECK rejected.
    pub forward_check_failures: u64,
    /// States rejected after a lazy transit through them failed.
    pub rejected: u64,
    /// Nodes pushed behind the rest of their state because the element had
    /// failed before, at that attempt or later, with every one of its
    /// blockers still printed (a nogood).
    pub deferred: u64,
    /// Nodes passed over without evaluation: a recorded FORWARDCHECK dead
    /// end says they fail (re-queued at the next attempt, as if evaluated).
    pub dead_end_skips: u64,
    /// REGRESSION states whose every element SAMPLEEXTRUSION found blocked
    /// (both ends printed) and that were tried again at the next attempt
    /// before backtracking: rounds of such retries.
    pub stays: u64,
}

impl SearchStats {
    pub fn count_failure(&mut self, f: Failure) {
        match f {
            Failure::NotStiff | Failure::Disconnected => self.stiffness_failures += 1,
            Failure::NoExtrusion => self.extrusion_failures += 1,
            Failure::NoTransit => self.transit_failures += 1,
            Failure::ForwardCheck { .. } => self.forward_check_failures += 1,
            Failure::NotConnected => {}
        }
    }
}
