//! What every planner does before its search: the FEA model, STIFF of the
//! complete structure (no valid sequence exists when it fails), the time
//! and evaluation limits, and the heuristic, timed.

use std::sync::Arc;
use std::time::{Duration, Instant};

use super::plan_stiffness::SequenceError;
use crate::problem::Problem;
use crate::search::evaluators::StiffnessEvaluator;
use crate::search::executors::Limits;
use crate::search::heuristic::{build_heuristic, Heuristic, HeuristicKind};
use crate::stiffness::{StiffnessChecker, StiffnessModel};

pub(crate) struct Driver {
    pub t0: Instant,
    pub limits: Limits,
    pub model: Arc<StiffnessModel>,
    /// The stiffness evaluator of the heuristic (StiffPlan's search) and,
    /// for PLANSTIFFNESS, of the search itself.
    pub evaluator: StiffnessEvaluator,
    pub heuristic_seconds: f64,
}

impl Driver {
    /// Starts the clock and refuses a structure that is not stiff when complete.
    pub fn start(
        problem: &Problem,
        tolerance_m: f64,
        timeout: Option<Duration>,
        max_evaluations: Option<u64>,
    ) -> Result<Self, SequenceError> {
        let t0 = Instant::now();
        let model = Arc::new(StiffnessModel::new(problem));
        let mut checker = StiffnessChecker::new(model.clone()).with_tolerance(tolerance_m);
        let all: Vec<usize> = (0..problem.elements.len()).collect();
        let complete = checker.check(&all);
        if !complete.stiff {
            return Err(SequenceError::CompleteStructureNotStiff(complete));
        }
        Ok(Driver {
            t0,
            limits: Limits {
                deadline: timeout.map(|t| t0 + t),
                max_evaluations,
            },
            model,
            evaluator: StiffnessEvaluator::new(problem, checker),
            heuristic_seconds: 0.0,
        })
    }

    /// h(e) of `kind`, timed into `heuristic_seconds`; StiffPlan's search
    /// on `threads` evaluators (the same plan for any count).
    pub fn heuristic(
        &mut self,
        problem: &Problem,
        kind: HeuristicKind,
        seed: u64,
        threads: usize,
    ) -> Result<Heuristic, SequenceError> {
        let t = Instant::now();
        let h = build_heuristic(
            problem,
            kind,
            seed,
            &mut self.evaluator,
            &self.limits,
            threads,
        );
        self.heuristic_seconds += t.elapsed().as_secs_f64();
        h.map_err(SequenceError::StiffPlanUnavailable)
    }
}
