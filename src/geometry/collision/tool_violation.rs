//! How far the bodies rigid with the TCP are from clearing the floor and the
//! printed bars at some poses of a tool path: a measure that varies
//! continuously with the tool's orientation and is 0 only where no body
//! touches anything at those poses. SAMPLEEXTRUSION descends it to find the
//! narrow free orientations of a bar at a crowded floor node
//! ([`crate::motion::ExtrusionPlanner`]).

use nalgebra::{Isometry3, Translation3};
use parry3d::bounding_volume::{Aabb, BoundingVolume};

use super::{CollisionChecker, TOOL_FLOOR_MARGIN_MM};
use crate::geometry::convert;
use crate::geometry::robot_bodies::BodyShape;
use crate::geometry::segment_distance::segment_segment_distance_sq;
use crate::problem::PrintedSet;

impl CollisionChecker {
    /// The tool's violation (mm) at the TCP poses `tcps[j]` for `j` in
    /// `measured`, all with one rotation (an extrusion's waypoints): summed
    /// over those poses and the bodies rigid with the TCP, how far each
    /// body lies below the floor and how far each printed bar reaches past
    /// the body face plane that comes nearest to separating them (for a
    /// body without face planes, the overlap of its capsule or bounding
    /// sphere). Bars are those of `printed`, and of `after` from pose
    /// `after_from` on; bars are thinned and the floor lowered by
    /// [`TOOL_FLOOR_MARGIN_MM`], as in [`Self::tool_contact_along`].
    ///
    /// 0 means every body is clear of everything at the measured poses
    /// (a separating face plane is a proof), so the exact test there finds
    /// nothing. The floor term uses the lowest TCP of all `tcps`, so 0
    /// also means no pose at all puts the tool in the floor. `near_bars`
    /// must hold every bar of `after` that the tool can reach at those
    /// poses ([`Self::bars_within_tool_reach`]). `on_bar` is
    /// told every bar that adds to the sum: with fewer printed bars but
    /// those, the measure is the same. `None` with a clearance (the tool
    /// test is off there).
    #[allow(clippy::too_many_arguments)]
    pub fn tool_violation_along(
        &self,
        tcps: &[Isometry3<f64>],
        printed: &PrintedSet,
        after: &PrintedSet,
        after_from: usize,
        measured: &[usize],
        near_bars: &[usize],
        on_bar: &mut dyn FnMut(usize),
    ) -> Option<f32> {
        if self.settings.clearance_m > 0.0 {
            return None;
        }
        let Some(first) = tcps.first() else {
            return Some(0.0);
        };
        debug_assert!(tcps.iter().all(|t| t.rotation == first.rotation));
        let bodies = &self.bodies.bodies;
        let floor = convert::length(self.settings.floor_z_m) - TOOL_FLOOR_MARGIN_MM;
        let mut total = 0.0f32;
        // The rotation is shared: how far each body reaches below the TCP,
        // and the tool's bounds about it, are measured once.
        let turned = Isometry3::from_parts(Translation3::identity(), first.rotation);
        let lowest_tcp_mm = tcps
            .iter()
            .map(|t| convert::length(t.translation.z))
            .fold(f32::INFINITY, f32::min);
        let mut bound = Aabb::new_invalid();
        for (i, in_tcp) in &self.tool_bodies {
            let pose = convert::pose(&(turned * in_tcp));
            let b = &bodies[*i];
            // Exact where it is below the floor, a bound above it.
            let lowest = lowest_tcp_mm + b.min_z(&pose, floor - lowest_tcp_mm);
            total += (floor - lowest).max(0.0) * measured.len().max(1) as f32;
            bound.merge(&b.aabb(&pose));
        }
        if after.is_empty() || measured.is_empty() {
            return Some(total);
        }
        let at = |j: usize| {
            let v = tcps[j].translation.vector;
            let shift = convert::vector([v.x, v.y, v.z]);
            Aabb::new(bound.mins + shift, bound.maxs + shift)
        };
        // The bars the tool's bounds meet at some measured pose, with their
        // bounds: most of those within reach are far from any one pose.
        let bars: Vec<(usize, Aabb)> = near_bars
            .iter()
            .filter_map(|&e| {
                let aabb = self.elements.bounds[e];
                measured
                    .iter()
                    .any(|&j| aabb.intersects(&at(j)))
                    .then_some((e, aabb))
            })
            .collect();
        let mut here = Vec::with_capacity(bars.len());
        for &j in measured {
            let obstacles = if j >= after_from { after } else { printed };
            let tool = at(j);
            here.clear();
            here.extend(
                bars.iter()
                    .filter(|(e, aabb)| obstacles.contains(*e) && aabb.intersects(&tool)),
            );
            if here.is_empty() {
                continue;
            }
            for (i, in_tcp) in &self.tool_bodies {
                let pose = convert::pose(&(tcps[j] * in_tcp));
                let b = &bodies[*i];
                let aabb = b.aabb(&pose);
                if !here.iter().any(|(_, bar)| bar.intersects(&aabb)) {
                    continue;
                }
                let inverse = pose.inverse();
                for &(e, bar_aabb) in &here {
                    if !bar_aabb.intersects(&aabb) {
                        continue;
                    }
                    let mut bar = self.elements.capsules[e].expect("leaves have bodies");
                    bar.radius -= TOOL_FLOOR_MARGIN_MM;
                    let depth = match (&b.polytope, &b.shape) {
                        (Some(p), _) => -p.plane_gap_mm(
                            inverse * bar.segment.a,
                            inverse * bar.segment.b,
                            bar.radius,
                        ),
                        (None, BodyShape::Capsule(c)) => {
                            let w = c.transform_by(&pose);
                            let (a, z) = (w.segment.a, w.segment.b);
                            let d2 =
                                segment_segment_distance_sq(a, z, bar.segment.a, bar.segment.b);
                            w.radius + bar.radius - d2.sqrt()
                        }
                        (None, BodyShape::Shape(_)) => {
                            let (centre, radius) = b.bounding_sphere(&pose);
                            let d2 = segment_segment_distance_sq(
                                centre,
                                centre,
                                bar.segment.a,
                                bar.segment.b,
                            );
                            radius + bar.radius - d2.sqrt()
                        }
                    };
                    if depth > 0.0 {
                        total += depth;
                        on_bar(e);
                    }
                }
            }
        }
        Some(total)
    }

