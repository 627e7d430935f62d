//! The search core (paper §V–VII): open list with keys ⟨i, r, h⟩,
//! persistence, deferred evaluation, PROGRESSION and REGRESSION, the four
//! heuristics, and PLANSTIFFNESS. Sans-IO: the search hands out [`Job`]s
//! and takes back [`Outcome`]s; executors decide where jobs run.

pub mod evaluate;
pub mod executor;
pub mod heuristic;
pub mod job;
pub mod open_list;
pub mod plan_stiffness;
mod printed_set;
pub mod sequence;
pub mod stats;

pub use evaluate::{Evaluator, Limits, StiffnessEvaluator};
pub use executor::{run_inline, Termination};
pub use heuristic::{Heuristic, HeuristicKind};
pub use job::{DirectedElement, Direction, Failure, Job, Outcome};
pub use plan_stiffness::{plan_stiffness, SequenceError, SequenceReport, SequenceRequest};
pub use printed_set::PrintedSet;
pub use sequence::{SearchConfig, SearchStatus, SequenceSearch, StateId};
pub use stats::SearchStats;
