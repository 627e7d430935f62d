//! PLANSTIFFNESS: stiffness-only sequence planning (no robot), PROGRESSION
//! or REGRESSION with any heuristic, driven by the inline executor. Also
//! provides the stiff plan behind the StiffPlan heuristic.

use std::sync::Arc;
use std::time::{Duration, Instant};

use super::evaluate::{EvaluatorStats, Limits, StiffnessEvaluator};
use super::executor::{run_inline, Termination};
use super::heuristic::{Heuristic, HeuristicKind};
use super::job::Direction;
use super::sequence::{SearchConfig, SequenceSearch};
use super::stats::SearchStats;
use crate::problem::DirectedElement;
use crate::problem::Problem;
use crate::stiffness::{StiffnessChecker, StiffnessModel, StiffnessReport};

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
    let t0 = Instant::now();
    let limits = Limits {
        deadline: req.timeout.map(|t| t0 + t),
        max_evaluations: req.max_evaluations,
    };
    let model = Arc::new(StiffnessModel::new(problem));
    let mut checker = StiffnessChecker::new(model).with_tolerance(req.tolerance_m);
    let all: Vec<usize> = (0..problem.elements.len()).collect();
    let complete = checker.check(&all);
    if !complete.stiff {
        return Err(SequenceError::CompleteStructureNotStiff(complete));
    }
    let mut evaluator = StiffnessEvaluator::new(problem, checker);

    let th = Instant::now();
    let heuristic = build_heuristic(problem, req.heuristic, req.seed, &mut evaluator, &limits)?;
    let heuristic_seconds = th.elapsed().as_secs_f64();

    let config = SearchConfig::stiffness_only(req.direction);
    let mut search = SequenceSearch::new(problem, &heuristic.values, config);
    let termination = run_inline(&mut search, &mut evaluator, &limits, &mut |_| {}, None);
    let (sequence, complete) = match search.solution() {
        Some(s) => (s, true),
        None => (search.best_partial(), false),
    };
    Ok(SequenceReport {
        termination,
        sequence,
        complete,
        stats: search.stats().clone(),
        evaluator: evaluator.stats().clone(),
        seconds: t0.elapsed().as_secs_f64(),
        heuristic_seconds,
    })
}

/// h(e) for every element; StiffPlan runs its stiffness-only search with `evaluator`.
pub fn build_heuristic(
    problem: &Problem,
    kind: HeuristicKind,
    seed: u64,
    evaluator: &mut StiffnessEvaluator,
    limits: &Limits,
) -> Result<Heuristic, SequenceError> {
    Ok(match kind {
        HeuristicKind::Random => Heuristic::random(problem, seed),
        HeuristicKind::EuclideanDist => Heuristic::euclidean(problem),
        HeuristicKind::GraphDist => Heuristic::graph(problem),
        HeuristicKind::StiffPlan => {
            let order = stiff_plan(problem, evaluator, limits)
                .map_err(SequenceError::StiffPlanUnavailable)?;
            let order: Vec<usize> = order.iter().map(|d| d.element).collect();
            Heuristic::from_sequence(problem.elements.len(), &order)
        }
    })
}

/// The StiffPlan heuristic's plan: PROGRESSION with EuclideanDist, stiffness only.
pub fn stiff_plan(
    problem: &Problem,
    evaluator: &mut StiffnessEvaluator,
    limits: &Limits,
) -> Result<Vec<DirectedElement>, Termination> {
    let h = Heuristic::euclidean(problem);
    let config = SearchConfig::stiffness_only(Direction::Progression);
    let mut search = SequenceSearch::new(problem, &h.values, config);
    match run_inline(&mut search, evaluator, limits, &mut |_| {}, None) {
        Termination::Solved => Ok(search.solution().expect("solved")),
        other => Err(other),
    }
}
