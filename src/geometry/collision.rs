//! Configuration and swept-motion collision checks: robot vs printed
//! elements (broad phase through the elements' BVH, exact narrow phase
//! after), vs the floor, and vs itself.

mod tool_blocked;
mod tool_violation;

pub use tool_blocked::{ToolPose, ToolSolids};

use std::cell::RefCell;
use std::sync::Arc;

use nalgebra::Isometry3;
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::math::Pose;
use parry3d::math::Vector;
use parry3d::query::details::{
    intersection_test_support_map_support_map,
    intersection_test_support_map_support_map_with_params,
};
use parry3d::query::gjk::VoronoiSimplex;
use parry3d::shape::Capsule;

use super::clearance::PLANNER_MIN_SLACK_MM;
use super::convert;
use super::element_bodies::ElementBodies;
use super::robot_bodies::{Body, BodyShape, RobotBodies, SelfPairGroup};
use super::segment_distance::segment_segment_distance_sq;
use crate::problem::PrintedSet;
use crate::robot::{Configuration, Robot, RobotError, DOF};

/// What the robot touched.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Obstacle {
    Element(usize),
    Floor,
    /// Another link of the robot (index into [`Robot::links`]).
    Link(usize),
}

/// A collision: which link hit what.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Contact {
    pub link: usize,
    pub obstacle: Obstacle,
}

/// Settings of the collision model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CollisionSettings {
    /// Height of the floor plane in metres. Default −2 mm, as in the
    /// reference: with the floor at 0 the nozzle tip would touch it at every
    /// ground node.
    pub floor_z_m: f64,
    /// Swept motions are checked at joint steps that move no robot point
    /// more than this per joint (metres): the per-joint resolution is this
    /// over the joint's lever (see [`CollisionChecker::resolution_rad`]).
    /// Default 2 mm: 0.0015 rad at a1 and 0.009 rad at a6 for the embedded
    /// KR6 R900 with the extruder.
    /// Only for [`CheckMethod::Sampled`].
    pub max_step_m: f64,
    /// How motions between configurations are checked.
    pub method: CheckMethod,
    /// Every body must stay at least this far from every obstacle (metres),
    /// except the nozzle tip's bodies, which must only not touch.
    pub clearance_m: f64,
    /// The nozzle tip: bodies of the nozzle link lying wholly within this
    /// distance of the TCP (metres). Default 1 cm, the length element bodies
    /// are shortened by at each node.
    pub tip_zone_m: f64,
    /// A slack (distance minus the required clearance) below this is a
    /// contact, millimetres: [`PLANNER_MIN_SLACK_MM`] when planning,
    /// [`super::MIN_SLACK_MM`] when validating.
    pub min_slack_mm: f32,
    /// Whether a proof of a motion measures a link's hull before its
    /// bodies (see [`super::robot_bodies::LinkGroup`]). The same verdicts
    /// either way, and faster with; but a body renewed from its link's
    /// hull is not measured itself, so the nearest obstacles a proof
    /// reports are lower bounds there. The validator, which reports them,
    /// measures every body.
    pub link_hulls_first: bool,
}

/// How a motion between two configurations is checked.
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    serde::Serialize,
    serde::Deserialize,
    strum::IntoStaticStr,
    strum::VariantNames,
    strum::EnumString,
)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case")]
pub enum CheckMethod {
    /// Conservative advancement: every configuration of the motion is
    /// proven clear, not only the checked ones.
    ConservativeAdvancement,
    /// Configurations at joint steps of `max_step_m` per joint lever; what
    /// lies between them is not checked (kept for comparison).
    Sampled,
}

/// How much coarser than the sampled resolution the quick test of
/// [`CollisionChecker::quick_segment_collision`] samples: 8 mm per joint
/// lever by default. Measured on klein_bottle and bunny_full_quad (one
/// thread): transit time −43 % and −28 % against the sampled resolution;
/// the proofs that then fail (a bar missed between samples) send 1.6 %
/// and 2.5 % of transits to the proven fallback.
pub const QUICK_STEP_FACTOR: usize = 4;

/// The default required clearance (metres).
pub const DEFAULT_CLEARANCE_M: f64 = 0.0;

impl Default for CollisionSettings {
    fn default() -> Self {
        CollisionSettings {
            floor_z_m: -0.002,
            max_step_m: 0.002,
            method: CheckMethod::ConservativeAdvancement,
            clearance_m: DEFAULT_CLEARANCE_M,
            tip_zone_m: 0.01,
            min_slack_mm: PLANNER_MIN_SLACK_MM,
            link_hulls_first: true,
        }
    }
}

/// The collision model of one robot and one structure, built once.
#[derive(Clone)]
pub struct CollisionChecker {
    robot: Arc<Robot>,
    bodies: RobotBodies,
    elements: Arc<ElementBodies>,
    settings: CollisionSettings,
    resolution_rad: [f64; DOF],
    /// Per body, per joint: the bound on how far a point of it moves per radian (mm).
    levers_mm: Vec<[f32; DOF]>,
    /// Per self-pair group, per joint: the bound on how fast its two links
    /// close in per radian (mm).
    group_levers_mm: Vec<[f32; DOF]>,
    /// For rates measured at a segment's start (tighter than the levers).
    joint_axes: Option<super::motion_bound::JointAxes>,
    /// Per body: the clearance it must keep (mm); 0 for the nozzle tip.
    required_mm: Vec<f32>,
    /// Per body: part of the nozzle tip.
    tip: Vec<bool>,
    /// The bodies rigid with the TCP (on its link or joined to it by fixed
    /// joints only), each with its pose in the TCP frame (m).
    tool_bodies: Vec<(usize, Isometry3<f64>)>,
}

/// How far (mm) below the floor [`CollisionChecker::tool_in_floor`] wants a
/// body placed from the TCP pose before it answers for every
/// configuration: far more than IK's error (10⁻⁶ mm) and f32's round-off
/// at a metre (10⁻⁴ mm), so that the configuration's own check, at its own
/// link poses, finds it below the floor too.
const TOOL_FLOOR_MARGIN_MM: f32 = 0.05;

/// The same margin for the blocking proof's own tool test
/// ([`CollisionChecker::tool_contact_along_within`]): still 50× f32's
/// round-off at a metre. The search keeps the wider one above (a narrower
/// one stops other branches early and changes which contacts it learns
/// from, so plans would change); the proof needs the narrow one: with
/// 0.05 mm, tool orientations that graze the floor or a bar by less than
/// that looked free to it, and it could prove nothing there.
pub(crate) const PROOF_MARGIN_MM: f32 = 0.005;

/// The joint step for joints that move no body (rad).
const MAX_RESOLUTION_RAD: f64 = 0.05;

#[derive(Default)]
struct Scratch {
    links: Vec<Isometry3<f64>>,
    poses: Vec<Pose>,
    aabbs: Vec<Aabb>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
    /// The printed elements near one link.
    static NEAR_ELEMENTS: RefCell<Vec<usize>> = const { RefCell::new(Vec::new()) };
}

/// One robot body placed, with what every bar test against it reuses.
struct BodyProbe<'a> {
    body: &'a Body,
    pose: &'a Pose,
    aabb: &'a Aabb,
    centre: parry3d::math::Vector,
    radius: f32,
    inverse: Pose,
}

