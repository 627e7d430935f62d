//! Command-line options shared by every command that uses the robot.

use std::path::PathBuf;

use clap::Args;

use filament::motion::{ExtrusionPlanner, RobotSpec};
use filament::problem::Problem;
use filament::robot::Robot;

#[derive(Args, Debug, Clone)]
pub struct RobotArgs {
    /// Robot URDF (default: the embedded KUKA KR6 R900 + extruder with
    /// K-DOPs enclosing the reference meshes). Meshes resolve relative to the file.
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// SRDF with disabled collision pairs (default: found beside the URDF).
    #[arg(long, requires = "robot")]
    pub srdf: Option<PathBuf>,
    /// Diameter of the element collision bodies in millimetres (default 1/16 inch).
    #[arg(long, default_value_t = 25.4 / 16.0)]
    pub element_diameter_mm: f64,
    /// Floor height in millimetres (the reference uses -2).
    #[arg(long, default_value_t = -2.0, allow_hyphen_values = true)]
    pub floor_z_mm: f64,
    /// Every robot body but the nozzle tip keeps at least this from the
    /// floor, the printed elements and the robot's other links, over every
    /// motion (millimetres; the tip, within 10 mm of the TCP, must only not touch).
    #[arg(long, default_value_t = filament::geometry::DEFAULT_CLEARANCE_M * 1e3, value_parser = super::non_negative, allow_hyphen_values = true)]
    pub clearance_mm: f64,
}

impl RobotArgs {
    /// The robot as data, with absolute paths (it is announced to workers
    /// that may run in another directory).
    pub fn spec(&self) -> RobotSpec {
        let abs = |p: &PathBuf| std::fs::canonicalize(p).unwrap_or_else(|_| p.clone());
        RobotSpec {
            urdf: self.robot.as_ref().map(abs),
            srdf: self.srdf.as_ref().map(abs),
            element_diameter_mm: self.element_diameter_mm,
            floor_z_mm: self.floor_z_mm,
            clearance_mm: self.clearance_mm,
        }
    }

    pub fn load_robot(&self) -> anyhow::Result<Robot> {
        self.spec().load_robot()
    }

    pub fn extrusion_planner(&self, problem: &Problem) -> anyhow::Result<ExtrusionPlanner> {
        self.spec().extrusion_planner(problem)
    }
}
