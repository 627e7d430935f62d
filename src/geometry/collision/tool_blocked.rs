//! TOOL BLOCKED: a proof that every tool orientation near a given one puts
//! a body rigid with the TCP into the floor or into a printed bar, with the
//! TCP at some point of an extrusion.
//!
//! A witness is a body vertex below the floor, or a point of a bar's axis
//! nearer a body than the bar's radius (so the bar's capsule overlaps it).
//! Turning the tool by an angle θ about the TCP moves every point at
//! distance r from the TCP by at most r·θ relative to the tool, so a
//! witness that overlaps by `depth` stays a contact for every rotation
//! within depth / r of the one measured. Inside a convex body a point's
//! signed distance is its offset from the nearest face plane; outside, its
//! distance to the nearest boundary triangle. Used to prove that a blocking
//! core blocks for every orientation, not only for the sampled ones
//! ([`crate::motion::ExtrusionPlanner::prove_tool_blocked`]).

use nalgebra::{UnitQuaternion, Vector3};

use super::CollisionChecker;
use crate::geometry::convert;
use crate::geometry::convex_hull::convex_hull;
use crate::geometry::robot_bodies::BodyShape;
use crate::geometry::segment_distance::point_segment_distance;

/// Allowance (mm): a margin below it proves nothing. Above the proof's
/// exact tool test's own margin ([`super::PROOF_MARGIN_MM`]), so that it
/// finds each proven contact. Vertices and planes are f32 millimetres
/// (about 1e-4 mm at a metre), hull planes drop slivers thinner than 1e-7
/// of the body's size.
const PROOF_TOLERANCE_MM: f64 = 0.006;

/// The search along a bar for its point deepest in a body stops when the
/// bracket is this short (mm).
const BRACKET_MM: f64 = 1e-3;

/// A triangle counts as facing a point when the point lies no deeper than
/// this (mm) behind its plane: a margin for the planes' rounding, which
/// only adds triangles to measure.
const VISIBLE_MM: f64 = 1e-6;

/// A boundary triangle of a hull with its plane.
struct HullTriangle {
    corners: [Vector3<f64>; 3],
    normal: Vector3<f64>,
    offset: f64,
}

impl HullTriangle {
    /// The triangle with its plane facing away from `inside`; `None` when
    /// it has no area (a sliver: its edges belong to other triangles too).
    fn new(corners: [Vector3<f64>; 3], inside: &Vector3<f64>) -> Option<Self> {
        let [p, q, r] = corners;
        let n = (q - p).cross(&(r - p));
        let length = n.norm();
        if length.is_nan() || length <= 0.0 {
            return None;
        }
        let mut normal = n / length;
        if normal.dot(&(inside - p)) > 0.0 {
            normal = -normal;
        }
        Some(HullTriangle {
            corners,
            offset: normal.dot(&p),
            normal,
        })
    }
}

/// One body rigid with the TCP, in the TCP frame (mm).
enum Solid {
    Capsule {
        a: Vector3<f64>,
        b: Vector3<f64>,
        radius: f64,
    },
    /// A convex hull: its vertices and every face plane (outward unit
    /// normal, offset).
    Hull {
        vertices: Vec<Vector3<f64>>,
        planes: Vec<(Vector3<f64>, f64)>,
        /// The hull's boundary triangles, for distances from outside, each
        /// with its plane (outward unit normal, offset).
        triangles: Vec<HullTriangle>,
        centre: Vector3<f64>,
        radius: f64,
    },
}

/// The bodies rigid with the TCP as exact solids in the TCP frame, and the
/// floor: what [`Self::blocked_within`] proves contacts with.
pub struct ToolSolids {
    solids: Vec<Solid>,
    /// A sphere around all of them (TCP frame, mm).
    centre: Vector3<f64>,
    radius: f64,
    floor_z_mm: f64,
}

