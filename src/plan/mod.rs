//! The fabrication plan: motions in execution order, the plan file
//! (filament-plan/1), the independent validator and exports.

use nalgebra::UnitQuaternion;

use crate::robot::Configuration;

/// What a motion does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionKind {
    /// Free motion between extrusions (PLANMOTION).
    Transit,
    /// Along the tool axis down to the start node, not extruding.
    Approach,
    /// Along the element, extruding.
    Extrusion,
    /// Along the tool axis away from the end node.
    Retreat,
}

impl MotionKind {
    pub fn name(self) -> &'static str {
        match self {
            MotionKind::Transit => "transit",
            MotionKind::Approach => "approach",
            MotionKind::Extrusion => "extrusion",
            MotionKind::Retreat => "retreat",
        }
    }
}

/// One motion of the plan: a joint path, first configuration = the previous motion's last.
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    pub kind: MotionKind,
    pub element: Option<usize>,
    /// The constant TCP orientation of approach, extrusion and retreat (world frame).
    pub tool_orientation: Option<UnitQuaternion<f64>>,
    pub path: Vec<Configuration>,
}

pub mod checkpoint;
pub mod file;

pub use file::{MotionEntry, PlanFile, PlanSettings, QuaternionXyzw, RobotRef, PLAN_FORMAT};
pub mod validate;

pub use validate::{validate_plan, PlanViolation, ValidationSettings, ValidationSummary};
