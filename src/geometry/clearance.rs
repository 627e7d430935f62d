//! CLEARANCE and certified motions: distances from every robot body to the
//! floor, the printed elements and the robot's other links, and
//! conservative advancement along a straight joint-space motion.
//!
//! Along `a → b`, a point of body `β` moves at most
//! `Σ_k lever[β][k] · |b_k − a_k|` per unit of the motion parameter `t`
//! ([`super::RobotBodies::body_levers_mm`]). If `β` is `d` from the nearest
//! obstacle at `t`, it cannot reach it (or come closer than the required
//! clearance `c`) before `t + (d − c) / that rate`; for a pair of robot
//! bodies both move, so their rates add. Stepping by the smallest such
//! bound from `t = 0` to `t = 1` leaves no gap between checked
//! configurations: every configuration of the motion is at least `c` from
//! every obstacle, not only the sampled ones.

use nalgebra::Isometry3;
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::math::{Pose, Vector};
use parry3d::shape::Shape;

use super::collision::{CollisionChecker, Contact, Obstacle};
use super::convert;
use super::robot_bodies::{Body, BodyShape};
use super::segment_distance::segment_segment_distance_sq;
use crate::problem::PrintedSet;
use crate::robot::{Configuration, DOF};

/// Obstacles farther than this from a body are not measured exactly
/// (millimetres): the body is known to be at least this far from them.
pub const DISTANCE_CAP_MM: f32 = 60.0;

/// A body's slack below this is a contact (millimetres): conservative
/// advancement would otherwise creep towards a grazing obstacle forever.
/// This is the validator's threshold.
pub const MIN_SLACK_MM: f32 = 0.01;

/// The planner's threshold (millimetres), larger than the validator's by
/// more than GJK's error on millimetre distances, so that a motion the
/// planner proved clear is never measured as touching by the validator at
/// another configuration.
pub const PLANNER_MIN_SLACK_MM: f32 = 0.05;

/// The nearest obstacle of one robot link at one configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Nearest {
    pub contact: Contact,
    /// Distance (mm); [`DISTANCE_CAP_MM`] means "at least that far".
    pub distance_mm: f32,
    /// The required clearance of that body (mm).
    pub required_mm: f32,
    /// Whether the body is part of the nozzle tip (held to 0 against the
    /// floor and the elements, see [`super::CollisionSettings::tip_zone_m`]).
    pub tip: bool,
}

impl Nearest {
    /// Body `i`'s link `d` mm from body `j`'s link.
    pub(super) fn self_pair(bodies: &[Body], i: usize, j: usize, d: f32, required_mm: f32) -> Self {
        Nearest {
            contact: Contact {
                link: bodies[i].link,
                obstacle: Obstacle::Link(bodies[j].link),
            },
            distance_mm: d,
            required_mm,
            tip: false,
        }
    }

    fn slack_mm(&self) -> f32 {
        self.distance_mm - self.required_mm
    }
}

/// One configuration's distances: the contact that breaks the clearance,
/// or how far the motion may safely go and the nearest obstacles (of the
/// bodies held to the clearance, and of the nozzle tip).
struct Survey {
    hit: Option<Nearest>,
    step: f64,
    nearest: [Option<Nearest>; 2],
}

#[derive(Default)]
struct Scratch {
    links: Vec<Isometry3<f64>>,
    poses: Vec<Pose>,
    aabbs: Vec<Aabb>,
    rates: Vec<f32>,
    link_aabbs: Vec<Option<Aabb>>,
    link_rates: Vec<f32>,
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
}

/// What a certified motion found.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MotionClearance {
    /// The smallest distance measured for any body but the nozzle tip, with
    /// where: the position along the path in waypoints (segment k runs from
    /// k − 1 to k). Every configuration between measurements is at least
    /// the required clearance away; this is the nearest that was measured.
    pub nearest: Option<(f64, Nearest)>,
    /// The same for the nozzle tip.
    pub nearest_tip: Option<(f64, Nearest)>,
    /// Configurations at which distances were taken (some bodies or all).
    pub steps: usize,
}

fn as_shape(s: &BodyShape) -> &dyn Shape {
    match s {
        BodyShape::Capsule(c) => c,
        BodyShape::Shape(s) => s.as_ref(),
    }
}