impl CollisionChecker {
    /// The bodies rigid with the TCP for [`ToolSolids::blocked_within`]. A
    /// body with no exact convex description (neither a capsule nor a hull)
    /// is left out: it only makes proofs harder.
    pub fn tool_solids(&self) -> ToolSolids {
        let mut solids = Vec::new();
        for (i, in_tcp) in &self.tool_bodies {
            let body = &self.bodies.bodies[*i];
            let place = |v: parry3d::math::Vector| {
                let p = in_tcp.rotation * Vector3::new(v.x as f64, v.y as f64, v.z as f64);
                p + in_tcp.translation.vector * 1e3
            };
            match (&body.shape, &body.polytope) {
                (BodyShape::Capsule(c), _) => solids.push(Solid::Capsule {
                    a: place(c.segment.a),
                    b: place(c.segment.b),
                    radius: c.radius as f64,
                }),
                (_, Some(p)) => {
                    let points: Vec<Vector3<f64>> = p.vertices().into_iter().map(place).collect();
                    if let Some(hull) = Solid::hull(&points) {
                        solids.push(hull);
                    }
                }
                _ => {}
            }
        }
        let spheres: Vec<(Vector3<f64>, f64)> = solids.iter().map(Solid::sphere).collect();
        let centre =
            spheres.iter().map(|(c, _)| c).sum::<Vector3<f64>>() / spheres.len().max(1) as f64;
        let radius = spheres
            .iter()
            .map(|(c, r)| (c - centre).norm() + r)
            .fold(0.0, f64::max);
        ToolSolids {
            solids,
            centre,
            radius,
            floor_z_mm: convert::length(self.settings.floor_z_m) as f64,
        }
    }
}

impl Solid {
    /// The convex hull of `points` (TCP frame, mm) as a solid; `None` when
    /// they span no volume.
    fn hull(points: &[Vector3<f64>]) -> Option<Solid> {
        let hull = convex_hull(points)?;
        // Coplanar triangles (a K-DOP face is several) give one plane.
        let mut planes: Vec<(Vector3<f64>, f64)> = Vec::new();
        for (n, h) in hull.planes() {
            let same = planes
                .iter()
                .any(|(m, g)| (m - n).norm() < 1e-9 && (g - h).abs() < 1e-9);
            if !same {
                planes.push((n, h));
            }
        }
        let (lo, hi) = hull
            .vertices
            .iter()
            .fold((hull.vertices[0], hull.vertices[0]), |(lo, hi), v| {
                (lo.inf(v), hi.sup(v))
            });
        let centre = (lo + hi) / 2.0;
        let radius = hull
            .vertices
            .iter()
            .map(|v| (v - centre).norm())
            .fold(0.0, f64::max);
        // The vertices' mean lies inside (the box's centre need not).
        let mean = hull.vertices.iter().sum::<Vector3<f64>>() / hull.vertices.len() as f64;
        let triangles = hull
            .triangles
            .iter()
            .filter_map(|t| HullTriangle::new(t.map(|i| hull.vertices[i as usize]), &mean))
            .collect();
        Some(Solid::Hull {
            vertices: hull.vertices.clone(),
            planes,
            triangles,
            centre,
            radius,
        })
    }
}

/// A tool pose of an extrusion relative to a point of the element's axis:
/// the TCP at `tcp_mm` (world mm), or backed off from it by `back_mm` along
/// the tool's own axis (the approach and the retreat). Either way a turn of
/// the tool is measured about `tcp_mm`: the backed-off tool turns with it.
#[derive(Clone, Copy, Debug)]
pub struct ToolPose {
    pub tcp_mm: Vector3<f64>,
    pub back_mm: f64,
}

