//! The plan file, `filament-plan/1` (JSON). Other tools read it: the field
//! names documented in the README are a contract.

use nalgebra::{Quaternion, UnitQuaternion};
use serde::{Deserialize, Serialize};

use std::path::Path;

use super::stats::{EngineStats, PlanStats};
use super::{Motion, MotionKind};
use crate::geometry::{CheckMethod, CollisionSettings, ElementBodySettings};
use crate::motion::RobotSpec;
use crate::robot::Robot;
use crate::robot::{Configuration, DOF};
use crate::search::{PlanReport, PlanRequest};
use crate::sequence_file::{ProblemRef, SequenceEntry};
use crate::Named;

pub const PLAN_FORMAT: &str = "filament-plan/1";

/// A unit quaternion as written in the file.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct QuaternionXyzw {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl From<UnitQuaternion<f64>> for QuaternionXyzw {
    fn from(q: UnitQuaternion<f64>) -> Self {
        QuaternionXyzw {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        }
    }
}

impl QuaternionXyzw {
    /// The rotation, or `None` if the quaternion is not finite or near zero.
    pub fn rotation(&self) -> Option<UnitQuaternion<f64>> {
        let q = Quaternion::new(self.w, self.x, self.y, self.z);
        let n = q.norm();
        (n.is_finite() && n > 1e-9).then(|| UnitQuaternion::from_quaternion(q))
    }
}

/// The robot a plan is for.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotRef {
    pub name: String,
    /// Joint names, in the order of every configuration in `motions`.
    pub joints: Vec<String>,
    pub initial_configuration: Vec<f64>,
    /// The URDF it was planned with; `null` for the embedded default.
    #[serde(default)]
    pub urdf: Option<String>,
    /// SHA-256 of that URDF's bytes (of the embedded text for the default):
    /// the collision model the plan was checked against.
    #[serde(default)]
    pub urdf_sha256: Option<String>,
}

/// One motion as written in the file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MotionEntry {
    pub kind: MotionKind,
    pub element: Option<usize>,
    pub tool_orientation: Option<QuaternionXyzw>,
    /// Joint configurations in radians, one array of `robot.joints.len()` per waypoint.
    pub path: Vec<Vec<f64>>,
}

impl From<&Motion> for MotionEntry {
    fn from(m: &Motion) -> Self {
        MotionEntry {
            kind: m.kind,
            element: m.element,
            tool_orientation: m.tool_orientation.map(Into::into),
            path: m.path.iter().map(|q| q.to_vec()).collect(),
        }
    }
}

impl MotionEntry {
    /// The path as configurations; `None` if a waypoint has the wrong joint count.
    pub fn configurations(&self) -> Option<Vec<Configuration>> {
        self.path
            .iter()
            .map(|q| <[f64; DOF]>::try_from(q.as_slice()).ok())
            .collect()
    }
}

/// Planner settings recorded with a plan (what the validator must re-check against).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanSettings {
    pub algorithm: String,
    pub heuristic: String,
    /// With `auto`: the member whose result this is (`algorithm/heuristic`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planner: Option<String>,
    pub seed: u64,
    pub transit: String,
    pub threads: usize,
    /// Worker processes, when a coordinator planned it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub workers: Option<usize>,
    /// STIFF tolerance on the max nodal translation, metres.
    pub tolerance_m: f64,
    /// Element collision body diameter, metres.
    pub element_diameter_m: f64,
    /// Element bodies are shortened by this at both ends, metres.
    pub element_shrink_m: f64,
    /// The floor plane's height, metres.
    pub floor_z_m: f64,
    /// Every robot body but the nozzle tip kept at least this from every
    /// obstacle, metres (plans older than the field: 0).
    #[serde(default)]
    pub clearance_m: f64,
    /// The nozzle tip: bodies of the nozzle link within this of the TCP,
    /// metres, held to 0 clearance against the floor and the elements.
    #[serde(default = "default_tip_zone_m")]
    pub tip_zone_m: f64,
    /// How motions were checked: `conservative-advancement` (every
    /// configuration between waypoints proven clear) or `sampled` (older plans).
    #[serde(default = "sampled")]
    pub collision_check: CheckMethod,
    pub timeout_s: Option<f64>,
}

fn default_tip_zone_m() -> f64 {
    CollisionSettings::default().tip_zone_m
}

fn sampled() -> CheckMethod {
    CheckMethod::Sampled
}

impl PlanSettings {
    /// What planned, for a person: `regression/euclidean`, or for `auto`
    /// the member that planned, `auto (regression/euclidean)`.
    pub fn planner_label(&self) -> String {
        match &self.planner {
            Some(p) => format!("{} ({p})", self.algorithm),
            None => format!("{}/{}", self.algorithm, self.heuristic),
        }
    }

    /// The algorithm that decided the sequence: the `auto` member's, or the one asked for.
    pub fn search_algorithm(&self) -> &str {
        self.planner
            .as_deref()
            .and_then(|p| p.split('/').next())
            .unwrap_or(&self.algorithm)
    }
}

/// The whole file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanFile {
    pub format: String,
    pub problem: ProblemRef,
    pub robot: RobotRef,
    pub settings: PlanSettings,
    /// False for the partial result of a failed run.
    pub complete: bool,
    pub sequence: Vec<SequenceEntry>,
    pub motions: Vec<MotionEntry>,
    #[serde(default)]
    pub stats: PlanStats,
}

impl PlanSettings {
    /// The settings of a run of `req` with `robot`.
    pub fn new(req: &PlanRequest, robot: &RobotSpec, timeout_s: Option<f64>) -> Self {
        PlanSettings {
            algorithm: req.algorithm.name().into(),
            heuristic: req.heuristic.name().into(),
            planner: None,
            seed: req.seed,
            transit: req.transit.name().into(),
            threads: req.threads,
            workers: None,
            tolerance_m: req.tolerance_m,
            element_diameter_m: robot.element_diameter_mm * 1e-3,
            element_shrink_m: ElementBodySettings::default().shrink_m,
            floor_z_m: robot.floor_z_mm * 1e-3,
            clearance_m: robot.clearance_mm * 1e-3,
            tip_zone_m: CollisionSettings::default().tip_zone_m,
            collision_check: CollisionSettings::default().method,
            timeout_s,
        }
    }
}

impl PlanFile {
    /// The plan file of run `r` (complete or partial) of `problem` with
    /// `robot`, loaded from `urdf` (`None`: the embedded one).
    pub fn new(
        problem: &ProblemRef,
        robot: &Robot,
        urdf: Option<&Path>,
        settings: PlanSettings,
        r: &PlanReport,
        engine: Option<EngineStats>,
    ) -> Self {
        PlanFile {
            format: PLAN_FORMAT.into(),
            problem: problem.clone(),
            robot: RobotRef {
                name: robot.name.clone(),
                joints: robot.joint_names.clone(),
                initial_configuration: robot.initial_configuration.to_vec(),
                urdf: urdf.map(|p| {
                    std::fs::canonicalize(p)
                        .unwrap_or_else(|_| p.to_path_buf())
                        .display()
                        .to_string()
                }),
                urdf_sha256: crate::robot::urdf_sha256(urdf).ok(),
            },
            settings,
            complete: r.complete,
            sequence: r.sequence.iter().map(|&d| d.into()).collect(),
            motions: r.motions.iter().map(MotionEntry::from).collect(),
            stats: PlanStats::new(r, engine),
        }
    }
}
