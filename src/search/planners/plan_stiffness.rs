//! PLANSTIFFNESS: stiffness-only sequence planning (no robot), PROGRESSION
//! or REGRESSION with any heuristic, driven by the inline executor. Also
//! provides the stiff plan behind the StiffPlan heuristic.

use std::time::Duration;

use super::driver::Driver;
use crate::problem::DirectedElement;
use crate::problem::Problem;
use crate::search::core::job::Direction;
use crate::search::core::sequence::{SearchConfig, SequenceSearch};
use crate::search::core::stats::SearchStats;
use crate::search::evaluators::EvaluatorStats;
use crate::search::executors::{run_inline, Termination};
use crate::search::heuristic::HeuristicKind;
use crate::stiffness::StiffnessReport;

/// What to plan.
#[derive(Clone, Debug)]
pub struct SequenceRequest {
    pub direction: Direction,
    pub heuristic: HeuristicKind,
    pub seed: u64,
    pub timeout: Option<Duration>,
    pub tolerance_m: f64,
    pub max_evaluations: Option<u64>,
}

/// The result of a stiffness-only planning run, complete or not.
#[derive(Clone, Debug)]
pub struct SequenceReport {
    pub termination: Termination,
    /// All elements, in print order, when solved; otherwise the deepest
    /// partial result: a prefix (PROGRESSION) or a suffix (REGRESSION).
    pub sequence: Vec<DirectedElement>,
    pub complete: bool,
    pub stats: SearchStats,
    pub evaluator: EvaluatorStats,
    /// Wall time of the whole run, heuristic included.
    pub seconds: f64,
    /// Part of `seconds` spent computing the heuristic (StiffPlan's own search).
    pub heuristic_seconds: f64,
}

/// Failures found before the search could start.
#[derive(Debug, thiserror::Error)]
pub enum SequenceError {
    #[error(
        "the complete structure is not stiff, so no valid sequence exists: {}",
        .0.reason()
    )]
    CompleteStructureNotStiff(StiffnessReport),
    #[error("the StiffPlan heuristic needs a stiffness-only PROGRESSION plan, and that search ended: {0:?}")]
    StiffPlanUnavailable(Termination),
}

/// Plans a stiffness-only sequence for `problem`.
pub fn plan_stiffness(
    problem: &Problem,
    req: &SequenceRequest,
) -> Result<SequenceReport, SequenceError> {
    let mut d = Driver::start(problem, req.tolerance_m, req.timeout, req.max_evaluations)?;
    let heuristic = d.heuristic(problem, req.heuristic, req.seed, 1)?;
    let config = SearchConfig::stiffness_only(req.direction);
    let mut search = SequenceSearch::new(problem, &heuristic.values, config);
    let termination = run_inline(&mut search, &mut d.evaluator, &d.limits, &mut |_| {}, None);
    let (sequence, complete) = match search.solution() {
        Some(s) => (s, true),
        None => (search.best_partial(), false),
    };
    Ok(SequenceReport {
        termination,
        sequence,
        complete,
        stats: search.stats().clone(),
        evaluator: d.evaluator.stats().clone(),
        seconds: d.t0.elapsed().as_secs_f64(),
        heuristic_seconds: d.heuristic_seconds,
    })
}