    /// The elements of `after` whose bodies come within the tool's reach
    /// (the farthest any body rigid with the TCP reaches from it) of the
    /// segment `a`–`b` grown by `margin_m`: every bar the tool can touch
    /// with its TCP that near the segment, whatever its orientation. One
    /// BVH query for a whole tool descent.
    pub fn bars_within_tool_reach(
        &self,
        a: nalgebra::Vector3<f64>,
        b: nalgebra::Vector3<f64>,
        margin_m: f64,
        after: &PrintedSet,
    ) -> Vec<usize> {
        let reach_mm = self
            .tool_bodies
            .iter()
            .map(|(i, in_tcp)| {
                let pose = convert::pose(in_tcp);
                let (centre, radius) = self.bodies.bodies[*i].bounding_sphere(&pose);
                centre.length() + radius
            })
            .fold(0.0f32, f32::max);
        let (pa, pb) = (convert::vector(a.into()), convert::vector(b.into()));
        let grow = reach_mm + convert::length(margin_m);
        let region = Aabb::new(pa.min(pb), pa.max(pb)).loosened(grow);
        let mut bars = Vec::new();
        self.elements.any_overlapping(&region, |e| {
            if after.contains(e) {
                bars.push(e);
            }
            false
        });
        bars
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::super::test_checkers;
    use crate::problem::generate::default_problem;
    use crate::problem::PrintedSet;

    /// The measure is 0 exactly where the exact tool test finds nothing at
    /// the poses measured (for both test robots, at random TCP paths along
    /// random bars among random printed sets), is positive wherever it
    /// finds a contact, and is unchanged when a bar it did not report is
    /// no longer printed.
    #[test]
    fn tool_violation_is_zero_where_the_tool_touches_nothing_and_sees_only_its_bars() {
        let problem = default_problem();
        let m = problem.elements.len();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for c in test_checkers(&problem) {
            let (mut clear, mut touching, mut unreported) = (0, 0, 0);
            for _ in 0..400 {
                let e = rng.random_range(0..m);
                let printed = PrintedSet::random_except(m, e, 0.6, &mut rng);
                let after = printed.with(e);
                let (a, b) = problem.element_points(e);
                let (a, b) = (Vector3::from(a), Vector3::from(b));
                let turn = Vector3::from_fn(|_, _| rng.random_range(-3.2..3.2));
                let rotation = UnitQuaternion::from_scaled_axis(turn);
                let back = rotation * Vector3::new(0.0, 0.0, -0.01);
                // Down the approach, along the bar, up the retreat.
                let mut tcps: Vec<Isometry3<f64>> = Vec::new();
                for (p, q) in [(a + back, a), (a, b), (b, b + back)] {
                    for k in 0..=10 {
                        let t = Translation3::from(p + (q - p) * (k as f64 / 10.0));
                        tcps.push(Isometry3::from_parts(t, rotation));
                    }
                }
                let after_from = 21;
                let measured: Vec<usize> =
                    (0..tcps.len()).filter(|_| rng.random_bool(0.3)).collect();
                let near = c.bars_within_tool_reach(a, b, 0.01, &after);
                let mut reported = Vec::new();
                let v = c
                    .tool_violation_along(
                        &tcps,
                        &printed,
                        &after,
                        after_from,
                        &measured,
                        &near,
                        &mut |x| reported.push(x),
                    )
                    .unwrap();
                let contact_at = |j: usize| {
                    let from = if j >= after_from { 0 } else { 1 };
                    c.tool_contact_along(&tcps[j..=j], &printed, &after, from)
                };
                let any_contact = measured.iter().any(|&j| contact_at(j).is_some());
                let floor = tcps.iter().any(|t| c.tool_in_floor(t));
                if v == 0.0 {
                    assert!(!any_contact && !floor, "bar {e}: 0, but the tool touches");
                    clear += 1;
                } else {
                    touching += any_contact as usize;
                }
                if any_contact {
                    assert!(v > 0.0, "bar {e}: a contact measured as 0");
                }
                // A printed bar it never reported changes nothing.
                let spare = printed.iter().find(|x| !reported.contains(x));
                if let Some(x) = spare {
                    let fewer = printed.without(x);
                    let w = c
                        .tool_violation_along(
                            &tcps,
                            &fewer,
                            &fewer.with(e),
                            after_from,
                            &measured,
                            &near,
                            &mut |_| {},
                        )
                        .unwrap();
                    assert_eq!(v.to_bits(), w.to_bits(), "bar {e}: without {x}");
                    unreported += 1;
                }
            }
            assert!(
                clear > 20 && touching > 20 && unreported > 100,
                "{clear} clear, {touching} touching, {unreported} checked without a bar"
            );
        }
    }
}