impl<'a> BodyProbe<'a> {
    fn new(body: &'a Body, pose: &'a Pose, aabb: &'a Aabb) -> Self {
        let (centre, radius) = body.bounding_sphere(pose);
        BodyProbe {
            body,
            pose,
            aabb,
            centre,
            radius,
            inverse: pose.inverse(),
        }
    }
}

/// Whether a world-frame capsule and a body capsule at `pose` overlap.
fn capsules_touch(body: &Capsule, pose: &Pose, other: &Capsule) -> bool {
    let w = body.transform_by(pose);
    let r = w.radius + other.radius;
    segment_segment_distance_sq(w.segment.a, w.segment.b, other.segment.a, other.segment.b) <= r * r
}

/// The interior steps 1..n of a motion cut into `n` steps, coarse to fine:
/// each step once, those at the largest power-of-two stride first.
fn coarse_to_fine(n: usize) -> impl Iterator<Item = usize> {
    let top = n.next_power_of_two();
    std::iter::successors(Some(top), |s| (*s > 1).then_some(s / 2))
        .flat_map(move |stride| (stride..n).step_by(2 * stride))
}

/// How much larger than a link's bounds the box is whose bars
/// [`StepCache`] keeps (mm): SAMPLEEXTRUSION's waypoints are 1 mm apart, so
/// the nozzle stays inside for several of them. Measured on the duck (see
/// the commit): 4 mm beat 8 and 16.
const STEP_BOX_MARGIN_MM: f32 = 4.0;

/// The relative and absolute (mm) margin taken off a GJK distance before
/// [`StepCache`] counts on it: GJK stops within about 10⁻³ of the distance.
const SELF_GAP_TOLERANCE: f32 = 1e-2;

/// From which step of a motion [`StepCache`] measures self-pair distances.
const SELF_GAP_FROM_STEP: usize = 3;

/// What consecutive collision checks of one motion in small steps reuse
/// ([`CollisionChecker::collision_stepped`]): per link, every bar near a
/// box a little larger than the link's bounds, so that one BVH query serves
/// while the link stays inside it. It changes no answer: the bars are a
/// superset of the BVH query's, in the same tree order (a depth-first walk
/// of one tree), and a bar outside the link's bounds fails the bounds test
/// that follows. One cache serves one checker; it holds no printed set.
///
/// It also keeps, per self-pair group, a configuration at which the
/// group's bodies were a known distance apart: while the joints have moved
/// too little since for the group's levers to close that gap, the group
/// cannot touch and is not tested again (the same answer, without GJK).
#[derive(Default)]
pub struct StepCache {
    /// Per body (or link, by its first body): a box grown around its
    /// bounds at some step, and every bar overlapping it. Any bounds inside
    /// the box may use its bars.
    near: Vec<Option<(Aabb, Vec<usize>)>>,
    /// Per self-pair group: where it was last tested, and a lower bound on
    /// its pairs' distances there (mm).
    self_clear: Vec<Option<(Configuration, f32)>>,
    /// Configurations checked so far with this cache.
    steps: usize,
}

impl StepCache {
    /// Every bar whose bounds overlap a box around `bound` (the bounds of
    /// body `slot`, or of the link whose bodies start there), in BVH order.
    fn near(
        &mut self,
        slot: usize,
        n_bodies: usize,
        bound: &Aabb,
        elements: &ElementBodies,
    ) -> &[usize] {
        if self.near.len() < n_bodies {
            self.near.resize(n_bodies, None);
        }
        let slot = &mut self.near[slot];
        if !slot
            .as_ref()
            .is_some_and(|(grown, _)| grown.contains(bound))
        {
            let grown = bound.loosened(STEP_BOX_MARGIN_MM);
            let mut bars = match slot.take() {
                Some((_, mut v)) => {
                    v.clear();
                    v
                }
                None => Vec::new(),
            };
            elements.any_overlapping(&grown, |e| {
                bars.push(e);
                false
            });
            *slot = Some((grown, bars));
        }
        &slot.as_ref().expect("just filled").1
    }
}

impl CollisionChecker {
    pub fn new(
        robot: Arc<Robot>,
        elements: Arc<ElementBodies>,
        settings: CollisionSettings,
    ) -> Result<Self, RobotError> {
        let bodies = RobotBodies::new(&robot)?;
        let levers = bodies.joint_levers_m(&robot);
        let resolution_rad = levers.map(|l| {
            if l > 0.0 {
                settings.max_step_m / l
            } else {
                MAX_RESOLUTION_RAD
            }
        });
        let levers_mm = bodies.body_levers_mm(&robot);
        let group_levers_mm = bodies.group_levers_mm(&robot, &levers_mm);
        let joint_axes = super::motion_bound::JointAxes::new(&robot, &bodies);
        let tip = bodies.tip_bodies(&robot, settings.tip_zone_m);
        let tool_bodies = tool_bodies(&robot, &bodies);
        let required_mm = tip
            .iter()
            .map(|&is_tip| {
                if is_tip {
                    0.0
                } else {
                    convert::length(settings.clearance_m)
                }
            })
            .collect();
        Ok(CollisionChecker {
            robot,
            bodies,
            elements,
            settings,
            resolution_rad,
            levers_mm,
            group_levers_mm,
            joint_axes,
            required_mm,
            tip,
            tool_bodies,
        })
    }

    /// Whether, with the TCP at `tcp` (world), a body rigid with the TCP
    /// lies below the floor (by more than [`TOOL_FLOOR_MARGIN_MM`]): then
    /// every configuration that puts the TCP there meets the floor, and
    /// [`Self::collision`] says so (the floor is its first test), whatever
    /// the IK branch. One test for a tool orientation instead of one
    /// configuration check per branch: for a bar on the floor most
    /// orientations put the extruder in it. Always `false` with a
    /// clearance, where the nearest obstacle, not the floor first, is the
    /// contact.
    pub fn tool_in_floor(&self, tcp: &Isometry3<f64>) -> bool {
        self.tool_in_floor_within(tcp, TOOL_FLOOR_MARGIN_MM)
    }

    /// [`Self::tool_in_floor`] with the floor lowered by `margin_mm`.
    pub(crate) fn tool_in_floor_within(&self, tcp: &Isometry3<f64>, margin_mm: f32) -> bool {
        if self.settings.clearance_m > 0.0 {
            return false;
        }
        (0..self.tool_bodies.len()).any(|k| self.place_tool_body(k, tcp, margin_mm).2)
    }

    /// Tool body `k` (of `tool_bodies`) placed from the TCP pose: its body
    /// index, its pose, and whether it lies below the floor by more than
    /// `margin_mm`.
    fn place_tool_body(
        &self,
        k: usize,
        tcp: &Isometry3<f64>,
        margin_mm: f32,
    ) -> (usize, Pose, bool) {
        let (i, in_tcp) = &self.tool_bodies[k];
        let floor = convert::length(self.settings.floor_z_m) - margin_mm;
        let pose = convert::pose(&(tcp * in_tcp));
        let below = self.bodies.bodies[*i].min_z(&pose, floor) <= floor;
        (*i, pose, below)
    }

