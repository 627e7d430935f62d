//! The robot: its description (URDF + SRDF), forward kinematics of every
//! link, and analytic inverse kinematics of the TCP.
//!
//! All poses are `nalgebra::Isometry3<f64>` in metres and radians, in the
//! robot base frame (the root link of the URDF), which is also the frame the
//! problem's node positions are placed in.

mod error;
mod ik;
mod kinematics;
mod srdf;
mod urdf;
mod urdf_writer;

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Unit, Vector3};

pub use error::RobotError;
pub use ik::{distance_sq, OpwSolver};
pub use kinematics::LinkPoses;

/// Number of actuated joints; the analytic IK is for 6-axis spherical-wrist arms.
pub const DOF: usize = 6;

/// Joint values in radians, in chain order (base to tool).
pub type Configuration = [f64; DOF];

/// The reference's initial configuration (DESIGN.md), used when the SRDF
/// names no `group_state`.
pub const REFERENCE_INITIAL_CONFIGURATION: Configuration = [
    0.0,
    -std::f64::consts::FRAC_PI_4,
    std::f64::consts::FRAC_PI_4,
    0.0,
    0.0,
    0.0,
];

/// Name of the TCP link the planner drives (the extruder's nozzle tip).
pub const DEFAULT_TCP_LINK: &str = "eef_tcp_frame";

/// Lower and upper bound of one joint in radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimit {
    pub lower_rad: f64,
    pub upper_rad: f64,
    /// The URDF's velocity limit (rad/s); 0 when it gives none.
    pub velocity_rad_s: f64,
}

impl JointLimit {
    pub fn contains(&self, q_rad: f64) -> bool {
        q_rad >= self.lower_rad && q_rad <= self.upper_rad
    }

    pub fn span_rad(&self) -> f64 {
        self.upper_rad - self.lower_rad
    }
}

/// How a link moves relative to its parent.
#[derive(Clone, Debug, PartialEq)]
pub enum JointMotion {
    Fixed,
    /// Rotation about `axis` (in the joint frame) by joint `index` of the chain.
    Revolute {
        index: usize,
        axis: Unit<Vector3<f64>>,
    },
}

/// The joint connecting a link to its parent.
#[derive(Clone, Debug)]
pub struct LinkParent {
    pub link: usize,
    pub joint_name: String,
    /// Joint frame in the parent link's frame.
    pub origin: Isometry3<f64>,
    pub motion: JointMotion,
}

/// A collision shape of a link, in metres, in the shape's own frame.
#[derive(Clone, Debug)]
pub enum Geometry {
    Box {
        half_extents_m: [f64; 3],
    },
    /// Axis along local z, centred on the origin.
    Cylinder {
        radius_m: f64,
        half_length_m: f64,
    },
    Sphere {
        radius_m: f64,
    },
    /// Axis along local z, centred on the origin; `half_length_m` excludes the caps.
    Capsule {
        radius_m: f64,
        half_length_m: f64,
    },
    /// Convex hull of a mesh's vertices (already scaled), as PyBullet does for
    /// non-static meshes.
    ConvexHull {
        mesh: String,
        points_m: Vec<[f64; 3]>,
    },
}

/// One collision shape attached to a link.
#[derive(Clone, Debug)]
pub struct CollisionGeometry {
    /// Shape frame in the link frame.
    pub origin: Isometry3<f64>,
    pub geometry: Geometry,
}

/// A link of the kinematic tree.
#[derive(Clone, Debug)]
pub struct Link {
    pub name: String,
    /// `None` for the root (the robot base frame).
    pub parent: Option<LinkParent>,
    pub collision: Vec<CollisionGeometry>,
}

/// A loaded robot: kinematic tree in topological order (parents first), the
/// six actuated joints, the TCP, self-collision exclusions and the IK.
#[derive(Clone, Debug)]
pub struct Robot {
    pub name: String,
    /// Where the description came from (a path, or `embedded:…`).
    pub source: PathBuf,
    pub links: Vec<Link>,
    pub joint_names: Vec<String>,
    pub limits: [JointLimit; DOF],
    pub tcp_link: usize,
    pub initial_configuration: Configuration,
    /// Link pairs (lower index first) never checked against each other:
    /// the SRDF's `disable_collisions` plus every parent–child pair.
    pub disabled_pairs: Vec<(usize, usize)>,
    ik: OpwSolver,
}

/// The project's own KUKA KR6 R900 + extruder description (boxes and cylinders enclosing the reference meshes, see `filament robot envelope`).
pub const DEFAULT_URDF: &str = include_str!("../../configs/filament_kr6_r900_extruder.urdf");
/// Its SRDF: disabled self-collision pairs and the initial configuration.
pub const DEFAULT_SRDF: &str = include_str!("../../configs/filament_kr6_r900_extruder.srdf");

/// SHA-256 (hex) of a URDF file's bytes, or of the embedded default's
/// text for `None`.
pub fn urdf_sha256(urdf: Option<&Path>) -> std::io::Result<String> {
    match urdf {
        None => Ok(crate::problem::sha256_hex(DEFAULT_URDF.as_bytes())),
        Some(p) => std::fs::read(p).map(|b| crate::problem::sha256_hex(&b)),
    }
}

impl Robot {
    /// The embedded default robot (boxes and cylinders enclosing the reference meshes).
    pub fn default_robot() -> Result<Robot, RobotError> {
        Robot::from_urdf_str(
            DEFAULT_URDF,
            Path::new("embedded:configs/filament_kr6_r900_extruder.urdf"),
            None,
            Some((
                DEFAULT_SRDF,
                Path::new("embedded:configs/filament_kr6_r900_extruder.srdf"),
            )),
            DEFAULT_TCP_LINK,
        )
    }

