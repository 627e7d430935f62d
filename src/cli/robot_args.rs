//! Command-line options shared by every command that uses the robot.

use std::path::PathBuf;
use std::sync::Arc;

use clap::Args;

use filament::geometry::{CollisionChecker, CollisionSettings, ElementBodies, ElementBodySettings};
use filament::motion::{ExtrusionPlanner, ExtrusionSettings};
use filament::problem::Problem;
use filament::robot::Robot;

#[derive(Args, Debug, Clone)]
pub struct RobotArgs {
    /// Robot URDF (default: the embedded KUKA KR6 R900 + extruder with
    /// primitive collision shapes). Meshes resolve relative to the file.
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
}

impl RobotArgs {
    pub fn load_robot(&self) -> anyhow::Result<Robot> {
        Ok(match &self.robot {
            Some(p) => Robot::from_urdf_file(p, self.srdf.as_deref())?,
            None => Robot::default_robot()?,
        })
    }

    pub fn collision_checker(&self, problem: &Problem) -> anyhow::Result<CollisionChecker> {
        if !(self.element_diameter_mm > 0.0 && self.element_diameter_mm.is_finite()) {
            anyhow::bail!(
                "--element-diameter-mm: must be a positive number, got {}",
                self.element_diameter_mm
            );
        }
        if !self.floor_z_mm.is_finite() {
            anyhow::bail!("--floor-z-mm: must be a number");
        }
        let robot = Arc::new(self.load_robot()?);
        let bodies = ElementBodies::new(
            problem,
            ElementBodySettings {
                diameter_m: self.element_diameter_mm * 1e-3,
                ..ElementBodySettings::default()
            },
        );
        let settings = CollisionSettings {
            floor_z_m: self.floor_z_mm * 1e-3,
            ..CollisionSettings::default()
        };
        Ok(CollisionChecker::new(robot, Arc::new(bodies), settings)?)
    }

    pub fn extrusion_planner(&self, problem: &Problem) -> anyhow::Result<ExtrusionPlanner> {
        Ok(ExtrusionPlanner::new(
            problem,
            self.collision_checker(problem)?,
            ExtrusionSettings::default(),
        ))
    }
}
