//! Search (paper §V–VII), in the parts a reader of the paper looks for:
//!
//! - [`core`]: the sans-IO search state machine, its open list ⟨i, r, h⟩
//!   with persistence and deferred evaluation, jobs and outcomes;
//! - [`heuristic`]: the four tiebreakers (Random, EuclideanDist,
//!   GraphDist, StiffPlan);
//! - [`evaluators`]: what turns a job into an outcome (STIFF only, or with
//!   the robot: SAMPLEEXTRUSION, PLANMOTION, FORWARDCHECK);
//! - [`executors`]: where jobs run (inline, a thread pool, any
//!   [`Backend`] such as worker processes), with speculation;
//! - [`planners`]: PLANSTIFFNESS and PROGRESSION / FORWARDCHECK /
//!   REGRESSION with the robot.

pub mod core;
pub mod evaluators;
pub mod executors;
pub mod heuristic;
pub mod planners;

pub use self::core::{
    Blocker, Direction, Extrusion, Failure, Job, Joints, Outcome, PlanSearch, SearchConfig,
    SearchCore, SearchStats, SearchStatus, SequenceSearch, StateId, Task, TaskOutcome, TransitJob,
    TransitMode, TransitPhaseStats,
};
pub use evaluators::{
    Evaluator, EvaluatorStats, RobotEvaluator, RobotEvaluatorStats, StiffnessEvaluator,
};
pub use executors::{
    replay, run_inline, run_pool, run_speculative, Backend, BackendEvent, Journal, Limits,
    PoolStats, ReplayError, Termination,
};
pub use heuristic::{Heuristic, HeuristicKind};
pub use planners::{
    blocking_core, blocking_core_orientations, plan_evaluator, plan_extrusion, plan_extrusion_with,
    plan_stiffness, Algorithm, PlanError, PlanHooks, PlanProgress, PlanReport, PlanRequest,
    SequenceError, SequenceReport, SequenceRequest,
};
