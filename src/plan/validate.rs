//! The independent plan validator. It re-checks a plan file against the
//! problem and the robot with nothing of the planner but forward
//! kinematics, the collision model and the stiffness checker: no sampler,
//! no IK, no search code. Every violation is reported with its index.

use std::sync::Arc;

use nalgebra::Vector3;
use serde::Serialize;

use super::file::PlanFile;
use super::MotionKind;
use crate::geometry::point_segment_distance;
use crate::geometry::{
    Certifier, CheckMethod, CollisionChecker, CollisionSettings, Contact, ElementBodies,
    ElementBodySettings, Nearest, Obstacle, MIN_SLACK_MM,
};
use crate::problem::PrintedSet;
use crate::problem::Problem;
use crate::robot::{Configuration, Robot, DOF};
use crate::sequence_file::{check_sequence, Violation};
use crate::stiffness::checker_for;
use crate::Named;

/// Tolerances of the validator.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ValidationSettings {
    /// Largest distance of an extrusion waypoint's TCP from the element's segment, metres.
    pub tcp_tolerance_m: f64,
    /// Largest deviation of the TCP orientation from the motion's first, radians.
    pub orientation_tolerance_rad: f64,
    /// Largest joint gap between one motion's last and the next motion's first configuration, radians.
    pub continuity_tolerance_rad: f64,
    /// How motions are checked: conservative advancement proves every
    /// configuration between two waypoints clear; `sampled` only checks
    /// joint steps of `max_step_m` (kept to compare against).
    pub method: CheckMethod,
    /// The sampled check's step: no robot point moves more than this per
    /// joint between two checked configurations (metres).
    pub max_step_m: f64,
    /// Required clearance (metres); `None`: the one the plan records.
    pub clearance_m: Option<f64>,
}

impl Default for ValidationSettings {
    fn default() -> Self {
        ValidationSettings {
            tcp_tolerance_m: 1e-4,
            orientation_tolerance_rad: 1e-3,
            continuity_tolerance_rad: 1e-9,
            method: CheckMethod::ConservativeAdvancement,
            max_step_m: 0.002,
            clearance_m: None,
        }
    }
}

/// One thing wrong with a plan.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum PlanViolation {
    /// A problem with the sequence (each element once, connectivity, stiffness).
    Sequence { violation: Violation },
    /// The plan is for another robot (joint names or count differ).
    Robot { message: String },
    /// The motion is not the one the sequence calls for here.
    MotionOrder {
        motion: usize,
        expected: String,
        found: String,
    },
    /// A waypoint without one value per joint, or a non-finite value.
    BadWaypoint { motion: usize, waypoint: usize },
    /// A motion with no waypoints.
    EmptyMotion { motion: usize },
    JointLimit {
        motion: usize,
        waypoint: usize,
        joint: usize,
        value_rad: f64,
    },
    /// A motion does not start where the previous one ended.
    Discontinuity { motion: usize, gap_rad: f64 },
    /// The plan does not start at the initial configuration.
    StartNotInitial { gap_rad: f64 },
    /// The plan does not end at the initial configuration.
    EndNotInitial { gap_rad: f64 },
    /// An extrusion waypoint's TCP is off the element's segment.
    OffSegment {
        motion: usize,
        waypoint: usize,
        element: usize,
        distance_m: f64,
    },
    /// The extrusion does not start at `from` or does not end at `to`.
    WrongEndpoint {
        motion: usize,
        element: usize,
        node: usize,
        distance_m: f64,
    },
    /// An approach or retreat waypoint is off the tool axis through the node.
    OffToolAxis {
        motion: usize,
        waypoint: usize,
        distance_m: f64,
    },
    /// The TCP orientation changes within approach/extrusion/retreat.
    OrientationChanged {
        motion: usize,
        waypoint: usize,
        angle_rad: f64,
    },
    /// The recorded tool orientation is not the one the joint path realises.
    OrientationMismatch { motion: usize, angle_rad: f64 },
    /// The tool axis is not in the hemisphere opposite the print direction.
    WrongHemisphere {
        motion: usize,
        element: usize,
        cos_angle: f64,
    },
    /// A configuration on the motion (a waypoint, or between two) collides.
    Collision {
        motion: usize,
        /// The waypoint, or the segment ending at it.
        waypoint: usize,
        link: String,
        with: String,
    },
    /// A configuration on the motion comes closer than the required clearance.
    TooClose {
        motion: usize,
        waypoint: usize,
        link: String,
        with: String,
        distance_mm: f64,
        required_mm: f64,
    },
}