    /// Loads a URDF file; meshes resolve relative to its directory. The SRDF
    /// is `srdf` when given, else found beside the URDF (see [`find_srdf`]).
    pub fn from_urdf_file(urdf_path: &Path, srdf_path: Option<&Path>) -> Result<Robot, RobotError> {
        let text = std::fs::read_to_string(urdf_path).map_err(|e| RobotError::Io {
            file: urdf_path.to_path_buf(),
            reason: e.to_string(),
        })?;
        let base_dir = urdf_path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default();
        let srdf_path = match srdf_path {
            Some(p) => Some(p.to_path_buf()),
            None => srdf::find_srdf(urdf_path, &text),
        };
        let srdf_text = match &srdf_path {
            Some(p) => Some(std::fs::read_to_string(p).map_err(|e| RobotError::Io {
                file: p.clone(),
                reason: e.to_string(),
            })?),
            None => None,
        };
        Robot::from_urdf_str(
            &text,
            urdf_path,
            Some(&base_dir),
            srdf_text.as_deref().zip(srdf_path.as_deref()),
            DEFAULT_TCP_LINK,
        )
    }

    /// Loads a robot from URDF text. `mesh_dir` resolves relative mesh paths
    /// (`None`: meshes are an error, as for the embedded description).
    pub fn from_urdf_str(
        urdf_text: &str,
        urdf_label: &Path,
        mesh_dir: Option<&Path>,
        srdf: Option<(&str, &Path)>,
        tcp_link: &str,
    ) -> Result<Robot, RobotError> {
        let tree = urdf::read_tree(urdf_text, urdf_label, mesh_dir, tcp_link)?;
        let srdf = match srdf {
            Some((text, path)) => Some(srdf::read_srdf(text, path)?),
            None => None,
        };
        let mut disabled = Vec::new();
        for (i, link) in tree.links.iter().enumerate() {
            if let Some(p) = &link.parent {
                disabled.push((p.link.min(i), p.link.max(i)));
            }
        }
        let index_of = |name: &str| tree.links.iter().position(|l| l.name == name);
        let mut initial = REFERENCE_INITIAL_CONFIGURATION;
        if let Some(s) = &srdf {
            // Pairs naming links this URDF lacks (the reference SRDF lists a
            // material feeder the simple URDF does not have) are irrelevant.
            for (a, b) in &s.disabled_pairs {
                if let (Some(i), Some(j)) = (index_of(a), index_of(b)) {
                    disabled.push((i.min(j), i.max(j)));
                }
            }
            if let Some(values) = &s.initial_state {
                for (k, name) in tree.joint_names.iter().enumerate() {
                    match values.iter().find(|(n, _)| n == name) {
                        Some((_, v)) => initial[k] = *v,
                        None => {
                            return Err(RobotError::Srdf {
                                file: s.path.clone(),
                                reason: format!(
                                    "group_state `{}` gives no value for joint `{name}`",
                                    srdf::INITIAL_STATE
                                ),
                            })
                        }
                    }
                }
            }
        }
        disabled.sort_unstable();
        disabled.dedup();
        for (k, (q, lim)) in initial.iter().zip(&tree.limits).enumerate() {
            if !lim.contains(*q) {
                return Err(RobotError::field(
                    urdf_label,
                    format!("joint `{}`", tree.joint_names[k]),
                    format!(
                        "the initial configuration {q} rad is outside the limits [{}, {}]",
                        lim.lower_rad, lim.upper_rad
                    ),
                ));
            }
        }
        let ik = OpwSolver::new(&tree.links, tree.tcp_link, urdf_label)?;
        Ok(Robot {
            name: tree.name,
            source: urdf_label.to_path_buf(),
            links: tree.links,
            joint_names: tree.joint_names,
            limits: tree.limits,
            tcp_link: tree.tcp_link,
            initial_configuration: initial,
            disabled_pairs: disabled,
            ik,
        })
    }

    /// Index of the link called `name`.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Whether `q` is within every joint limit.
    pub fn within_limits(&self, q: &Configuration) -> bool {
        q.iter().zip(&self.limits).all(|(v, l)| l.contains(*v))
    }

    /// Whether the pair of links is excluded from self-collision checks.
    pub fn is_disabled_pair(&self, a: usize, b: usize) -> bool {
        self.disabled_pairs
            .binary_search(&(a.min(b), a.max(b)))
            .is_ok()
    }

    /// The link that carries the nozzle: the TCP link, or its nearest
    /// ancestor with collision shapes (the TCP frame itself has none).
    pub fn nozzle_link(&self) -> usize {
        let mut l = self.tcp_link;
        while self.links[l].collision.is_empty() {
            match &self.links[l].parent {
                Some(p) => l = p.link,
                None => return self.tcp_link,
            }
        }
        l
    }

    /// The TCP pose in the frame of [`Robot::nozzle_link`] (fixed joints
    /// between them, so any configuration gives the same answer).
    pub fn tcp_in_nozzle_link(&self) -> Isometry3<f64> {
        let poses = self.link_poses(&self.initial_configuration);
        poses[self.nozzle_link()].inverse() * poses[self.tcp_link]
    }

    /// The analytic IK solver of this arm.
    pub fn ik(&self) -> &OpwSolver {
        &self.ik
    }
}
