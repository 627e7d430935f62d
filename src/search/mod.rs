//! The search core (paper §V–VII): open list with keys ⟨i, r, h⟩,
//! persistence, deferred evaluation, PROGRESSION and REGRESSION, the four
//! heuristics, and PLANSTIFFNESS. Sans-IO: the search hands out [`Job`]s
//! and takes back [`Outcome`]s; executors decide where jobs run.

pub mod evaluate;
pub mod executor;
pub mod heuristic;
pub mod job;
pub mod open_list;
pub mod plan_extrusion;
pub mod plan_search;
pub mod plan_stiffness;
pub mod pool;
pub mod robot_evaluator;
pub mod sequence;
pub mod speculate;
pub mod stats;

pub use evaluate::{Evaluator, EvaluatorStats, Limits, StiffnessEvaluator};
pub use executor::{run_inline, Journal, SearchCore, Termination};
pub use heuristic::{Heuristic, HeuristicKind};
pub use job::{Direction, Extrusion, Failure, Job, Joints, Outcome, Task, TaskOutcome, TransitJob};
pub use plan_extrusion::{
    plan_evaluator, plan_extrusion, plan_extrusion_with, Algorithm, PlanError, PlanHooks,
    PlanProgress, PlanReport, PlanRequest,
};
pub use plan_search::{PlanSearch, TransitMode, TransitPhaseStats};
pub use plan_stiffness::{plan_stiffness, SequenceError, SequenceReport, SequenceRequest};
pub use pool::run_pool;
pub use robot_evaluator::{RobotEvaluator, RobotEvaluatorOptions, RobotEvaluatorStats};
pub use sequence::{SearchConfig, SearchStatus, SequenceSearch, StateId};
pub use speculate::{replay, run_speculative, Backend, BackendEvent, PoolStats, ReplayError};
pub use stats::SearchStats;