impl ToolSolids {
    /// Whether every tool rotation within `angle_rad` of `rotation` puts a
    /// body into the floor or into one of the bars `bars_mm` (axis ends,
    /// world mm, capsules of `bar_radius_mm`) at one of `poses`: some
    /// witness, measured at `rotation`, is deeper than a turn of
    /// `angle_rad` about the pose's TCP can move it.
    pub fn blocked_within(
        &self,
        rotation: &UnitQuaternion<f64>,
        poses: &[ToolPose],
        bars_mm: &[[Vector3<f64>; 2]],
        bar_radius_mm: f64,
        angle_rad: f64,
    ) -> bool {
        // A body point at `v` (TCP frame) of the tool backed off by `back`
        // lies at `v − back·z` from the turning point.
        let floor_depth = |pose: &ToolPose, v: &Vector3<f64>| {
            let u = v - Vector3::z() * pose.back_mm;
            self.floor_z_mm - (pose.tcp_mm.z + (rotation * u).z) - angle_rad * u.norm()
        };
        // Every pose shares the rotation: a body point at `v` lies lowest at
        // the pose whose TCP, backed off, is lowest. Only that one (and the
        // lowest on the axis) is measured for the floor.
        let axis_z = (rotation * Vector3::z()).z;
        let lowest = |on_axis: bool| {
            poses
                .iter()
                .filter(|p| !on_axis || p.back_mm == 0.0)
                .min_by(|a, b| {
                    let z = |p: &ToolPose| p.tcp_mm.z - p.back_mm * axis_z;
                    z(a).total_cmp(&z(b))
                })
        };
        for pose in [lowest(false), lowest(true)].into_iter().flatten() {
            for s in &self.solids {
                // A body whose bounding sphere clears the floor has no
                // vertex below it.
                let (centre, reach) = s.sphere();
                let u = centre - Vector3::z() * pose.back_mm;
                if pose.tcp_mm.z + (rotation * u).z - reach >= self.floor_z_mm {
                    continue;
                }
                let below = match s {
                    Solid::Capsule { a, b, radius } => [a, b]
                        .iter()
                        .any(|e| floor_depth(pose, e) + radius > PROOF_TOLERANCE_MM),
                    Solid::Hull { vertices, .. } => vertices
                        .iter()
                        .any(|v| floor_depth(pose, v) > PROOF_TOLERANCE_MM),
                };
                if below {
                    return true;
                }
            }
        }
        let inverse = rotation.inverse();
        for pose in poses {
            let back = Vector3::z() * pose.back_mm;
            // The tool's sphere in the world, for a first test of each bar.
            let centre = pose.tcp_mm + rotation * (self.centre - back);
            let reach = self.radius + bar_radius_mm;
            for [a, b] in bars_mm {
                if point_segment_distance(&centre, a, b) >= reach {
                    continue;
                }
                // The bar in the frame of the (backed-off) tool; a point's
                // lever is its distance from the turning point.
                let (a, b) = (
                    inverse * (a - pose.tcp_mm) + back,
                    inverse * (b - pose.tcp_mm) + back,
                );
                if self
                    .solids
                    .iter()
                    .any(|s| s.holds_bar_point(&a, &b, &back, bar_radius_mm, angle_rad))
                {
                    return true;
                }
            }
        }
        false
    }
}

impl Solid {
    /// A sphere around the body (TCP frame, mm): centre and radius.
    fn sphere(&self) -> (Vector3<f64>, f64) {
        match self {
            Solid::Capsule { a, b, radius } => ((a + b) / 2.0, (b - a).norm() / 2.0 + radius),
            Solid::Hull { centre, radius, .. } => (*centre, *radius),
        }
    }

    /// Whether some point of the axis `a`–`b` (TCP frame, mm) is nearer
    /// this body than `bar_radius_mm` by more than `angle_rad` times its
    /// lever (its distance from `pivot`, where the tool turns) and the
    /// tolerance: the capsule around it then overlaps the body for every
    /// rotation within that angle.
    fn holds_bar_point(
        &self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        pivot: &Vector3<f64>,
        bar_radius_mm: f64,
        angle_rad: f64,
    ) -> bool {
        let (centre, reach) = self.sphere();
        let reach = reach + bar_radius_mm;
        // The stretch of the axis within the bar's radius of the body's
        // bounding sphere.
        let d = b - a;
        let len2 = d.norm_squared();
        if len2 <= 0.0 {
            return false;
        }
        let t_mid = ((centre - a).dot(&d) / len2).clamp(0.0, 1.0);
        let off2 = (a + d * t_mid - centre).norm_squared();
        if off2 >= reach * reach {
            return false;
        }
        let half = ((reach * reach - off2).max(0.0) / len2).sqrt();
        let (t0, t1) = ((t_mid - half).max(0.0), (t_mid + half).min(1.0));
        // f(t): the body's signed distance from the axis point at t, less
        // what a witness there needs (a contact by more than angle × lever
        // and the tolerance). Both parts are convex in t, so f's minimum is
        // found by golden section, and f changes by at most `slope` per
        // unit of t: a bracket whose best value exceeds slope × its length
        // holds no witness. First on the cheap lower bound of the distance
        // (the widest face-plane offset, exact inside): most bars end there.
        let length = len2.sqrt();
        let slope = (1.0 + angle_rad) * length;
        let need =
            |x: &Vector3<f64>| bar_radius_mm - PROOF_TOLERANCE_MM - angle_rad * (x - pivot).norm();
        let bound = |t: f64| {
            let x = a + d * t;
            let (lower, exact) = self.signed_distance_bound(&x);
            (lower - need(&x), exact)
        };
        match golden_section(t0, t1, length, slope, bound) {
            Search::Witness => return true,
            Search::None => return false,
            Search::Unsure => {}
        }
        let exact = |t: f64| {
            let x = a + d * t;
            (self.signed_distance(&x) - need(&x), true)
        };
        matches!(
            golden_section(t0, t1, length, slope, exact),
            Search::Witness
        )
    }