    /// The first of the TCP poses `tcps` (an extrusion's waypoints) at
    /// which a body rigid with the TCP meets the floor or a printed
    /// element (those of `printed`, and from waypoint `after_from` on
    /// those of `after`, which holds `printed`), with what it meets. Every configuration that
    /// puts the TCP there meets it too, whatever the IK branch: each pose
    /// of one tool orientation is tested once instead of once per branch.
    /// The test is strict by [`TOOL_FLOOR_MARGIN_MM`] (bars thinned, the
    /// floor lowered by it) so that a configuration's own check, at its
    /// own link poses, finds the contact too. Always `None` with a
    /// clearance, as [`Self::tool_in_floor`].
    pub fn tool_contact_along(
        &self,
        tcps: &[Isometry3<f64>],
        printed: &PrintedSet,
        after: &PrintedSet,
        after_from: usize,
    ) -> Option<(usize, Contact)> {
        self.tool_contact_along_within(tcps, printed, after, after_from, TOOL_FLOOR_MARGIN_MM)
    }

    /// [`Self::tool_contact_along`] with bars thinned and the floor lowered
    /// by `margin_mm` instead.
    pub(crate) fn tool_contact_along_within(
        &self,
        tcps: &[Isometry3<f64>],
        printed: &PrintedSet,
        after: &PrintedSet,
        after_from: usize,
        margin_mm: f32,
    ) -> Option<(usize, Contact)> {
        if self.settings.clearance_m > 0.0 {
            return None;
        }
        debug_assert!(printed.iter().all(|e| after.contains(e)));
        let bodies = &self.bodies.bodies;
        let tool = self.tool_bodies.len();
        if tool == 0 {
            return None;
        }
        // Every tool body placed at every pose, up to the first pose that
        // puts one below the floor: reported there, unless a bar is met at
        // an earlier pose (at one pose the floor comes first).
        let mut placed: Vec<(usize, Pose, Aabb)> = Vec::with_capacity(tool * tcps.len());
        let mut floor = None;
        'poses: for (j, tcp) in tcps.iter().enumerate() {
            for k in 0..tool {
                let (i, pose, below) = self.place_tool_body(k, tcp, margin_mm);
                let b = &bodies[i];
                if below {
                    let contact = Contact {
                        link: b.link,
                        obstacle: Obstacle::Floor,
                    };
                    floor = Some((j, contact));
                    placed.truncate(j * tool);
                    break 'poses;
                }
                placed.push((i, pose, b.aabb(&pose)));
            }
        }
        let poses = placed.len() / tool;
        if poses == 0 || after.is_empty() {
            return floor;
        }
        // Per tool body, the bars (obstacles somewhere along: `after` holds
        // `printed`) whose bounds meet the body's at some pose: one BVH
        // query for the whole sweep, each bar tested only where the body's
        // own bounds at a pose meet it (as the contact test does first).
        // The bars keep the BVH's order, so the first bar met is the same.
        let swept: Vec<Aabb> = (0..tool)
            .map(|k| (1..poses).fold(placed[k].2, |a, j| a.merged(&placed[j * tool + k].2)))
            .collect();
        let all = swept.iter().skip(1).fold(swept[0], |a, b| a.merged(b));
        let mut near: Vec<Vec<usize>> = vec![Vec::new(); tool];
        self.elements.any_overlapping(&all, |e| {
            if after.contains(e) {
                let bounds = &self.elements.bounds[e];
                for (list, sweep) in near.iter_mut().zip(&swept) {
                    if bounds.intersects(sweep) {
                        list.push(e);
                    }
                }
            }
            false
        });
        for j in 0..poses {
            let obstacles = if j >= after_from { after } else { printed };
            if obstacles.is_empty() {
                continue;
            }
            for (k, bars) in near.iter().enumerate() {
                let (i, pose, aabb) = &placed[j * tool + k];
                let b = &bodies[*i];
                let mut probe = None;
                let hit = bars.iter().copied().find(|&e| {
                    obstacles.contains(e)
                        && self.elements.bounds[e].intersects(aabb)
                        && self.probe_touches_thinned(
                            probe.get_or_insert_with(|| BodyProbe::new(b, pose, aabb)),
                            e,
                            margin_mm,
                        )
                });
                if let Some(e) = hit {
                    let contact = Contact {
                        link: b.link,
                        obstacle: Obstacle::Element(e),
                    };
                    return Some((j, contact));
                }
            }
        }
        floor
    }

    /// Per body, per joint: how far a point of the body can move per radian (mm).
    pub fn levers_mm(&self) -> &[[f32; DOF]] {
        &self.levers_mm
    }

    /// Per self-pair group (see [`RobotBodies::self_groups`]), per joint:
    /// how fast its two links can close in on each other per radian (mm).
    pub fn group_levers_mm(&self) -> &[[f32; DOF]] {
        &self.group_levers_mm
    }

    /// Per body, how fast (mm per unit of the parameter) any of its points
    /// can move along the straight segment from the configuration whose
    /// link poses are `links` by `dq_rad`: the configuration-free levers,
    /// tightened by the joint axes' positions at the start where the robot
    /// is a serial chain (see [`super::motion_bound`]).
    pub fn body_rates_mm(
        &self,
        links: &[nalgebra::Isometry3<f64>],
        dq_rad: &[f64; DOF],
        out: &mut Vec<f32>,
    ) {
        match &self.joint_axes {
            Some(axes) => axes.body_rates_mm(links, dq_rad, &self.levers_mm, out),
            None => {
                out.clear();
                out.extend(
                    self.levers_mm
                        .iter()
                        .map(|l| (0..DOF).map(|k| l[k] * dq_rad[k].abs() as f32).sum::<f32>()),
                );
            }
        }
    }

    /// [`super::motion_bound::JointAxes::body_rate_within_mm`] for body
    /// `i`; `None` for a robot without one revolute joint per index.
    pub fn body_rate_within_mm(
        &self,
        i: usize,
        links: &[nalgebra::Isometry3<f64>],
        dq_rad: &[f64; DOF],
    ) -> Option<(f64, f64)> {
        self.joint_axes
            .as_ref()
            .map(|a| a.body_rate_within_mm(i, links, dq_rad, &self.levers_mm[i]))
    }

    /// Whether body `i` is part of the nozzle tip.
    pub fn is_tip(&self, i: usize) -> bool {
        self.tip[i]
    }

    /// The clearance body `i` must keep (mm): 0 for the nozzle tip.
    pub fn required_mm(&self, i: usize) -> f32 {
        self.required_mm[i]
    }

    pub fn robot(&self) -> &Arc<Robot> {
        &self.robot
    }

    pub fn elements(&self) -> &Arc<ElementBodies> {
        &self.elements
    }

    /// Joint-space step per joint at which swept motions are checked (rad):
    /// `max_step_m` over the joint's lever (the largest distance of any body
    /// beyond it from its axis, see [`RobotBodies::joint_levers_m`]).
    pub fn resolution_rad(&self) -> &[f64; DOF] {
        &self.resolution_rad
    }

    pub fn settings(&self) -> &CollisionSettings {
        &self.settings
    }

    pub fn bodies(&self) -> &RobotBodies {
        &self.bodies
    }

    /// The first collision of the robot at `q` with the elements in
    /// `printed`, the floor or itself; `None` when `q` is collision-free.
    /// Joint limits are not checked here.
    pub fn collision(&self, q: &Configuration, printed: &PrintedSet) -> Option<Contact> {
        if self.settings.clearance_m > 0.0 {
            // Touching is not enough to fail: nearer than the clearance is.
            return self
                .nearest(q, printed)
                .filter(|n| n.distance_mm - n.required_mm < self.settings.min_slack_mm)
                .map(|n| n.contact);
        }
        SCRATCH.with(|s| {
            let mut s = s.borrow_mut();
            self.place_bodies(q, &mut s);
            self.collision_at(&s.poses, &s.aabbs, printed, None)
        })
    }

    /// [`Self::collision`] for one of a run of nearby configurations (a
    /// motion in small steps): the same answer, with the BVH queries of the
    /// earlier steps in `cache` reused.
    pub fn collision_stepped(
        &self,
        q: &Configuration,
        printed: &PrintedSet,
        cache: &mut StepCache,
    ) -> Option<Contact> {
        if self.settings.clearance_m > 0.0 {
            return self.collision(q, printed);
        }
        SCRATCH.with(|s| {
            let mut s = s.borrow_mut();
            self.place_bodies(q, &mut s);
            self.collision_at(&s.poses, &s.aabbs, printed, Some((q, cache)))
        })
    }

    /// Whether some self pair may touch at `q`: `false` when every group is
    /// either proven apart by the distance it kept since its last test
    /// (`cache`) or tested clear now (and its distance kept for the next
    /// steps). A pair touches only if `true`; the caller then looks for the
    /// first contact in pair order, as without the cache.
    fn self_pairs_may_touch(
        &self,
        q: &Configuration,
        poses: &[Pose],
        aabbs: &[Aabb],
        cache: &mut StepCache,
    ) -> bool {
        let groups = &self.bodies.self_groups;
        if cache.self_clear.len() < groups.len() {
            cache.self_clear.resize(groups.len(), None);
        }
        let bodies = &self.bodies.bodies;
        // Most branches stop within their first few waypoints: a distance
        // costs more than a touch test and pays only over later steps.
        let measure = cache.steps >= SELF_GAP_FROM_STEP;
        cache.steps += 1;
        for ((g, lever), kept) in groups
            .iter()
            .zip(&self.group_levers_mm)
            .zip(cache.self_clear.iter_mut())
        {
            if let Some((at, gap_mm)) = kept {
                let closed_mm: f32 = (0..DOF)
                    .map(|k| lever[k] * (q[k] - at[k]).abs() as f32)
                    .sum();
                if closed_mm < *gap_mm {
                    continue;
                }
            }
            // A gap along a separating axis is a lower bound as it is.
            if let Some(apart_mm) = self.stand_ins_apart_mm(g, poses, None) {
                *kept = Some((*q, if measure { apart_mm } else { 0.0 }));
                continue;
            }
            let mut gap_mm = f32::INFINITY;
            for &(i, j) in &g.pairs {
                let d_mm = if !aabbs[i].intersects(&aabbs[j]) {
                    super::clearance::aabb_gap_mm(&aabbs[i], &aabbs[j])
                } else if self.pair_touches(i, j, poses) {
                    return true;
                } else if !measure {
                    0.0
                } else {
                    super::clearance::body_body_mm(&bodies[i], &poses[i], &bodies[j], &poses[j])
                };
                gap_mm = gap_mm.min(d_mm);
            }
            // GJK's distance converges from above: a margin keeps the bound below it.
            *kept = Some((*q, gap_mm * (1.0 - SELF_GAP_TOLERANCE) - SELF_GAP_TOLERANCE));
        }
        false
    }

    /// Whether self pair `i`–`j` touches at `poses`, bounds aside.
    ///
    /// The axis that last separated the pair is tried first: along a
    /// motion the pair's relative pose changes little, so that axis usually
    /// still separates, a proof of two support points against GJK's dozen.
    /// It only decides "apart", by more than round-off (a separating axis
    /// is exact), where GJK would say the same; otherwise GJK decides,
    /// started cold, and its new axis is kept. Started from the kept axis,
    /// GJK answered pairs that skim contact differently from a cold start,
    /// so an outcome depended on which thread had evaluated what before:
    /// two `--threads 2` runs of the knot planned differently
    /// (`tests/evaluation_history.rs`).
    fn pair_touches(&self, i: usize, j: usize, poses: &[Pose]) -> bool {
        let bodies = &self.bodies.bodies;
        match (&bodies[i].shape, &bodies[j].shape) {
            (BodyShape::Capsule(ca), BodyShape::Capsule(cb)) => {
                capsules_touch(ca, &poses[i], &cb.transform_by(&poses[j]))
            }
            _ => {
                let pos12 = poses[i].inv_mul(&poses[j]);
                let (a, b) = (bodies[i].support_map(), bodies[j].support_map());
                super::separating_axes::with_axis(i, j, self.bodies.axis_slots(), |axis| {
                    if *axis != Vector::ZERO
                        && super::separating_axes::separates(&pos12, a, b, *axis)
                    {
                        return false;
                    }
                    let (touch, found) = intersection_test_support_map_support_map_with_params(
                        &pos12,
                        a,
                        b,
                        &mut VoronoiSimplex::new(),
                        None,
                    );
                    if !touch {
                        *axis = found;
                    }
                    touch
                })
            }
        }
    }

    /// Every body's pose and bounds at `q`, into `s`.
    fn place_bodies(&self, q: &Configuration, s: &mut Scratch) {
        let Scratch {
            links,
            poses,
            aabbs,
        } = s;
        self.robot.link_poses_into(q, links);
        poses.clear();
        aabbs.clear();
        for b in &self.bodies.bodies {
            let pose = convert::pose(&(links[b.link] * b.origin));
            aabbs.push(b.aabb(&pose));
            poses.push(pose);
        }
    }

    fn collision_at(
        &self,
        poses: &[Pose],
        aabbs: &[Aabb],
        printed: &PrintedSet,
        stepped: Option<(&Configuration, &mut StepCache)>,
    ) -> Option<Contact> {
        if let Some(c) = self.floor_contact(poses) {
            return Some(c);
        }
        let mut cache = None;
        let may_touch = match stepped {
            Some((q, c)) => {
                let may = self.self_pairs_may_touch(q, poses, aabbs, c);
                cache = Some(c);
                may
            }
            None => true,
        };
        if may_touch {
            if let Some(c) = self.self_contact(poses, aabbs) {
                return Some(c);
            }
        }
        self.element_contact(poses, aabbs, printed, cache)
    }

    /// The first moving body below the floor.
    fn floor_contact(&self, poses: &[Pose]) -> Option<Contact> {
        let floor = convert::length(self.settings.floor_z_m);
        let bodies = &self.bodies.bodies;
        // A link whose hull is above the floor has no body below it.
        let margin = super::certifier::HULL_ROUND_OFF_MM;
        self.bodies
            .link_groups
            .iter()
            .filter(|g| {
                g.hull.as_ref().is_none_or(|h| {
                    h.is_static || h.min_z(&poses[g.bodies.start], floor + margin) <= floor + margin
                })
            })
            .flat_map(|g| g.bodies.clone())
            .find(|&i| !bodies[i].is_static && bodies[i].min_z(&poses[i], floor) <= floor)
            .map(|i| Contact {
                link: bodies[i].link,
                obstacle: Obstacle::Floor,
            })
    }

    /// The first checked self pair that touches, in pair order.
    fn self_contact(&self, poses: &[Pose], aabbs: &[Aabb]) -> Option<Contact> {
        let bodies = &self.bodies.bodies;
        let groups = &self.bodies.self_groups;
        // Per group, once asked: whether its stand-ins are apart (then no
        // pair of it touches, and the first pair that does is the same).
        let mut apart: [Option<bool>; 64] = [None; 64];
        self.bodies
            .self_pairs
            .iter()
            .zip(&self.bodies.pair_groups)
            .find(|&(&(i, j), &g)| {
                if !aabbs[i].intersects(&aabbs[j]) {
                    return false;
                }
                let skip = match apart.get_mut(g) {
                    Some(slot) => *slot.get_or_insert_with(|| {
                        self.stand_ins_apart_mm(&groups[g], poses, None).is_some()
                    }),
                    None => false,
                };
                !skip && self.pair_touches(i, j, poses)
            })
            .map(|(&(i, j), _)| Contact {
                link: bodies[i].link,
                obstacle: Obstacle::Link(bodies[j].link),
            })
    }

    /// For a self-pair group with stand-ins ([`LinkGroup::stand_in`]):
    /// `Some` when they are proven apart, with a lower bound on every pair's
    /// distance (mm); `None` when they may touch, or the group has none, and
    /// its pairs decide. The bound is the gap along a separating axis: the
    /// one kept from the last query of the group where it still separates
    /// (two support points), else GJK's. With `at_least_mm`, a kept axis's
    /// gap below it is not enough, and GJK measures the distance instead.
    ///
    /// [`LinkGroup::stand_in`]: super::robot_bodies::LinkGroup::stand_in
    pub(super) fn stand_ins_apart_mm(
        &self,
        g: &SelfPairGroup,
        poses: &[Pose],
        at_least_mm: Option<f32>,
    ) -> Option<f32> {
        use super::separating_axes::{separation_mm, with_axis, MARGIN_MM};
        let (ka, kb) = g.stand_ins?;
        let (bodies, links) = (&self.bodies.bodies, &self.bodies.link_groups);
        let (ga, gb) = (&links[ka], &links[kb]);
        let (a, b) = (ga.stand_in(bodies)?, gb.stand_in(bodies)?);
        let (pa, pb) = (&poses[ga.bodies.start], &poses[gb.bodies.start]);
        let pos12 = pa.inv_mul(pb);
        let (sa, sb) = (a.support_map(), b.support_map());
        // What the hulls' round-off may hide, on top of the proof's margin.
        let spare = MARGIN_MM + 2.0 * super::certifier::HULL_ROUND_OFF_MM;
        let n = bodies.len();
        with_axis(n + ka, n + kb, self.bodies.axis_slots(), |axis| {
            if *axis != Vector::ZERO {
                let gap = separation_mm(&pos12, sa, sb, *axis) - spare;
                if gap > 0.0 && at_least_mm.is_none_or(|m| gap >= m) {
                    return Some(gap);
                }
            }
            if let Some(m) = at_least_mm {
                let d = super::clearance::body_body_mm(a, pa, b, pb) - spare;
                return (d >= m).then_some(d);
            }
            let (touch, found) = intersection_test_support_map_support_map_with_params(
                &pos12,
                sa,
                sb,
                &mut VoronoiSimplex::new(),
                None,
            );
            if touch || found == Vector::ZERO {
                return None;
            }
            let gap = separation_mm(&pos12, sa, sb, found) - spare;
            *axis = found;
            (gap > 0.0).then_some(gap)
        })
    }

    /// The first printed element a body touches, link by link.
    fn element_contact(
        &self,
        poses: &[Pose],
        aabbs: &[Aabb],
        printed: &PrintedSet,
        mut cache: Option<&mut StepCache>,
    ) -> Option<Contact> {
        if printed.is_empty() {
            return None;
        }
        let bodies = &self.bodies.bodies;
        // One BVH query per link (its bodies' bounds merged), then each body
        // against the printed bars found: a link of several bodies walks
        // the tree once, not once per body.
        NEAR_ELEMENTS.with(|near| {
            let mut near = near.borrow_mut();
            for link in &self.bodies.link_groups {
                let group = link.bodies.clone();
                let bound = aabbs[group.clone()]
                    .iter()
                    .fold(aabbs[group.start], |m, a| m.merged(a));
                near.clear();
                // The printed bars near, in element order either way, so
                // that both name the same first bar: the cache's superset
                // comes in the static tree's order, the uncached query in
                // the printed tree's.
                match cache.as_deref_mut() {
                    Some(c) => {
                        let around = c.near(group.start, bodies.len(), &bound, &self.elements);
                        near.extend(around.iter().copied().filter(|&e| printed.contains(e)));
                        near.sort_unstable();
                    }
                    None => {
                        // A link of one body prunes by its turned box too.
                        let obb = (group.len() == 1)
                            .then(|| bodies[group.start].oriented_box(&poses[group.start]));
                        self.elements.for_each_printed_overlapping(
                            printed,
                            &bound,
                            obb.as_ref(),
                            |e| near.push(e),
                        );
                        near.sort_unstable();
                    }
                }
                // Bars the link's hull clears cannot touch its bodies.
                if let Some(hull) = &link.hull {
                    if !near.is_empty() {
                        // The hull is in the frame of the link's first body.
                        let pose = poses[group.start];
                        let aabb = hull
                            .aabb(&pose)
                            .loosened(super::certifier::HULL_ROUND_OFF_MM);
                        let probe = BodyProbe::new(hull, &pose, &aabb);
                        near.retain(|&e| !self.hull_rejects(&probe, e));
                    }
                }
                for i in group {
                    if near.is_empty() {
                        break;
                    }
                    let (b, pose) = (&bodies[i], &poses[i]);
                    if let Some(e) = self.body_touches(b, pose, &aabbs[i], &near) {
                        return Some(Contact {
                            link: b.link,
                            obstacle: Obstacle::Element(e),
                        });
                    }
                }
            }
            None
        })
    }

    /// The first of the bars `near` that body `b` at `pose` (bounds `aabb`) touches.
    fn body_touches(&self, b: &Body, pose: &Pose, aabb: &Aabb, near: &[usize]) -> Option<usize> {
        let probe = BodyProbe::new(b, pose, aabb);
        near.iter()
            .copied()
            .find(|&e| self.probe_touches(&probe, e))
    }

    /// Whether a link's hull at `probe` (bounds loosened by its round-off)
    /// is proven clear of bar `e` by the cheap tests alone: its bounds, its
    /// sphere or one of its face planes, each with the hull's round-off to
    /// spare. GJK against the hull is left out: at the structure, where its
    /// bounds meet bars, the hull's many vertices cost more than its
    /// bodies' own tests.
    fn hull_rejects(&self, probe: &BodyProbe, e: usize) -> bool {
        let margin = super::certifier::HULL_ROUND_OFF_MM;
        if !self.elements.bounds[e].intersects(probe.aabb) {
            return true;
        }
        let bar = self.elements.capsules[e]
            .as_ref()
            .expect("leaves have bodies");
        let reach = probe.radius + bar.radius + margin;
        if segment_segment_distance_sq(probe.centre, probe.centre, bar.segment.a, bar.segment.b)
            > reach * reach
        {
            return true;
        }
        probe.body.polytope.as_ref().is_some_and(|p| {
            let (a, z) = (probe.inverse * bar.segment.a, probe.inverse * bar.segment.b);
            p.some_plane_gap(a, z, bar.radius, |gap| gap > margin)
        })
    }

    /// Whether the body of `probe` touches bar `e`: bounds, sphere and
    /// plane tests first, the exact test last.
    fn probe_touches(&self, probe: &BodyProbe, e: usize) -> bool {
        self.probe_touches_thinned(probe, e, 0.0)
    }

    /// Whether the body of `probe` touches bar `e` with its radius less
    /// `thinned_mm` (0: the bar itself).
    #[inline(always)]
    fn probe_touches_thinned(&self, probe: &BodyProbe, e: usize, thinned_mm: f32) -> bool {
        let BodyProbe {
            body: b,
            pose,
            aabb,
            centre,
            radius,
            inverse,
        } = probe;
        if !self.elements.bounds[e].intersects(aabb) {
            return false;
        }
        let mut bar = *self.elements.capsules[e]
            .as_ref()
            .expect("leaves have bodies");
        bar.radius -= thinned_mm;
        let reach = radius + bar.radius;
        if segment_segment_distance_sq(*centre, *centre, bar.segment.a, bar.segment.b)
            > reach * reach
        {
            return false;
        }
        if let Some(p) = &b.polytope {
            let (a, z) = (inverse * bar.segment.a, inverse * bar.segment.b);
            if p.some_plane_gap(a, z, bar.radius, |gap| gap > 0.0) {
                return false;
            }
        }
        match &b.shape {
            BodyShape::Capsule(c) => capsules_touch(c, pose, &bar),
            BodyShape::Shape(_) => {
                let (cpose, mut capsule) = *self.elements.canonical[e]
                    .as_ref()
                    .expect("leaves have bodies");
                capsule.radius -= thinned_mm;
                intersection_test_support_map_support_map(
                    &pose.inv_mul(&cpose),
                    b.support_map(),
                    &capsule,
                )
            }
        }
    }

    /// Every element of `printed` the robot at `q` touches, appended to
    /// `out` in no particular order, each once; the floor and the robot
    /// itself are not checked. Touching only: with a clearance, use
    /// [`Self::collision`] (what is nearer than the clearance fails).
    pub fn touched_elements(&self, q: &Configuration, printed: &PrintedSet, out: &mut Vec<usize>) {
        self.touched_elements_in(q, printed, out, None)
    }

    /// [`Self::touched_elements`] for one of a run of nearby configurations:
    /// the same elements, with the BVH queries of the earlier steps in
    /// `cache` reused.
    pub fn touched_elements_stepped(
        &self,
        q: &Configuration,
        printed: &PrintedSet,
        out: &mut Vec<usize>,
        cache: &mut StepCache,
    ) {
        self.touched_elements_in(q, printed, out, Some(cache))
    }

    fn touched_elements_in(
        &self,
        q: &Configuration,
        printed: &PrintedSet,
        out: &mut Vec<usize>,
        mut cache: Option<&mut StepCache>,
    ) {
        if printed.is_empty() {
            return;
        }
        SCRATCH.with(|s| {
            let mut s = s.borrow_mut();
            self.place_bodies(q, &mut s);
            let Scratch { poses, aabbs, .. } = &*s;
            let first = out.len();
            let n_bodies = self.bodies.bodies.len();
            // One BVH query per body: with every element an obstacle, a
            // link's merged bounds hold many bars that none of its bodies
            // comes near.
            for (i, b) in self.bodies.bodies.iter().enumerate() {
                let probe = BodyProbe::new(b, &poses[i], &aabbs[i]);
                let mut visit = |e: usize| {
                    if printed.contains(e)
                        && !out[first..].contains(&e)
                        && self.probe_touches(&probe, e)
                    {
                        out.push(e);
                    }
                };
                match cache.as_deref_mut() {
                    Some(c) => c
                        .near(i, n_bodies, &aabbs[i], &self.elements)
                        .iter()
                        .for_each(|&e| visit(e)),
                    None => {
                        let obb = b.oriented_box(&poses[i]);
                        self.elements.for_each_printed_overlapping(
                            printed,
                            &aabbs[i],
                            Some(&obb),
                            visit,
                        );
                    }
                }
            }
        })
    }

    /// Number of equal joint-space steps from `a` to `b` at the configured resolution.
    pub fn steps(&self, a: &Configuration, b: &Configuration) -> usize {
        let mut n = 1usize;
        for k in 0..DOF {
            let s = ((b[k] - a[k]).abs() / self.resolution_rad[k]).ceil();
            if s.is_finite() {
                n = n.max(s as usize);
            }
        }
        n
    }

    /// The first collision on the straight joint-space motion `a → b`:
    /// with [`CheckMethod::ConservativeAdvancement`] anywhere on it (`a`
    /// and `b` included, clearance enforced); with [`CheckMethod::Sampled`]
    /// at the configured resolution, `b` included and `a` excluded (it is
    /// the previous motion's end, already checked).
    pub fn segment_collision(
        &self,
        a: &Configuration,
        b: &Configuration,
        printed: &PrintedSet,
    ) -> Option<Contact> {
        if self.settings.method == CheckMethod::ConservativeAdvancement {
            // The cheap contact test at the end first: blocked motions are
            // usually blocked there.
            if let Some(c) = self.collision(b, printed) {
                return Some(c);
            }
            return self
                .certified_segment(a, b, printed)
                .err()
                .map(|(_, n)| n.contact);
        }
        self.sampled_segment_collision(a, b, printed)
    }

    /// The first collision found on `a → b` at the sampled resolution
    /// (`b` included, `a` excluded), whatever the method.
    pub fn sampled_segment_collision(
        &self,
        a: &Configuration,
        b: &Configuration,
        printed: &PrintedSet,
    ) -> Option<Contact> {
        self.segment_collision_in_steps(a, b, printed, self.steps(a, b))
    }

    /// The first collision found on `a → b` at [`QUICK_STEP_FACTOR`] times
    /// the sampled resolution's spacing: a quick test that can miss what
    /// lies between samples, for a search that a proof follows.
    pub fn quick_segment_collision(
        &self,
        a: &Configuration,
        b: &Configuration,
        printed: &PrintedSet,
    ) -> Option<Contact> {
        self.coarse_segment_collision(a, b, printed, QUICK_STEP_FACTOR)
    }

    /// The first collision found on `a → b` at `factor` times the sampled
    /// resolution's spacing (`b` included, `a` not): a screen that can miss
    /// what lies between samples.
    pub fn coarse_segment_collision(
        &self,
        a: &Configuration,
        b: &Configuration,
        printed: &PrintedSet,
        factor: usize,
    ) -> Option<Contact> {
        let n = self.steps(a, b).div_ceil(factor.max(1));
        self.segment_collision_in_steps(a, b, printed, n)
    }

    fn segment_collision_in_steps(
        &self,
        a: &Configuration,
        b: &Configuration,
        printed: &PrintedSet,
        n: usize,
    ) -> Option<Contact> {
        if let Some(c) = self.collision(b, printed) {
            return Some(c);
        }
        // Interior steps coarse to fine (midpoint, quarters, …): a blocked
        // motion is usually found after a few checks; a free one costs the same.
        for i in coarse_to_fine(n) {
            let t = i as f64 / n as f64;
            let mut q = [0.0; DOF];
            for k in 0..DOF {
                q[k] = a[k] + (b[k] - a[k]) * t;
            }
            if let Some(c) = self.collision(&q, printed) {
                return Some(c);
            }
        }
        None
    }

    /// The first collision along a piecewise-linear joint path (every
    /// waypoint and the motion between them), with its waypoint index.
    pub fn path_collision(
        &self,
        path: &[Configuration],
        printed: &PrintedSet,
    ) -> Option<(usize, Contact)> {
        if self.settings.method == CheckMethod::ConservativeAdvancement {
            for (w, q) in path.iter().enumerate() {
                if let Some(c) = self.collision(q, printed) {
                    return Some((w, c));
                }
            }
            return self
                .certified_path(path, printed)
                .err()
                .map(|(w, _, n)| (w, n.contact));
        }
        let first = path.first()?;
        if let Some(c) = self.collision(first, printed) {
            return Some((0, c));
        }
        for (i, w) in path.windows(2).enumerate() {
            if let Some(c) = self.segment_collision(&w[0], &w[1], printed) {
                return Some((i + 1, c));
            }
        }
        None
    }
}