impl std::fmt::Display for PlanViolation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use PlanViolation::*;
        match self {
            Sequence { violation } => write!(f, "sequence: {violation}"),
            Robot { message } => write!(f, "robot: {message}"),
            MotionOrder { motion, expected, found } => write!(f, "motion {motion}: expected {expected}, found {found}"),
            BadWaypoint { motion, waypoint } => write!(f, "motion {motion} waypoint {waypoint}: not {DOF} finite joint values"),
            EmptyMotion { motion } => write!(f, "motion {motion}: no waypoints"),
            JointLimit { motion, waypoint, joint, value_rad } => write!(f, "motion {motion} waypoint {waypoint}: joint {joint} at {value_rad:.4} rad is outside its limits"),
            Discontinuity { motion, gap_rad } => write!(f, "motion {motion}: starts {gap_rad:.3e} rad away from where motion {} ended", motion - 1),
            StartNotInitial { gap_rad } => write!(f, "the plan starts {gap_rad:.3e} rad away from the initial configuration"),
            EndNotInitial { gap_rad } => write!(f, "the plan ends {gap_rad:.3e} rad away from the initial configuration"),
            OffSegment { motion, waypoint, element, distance_m } => write!(f, "motion {motion} waypoint {waypoint}: TCP {:.3} mm off element {element}", distance_m * 1e3),
            WrongEndpoint { motion, element, node, distance_m } => write!(f, "motion {motion}: extrusion of element {element} misses node {node} by {:.3} mm", distance_m * 1e3),
            OffToolAxis { motion, waypoint, distance_m } => write!(f, "motion {motion} waypoint {waypoint}: TCP {:.3} mm off the tool axis", distance_m * 1e3),
            OrientationChanged { motion, waypoint, angle_rad } => write!(f, "motion {motion} waypoint {waypoint}: tool orientation turned {angle_rad:.2e} rad"),
            OrientationMismatch { motion, angle_rad } => write!(f, "motion {motion}: recorded tool orientation is {angle_rad:.2e} rad from the path's"),
            WrongHemisphere { motion, element, cos_angle } => write!(f, "motion {motion}: tool axis of element {element} points along the print direction (cos {cos_angle:.3})"),
            Collision { motion, waypoint, link, with } => write!(f, "motion {motion} waypoint {waypoint}: {link} collides with {with}"),
            TooClose { motion, waypoint, link, with, distance_mm, required_mm } => write!(f, "motion {motion} waypoint {waypoint}: {link} comes {distance_mm:.3} mm from {with}, closer than the required {required_mm} mm"),
        }
    }
}

/// Where the robot came nearest to an obstacle.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClearanceAt {
    /// Distance (mm); 60 means "at least 60" (distances are measured up to that).
    pub distance_mm: f64,
    pub motion: usize,
    /// The segment ending at this waypoint (or the waypoint itself).
    pub waypoint: usize,
    pub link: String,
    pub obstacle: String,
    /// Whether the link is part of the nozzle tip (held to 0 mm, not to the clearance).
    pub nozzle_tip: bool,
}