    /// A lower bound on the signed distance from `x` (TCP frame, mm) to
    /// this body, and whether it is exact: the widest face-plane offset of
    /// a hull (its signed distance inside).
    fn signed_distance_bound(&self, x: &Vector3<f64>) -> (f64, bool) {
        match self {
            Solid::Capsule { a, b, radius } => (point_segment_distance(x, a, b) - radius, true),
            Solid::Hull { planes, .. } => {
                let widest = planes
                    .iter()
                    .map(|(n, h)| n.dot(x) - h)
                    .fold(f64::NEG_INFINITY, f64::max);
                (widest, widest <= 0.0)
            }
        }
    }

    /// The signed distance (mm; negative inside) from `x` (TCP frame) to
    /// this body; never below the true one (+∞ where rounding leaves no
    /// triangle to measure), so a contact it shows is one.
    fn signed_distance(&self, x: &Vector3<f64>) -> f64 {
        let (lower, exact) = self.signed_distance_bound(x);
        match self {
            Solid::Hull { triangles, .. } if !exact => {
                // Outside, the nearest boundary point lies on a triangle
                // whose plane has x on its outer side (x minus that point
                // is in the normal cone there): the others cannot be nearer.
                triangles
                    .iter()
                    .filter(|t| t.normal.dot(x) - t.offset > -VISIBLE_MM)
                    .map(|t| {
                        let [p, q, r] = &t.corners;
                        triangle_point_distance(p, q, r, x)
                    })
                    .fold(f64::INFINITY, f64::min)
            }
            _ => lower,
        }
    }
}

/// What [`golden_section`] found.
enum Search {
    /// A point whose exact value is below zero.
    Witness,
    /// No point of the bracket is below zero.
    None,
    /// Bounds below zero that are not exact: only an exact search can tell.
    Unsure,
}

/// Golden-section search for a point of [t0, t1] where the convex function
/// behind `value` is below zero. `value(t)` gives a lower bound of it at t
/// (itself convex) and whether the bound is exact there; `slope` bounds
/// its change per unit of t, and `length` (mm) is one unit's length.
fn golden_section(
    t0: f64,
    t1: f64,
    length: f64,
    slope: f64,
    value: impl Fn(f64) -> (f64, bool),
) -> Search {
    const INVERSE_PHI: f64 = 0.618_033_988_749_894_8;
    // Every value is measured here: an exact one below zero ends the
    // search, an inexact one only marks it unsure.
    let mut unsure = false;
    let mut measure = |t: f64| match value(t) {
        (v, true) if v < 0.0 => Err(Search::Witness),
        (v, _) => {
            unsure |= v < 0.0;
            Ok(v)
        }
    };
    let mut run = || -> Result<(), Search> {
        let (mut lo, mut hi) = (t0, t1);
        let (mut c, mut e) = (hi - INVERSE_PHI * (hi - lo), lo + INVERSE_PHI * (hi - lo));
        let (mut fc, mut fe) = (measure(c)?, measure(e)?);
        while fc.min(fe) < slope * (hi - lo) && (hi - lo) * length >= BRACKET_MM {
            if fc < fe {
                (hi, e, fe) = (e, c, fc);
                c = hi - INVERSE_PHI * (hi - lo);
                fc = measure(c)?;
            } else {
                (lo, c, fc) = (c, e, fe);
                e = lo + INVERSE_PHI * (hi - lo);
                fe = measure(e)?;
            }
        }
        Ok(())
    };
    match run() {
        Err(witness) => witness,
        // Settled by the slope, or bracketed to nothing: below zero only
        // where a bound was inexact.
        Ok(()) if unsure => Search::Unsure,
        Ok(()) => Search::None,
    }
}

/// Distance from `x` to the triangle `a`, `b`, `c`: to its plane where
/// `x` projects inside it, else to the nearest edge.
fn triangle_point_distance(
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    c: &Vector3<f64>,
    x: &Vector3<f64>,
) -> f64 {
    let normal = (b - a).cross(&(c - a));
    let area2 = normal.norm_squared();
    if area2 > 0.0 {
        // Barycentric signs of the projection: inside when all agree.
        let inside = [(a, b), (b, c), (c, a)]
            .iter()
            .all(|(p, q)| (*q - *p).cross(&(x - *p)).dot(&normal) >= 0.0);
        if inside {
            return (x - a).dot(&normal).abs() / area2.sqrt();
        }
    }
    point_segment_distance(x, a, b)
        .min(point_segment_distance(x, b, c))
        .min(point_segment_distance(x, c, a))
}

