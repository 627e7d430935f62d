//! What the search hands out and takes back. A job's outcome is a pure
//! function of the problem, the job and the run seed, so any executor may
//! evaluate it anywhere, speculatively, and memoise the result.

use serde::{Deserialize, Serialize};

use super::{PrintedSet, StateId};

/// Search direction (paper §VI, §VII).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Direction {
    /// PROGRESSION: forward from nothing printed, adding elements.
    Progression,
    /// REGRESSION: backward from everything printed, removing elements.
    Regression,
}

impl Direction {
    pub fn name(self) -> &'static str {
        match self {
            Direction::Progression => "progression",
            Direction::Regression => "regression",
        }
    }
}

impl std::str::FromStr for Direction {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "progression" => Ok(Direction::Progression),
            "regression" => Ok(Direction::Regression),
            _ => Err(format!("unknown algorithm `{s}` (progression, regression)")),
        }
    }
}

/// An element and the direction it is extruded in: from `from` to `to`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct DirectedElement {
    pub element: usize,
    pub from: usize,
    pub to: usize,
}

/// Evaluate search node ⟨state, element⟩ at attempt `attempt` (deferred
/// evaluation: nodes are evaluated when popped, not when pushed).
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Job {
    pub state: StateId,
    pub element: usize,
    pub attempt: u32,
    pub direction: Direction,
    /// The elements printed *before* `element` in print order: P for
    /// PROGRESSION, P \ {e} for REGRESSION. The start node must be in it (or ground).
    pub printed_before: PrintedSet,
}

impl Job {
    /// The set whose stiffness decides the node: P ∪ {e} going forward, P \ {e} going backward.
    pub fn checked_set(&self) -> PrintedSet {
        match self.direction {
            Direction::Progression => self.printed_before.with(self.element),
            Direction::Regression => self.printed_before.clone(),
        }
    }

    /// The seed for any sampling this job does: a function of the run seed
    /// and the job only, never of who evaluates it or when.
    pub fn seed(&self, run_seed: u64) -> u64 {
        let mut h = run_seed ^ 0x9e37_79b9_7f4a_7c15;
        for x in [
            self.printed_before.digest(),
            self.element as u64,
            self.attempt as u64,
        ] {
            h = (h ^ x).wrapping_mul(0xff51_afd7_ed55_8ccd);
            h ^= h >> 33;
        }
        h
    }
}

/// Why a node could not be expanded.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Failure {
    /// Neither end of the element is printed or grounded.
    NotConnected,
    /// The resulting structure deflects more than the tolerance.
    NotStiff,
    /// A printed part is not connected to ground (regression removed a bridge).
    Disconnected,
}

/// The result of evaluating a [`Job`].
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Outcome {
    /// The element can be printed next, in this direction.
    Extruded(DirectedElement),
    /// Cannot succeed at any attempt: the node is dropped (no persistence).
    Pruned(Failure),
    /// Failed at this attempt; a later attempt with a larger budget may succeed.
    Failed(Failure),
}