/// What was checked, for the report.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ValidationSummary {
    pub elements: usize,
    pub motions: usize,
    pub waypoints: usize,
    /// Configurations checked for collision (distance queries or samples).
    pub collision_checks: u64,
    /// `conservative-advancement` or `sampled`.
    pub method: String,
    /// The clearance every body but the nozzle tip had to keep (mm).
    pub required_clearance_mm: f64,
    /// The smallest clearance of any body but the nozzle tip, and where.
    pub min_clearance: Option<ClearanceAt>,
    /// The same for the nozzle tip.
    pub min_tip_clearance: Option<ClearanceAt>,
    /// The smallest clearance per motion kind (nozzle tip excluded).
    pub min_clearance_by_kind: std::collections::BTreeMap<String, ClearanceAt>,
}

/// Validates `plan` for `problem` and `robot`. `problem` and `robot` must be
/// the ones the plan names (the caller checks hashes and names).
pub fn validate_plan(
    plan: &PlanFile,
    problem: &Problem,
    robot: Arc<Robot>,
    settings: &ValidationSettings,
) -> (Vec<PlanViolation>, ValidationSummary) {
    let mut out = Vec::new();
    let m = problem.elements.len();
    let mut summary = ValidationSummary {
        elements: m,
        motions: plan.motions.len(),
        ..ValidationSummary::default()
    };

    // The sequence: each element once, start node printed, every prefix stiff.
    let mut stiffness = checker_for(problem, plan.settings.tolerance_m);
    for v in check_sequence(problem, &mut stiffness, &plan.sequence) {
        out.push(PlanViolation::Sequence { violation: v });
    }

    if robot.joint_names != plan.robot.joints {
        out.push(PlanViolation::Robot {
            message: format!(
                "the plan's joints {:?} are not the robot's {:?}",
                plan.robot.joints, robot.joint_names
            ),
        });
        return (out, summary);
    }

    let paths = waypoint_paths(plan, &robot, &mut out);
    summary.waypoints = paths.iter().map(Vec::len).sum();
    check_motion_order(plan, &mut out);
    check_continuity(&paths, &robot, settings, &mut out);
    check_extrusion_geometry(plan, problem, &paths, &robot, settings, &mut out);
    check_collisions(
        plan,
        problem,
        &paths,
        robot,
        settings,
        &mut out,
        &mut summary,
    );
    (out, summary)
}

/// Every waypoint well-formed and within the joint limits; the paths as
/// configurations (malformed waypoints left out).
fn waypoint_paths(
    plan: &PlanFile,
    robot: &Robot,
    out: &mut Vec<PlanViolation>,
) -> Vec<Vec<Configuration>> {
    let mut paths: Vec<Vec<Configuration>> = Vec::with_capacity(plan.motions.len());
    for (i, motion) in plan.motions.iter().enumerate() {
        let mut path = Vec::with_capacity(motion.path.len());
        for (w, q) in motion.path.iter().enumerate() {
            match <[f64; DOF]>::try_from(q.as_slice()) {
                Ok(q) if q.iter().all(|v| v.is_finite()) => {
                    for (j, l) in robot.limits.iter().enumerate() {
                        if !l.contains(q[j]) {
                            out.push(PlanViolation::JointLimit {
                                motion: i,
                                waypoint: w,
                                joint: j,
                                value_rad: q[j],
                            });
                        }
                    }
                    path.push(q);
                }
                _ => out.push(PlanViolation::BadWaypoint {
                    motion: i,
                    waypoint: w,
                }),
            }
        }
        if motion.path.is_empty() {
            out.push(PlanViolation::EmptyMotion { motion: i });
        }
        paths.push(path);
    }
    paths
}

