//! One motion of a plan: its kind and its joint path.

use nalgebra::UnitQuaternion;

use crate::robot::Configuration;

/// What a motion does.
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    serde::Serialize,
    serde::Deserialize,
    strum::Display,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
)]
#[serde(rename_all = "snake_case")]
#[strum(serialize_all = "snake_case")]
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

/// One motion of the plan: a joint path, first configuration = the previous motion's last.
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    pub kind: MotionKind,
    pub element: Option<usize>,
    /// The constant TCP orientation of approach, extrusion and retreat (world frame).
    pub tool_orientation: Option<UnitQuaternion<f64>>,
    pub path: Vec<Configuration>,
}
