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

/// Allowance (mm): a margin below it proves nothing. Above the exact tool
/// test's own margin, so that it finds each proven contact. Vertices and
/// planes are f32 millimetres (about 1e-4 mm at a metre), hull planes drop
/// slivers thinner than 1e-7 of the body's size.
const PROOF_TOLERANCE_MM: f64 = 0.06;

/// Bar points are tested this far apart (mm) along the part of the bar
/// inside a body's bounding sphere.
const BAR_POINT_SPACING_MM: f64 = 0.5;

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
        /// The hull's boundary triangles, for distances from outside.
        triangles: Vec<[Vector3<f64>; 3]>,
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
                    let Some(hull) = convex_hull(&points) else {
                        continue;
                    };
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
                    let vertices = hull.vertices.clone();
                    let triangles = hull
                        .triangles
                        .iter()
                        .map(|t| t.map(|i| hull.vertices[i as usize]))
                        .collect();
                    solids.push(Solid::Hull {
                        vertices,
                        planes,
                        triangles,
                        centre,
                        radius,
                    });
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
        let n = (((t1 - t0) * len2.sqrt() / BAR_POINT_SPACING_MM).ceil() as usize).max(1);
        (0..=n).any(|k| {
            let x = a + d * (t0 + (t1 - t0) * k as f64 / n as f64);
            let limit = bar_radius_mm - PROOF_TOLERANCE_MM - angle_rad * (x - pivot).norm();
            self.signed_distance_below(&x, limit)
        })
    }

    /// Whether the signed distance (mm; negative inside) from `x` (TCP
    /// frame) to this body is below `limit`.
    fn signed_distance_below(&self, x: &Vector3<f64>, limit: f64) -> bool {
        match self {
            Solid::Capsule { a, b, radius } => point_segment_distance(x, a, b) - radius < limit,
            Solid::Hull {
                planes, triangles, ..
            } => {
                // Inside, the signed distance is the largest plane offset
                // (the nearest face); outside, that is a lower bound.
                let mut widest = f64::NEG_INFINITY;
                for (n, h) in planes {
                    widest = widest.max(n.dot(x) - h);
                    if widest >= limit {
                        return false;
                    }
                }
                if widest <= 0.0 {
                    return true;
                }
                triangles
                    .iter()
                    .any(|[p, q, r]| triangle_point_distance(p, q, r, x) < limit)
            }
        }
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
                    let hit = poses.iter().any(|t| c.tool_in_floor(t))
                        || c.tool_contact_along(&poses, &printed, &printed, poses.len())
                            .is_some();
                    assert!(hit, "bar {e}: a rotation within {angle} rad is clear");
                    checked += 1;
                }
            }
            assert!(proven > 30, "only {proven} proofs");
            assert!(checked > 600);
        }
    }
}