/// Order: transit, then approach / extrusion / retreat / transit per element.
fn check_motion_order(plan: &PlanFile, out: &mut Vec<PlanViolation>) {
    let mut expected = vec![(MotionKind::Transit, None)];
    for s in &plan.sequence {
        for kind in [
            MotionKind::Approach,
            MotionKind::Extrusion,
            MotionKind::Retreat,
            MotionKind::Transit,
        ] {
            let element = (kind != MotionKind::Transit).then_some(s.element);
            expected.push((kind, element));
        }
    }
    let describe = |k: MotionKind, e: Option<usize>| match e {
        Some(e) => format!("{} of element {e}", k.name()),
        None => k.name().to_string(),
    };
    for i in 0..expected.len().max(plan.motions.len()) {
        let want = expected.get(i).map(|&(k, e)| describe(k, e));
        let got = plan.motions.get(i).map(|mo| describe(mo.kind, mo.element));
        if want != got {
            out.push(PlanViolation::MotionOrder {
                motion: i,
                expected: want.unwrap_or_else(|| "the end of the plan".into()),
                found: got.unwrap_or_else(|| "the end of the plan".into()),
            });
        }
    }
}

/// Continuity between motions, and the plan starting and ending at the
/// robot's initial configuration.
fn check_continuity(
    paths: &[Vec<Configuration>],
    robot: &Robot,
    settings: &ValidationSettings,
    out: &mut Vec<PlanViolation>,
) {
    let gap = |a: &Configuration, b: &Configuration| {
        (0..DOF).map(|k| (a[k] - b[k]).abs()).fold(0.0, f64::max)
    };
    let q0 = robot.initial_configuration;
    for i in 1..paths.len() {
        if let (Some(a), Some(b)) = (paths[i - 1].last(), paths[i].first()) {
            let g = gap(a, b);
            if g > settings.continuity_tolerance_rad {
                out.push(PlanViolation::Discontinuity {
                    motion: i,
                    gap_rad: g,
                });
            }
        }
    }
    if let Some(first) = paths.first().and_then(|p| p.first()) {
        let g = gap(first, &q0);
        if g > settings.continuity_tolerance_rad {
            out.push(PlanViolation::StartNotInitial { gap_rad: g });
        }
    }
    if let Some(last) = paths.last().and_then(|p| p.last()) {
        let g = gap(last, &q0);
        if g > settings.continuity_tolerance_rad {
            out.push(PlanViolation::EndNotInitial { gap_rad: g });
        }
    }
}

/// Extrusion geometry: the TCP on the element, orientation constant and
/// in the hemisphere opposite the print direction.
fn check_extrusion_geometry(
    plan: &PlanFile,
    problem: &Problem,
    paths: &[Vec<Configuration>],
    robot: &Robot,
    settings: &ValidationSettings,
    out: &mut Vec<PlanViolation>,
) {
    let m = problem.elements.len();
    let position = |n: usize| Vector3::from(problem.nodes[n].position_m);
    let direction_of = |e: usize| {
        plan.sequence
            .iter()
            .find(|s| s.element == e)
            .map(|s| (s.from, s.to))
            .filter(|&(f, t)| f < problem.nodes.len() && t < problem.nodes.len())
    };
    for (i, motion) in plan.motions.iter().enumerate() {
        if motion.kind == MotionKind::Transit {
            continue;
        }
        let Some(e) = motion.element.filter(|&e| e < m) else {
            continue;
        };
        let Some((from, to)) = direction_of(e) else {
            continue;
        };
        let path = &paths[i];
        let Some(first) = path.first() else { continue };
        let (p1, p2) = (position(from), position(to));
        let reference = robot.tcp_pose(first).rotation;
        if let Some(declared) = motion.tool_orientation.and_then(|q| q.rotation()) {
            let a = declared.angle_to(&reference);
            if a > settings.orientation_tolerance_rad {
                out.push(PlanViolation::OrientationMismatch {
                    motion: i,
                    angle_rad: a,
                });
            }
        }
        let axis = reference * Vector3::z();
        if motion.kind == MotionKind::Extrusion {
            let d = (p2 - p1).normalize();
            let c = axis.dot(&d);
            if c > 1e-9 {
                out.push(PlanViolation::WrongHemisphere {
                    motion: i,
                    element: e,
                    cos_angle: c,
                });
            }
        }
        for (w, q) in path.iter().enumerate() {
            let pose = robot.tcp_pose(q);
            let a = pose.rotation.angle_to(&reference);
            if a > settings.orientation_tolerance_rad {
                out.push(PlanViolation::OrientationChanged {
                    motion: i,
                    waypoint: w,
                    angle_rad: a,
                });
            }
            let p = pose.translation.vector;
            match motion.kind {
                MotionKind::Extrusion => {
                    let d = point_segment_distance(&p, &p1, &p2);
                    if d > settings.tcp_tolerance_m {
                        out.push(PlanViolation::OffSegment {
                            motion: i,
                            waypoint: w,
                            element: e,
                            distance_m: d,
                        });
                    }
                }
                MotionKind::Approach | MotionKind::Retreat => {
                    let node = if motion.kind == MotionKind::Approach {
                        p1
                    } else {
                        p2
                    };
                    let r = p - node;
                    let d = (r - axis * r.dot(&axis)).norm();
                    if d > settings.tcp_tolerance_m {
                        out.push(PlanViolation::OffToolAxis {
                            motion: i,
                            waypoint: w,
                            distance_m: d,
                        });
                    }
                }
                MotionKind::Transit => {}
            }
        }
        if motion.kind == MotionKind::Extrusion {
            for (node, q) in [(from, path.first()), (to, path.last())] {
                let q = q.expect("non-empty");
                let d = (robot.tcp_pose(q).translation.vector - position(node)).norm();
                if d > settings.tcp_tolerance_m {
                    out.push(PlanViolation::WrongEndpoint {
                        motion: i,
                        element: e,
                        node,
                        distance_m: d,
                    });
                }
            }
        }
    }
}

