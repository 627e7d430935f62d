//! CHECKED DISTANCE: GJK's distance between two convex shapes, checked
//! against the gap its own witnesses certify.
//!
//! parry3d's GJK (0.31) can stop on a tetrahedron that round-off puts
//! around the origin while its last probe found the shapes apart, and then
//! report the distance between that simplex's witness points: on the
//! default robot's link 4 and link 6 bodies, 24.9 mm where the bodies are
//! 0.9 mm apart, in one configuration of a smooth motion. A distance too
//! large is a proof of clearance that does not hold, so every answer is
//! checked: along the unit vector `u` between the witnesses, the supports
//! give the gap `min u·B − max u·A`, a lower bound on the distance for any
//! `u`. The answer is that gap (the larger along the witnesses' vector
//! and GJK's last direction): never more than the true distance. A
//! converged GJK answer lies within its own tolerance (about 1e-3
//! relative) of it; one that does not is retried from other starting
//! directions, and if none converges the largest gap found is the answer.

use parry3d::math::{Pose, Real, Vector};
use parry3d::query::gjk::{self, CsoPoint, GJKResult, VoronoiSimplex};
use parry3d::shape::SupportMap;

/// A GJK answer whose certified gap is within this share of it …
const REL_TOLERANCE: Real = 2e-3;
/// … plus this (mm) is taken (as the gap); one farther off is retried.
const ABS_TOLERANCE_MM: Real = 5e-3;

/// A lower bound on the distance between `g1` (at the identity) and `g2`
/// (at `pos12`), in their units (millimetres here), within GJK's tolerance
/// of it where GJK converges; 0 if they touch or overlap. The answer is a
/// gap the supports certify, never GJK's own distance: that is an upper
/// bound.
pub fn checked_distance(pos12: &Pose, g1: &dyn SupportMap, g2: &dyn SupportMap) -> Real {
    let centres = -pos12.translation;
    let first = centres.try_normalize().unwrap_or(Vector::X);
    let mut best_gap: Real = 0.0;
    let mut simplex = VoronoiSimplex::new();
    for (k, start) in [first, Vector::X, Vector::Y, Vector::Z, -first]
        .into_iter()
        .enumerate()
    {
        simplex.reset(CsoPoint::from_shapes(pos12, g1, g2, start));
        match gjk::closest_points(pos12, g1, g2, Real::MAX, true, &mut simplex) {
            // Overlap (or touching): trusted from the first start, as a
            // claim of contact is never unsafe; a retry's is not taken
            // over the gaps already certified.
            GJKResult::Intersection => {
                if k == 0 {
                    return 0.0;
                }
            }
            GJKResult::ClosestPoints(p1, p2, dir) => {
                let d = (p2 - p1).length();
                if d <= 0.0 {
                    if k == 0 {
                        return 0.0;
                    }
                    continue;
                }
                // GJK's last direction first: its own gap, which it
                // stopped on; the witnesses' vector only where that fails.
                let within = |gap: Real| gap >= d - (REL_TOLERANCE * d + ABS_TOLERANCE_MM);
                let gap = gap_along(pos12, g1, g2, dir);
                if within(gap) {
                    return gap.clamp(0.0, d);
                }
                let gap = gap.max(gap_along(pos12, g1, g2, (p2 - p1) / d));
                if within(gap) {
                    return gap.clamp(0.0, d);
                }
                best_gap = best_gap.max(gap);
            }
            GJKResult::NoIntersection(dir) | GJKResult::Proximity(dir) => {
                best_gap = best_gap.max(gap_along(pos12, g1, g2, dir));
            }
        }
    }
    best_gap.max(0.0)
}

/// `min u·B − max u·A` (`u` a unit vector from `g1` towards `g2`): the two
/// shapes' extents along `u` are this far apart; negative where they
/// overlap along it.
fn gap_along(pos12: &Pose, g1: &dyn SupportMap, g2: &dyn SupportMap, u: Vector) -> Real {
    let a = g1.local_support_point(u);
    let b = g2.support_point(pos12, -u);
    u.dot(b) - u.dot(a)
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::query::details::distance_support_map_support_map;
    use parry3d::shape::{Ball, Cuboid};

    #[test]
    fn a_ball_and_a_box_are_as_far_apart_as_geometry_says() {
        let ball = Ball::new(2.0);
        let cube = Cuboid::new(Vector::new(1.0, 1.0, 1.0));
        for (x, want) in [(10.0, 7.0), (3.5, 0.5), (2.5, 0.0), (0.0, 0.0)] {
            let pos = Pose::translation(x, 0.0, 0.0);
            let d = checked_distance(&pos, &ball, &cube);
            assert!((d - want).abs() < 1e-3, "{x}: {d}");
            // Never above GJK's own answer, an upper bound.
            assert!(d <= distance_support_map_support_map(&pos, &ball, &cube) + 1e-6);
        }
        // Diagonal: from the ball's centre to the box's corner, less 2.
        let pos = Pose::translation(5.0, 5.0, 5.0);
        let want = (3.0f32 * 16.0).sqrt() - 2.0;
        assert!((checked_distance(&pos, &ball, &cube) - want).abs() < 1e-3);
    }

    #[test]
    fn the_gap_bounds_the_distance_along_any_direction() {
        let ball = Ball::new(1.0);
        let cube = Cuboid::new(Vector::new(1.0, 2.0, 3.0));
        let pos = Pose::translation(4.0, 1.0, -2.0);
        let d = checked_distance(&pos, &ball, &cube);
        for k in 0..50 {
            let t = k as Real * 0.37;
            let u = Vector::new(
                t.cos() * (t * 0.5).sin(),
                t.sin() * (t * 0.5).sin(),
                (t * 0.5).cos(),
            )
            .normalize();
            assert!(gap_along(&pos, &ball, &cube, u) <= d + 1e-4);
        }
    }
}
