//! CHECKED DISTANCE: GJK's distance between two convex shapes, checked
//! against the gap its own witnesses certify.
//!
//! parry3d's GJK (0.31) can stop on a tetrahedron that round-off puts
//! around the origin while its last probe found the shapes apart, and then
//! report the distance between that simplex's witness points: on the
//! default robot's link 2 and link 4 bodies, 24.9 mm where the bodies are
//! 0.9 mm apart, in one configuration of a smooth motion. A distance too
//! large is a proof of clearance that does not hold, so every answer is
//! checked: along GJK's last direction (or the unit vector between the
//! witnesses) the supports give the gap `min u·B − max u·A`, a lower bound
//! on the distance for any `u`. A converged answer lies within GJK's own
//! tolerance (about 1.1e-3 relative) above that gap and is taken; one that
//! does not is retried from four other starting directions, and where none
//! is confirmed the largest gap found is the answer: never more than the
//! distance, if less, by as much as GJK's direction was off. The same
//! wrong answer can come back from every start, so the smallest of them
//! proves nothing.
//!
//! The confirmed answer is GJK's, not the gap: GJK's number is an upper
//! bound within its tolerance of the truth, and the gap a lower bound
//! within the same tolerance below. Taking the gap cost the duck's
//! extrusions about a quarter more proof steps (proofs graze the planner's
//! 0.05 mm threshold), and between two large, nearly parallel faces a
//! direction off by a hair loses a tenth of a millimetre of gap: a plan
//! whose links 2 and 4 pass 0.072 mm apart (measured exactly, feature by
//! feature) was reported touching.

use parry3d::math::{Pose, Real, Vector};
use parry3d::query::gjk::{self, CsoPoint, GJKResult, VoronoiSimplex};
use parry3d::shape::SupportMap;

/// A GJK answer is confirmed where its gap is within this share of it …
const REL_TOLERANCE: Real = 2e-3;
/// … plus this (mm); one farther off is retried.
const ABS_TOLERANCE_MM: Real = 5e-3;

/// The distance between `g1` (at the identity) and `g2` (at `pos12`), in
/// their units (millimetres here); 0 if they touch or overlap: GJK's answer
/// where the supports confirm it, else a gap they certify (see the module
/// note).
pub fn checked_distance<G1, G2>(pos12: &Pose, g1: &G1, g2: &G2) -> Real
where
    G1: ?Sized + SupportMap,
    G2: ?Sized + SupportMap,
{
    checked_distance_and_axis(pos12, g1, g2).0
}

/// [`checked_distance`] with the unit direction (`g1`'s frame, towards
/// `g2`) along which the supports certified the answer's gap, to start
/// from where the pair is measured again; zero where they touch.
pub fn checked_distance_and_axis<G1, G2>(pos12: &Pose, g1: &G1, g2: &G2) -> (Real, Vector)
where
    G1: ?Sized + SupportMap,
    G2: ?Sized + SupportMap,
{
    let centres = -pos12.translation;
    let first = centres.try_normalize().unwrap_or(Vector::X);
    let (mut best_gap, mut best_axis): (Real, Vector) = (0.0, Vector::ZERO);
    let mut keep = |gap: Real, axis: Vector| {
        if gap > best_gap {
            (best_gap, best_axis) = (gap, axis);
        }
    };
    let mut simplex = VoronoiSimplex::new();
    for (k, start) in [first, Vector::X, Vector::Y, Vector::Z, -first]
        .into_iter()
        .enumerate()
    {
        simplex.reset(CsoPoint::from_shapes(pos12, g1, g2, start));
        match gjk::closest_points(pos12, g1, g2, Real::MAX, true, &mut simplex) {
            // Overlap (or touching): trusted from the first start, as a
            // claim of contact is never unsafe; a retry's does not
            // overrule the answers before it.
            GJKResult::Intersection => {
                if k == 0 {
                    return (0.0, Vector::ZERO);
                }
            }
            GJKResult::ClosestPoints(p1, p2, dir) => {
                let d = (p2 - p1).length();
                if d <= 0.0 {
                    if k == 0 {
                        return (0.0, Vector::ZERO);
                    }
                    continue;
                }
                // GJK's last direction first: the gap it stopped on; the
                // witnesses' vector only where that falls short.
                let confirms = |gap: Real| gap >= d - (REL_TOLERANCE * d + ABS_TOLERANCE_MM);
                let gap = gap_along(pos12, g1, g2, dir);
                if confirms(gap) {
                    return (d, dir);
                }
                keep(gap, dir);
                let witnesses = (p2 - p1) / d;
                let gap = gap_along(pos12, g1, g2, witnesses);
                if confirms(gap) {
                    return (d, witnesses);
                }
                keep(gap, witnesses);
            }
            GJKResult::NoIntersection(dir) | GJKResult::Proximity(dir) => {
                keep(gap_along(pos12, g1, g2, dir), dir);
            }
        }
    }
    (best_gap.max(0.0), best_axis)
}

/// `min u·B − max u·A` (`u` a unit vector from `g1` towards `g2`): the two
/// shapes' extents along `u` are this far apart; negative where they
/// overlap along it.
fn gap_along<G1, G2>(pos12: &Pose, g1: &G1, g2: &G2, u: Vector) -> Real
where
    G1: ?Sized + SupportMap,
    G2: ?Sized + SupportMap,
{
    let a = g1.local_support_point(u);
    let b_local = g2.local_support_point(pos12.rotation.inverse() * -u);
    // In f64: the gap is a difference of two dot products of coordinates
    // a few hundred millimetres long, of which f32 would lose 0.1 µm.
    let f = |v: Vector| nalgebra::Vector3::new(v.x as f64, v.y as f64, v.z as f64);
    let r = pos12.rotation;
    let rot = nalgebra::UnitQuaternion::new_normalize(nalgebra::Quaternion::new(
        r.w as f64, r.x as f64, r.y as f64, r.z as f64,
    ));
    let b = rot * f(b_local) + f(pos12.translation);
    let u = f(u);
    (u.dot(&b) - u.dot(&f(a))) as Real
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
            // A confirmed answer is GJK's own.
            assert_eq!(d, distance_support_map_support_map(&pos, &ball, &cube));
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