/// Distance (mm) between two bodies at their poses; 0 if they overlap.
pub(super) fn body_body_mm(a: &Body, pa: &Pose, b: &Body, pb: &Pose) -> f32 {
    if let (BodyShape::Capsule(ca), BodyShape::Capsule(cb)) = (&a.shape, &b.shape) {
        let (wa, wb) = (ca.transform_by(pa), cb.transform_by(pb));
        let d = segment_segment_distance_sq(wa.segment.a, wa.segment.b, wb.segment.a, wb.segment.b)
            .sqrt();
        return (d - wa.radius - wb.radius).max(0.0);
    }
    parry3d::query::distance(pa, as_shape(&a.shape), pb, as_shape(&b.shape))
        .map(|d| d.distance.max(0.0))
        .unwrap_or(0.0)
}

/// Lower bound on the distance between the contents of two AABBs (mm).
pub(super) fn aabb_gap_mm(a: &Aabb, b: &Aabb) -> f32 {
    let lo = (a.mins - b.maxs).max(b.mins - a.maxs).max(Vector::ZERO);
    lo.length()
}

impl CollisionChecker {
    /// The nearest obstacle of body `i` among the floor and the printed
    /// elements (mm, capped at [`DISTANCE_CAP_MM`]).
    pub(super) fn body_nearest(
        &self,
        i: usize,
        pose: &Pose,
        aabb: &Aabb,
        printed: &PrintedSet,
    ) -> Nearest {
        let b = &self.bodies().bodies[i];
        let mut best = Nearest {
            contact: Contact {
                link: b.link,
                obstacle: Obstacle::Floor,
            },
            distance_mm: DISTANCE_CAP_MM,
            required_mm: self.required_mm(i),
            tip: self.is_tip(i),
        };
        if !b.is_static {
            let floor = convert::length(self.settings().floor_z_m);
            let d = (b.lowest_z(pose) - floor).max(0.0);
            if d < best.distance_mm {
                best.distance_mm = d;
            }
        }
        if printed.is_empty() {
            return best;
        }
        let elements = self.elements();
        let (centre, radius) = b.bounding_sphere(pose);
        let search = aabb.loosened(best.distance_mm);
        elements.any_overlapping(&search, |e| {
            if !printed.contains(e) {
                return false;
            }
            let bar = elements.capsules[e].as_ref().expect("leaves have bodies");
            let lower = segment_segment_distance_sq(centre, centre, bar.segment.a, bar.segment.b)
                .sqrt()
                - radius
                - bar.radius;
            if lower >= best.distance_mm {
                return false;
            }
            let d = match &b.shape {
                BodyShape::Capsule(c) => {
                    let w = c.transform_by(pose);
                    let s = segment_segment_distance_sq(
                        w.segment.a,
                        w.segment.b,
                        bar.segment.a,
                        bar.segment.b,
                    )
                    .sqrt();
                    (s - w.radius - bar.radius).max(0.0)
                }
                BodyShape::Shape(s) => {
                    let (cpose, capsule) =
                        elements.canonical[e].as_ref().expect("leaves have bodies");
                    parry3d::query::distance(pose, s.as_ref(), cpose, capsule)
                        .map(|d| d.distance.max(0.0))
                        .unwrap_or(0.0)
                }
            };
            if d < best.distance_mm {
                best.distance_mm = d;
                best.contact.obstacle = Obstacle::Element(e);
            }
            false
        });
        best
    }

