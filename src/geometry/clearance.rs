//! CLEARANCE: how far each robot body is from the floor, the printed
//! elements and the robot's other links (parry distance queries in
//! millimetres, capped at [`DISTANCE_CAP_MM`]), and what a proven motion
//! found. The proof itself, conservative advancement, is
//! [`super::certifier`]: along `a → b` a point of body `β` moves at most
//! `Σ_k lever[β][k] · |b_k − a_k|` per unit of the motion parameter, so a
//! body `d` from its nearest obstacle cannot come closer than the required
//! clearance `c` before `(d − c)` of that is spent.

use parry3d::bounding_volume::Aabb;
use parry3d::math::{Pose, Vector};
use parry3d::shape::Capsule;

use super::certifier::Certifier;
use super::checked_distance::checked_distance;
use super::collision::{CollisionChecker, Contact, Obstacle};
use super::convert;
use super::distance_hints::{DistanceHints, HintKey};
use super::robot_bodies::{Body, BodyShape};
use super::segment_distance::segment_segment_distance_sq;
use crate::problem::PrintedSet;
use crate::robot::Configuration;

/// Obstacles farther than this from a body are not measured exactly
/// (millimetres): the body is known to be at least this far from them.
pub const DISTANCE_CAP_MM: f32 = 60.0;

/// The cap of the distances conservative advancement measures (mm): a
/// budget beyond it buys long steps only far from everything, where the
/// search for obstacles within it costs more than the extra rounds.
/// Against 60 mm (one thread, same plans): klein_bottle, topopt-100 and
/// voronoi 3–8 % faster; 15 mm was no faster than 30 mm, 150 mm 25–30 %
/// slower.
pub const PROOF_CAP_MM: f32 = 30.0;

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

/// Distance (mm) between two bodies at their poses; 0 if they overlap.
pub(super) fn body_body_mm(a: &Body, pa: &Pose, b: &Body, pb: &Pose) -> f32 {
    if let (BodyShape::Capsule(ca), BodyShape::Capsule(cb)) = (&a.shape, &b.shape) {
        let (wa, wb) = (ca.transform_by(pa), cb.transform_by(pb));
        let d = segment_segment_distance_sq(wa.segment.a, wa.segment.b, wb.segment.a, wb.segment.b)
            .sqrt();
        return (d - wa.radius - wb.radius).max(0.0);
    }
    checked_distance(&pa.inv_mul(pb), a.support_map(), b.support_map()).max(0.0)
}

/// Distance (mm) from a body at `pose` to an element's capsule in its
/// canonical frame `cpose`; 0 if they touch. GJK runs against the capsule's
/// axis and the radius is taken off after: against the round capsule
/// itself it converges slowly.
pub(super) fn body_bar_mm(b: &Body, pose: &Pose, cpose: &Pose, bar: &Capsule) -> f32 {
    let d = checked_distance(&pose.inv_mul(cpose), b.support_map(), &bar.segment);
    (d - bar.radius).max(0.0)
}

/// Lower bound on the distance between the contents of two AABBs (mm).
pub(super) fn aabb_gap_mm(a: &Aabb, b: &Aabb) -> f32 {
    let lo = (a.mins - b.maxs).max(b.mins - a.maxs).max(Vector::ZERO);
    lo.length()
}

impl CollisionChecker {
    /// The nearest obstacle of body `i` among the floor and the printed
    /// elements (mm, capped at `cap_mm`).
    pub(super) fn body_nearest(
        &self,
        i: usize,
        pose: &Pose,
        aabb: &Aabb,
        printed: &PrintedSet,
        cap_mm: f32,
        hints: Option<(&mut DistanceHints, u32)>,
    ) -> Nearest {
        let b = &self.bodies().bodies[i];
        let (required_mm, tip) = (self.required_mm(i), self.is_tip(i));
        self.nearest_to_body(b, required_mm, tip, pose, aabb, printed, cap_mm, hints)
    }

    /// The nearest obstacle of body `b` (not necessarily one of the
    /// robot's: a link's hull) among the floor and the printed elements
    /// (mm, capped at `cap_mm`), reported with `required_mm` and `tip`;
    /// bars measured with `hints` under the shape key given with them
    /// (see [`DistanceHints`]) where given.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn nearest_to_body(
        &self,
        b: &Body,
        required_mm: f32,
        tip: bool,
        pose: &Pose,
        aabb: &Aabb,
        printed: &PrintedSet,
        cap_mm: f32,
        mut hints: Option<(&mut DistanceHints, u32)>,
    ) -> Nearest {
        let floor_mm = required_mm + self.settings().min_slack_mm;
        let mut best = Nearest {
            contact: Contact {
                link: b.link,
                obstacle: Obstacle::Floor,
            },
            distance_mm: cap_mm,
            required_mm,
            tip,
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
        let inverse = pose.inverse();
        let obb = b.oriented_box(pose);
        // Best first over the BVH: subtrees in order of how near the body's
        // turned box may be to them, each pruned once the nearest bar found
        // so far is nearer than that bound.
        let leaf_mm = |e: usize, within_mm: f32| -> Option<f32> {
            if !printed.contains(e) {
                return None;
            }
            let bar = elements.capsules[e].as_ref().expect("leaves have bodies");
            let lower = segment_segment_distance_sq(centre, centre, bar.segment.a, bar.segment.b)
                .sqrt()
                - radius
                - bar.radius;
            if lower >= within_mm {
                return None;
            }
            // The polytope's face planes bound it far tighter than its sphere.
            if let Some(p) = &b.polytope {
                let (a, b) = (inverse * bar.segment.a, inverse * bar.segment.b);
                if p.some_plane_gap(a, b, bar.radius, |gap| gap >= within_mm) {
                    return None;
                }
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
                BodyShape::Shape(_) => {
                    let (cpose, capsule) =
                        elements.canonical[e].as_ref().expect("leaves have bodies");
                    match hints.as_mut() {
                        Some((hints, shape)) => hints.distance_mm(
                            HintKey::Bar(*shape, e as u32),
                            &pose.inv_mul(cpose),
                            b.support_map(),
                            &capsule.segment,
                            capsule.radius,
                            floor_mm,
                        ),
                        None => body_bar_mm(b, pose, cpose, capsule),
                    }
                }
            };
            (d < within_mm).then_some(d)
        };
        if let Some((e, d)) =
            elements.nearest_printed_to_body(printed, aabb, &obb, best.distance_mm, leaf_mm)
        {
            best.distance_mm = d;
            best.contact.obstacle = Obstacle::Element(e);
        }
        best
    }

    /// The nearest obstacle of the whole robot at `q`: the one with the
    /// smallest slack over bodies and self pairs (distances at least
    /// [`DISTANCE_CAP_MM`] read as that).
    pub fn nearest(&self, q: &Configuration, printed: &PrintedSet) -> Option<Nearest> {
        // Every body measured: the nearest obstacle itself is wanted.
        match Certifier::start_capped(self, q, printed, DISTANCE_CAP_MM, false) {
            Err(n) => Some(n),
            Ok(c) => [c.clearance.nearest, c.clearance.nearest_tip]
                .into_iter()
                .flatten()
                .map(|(_, n)| n)
                .min_by(|a, b| a.slack_mm().total_cmp(&b.slack_mm())),
        }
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
