//! What a planner's robot is, as data: the same description builds the same
//! [`ExtrusionPlanner`] in the CLI, in a thread pool and in a worker process.

use std::path::PathBuf;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::{ExtrusionPlanner, ExtrusionSettings};
use crate::geometry::{
    CollisionChecker, CollisionSettings, ElementBodies, ElementBodySettings, DEFAULT_CLEARANCE_M,
};
use crate::problem::Problem;
use crate::robot::Robot;

/// The robot model and the collision bodies of the printed elements.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotSpec {
    /// URDF file; `None`: the embedded KUKA KR6 R900 with primitive shapes.
    pub urdf: Option<PathBuf>,
    /// SRDF with disabled collision pairs (default: found beside the URDF).
    pub srdf: Option<PathBuf>,
    /// Diameter of the element collision bodies, in millimetres.
    pub element_diameter_mm: f64,
    /// Floor height, in millimetres.
    pub floor_z_mm: f64,
    /// Clearance every robot body but the nozzle tip keeps from every
    /// obstacle, in millimetres.
    pub clearance_mm: f64,
}

impl Default for RobotSpec {
    fn default() -> Self {
        RobotSpec {
            urdf: None,
            srdf: None,
            element_diameter_mm: 25.4 / 16.0,
            floor_z_mm: -2.0,
            clearance_mm: DEFAULT_CLEARANCE_M * 1e3,
        }
    }
}

impl RobotSpec {
    /// SHA-256 (hex) of the URDF file's bytes; `None` for the embedded robot.
    pub fn urdf_sha256(&self) -> anyhow::Result<Option<String>> {
        self.urdf
            .as_deref()
            .map(|p| {
                crate::robot::urdf_sha256(Some(p))
                    .map_err(|e| anyhow::anyhow!("{}: cannot read: {e}", p.display()))
            })
            .transpose()
    }

    pub fn load_robot(&self) -> anyhow::Result<Robot> {
        Ok(match &self.urdf {
            Some(p) => Robot::from_urdf_file(p, self.srdf.as_deref())?,
            None => Robot::default_robot()?,
        })
    }

    pub fn collision_checker(&self, problem: &Problem) -> anyhow::Result<CollisionChecker> {
        self.collision_checker_with(problem, self.load_robot()?)
    }

    /// The collision checker of this spec with `robot` loaded elsewhere
    /// (a remote worker builds it from fetched files).
    pub fn collision_checker_with(
        &self,
        problem: &Problem,
        robot: Robot,
    ) -> anyhow::Result<CollisionChecker> {
        if !(self.element_diameter_mm > 0.0 && self.element_diameter_mm.is_finite()) {
            anyhow::bail!(
                "--element-diameter-mm: must be a positive number, got {}",
                self.element_diameter_mm
            );
        }
        if !self.floor_z_mm.is_finite() {
            anyhow::bail!("--floor-z-mm: must be a number");
        }
        if !(self.clearance_mm >= 0.0 && self.clearance_mm.is_finite()) {
            anyhow::bail!(
                "--clearance-mm: must be a number ≥ 0, got {}",
                self.clearance_mm
            );
        }
        let robot = Arc::new(robot);
        let bodies = ElementBodies::new(
            problem,
            ElementBodySettings {
                diameter_m: self.element_diameter_mm * 1e-3,
                ..ElementBodySettings::default()
            },
        );
        let settings = CollisionSettings {
            floor_z_m: self.floor_z_mm * 1e-3,
            clearance_m: self.clearance_mm * 1e-3,
            ..CollisionSettings::default()
        };
        Ok(CollisionChecker::new(robot, Arc::new(bodies), settings)?)
    }

    pub fn extrusion_planner(&self, problem: &Problem) -> anyhow::Result<ExtrusionPlanner> {
        self.extrusion_planner_with(problem, self.load_robot()?)
    }

    /// The planner of a stand-in for `outer` (this spec's robot, loaded)
    /// in proofs of "no plan": the robot at `urdf` (and `srdf`), every
    /// other setting as here, checked to stand in ([`stands_in_for`]):
    /// where it has no plan neither has `outer`. Not with a clearance: the
    /// nozzle tips that are exempt from it need not match.
    pub fn stand_in_planner(
        &self,
        problem: &Problem,
        outer: &Robot,
        urdf: &std::path::Path,
        srdf: Option<&std::path::Path>,
    ) -> anyhow::Result<ExtrusionPlanner> {
        if self.clearance_mm > 0.0 {
            anyhow::bail!(
                "a stand-in robot proves nothing with --clearance-mm {} (the nozzle tips exempt from it may differ): use 0",
                self.clearance_mm
            );
        }
        let stand_in = RobotSpec {
            urdf: Some(urdf.to_path_buf()),
            srdf: srdf.map(std::path::Path::to_path_buf),
            ..self.clone()
        };
        let inner = stand_in.load_robot()?;
        crate::geometry::stands_in_for(outer, &inner).map_err(|why| {
            anyhow::anyhow!(
                "{} cannot stand in for {}: {why}",
                urdf.display(),
                outer.source.display()
            )
        })?;
        stand_in.extrusion_planner_with(problem, inner)
    }

    pub fn extrusion_planner_with(
        &self,
        problem: &Problem,
        robot: Robot,
    ) -> anyhow::Result<ExtrusionPlanner> {
        Ok(ExtrusionPlanner::new(
            problem,
            self.collision_checker_with(problem, robot)?,
            ExtrusionSettings::default(),
        ))
    }
}