/// Collisions: every configuration and the motion between consecutive
/// ones, against exactly the elements printed at that time (an element
/// counts as printed once its extrusion motion is over), with the
/// clearance met and where it was smallest.
fn check_collisions(
    plan: &PlanFile,
    problem: &Problem,
    paths: &[Vec<Configuration>],
    robot: Arc<Robot>,
    settings: &ValidationSettings,
    out: &mut Vec<PlanViolation>,
    summary: &mut ValidationSummary,
) {
    let bodies = ElementBodies::new(
        problem,
        ElementBodySettings {
            diameter_m: plan.settings.element_diameter_m,
            shrink_m: plan.settings.element_shrink_m,
        },
    );
    let clearance_m = settings.clearance_m.unwrap_or(plan.settings.clearance_m);
    let checker = match CollisionChecker::new(
        robot.clone(),
        Arc::new(bodies),
        CollisionSettings {
            floor_z_m: plan.settings.floor_z_m,
            max_step_m: settings.max_step_m,
            method: settings.method,
            clearance_m,
            tip_zone_m: plan.settings.tip_zone_m,
            min_slack_mm: MIN_SLACK_MM,
            // Every body measured: the clearances reported are exact.
            link_hulls_first: false,
        },
    ) {
        Ok(c) => c,
        Err(e) => {
            out.push(PlanViolation::Robot {
                message: format!("cannot build its collision model: {e}"),
            });
            return;
        }
    };
    summary.method = settings.method.name().into();
    summary.required_clearance_mm = clearance_m * 1e3;
    let name = |c: &Contact| -> (String, String) {
        let link = robot.links[c.link].name.clone();
        let with = match c.obstacle {
            Obstacle::Element(e) => format!("element {e}"),
            Obstacle::Floor => "the floor".into(),
            Obstacle::Link(l) => format!("link {}", robot.links[l].name),
        };
        (link, with)
    };
    let m = problem.elements.len();
    let mut printed = PrintedSet::empty(m);
    for (i, motion) in plan.motions.iter().enumerate() {
        let path = &paths[i];
        // Where the motion breaks the clearance: waypoint (or the segment
        // ending there), what, and how near when measured.
        let mut hits: Vec<(usize, Contact, Option<Nearest>)> = Vec::new();
        match settings.method {
            CheckMethod::Sampled => {
                for (w, q) in path.iter().enumerate() {
                    let hit = if w == 0 {
                        summary.collision_checks += 1;
                        checker.collision(q, &printed)
                    } else {
                        summary.collision_checks += checker.steps(&path[w - 1], q) as u64;
                        checker.segment_collision(&path[w - 1], q, &printed)
                    };
                    if let Some(c) = hit {
                        hits.push((w, c, None));
                    }
                }
            }
            CheckMethod::ConservativeAdvancement => {
                // One proof along the motion, its budgets carried from
                // waypoint to waypoint; after a contact it starts again from
                // the waypoint before the next segment, so every segment is
                // still checked.
                let mut fold = |start: usize, c: Certifier| {
                    summary.collision_checks += c.clearance.steps as u64;
                    for (position, n) in c.clearance.nearest.iter().chain(&c.clearance.nearest_tip)
                    {
                        let waypoint = start + position.ceil() as usize;
                        note_clearance(summary, motion.kind, i, waypoint, n, &name);
                    }
                };
                let mut proof: Option<(usize, Certifier)> = None;
                for (w, q) in path.iter().enumerate() {
                    let step = if let Some((_, c)) = proof.as_mut() {
                        c.advance(q).map_err(|(_, n)| n)
                    } else {
                        let from = w.saturating_sub(1);
                        match Certifier::start(&checker, &path[from], &printed) {
                            Err(n) => Err(n),
                            Ok(mut c) => {
                                let r = if w == 0 {
                                    Ok(())
                                } else {
                                    c.advance(q).map_err(|(_, n)| n)
                                };
                                proof = Some((from, c));
                                r
                            }
                        }
                    };
                    if let Err(n) = step {
                        if let Some((start, c)) = proof.take() {
                            fold(start, c);
                        }
                        hits.push((w, n.contact, Some(n)));
                    }
                }
                if let Some((start, c)) = proof.take() {
                    fold(start, c);
                }
            }
        }
        for (w, c, nearest) in hits {
            let (link, with) = name(&c);
            out.push(match nearest {
                Some(n) if n.distance_mm >= MIN_SLACK_MM => PlanViolation::TooClose {
                    motion: i,
                    waypoint: w,
                    link,
                    with,
                    distance_mm: n.distance_mm as f64,
                    required_mm: n.required_mm as f64,
                },
                _ => PlanViolation::Collision {
                    motion: i,
                    waypoint: w,
                    link,
                    with,
                },
            });
        }
        if motion.kind == MotionKind::Extrusion {
            if let Some(e) = motion.element.filter(|&e| e < m) {
                printed.insert(e);
            }
        }
    }
}

