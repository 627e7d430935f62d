//! The planners: PLANSTIFFNESS (stiffness only, [`plan_stiffness`]) and
//! PROGRESSION, FORWARDCHECK and REGRESSION with the robot (paper Alg. 2–4,
//! [`plan_extrusion`]), each a search core, its heuristic and an executor.

mod driver;
mod plan_extrusion;
mod plan_stiffness;

pub use plan_extrusion::{
    blocking_core, blocking_core_orientations, plan_evaluator, plan_extrusion, plan_extrusion_with,
    Algorithm, PlanError, PlanHooks, PlanProgress, PlanReport, PlanRequest,
};
pub use plan_stiffness::{plan_stiffness, SequenceError, SequenceReport, SequenceRequest};
