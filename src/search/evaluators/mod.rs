//! Evaluators turn a [`Job`] into an [`Outcome`]. They own the expensive
//! per-problem structures (the FEA model, the collision model) and are
//! built once per process or thread: [`StiffnessEvaluator`] for
//! PLANSTIFFNESS, [`RobotEvaluator`] for the planners with the robot.

mod robot;
mod stiffness;

use std::sync::Arc;

pub use robot::{ForwardCheckDraws, RobotEvaluator, RobotEvaluatorStats};
pub use stiffness::{EvaluatorStats, StiffnessEvaluator, Verdict};

use super::core::{Job, Outcome, Task, TaskOutcome, TransitJob};
use crate::robot::Configuration;

/// Evaluates search jobs. Outcomes must depend only on the problem, the
/// job and the run seed, so that any executor gives the same plan.
pub trait Evaluator {
    fn evaluate(&mut self, job: &Job) -> Outcome;

    /// PLANMOTION for a lazy transit; an evaluator without a robot has none.
    fn plan_transit(&mut self, _job: &TransitJob) -> Option<Arc<Vec<Configuration>>> {
        None
    }

    fn run(&mut self, task: &Task) -> TaskOutcome {
        match task {
            Task::Expand(j) => TaskOutcome::Expand(self.evaluate(j)),
            Task::Transit(t) => TaskOutcome::Transit(self.plan_transit(t)),
        }
    }
}