#[cfg(test)]
mod tests {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::super::test_checkers;
    use super::ToolPose;
    use crate::problem::generate::default_problem;
    use crate::problem::PrintedSet;

    /// What a proof claims holds: wherever `blocked_within` says every
    /// rotation within an angle of a drawn one collides, random rotations
    /// within that angle all meet the floor or a bar in the exact tool test
    /// (for both test robots, TCPs along random bars among random printed
    /// sets); and it proves something often, so the test is not vacuous.
    #[test]
    fn a_blocked_cell_holds_no_free_rotation() {
        let problem = default_problem();
        let m = problem.elements.len();
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        for c in test_checkers(&problem) {
            let solids = c.tool_solids();
            let radius_mm = c.elements().settings.diameter_m * 1e3 / 2.0;
            let (mut proven, mut checked) = (0, 0);
            for _ in 0..300 {
                let e = rng.random_range(0..m);
                let printed = PrintedSet::random_except(m, e, 0.7, &mut rng);
                let (a, b) = problem.element_points(e);
                let (a, b) = (Vector3::from(a), Vector3::from(b));
                let tcps_m: Vec<Vector3<f64>> =
                    (0..=4).map(|k| a + (b - a) * (k as f64 / 4.0)).collect();
                // Along the bar, and backed off up to 10 mm at both ends.
                let back_m = [0.0, 0.004, 0.01][rng.random_range(0..3)];
                let poses: Vec<ToolPose> = tcps_m
                    .iter()
                    .map(|p| ToolPose {
                        tcp_mm: p * 1e3,
                        back_mm: back_m * 1e3,
                    })
                    .collect();
                let bars: Vec<[Vector3<f64>; 2]> = c
                    .bars_within_tool_reach(a, b, 0.0, &printed)
                    .into_iter()
                    .filter_map(|x| c.elements().capsules[x].as_ref())
                    .map(|cap| {
                        [cap.segment.a, cap.segment.b]
                            .map(|v| Vector3::new(v.x as f64, v.y as f64, v.z as f64))
                    })
                    .collect();
                let rotation = UnitQuaternion::from_scaled_axis(Vector3::from_fn(|_, _| {
                    rng.random_range(-3.2..3.2)
                }));
                let angle = [0.0, 0.02, 0.1, 0.3][rng.random_range(0..4)];
                if !solids.blocked_within(&rotation, &poses, &bars, radius_mm, angle) {
                    continue;
                }
                proven += 1;
                for _ in 0..20 {
                    let axis = nalgebra::Unit::new_normalize(Vector3::from_fn(|_, _| {
                        rng.random_range(-1.0..1.0)
                    }));
                    let turned =
                        UnitQuaternion::from_axis_angle(&axis, angle * rng.random_range(0.0..1.0))
                            * rotation;
                    let back = turned * Vector3::new(0.0, 0.0, -back_m);
                    let poses: Vec<Isometry3<f64>> = tcps_m
                        .iter()
                        .map(|p| Isometry3::from_parts(Translation3::from(*p + back), turned))
                        .collect();
                    // Thinned bars and a lowered floor: what the exact test
                    // finds the proof's witnesses must be deep enough for.
                    let margin = super::super::PROOF_MARGIN_MM;
                    let hit = poses.iter().any(|t| c.tool_in_floor_within(t, margin))
                        || c.tool_contact_along_within(
                            &poses,
                            &printed,
                            &printed,
                            poses.len(),
                            margin,
                        )
                        .is_some();
                    assert!(hit, "bar {e}: a rotation within {angle} rad is clear");
                    checked += 1;
                }
            }
            assert!(proven > 30, "only {proven} proofs");
            assert!(checked > 600);
        }
    }

