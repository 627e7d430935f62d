//! The fabrication plan: motions in execution order, the plan file
//! (filament-plan/1), the independent validator and exports.

pub use crate::motion::{Motion, MotionKind};

pub mod checkpoint;
pub mod file;
pub mod stats;

pub use file::{MotionEntry, PlanFile, PlanSettings, QuaternionXyzw, RobotRef, PLAN_FORMAT};
pub use stats::{EngineStats, PlanStats, WorkerTotals};
pub mod validate;

pub use validate::{
    validate_plan, ClearanceAt, PlanViolation, ValidationSettings, ValidationSummary,
};