    /// Every body's nearest obstacle and every checked self pair's distance
    /// at `q`, moving along `dq`: the contact that breaks the clearance, or
    /// the largest safe step in `t` and the nearest obstacles. Self pairs
    /// are measured link pair by link pair, and skipped when their AABBs
    /// are far enough apart that they can neither limit the step nor be
    /// the nearest obstacle.
    fn survey(&self, q: &Configuration, dq: &[f64; DOF], printed: &PrintedSet) -> Survey {
        SCRATCH.with(|s| {
            let mut s = s.borrow_mut();
            let Scratch {
                links,
                poses,
                aabbs,
                rates,
                link_aabbs,
                link_rates,
            } = &mut *s;
            self.robot().link_poses_into(q, links);
            let bodies = &self.bodies().bodies;
            poses.clear();
            aabbs.clear();
            rates.clear();
            for (b, lever) in bodies.iter().zip(self.levers_mm()) {
                let pose = convert::pose(&(links[b.link] * b.origin));
                aabbs.push(b.aabb(&pose));
                poses.push(pose);
                rates.push((0..DOF).map(|k| lever[k] * dq[k].abs() as f32).sum::<f32>());
            }
            let mut out = Survey {
                hit: None,
                step: f64::INFINITY,
                nearest: [None, None],
            };
            // Folds one measurement in; true when it breaks the clearance.
            let take = |out: &mut Survey, n: Nearest, rate: f32| -> bool {
                let slack = n.slack_mm();
                if slack < self.settings().min_slack_mm {
                    out.hit = Some(n);
                    return true;
                }
                if rate > 0.0 {
                    out.step = out.step.min(slack as f64 / rate as f64);
                }
                let slot = &mut out.nearest[n.tip as usize];
                if slot.is_none_or(|m| n.distance_mm < m.distance_mm) {
                    *slot = Some(n);
                }
                false
            };
            for i in 0..bodies.len() {
                let n = self.body_nearest(i, &poses[i], &aabbs[i], printed);
                if take(&mut out, n, rates[i]) {
                    return out;
                }
            }
            // Link bounds for the self pairs.
            link_aabbs.clear();
            link_aabbs.resize(self.robot().links.len(), None);
            link_rates.clear();
            link_rates.resize(self.robot().links.len(), 0.0);
            for (i, b) in bodies.iter().enumerate() {
                let slot = &mut link_aabbs[b.link];
                *slot = Some(match slot {
                    Some(x) => x.merged(&aabbs[i]),
                    None => aabbs[i],
                });
                link_rates[b.link] = link_rates[b.link].max(rates[i]);
            }
            // Whether a gap of at least `lower` can matter.
            let matters = |out: &Survey, lower: f32, required: f32, rate: f32| -> bool {
                if lower >= DISTANCE_CAP_MM {
                    return false;
                }
                let nearer = out.nearest[0].is_none_or(|m| lower < m.distance_mm);
                let limits = rate > 0.0 && ((lower - required) as f64) < out.step * rate as f64;
                nearer || limits || lower - required < self.settings().min_slack_mm
            };
            for group in &self.bodies().self_groups {
                let (la, lb) = group.links;
                let (Some(a), Some(b)) = (&link_aabbs[la], &link_aabbs[lb]) else {
                    continue;
                };
                let required = group.required_mm(self);
                if !matters(
                    &out,
                    aabb_gap_mm(a, b),
                    required,
                    link_rates[la] + link_rates[lb],
                ) {
                    continue;
                }
                for &(i, j) in &group.pairs {
                    let rate = rates[i] + rates[j];
                    if !matters(&out, aabb_gap_mm(&aabbs[i], &aabbs[j]), required, rate) {
                        continue;
                    }
                    let d = body_body_mm(&bodies[i], &poses[i], &bodies[j], &poses[j])
                        .min(DISTANCE_CAP_MM);
                    let n = Nearest::self_pair(bodies, i, j, d, required);
                    if take(&mut out, n, rate) {
                        return out;
                    }
                }
            }
            out
        })
    }

    /// The nearest obstacle of the whole robot at `q` (the smallest slack
    /// over bodies and self pairs).
    pub fn nearest(&self, q: &Configuration, printed: &PrintedSet) -> Option<Nearest> {
        let s = self.survey(q, &[0.0; DOF], printed);
        s.hit.or_else(|| {
            s.nearest
                .into_iter()
                .flatten()
                .min_by(|a, b| a.slack_mm().total_cmp(&b.slack_mm()))
        })
    }

    /// The first configuration on `a → b` (both included) closer to an
    /// obstacle than the required clearance (see [`Self::certified_path`]).
    pub fn certified_segment(
        &self,
        a: &Configuration,
        b: &Configuration,
        printed: &PrintedSet,
    ) -> Result<MotionClearance, (f64, Nearest)> {
        self.certified_path(&[*a, *b], printed)
            .map_err(|(w, t, n)| (if w == 0 { 0.0 } else { t }, n))
    }
}