/// Keeps the smallest clearance overall, per motion kind, and of the tip.
fn note_clearance(
    summary: &mut ValidationSummary,
    kind: MotionKind,
    motion: usize,
    waypoint: usize,
    n: &Nearest,
    name: &dyn Fn(&Contact) -> (String, String),
) {
    let nozzle_tip = n.tip;
    let (link, obstacle) = name(&n.contact);
    let at = ClearanceAt {
        distance_mm: n.distance_mm as f64,
        motion,
        waypoint,
        link,
        obstacle,
        nozzle_tip,
    };
    let closer =
        |slot: &Option<ClearanceAt>| slot.as_ref().is_none_or(|s| at.distance_mm < s.distance_mm);
    if nozzle_tip {
        if closer(&summary.min_tip_clearance) {
            summary.min_tip_clearance = Some(at);
        }
        return;
    }
    if closer(&summary.min_clearance) {
        summary.min_clearance = Some(at.clone());
    }
    let slot = summary.min_clearance_by_kind.entry(kind.name().to_string());
    match slot {
        std::collections::btree_map::Entry::Vacant(v) => {
            v.insert(at);
        }
        std::collections::btree_map::Entry::Occupied(mut o) => {
            if at.distance_mm < o.get().distance_mm {
                o.insert(at);
            }
        }
    }
}