/// The moving bodies on links joined to the TCP's link by fixed joints
/// only, each with its pose in the TCP frame (m): where the TCP is, they
/// are, whatever the joints.
fn tool_bodies(robot: &Robot, bodies: &RobotBodies) -> Vec<(usize, Isometry3<f64>)> {
    // The link a link moves with: the nearest one (itself included) whose
    // parent joint moves, or the root.
    let anchor = |mut l: usize| {
        while let Some(p) = &robot.links[l].parent {
            if !matches!(p.motion, crate::robot::JointMotion::Fixed) {
                break;
            }
            l = p.link;
        }
        l
    };
    let tcp_anchor = anchor(robot.tcp_link);
    let q = robot.initial_configuration;
    let links = robot.link_poses(&q);
    let tcp_inverse = links[robot.tcp_link].inverse();
    bodies
        .bodies
        .iter()
        .enumerate()
        .filter(|(_, b)| !b.is_static && anchor(b.link) == tcp_anchor)
        .map(|(i, b)| (i, tcp_inverse * links[b.link] * b.origin))
        .collect()
}

/// For tests: one checker per test robot ([`crate::robot::test_robots`])
/// over the bars of `problem`, with the default settings.
#[cfg(test)]
pub(crate) fn test_checkers(problem: &crate::problem::Problem) -> Vec<CollisionChecker> {
    let elements = Arc::new(ElementBodies::new(
        problem,
        super::ElementBodySettings::default(),
    ));
    crate::robot::test_robots()
        .into_iter()
        .map(|robot| {
            CollisionChecker::new(Arc::new(robot), elements.clone(), Default::default())
                .expect("test robots load")
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::problem::generate::default_problem;

    impl CollisionChecker {
        /// The same checker with no link hulls or stand-ins: every answer
        /// from the bodies alone.
        fn without_link_hulls(&self) -> CollisionChecker {
            let mut c = self.clone();
            for g in &mut c.bodies.link_groups {
                g.hull = None;
            }
            for g in &mut c.bodies.self_groups {
                g.stand_ins = None;
            }
            c
        }
    }

    /// A configuration with the TCP at a random node of `c`'s structure,
    /// the tool tilted at random, near `seed` (`None` out of reach).
    fn at_a_node(
        c: &CollisionChecker,
        rng: &mut ChaCha8Rng,
        seed: &Configuration,
    ) -> Option<Configuration> {
        let bars = &c.elements().capsules;
        let e = rng.random_range(0..bars.len());
        let bar = bars[e].as_ref()?;
        let p = if rng.random_bool(0.5) {
            bar.segment.a
        } else {
            bar.segment.b
        };
        let axis = nalgebra::Vector3::new(
            rng.random_range(-0.6..0.6),
            rng.random_range(-0.6..0.6),
            1.0,
        );
        let down = nalgebra::UnitQuaternion::rotation_between(&nalgebra::Vector3::z(), &-axis)?;
        let pose = Isometry3::from_parts(
            nalgebra::Translation3::new(
                p.x as f64 / convert::MM_PER_M,
                p.y as f64 / convert::MM_PER_M,
                p.z as f64 / convert::MM_PER_M,
            ),
            down,
        );
        c.robot().ik().closest(&pose, &c.robot().limits, seed)
    }

    /// A link's hull holds every vertex of its bodies, and testing the
    /// hulls first (bars, floor, self pairs, proofs of motions) changes no
    /// answer: the same first contact at random configurations and at the
    /// structure's nodes, the same verdict on short motions there, for both
    /// robots; the default robot has hulls to test.
    #[test]
    fn link_hulls_hold_their_bodies_and_change_no_answer() {
        let problem = default_problem();
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let mut hulls = 0;
        for c in test_checkers(&problem) {
            let plain = c.without_link_hulls();
            let bodies = &c.bodies().bodies;
            for g in &c.bodies().link_groups {
                let Some(hull) = &g.hull else { continue };
                hulls += 1;
                // Convex sets: the hull holds a body where its support
                // reaches as far as the body's in every direction.
                let h = hull.support_map();
                for i in g.bodies.clone() {
                    let b = bodies[i].support_map();
                    // Body i's frame in the hull's (the first body's).
                    let to_hull = convert::pose(&(hull.origin.inverse() * bodies[i].origin));
                    for _ in 0..2000 {
                        let d = Vector::new(
                            rng.random_range(-1.0..1.0),
                            rng.random_range(-1.0..1.0),
                            rng.random_range(-1.0..1.0),
                        )
                        .normalize();
                        let local = to_hull.rotation.inverse() * d;
                        let body_reach = (to_hull * b.local_support_point(local)).dot(d);
                        let hull_reach = h.local_support_point(d).dot(d);
                        assert!(
                            hull_reach >= body_reach - 1e-3,
                            "link {}: body {i} reaches {} mm beyond the hull along {d:?}",
                            g.link,
                            body_reach - hull_reach
                        );
                    }
                }
            }
            let mut printed = PrintedSet::empty(c.elements().capsules.len());
            for e in 0..c.elements().capsules.len() {
                if rng.random_bool(0.8) {
                    printed.insert(e);
                }
            }
            let random = |rng: &mut ChaCha8Rng| -> Configuration {
                std::array::from_fn(|k| {
                    let l = &c.robot().limits[k];
                    rng.random_range(l.lower_rad..=l.upper_rad)
                })
            };
            let (mut kinds, mut motions) = ([0usize; 4], [0usize; 2]);
            for k in 0..3000 {
                let q0 = random(&mut rng);
                let q = if k % 2 == 0 {
                    Some(q0)
                } else {
                    at_a_node(&c, &mut rng, &q0)
                };
                let Some(q) = q else { continue };
                let got = c.collision(&q, &printed);
                assert_eq!(got, plain.collision(&q, &printed), "at {q:?}");
                kinds[match got.map(|x| x.obstacle) {
                    None => 0,
                    Some(Obstacle::Floor) => 1,
                    Some(Obstacle::Link(_)) => 2,
                    Some(Obstacle::Element(_)) => 3,
                }] += 1;
                if got.is_none() {
                    let b: Configuration =
                        std::array::from_fn(|j| q[j] + rng.random_range(-0.4..0.4));
                    let proven = c.certified_segment(&q, &b, &printed).is_ok();
                    assert_eq!(
                        proven,
                        plain.certified_segment(&q, &b, &printed).is_ok(),
                        "{q:?} → {b:?}"
                    );
                    motions[proven as usize] += 1;
                }
            }
            assert!(
                kinds.iter().all(|&n| n > 20),
                "clear, floor, self, bars: {kinds:?}"
            );
            assert!(
                motions.iter().all(|&n| n > 20),
                "motions blocked, proven: {motions:?}"
            );
        }
        assert!(hulls > 0, "no link with a hull");
    }

    /// Where two links' stand-ins are proven apart, every checked pair of
    /// their bodies is at least the reported gap apart.
    #[test]
    fn a_stand_in_gap_is_a_lower_bound_on_every_pair() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        for c in test_checkers(&default_problem()) {
            let bodies = &c.bodies().bodies;
            let mut s = Scratch::default();
            let (mut apart, mut near) = (0usize, 0usize);
            for _ in 0..2000 {
                let q: Configuration = std::array::from_fn(|k| {
                    let l = &c.robot().limits[k];
                    rng.random_range(l.lower_rad..=l.upper_rad)
                });
                c.place_bodies(&q, &mut s);
                for g in c
                    .bodies()
                    .self_groups
                    .iter()
                    .filter(|g| g.stand_ins.is_some())
                {
                    let nearest = g
                        .pairs
                        .iter()
                        .map(|&(i, j)| {
                            super::super::clearance::body_body_mm(
                                &bodies[i],
                                &s.poses[i],
                                &bodies[j],
                                &s.poses[j],
                            )
                        })
                        .fold(f32::INFINITY, f32::min);
                    for at_least in [None, Some(1.0)] {
                        match c.stand_ins_apart_mm(g, &s.poses, at_least) {
                            Some(d) => {
                                apart += 1;
                                // Both GJK's, within its error (about 10⁻³ of the distance).
                                let within = nearest * (1.0 + 1e-3) + 1e-3;
                                assert!(d <= within, "{d} mm apart, a pair {nearest}");
                                assert!(at_least.is_none_or(|m| d >= m));
                            }
                            None => near += 1,
                        }
                    }
                }
            }
            if c.bodies().self_groups.iter().any(|g| g.stand_ins.is_some()) {
                assert!(apart > 100 && near > 100, "{apart} apart, {near} near");
            }
        }
    }

    /// Along motions in small steps through self collisions, a self-pair
    /// test that starts from the last separating axis answers as plain GJK
    /// does, for both robots, touching and apart.
    #[test]
    fn kept_separating_axes_give_gjks_answers() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for c in test_checkers(&default_problem()) {
            let bodies = &c.bodies().bodies;
            let pairs: Vec<(usize, usize)> = c
                .bodies()
                .self_groups
                .iter()
                .flat_map(|g| g.pairs.iter().copied())
                .collect();
            let (mut touching, mut apart) = (0usize, 0usize);
            let mut s = Scratch::default();
            for _ in 0..40 {
                let a: Configuration = std::array::from_fn(|k| {
                    let l = &c.robot().limits[k];
                    rng.random_range(l.lower_rad..=l.upper_rad)
                });
                let dq: [f64; DOF] = std::array::from_fn(|_| rng.random_range(-1.5..=1.5));
                for step in 0..=60 {
                    let t = step as f64 / 60.0;
                    let q: Configuration = std::array::from_fn(|k| a[k] + dq[k] * t);
                    c.place_bodies(&q, &mut s);
                    for &(i, j) in &pairs {
                        let plain = match (&bodies[i].shape, &bodies[j].shape) {
                            (BodyShape::Capsule(_), BodyShape::Capsule(_)) => continue,
                            _ => intersection_test_support_map_support_map(
                                &s.poses[i].inv_mul(&s.poses[j]),
                                bodies[i].support_map(),
                                bodies[j].support_map(),
                            ),
                        };
                        assert_eq!(
                            c.pair_touches(i, j, &s.poses),
                            plain,
                            "pair {i}-{j} at {q:?}"
                        );
                        if plain {
                            touching += 1;
                        } else {
                            apart += 1;
                        }
                    }
                }
            }
            assert!(
                touching > 50 && apart > 1000,
                "{touching} touching, {apart} apart"
            );
        }
    }

    /// `tool_in_floor` answers for every configuration: wherever it says
    /// the extruder is in the floor, the full check of that configuration
    /// meets the floor, for both robots; and it does fire.
    #[test]
    fn tool_in_floor_means_every_configuration_meets_the_floor() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for c in test_checkers(&default_problem()) {
            assert!(!c.tool_bodies.is_empty());
            let printed = PrintedSet::empty(c.elements().capsules.len());
            let (mut fired, mut quiet) = (0usize, 0usize);
            for _ in 0..3000 {
                let q: Configuration = std::array::from_fn(|k| {
                    let l = &c.robot().limits[k];
                    rng.random_range(l.lower_rad..=l.upper_rad)
                });
                if c.tool_in_floor(&c.robot().tcp_pose(&q)) {
                    fired += 1;
                    let contact = c.collision(&q, &printed);
                    assert_eq!(
                        contact.map(|k| k.obstacle),
                        Some(Obstacle::Floor),
                        "at {q:?}"
                    );
                } else {
                    quiet += 1;
                }
            }
            assert!(fired > 100 && quiet > 100, "{fired} fired, {quiet} quiet");
        }
    }

    /// Where the tool, placed from a TCP pose alone, meets a bar, every
    /// IK branch that puts the TCP there touches that bar too (and where
    /// it meets the floor, the floor is the branch's contact), for both
    /// test robots: skipping the branches loses no free one. TCP poses on
    /// the bars' axes with random orientations, so that it fires often.
    #[test]
    fn tool_contact_along_means_every_branch_meets_it() {
        use nalgebra::{Translation3, UnitQuaternion, Vector3};
        let problem = default_problem();
        let m = problem.elements.len();
        let printed = PrintedSet::full(m);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for c in test_checkers(&problem) {
            let (mut bars, mut quiet) = (0usize, 0usize);
            let mut solutions = Vec::new();
            for _ in 0..1500 {
                let e = rng.random_range(0..m);
                let (a, b) = problem.element_points(e);
                let s = rng.random_range(0.0..1.0);
                let p = Vector3::from_fn(|k, _| a[k] + (b[k] - a[k]) * s);
                let turn = Vector3::from_fn(|_, _| rng.random_range(-3.2..3.2));
                let tcp = Isometry3::from_parts(
                    Translation3::from(p),
                    UnitQuaternion::from_scaled_axis(turn),
                );
                c.robot()
                    .ik()
                    .solve(&tcp, &c.robot().limits, &mut solutions);
                let Some((j, contact)) = c.tool_contact_along(&[tcp], &printed, &printed, 0) else {
                    quiet += solutions.len();
                    continue;
                };
                assert_eq!(j, 0);
                for q in &solutions {
                    match contact.obstacle {
                        Obstacle::Floor => assert_eq!(
                            c.collision(q, &printed).map(|k| k.obstacle),
                            Some(Obstacle::Floor)
                        ),
                        Obstacle::Element(x) => {
                            bars += 1;
                            let mut touched = Vec::new();
                            c.touched_elements(q, &printed, &mut touched);
                            assert!(touched.contains(&x), "bar {x} at {q:?}");
                        }
                        Obstacle::Link(_) => panic!("the tool test checks no self pair"),
                    }
                }
            }
            assert!(
                bars > 200 && quiet > 20,
                "{bars} branches on bars, {quiet} quiet"
            );
        }
    }

    #[test]
    fn coarse_to_fine_visits_every_interior_step_once() {
        for n in [1usize, 2, 3, 7, 8, 9, 100, 257] {
            let order: Vec<usize> = coarse_to_fine(n).collect();
            let mut sorted = order.clone();
            sorted.sort();
            assert_eq!(sorted, (1..n).collect::<Vec<_>>(), "n = {n}");
        }
        // The midpoint region comes first.
        assert_eq!(coarse_to_fine(8).take(3).collect::<Vec<_>>(), [4, 2, 6]);
    }
}
