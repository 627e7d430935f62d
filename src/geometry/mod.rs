//! Collision geometry: element bodies under one static BVH, the robot's
//! links as parry3d shapes, and the configuration and swept-motion checks
//! against a printed set, the floor and the robot itself.
//!
//! parry3d works in f32 with glam types, here in millimetres; the rest of
//! filament in f64 metres with nalgebra. [`convert`] is the one place where
//! the two meet.

mod collision;
pub mod convert;
mod element_bodies;
mod robot_bodies;
mod segment_distance;

pub use collision::{CollisionChecker, CollisionSettings, Contact, Obstacle};
pub use element_bodies::{ElementBodies, ElementBodySettings};
pub use robot_bodies::{Body, BodyShape, RobotBodies};
pub use segment_distance::segment_segment_distance_sq;
