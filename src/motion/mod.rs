//! The robot's motion primitives: SAMPLEEXTRUSION (paper Alg. 1), the
//! constrained extrusion path it follows, and PLANMOTION (RRT-Connect with
//! shortcut smoothing) for transits. Every sampler is deterministic for a
//! given seed; its budget grows with the attempt number (persistence).

mod blocking_proof;
mod extrusion;
mod obstruction;
mod path;
mod peel;
mod robot_spec;
mod transit;

pub use blocking_proof::{CoreProof, ToolBlockProof};
pub use extrusion::{
    element_seed, ExtrusionDiagnosis, ExtrusionFailure, ExtrusionPlanner, ExtrusionSample,
    ExtrusionSettings, ExtrusionStats, ExtrusionTrajectory,
};
pub use obstruction::{DrawWindow, ObstructedDraw, ObstructionStream};
pub use path::{Motion, MotionKind};
pub use peel::Peeling;
pub use robot_spec::RobotSpec;
pub use transit::{plan_motion, TransitFailure, TransitSettings, TransitStats};

use crate::robot::{Configuration, DOF};

/// Largest per-joint difference between two configurations, in radians.
pub fn max_joint_gap_rad(a: &Configuration, b: &Configuration) -> f64 {
    (0..DOF).map(|k| (a[k] - b[k]).abs()).fold(0.0, f64::max)
}
