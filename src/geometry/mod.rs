//! Collision geometry: element bodies under one static BVH, the robot's
//! links as parry3d shapes, and the configuration and swept-motion checks
//! against a printed set, the floor and the robot itself.
//!
//! parry3d works in f32 with glam types, here in millimetres; the rest of
//! filament in f64 metres with nalgebra. [`convert`] is the one place where
//! the two meet.

mod certifier;
mod checked_distance;
mod clearance;
mod collision;
pub mod convert;
pub mod convex_hull;
mod distance_hints;
mod element_bodies;
mod enclosure;
mod envelope;
pub mod kdop;
mod motion_bound;
mod oriented_box;
pub mod polytope;
mod printed_tree;
mod robot_bodies;
mod segment_distance;
mod separating_axes;
mod stand_in;

pub use certifier::Certifier;
pub use clearance::{
    MotionClearance, Nearest, DISTANCE_CAP_MM, MIN_SLACK_MM, PLANNER_MIN_SLACK_MM,
};
#[cfg(test)]
pub(crate) use collision::test_checkers;
pub(crate) use collision::PROOF_MARGIN_MM;
pub use collision::{
    CheckMethod, CollisionChecker, CollisionSettings, Contact, Obstacle, StepCache, ToolPose,
    ToolSolids, DEFAULT_CLEARANCE_M,
};
pub use element_bodies::{ElementBodies, ElementBodySettings};
pub use enclosure::{check_enclosure, EnclosureReport, LinkEnclosure};
pub use envelope::{enclose_hull, envelope_robot, EnvelopeSettings, KdopFit, POLYTOPE_DIR};
pub use robot_bodies::{Body, BodyShape, RobotBodies, SelfPairGroup};
pub use segment_distance::{point_segment_distance, segment_segment_distance_sq};
pub use separating_axes::forget_separating_axes;
pub use stand_in::stands_in_for;
