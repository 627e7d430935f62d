//! The worker side of the coordinator/worker engine: a process that builds
//! its evaluators once per problem and then evaluates jobs. The iceoryx2
//! transport comes with the distributed-engine issue; this crate already
//! owns the part that does not depend on it.

use filament::search::{Evaluator, Job, Outcome, StiffnessEvaluator};
use filament::stiffness::checker_for;
use filament::Problem;

/// Evaluates jobs for one problem (built once: FEA model, later the BVH).
pub struct Worker {
    evaluator: StiffnessEvaluator,
    jobs_done: u64,
}

impl Worker {
    pub fn new(problem: &Problem, tolerance_m: f64) -> Self {
        Worker {
            evaluator: StiffnessEvaluator::new(problem, checker_for(problem, tolerance_m)),
            jobs_done: 0,
        }
    }

    /// Evaluates one job; the outcome depends only on the problem and the job.
    pub fn evaluate(&mut self, job: &Job) -> Outcome {
        self.jobs_done += 1;
        self.evaluator.evaluate(job)
    }

    pub fn jobs_done(&self) -> u64 {
        self.jobs_done
    }
}