    /// A tool that grazes the floor by 0.02 mm: the search's tool test (0.05 mm
    /// margin) lets it pass, the proof's (0.005 mm) does not, and the proof
    /// closes it: contacts that shallow are what left bunny_full_tri's core
    /// unproven with the mesh robot.
    #[test]
    fn a_grazing_contact_is_proven() {
        let problem = default_problem();
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for c in test_checkers(&problem) {
            let solids = c.tool_solids();
            for _ in 0..20 {
                let rotation = UnitQuaternion::from_scaled_axis(Vector3::from_fn(|_, _| {
                    rng.random_range(-3.2..3.2)
                }));
                let at = |z_mm: f64| {
                    Isometry3::from_parts(Translation3::new(0.4, 0.1, z_mm * 1e-3), rotation)
                };
                // The TCP height (mm) at which the tool just touches the floor.
                let (mut lo, mut hi) = (-2000.0, 2000.0);
                while hi - lo > 1e-7 {
                    let mid = (lo + hi) / 2.0;
                    if c.tool_in_floor_within(&at(mid), 0.0) {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                let z = hi - 0.02;
                assert!(!c.tool_in_floor(&at(z)), "the search's test sees 0.02 mm");
                assert!(c.tool_in_floor_within(&at(z), super::super::PROOF_MARGIN_MM));
                let pose = ToolPose {
                    tcp_mm: Vector3::new(400.0, 100.0, z),
                    back_mm: 0.0,
                };
                assert!(solids.blocked_within(&rotation, &[pose], &[], 0.8, 0.0));
            }
        }
    }

    /// The signed distance to a hull against a box's, which is known in
    /// closed form: inside, minus the depth below the nearest face; outside,
    /// the length of the excess over the box along each axis.
    #[test]
    fn a_hulls_signed_distance_is_the_boxs() {
        let h = Vector3::new(20.0, 10.0, 5.0);
        let corners: Vec<Vector3<f64>> = (0..8)
            .map(|k| {
                Vector3::new(
                    if k & 1 == 0 { -h.x } else { h.x },
                    if k & 2 == 0 { -h.y } else { h.y },
                    if k & 4 == 0 { -h.z } else { h.z },
                )
            })
            .collect();
        let solid = super::Solid::hull(&corners).expect("a box spans volume");
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (mut inside, mut outside) = (0, 0);
        for _ in 0..2000 {
            let x = Vector3::from_fn(|i, _| rng.random_range(-2.0..2.0) * h[i]);
            let excess = Vector3::from_fn(|i, _| (x[i].abs() - h[i]).max(0.0));
            let want = if excess.norm() > 0.0 {
                outside += 1;
                excess.norm()
            } else {
                inside += 1;
                (0..3)
                    .map(|i| x[i].abs() - h[i])
                    .fold(f64::NEG_INFINITY, f64::max)
            };
            let got = solid.signed_distance(&x);
            assert!((got - want).abs() < 1e-9, "at {x:?}: {got} against {want}");
            let (bound, exact) = solid.signed_distance_bound(&x);
            assert!(bound <= got + 1e-12);
            assert_eq!(exact, want <= 0.0);
        }
        assert!(inside > 100 && outside > 100);
    }

    /// The search along a bar finds a witness where one exists, however
    /// narrow (with depth 0.49 the dip is 0.02 mm wide on a 100 mm bar,
    /// which points 0.5 mm apart could step over), and reports none where
    /// the function stays above zero, on a convex function with a known minimum.
    #[test]
    fn the_golden_section_finds_a_narrow_dip_and_no_false_one() {
        use super::{golden_section, Search};
        // |t - 0.3| · 100 - 0.5 + depth: below zero within 0.005 of 0.3
        // for depth 0, within 0.0001 for 0.49; never from 0.5 on.
        let length = 100.0;
        let slope = 100.0;
        for (depth, witness) in [(0.0, true), (0.49, true), (0.51, false), (1.0, false)] {
            let f = |t: f64| ((t - 0.3f64).abs() * 100.0 - 0.5 + depth, true);
            let found = matches!(golden_section(0.0, 1.0, length, slope, f), Search::Witness);
            assert_eq!(found, witness, "depth {depth}");
        }
        // A bound below zero that is not exact is not a witness.
        let f = |t: f64| ((t - 0.3f64).abs() * 100.0 - 0.5, false);
        assert!(matches!(
            golden_section(0.0, 1.0, length, slope, f),
            Search::Unsure
        ));
        // Far above zero: settled at once by the slope, without a search.
        let calls = std::cell::Cell::new(0);
        let f = |t: f64| {
            calls.set(calls.get() + 1);
            (t * 10.0 + 500.0, true)
        };
        assert!(matches!(
            golden_section(0.0, 1.0, length, slope, f),
            Search::None
        ));
        assert_eq!(calls.get(), 2);
    }
}
