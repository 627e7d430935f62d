//! STANDS IN: whether a proof that a structure has no plan for one robot
//! (the inner) holds for another (the outer). It does when every
//! configuration the outer may take the inner may take too, and every
//! contact of the inner is one of the outer: the same kinematic tree and
//! TCP, joint limits no wider, every self pair the inner checks checked,
//! and each of the inner's collision shapes inside the union of the outer's
//! shapes of the same link. Then a plan clear for the outer would be clear
//! for the inner, which has none.
//!
//! The shape test is exact, not sampled: a convex shape lies inside one
//! convex solid when its vertices do; a shape that no single solid holds is
//! cut by a face plane of a solid into the part that solid holds (its
//! vertices are inside) and a rest that the others must hold, and so on.
//! An envelope cut into slabs (`filament robot envelope`) is undone by its
//! own slab planes.

use nalgebra::{Point3, Vector3};

use super::convex_hull::convex_hull;
use super::enclosure::{corner_points, Solid};
use crate::robot::{Geometry, JointMotion, Robot};

/// Cuts of one shape before it counts as not enclosed.
const MAX_CUTS: usize = 12;

/// How far outside a solid a vertex may lie for round-off (metres): shapes
/// come from f32 STL files (a K-DOP's vertices stray up to 0.08 µm from its
/// own face planes), and the cut pieces' new vertices lie on a solid's face
/// plane. The proof's contacts are at least
/// [`super::collision::PROOF_MARGIN_MM`] (5 µm) deep, so a contact of the
/// stand-in is still one of the robot.
const ROUND_OFF_M: f64 = 1e-6;

/// Joint origins and axes that differ by more than this are different (m, rad).
const SAME_FRAME: f64 = 1e-9;

/// `Ok` when a proof of "no plan" for `inner` holds for `outer`; else the
/// first reason it does not, naming the link, joint or shape.
pub fn stands_in_for(outer: &Robot, inner: &Robot) -> Result<(), String> {
    same_kinematics(outer, inner)?;
    for k in 0..outer.limits.len() {
        let (o, i) = (&outer.limits[k], &inner.limits[k]);
        if o.lower_rad < i.lower_rad - SAME_FRAME || o.upper_rad > i.upper_rad + SAME_FRAME {
            return Err(format!(
                "joint {}: the robot's limits [{:.6}, {:.6}] rad are wider than the stand-in's [{:.6}, {:.6}]",
                outer.joint_names[k], o.lower_rad, o.upper_rad, i.lower_rad, i.upper_rad
            ));
        }
    }
    checked_pairs(outer, inner)?;
    for link in inner.links.iter().filter(|l| !l.collision.is_empty()) {
        let solids = Solid::of_link(outer, &link.name);
        for (ci, c) in link.collision.iter().enumerate() {
            let name = match &c.geometry {
                Geometry::ConvexHull { mesh, .. } => mesh.clone(),
                _ => format!("collision {ci}"),
            };
            let Some(vertices) = corner_points(c) else {
                return Err(format!(
                    "link {}, {name}: a round shape; only meshes and boxes can be shown enclosed",
                    link.name
                ));
            };
            let vertices: Vec<Vector3<f64>> = vertices.iter().map(|p| p.coords).collect();
            if !hull_within(&vertices, &solids, MAX_CUTS) {
                return Err(format!(
                    "link {}, {name}: not inside the robot's shapes of that link",
                    link.name
                ));
            }
        }
    }
    Ok(())
}

/// Every link of `inner` is in `outer`, with the same parent, joint frame
/// and motion, and the TCP is the same link.
fn same_kinematics(outer: &Robot, inner: &Robot) -> Result<(), String> {
    if outer.joint_names != inner.joint_names {
        return Err(format!(
            "the actuated joints differ: {:?} and the stand-in's {:?}",
            outer.joint_names, inner.joint_names
        ));
    }
    if outer.links[outer.tcp_link].name != inner.links[inner.tcp_link].name {
        return Err(format!(
            "the TCP differs: link {} and the stand-in's {}",
            outer.links[outer.tcp_link].name, inner.links[inner.tcp_link].name
        ));
    }
    for link in &inner.links {
        let Some(o) = outer.link_index(&link.name) else {
            return Err(format!("link {}: not in the robot", link.name));
        };
        let differs = || {
            Err(format!(
                "link {}: its joint differs from the robot's",
                link.name
            ))
        };
        match (&outer.links[o].parent, &link.parent) {
            (None, None) => {}
            (Some(a), Some(b)) => {
                let a_parent = &outer.links[a.link].name;
                let b_parent = &inner.links[b.link].name;
                let frame = (a.origin.translation.vector - b.origin.translation.vector).norm()
                    <= SAME_FRAME
                    && a.origin.rotation.angle_to(&b.origin.rotation) <= SAME_FRAME;
                let motion = match (&a.motion, &b.motion) {
                    (JointMotion::Fixed, JointMotion::Fixed) => true,
                    (
                        JointMotion::Revolute { index: i, axis: x },
                        JointMotion::Revolute { index: j, axis: y },
                    ) => i == j && (x.as_ref() - y.as_ref()).norm() <= SAME_FRAME,
                    _ => false,
                };
                if a_parent != b_parent || !frame || !motion {
                    return differs();
                }
            }
            _ => return differs(),
        }
    }
    Ok(())
}

/// Every pair of `inner`'s links with shapes that it checks, `outer` checks.
fn checked_pairs(outer: &Robot, inner: &Robot) -> Result<(), String> {
    let shaped: Vec<usize> = (0..inner.links.len())
        .filter(|&l| !inner.links[l].collision.is_empty())
        .collect();
    for (k, &a) in shaped.iter().enumerate() {
        for &b in &shaped[k + 1..] {
            if inner.is_disabled_pair(a, b) {
                continue;
            }
            let (na, nb) = (&inner.links[a].name, &inner.links[b].name);
            let (Some(oa), Some(ob)) = (outer.link_index(na), outer.link_index(nb)) else {
                continue;
            };
            if outer.is_disabled_pair(oa, ob) {
                return Err(format!(
                    "links {na} and {nb}: the stand-in checks them against each other, the robot does not"
                ));
            }
        }
    }
    Ok(())
}

/// Whether the convex hull of `points` lies inside the union of `solids`
/// (each convex), cutting it at most `cuts` times.
fn hull_within(points: &[Vector3<f64>], solids: &[Solid], cuts: usize) -> bool {
    let inside = |pts: &[Vector3<f64>], s: &Solid| {
        pts.iter()
            .all(|p| s.depth_m(&Point3::from(*p)) >= -ROUND_OFF_M)
    };
    if solids.iter().any(|s| inside(points, s)) {
        return true;
    }
    if cuts == 0 {
        return false;
    }
    let Some(hull) = convex_hull(points) else {
        // No volume: a flat piece is held by a solid whose vertices test
        // above says so, or is not shown held.
        return false;
    };
    let edges = hull.edges();
    // A face plane of some solid that leaves part of the hull on each side,
    // the solid's side held by the solid: the rest must be held by the union.
    for s in solids {
        for (n, h) in s.planes_in_link() {
            let side: Vec<f64> = hull.vertices.iter().map(|v| n.dot(v) - h).collect();
            let (below, above) = (
                side.iter().any(|&d| d < -ROUND_OFF_M),
                side.iter().any(|&d| d > ROUND_OFF_M),
            );
            if !(below && above) {
                continue;
            }
            let (near, far) = cut(&hull.vertices, &edges, &side);
            if inside(&near, s) {
                return hull_within(&far, solids, cuts - 1);
            }
        }
    }
    false
}

/// The vertices of a convex polytope (`vertices`, `edges`) on each side of
/// a plane (`side`: each vertex's signed distance, negative on the solid's
/// side): those on it, and where its edges cross the plane.
fn cut(
    vertices: &[Vector3<f64>],
    edges: &[[usize; 2]],
    side: &[f64],
) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    let (mut near, mut far) = (Vec::new(), Vec::new());
    for (v, &d) in vertices.iter().zip(side) {
        if d <= 0.0 {
            near.push(*v);
        }
        if d >= 0.0 {
            far.push(*v);
        }
    }
    for &[a, b] in edges {
        let (da, db) = (side[a], side[b]);
        if (da < 0.0 && db > 0.0) || (da > 0.0 && db < 0.0) {
            let t = da / (da - db);
            let x = vertices[a] + (vertices[b] - vertices[a]) * t;
            near.push(x);
            far.push(x);
        }
    }
    (near, far)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::CollisionGeometry;
    use nalgebra::Isometry3;

    fn hull_solid(points: &[[f64; 3]]) -> Solid {
        Solid::of(&CollisionGeometry {
            origin: Isometry3::identity(),
            geometry: Geometry::ConvexHull {
                mesh: "test".into(),
                points_m: points.to_vec(),
            },
        })
        .unwrap()
    }

    fn cube(lo: [f64; 3], hi: [f64; 3]) -> Vec<[f64; 3]> {
        (0..8)
            .map(|i| {
                let pick = |k: usize| if i & (1 << k) == 0 { lo[k] } else { hi[k] };
                [pick(0), pick(1), pick(2)]
            })
            .collect()
    }

    fn points(p: &[[f64; 3]]) -> Vec<Vector3<f64>> {
        p.iter().map(|x| Vector3::from(*x)).collect()
    }

    /// A bar held by two boxes that overlap along it is enclosed (no one
    /// box holds it); with a gap between them it is not, though every one of
    /// its vertices lies inside a box.
    #[test]
    fn a_shape_across_two_solids_is_enclosed_only_without_a_gap() {
        let bar = points(&cube([0.0, 0.0, 0.0], [2.0, 1.0, 1.0]));
        let joined = [
            hull_solid(&cube([-0.1, -0.1, -0.1], [1.2, 1.1, 1.1])),
            hull_solid(&cube([1.0, -0.1, -0.1], [2.1, 1.1, 1.1])),
        ];
        assert!(!joined
            .iter()
            .any(|s| bar.iter().all(|p| s.depth_m(&Point3::from(*p)) >= 0.0)));
        assert!(hull_within(&bar, &joined, MAX_CUTS));
        let gap = [
            hull_solid(&cube([-0.1, -0.1, -0.1], [0.9, 1.1, 1.1])),
            hull_solid(&cube([1.1, -0.1, -0.1], [2.1, 1.1, 1.1])),
        ];
        assert!(bar
            .iter()
            .all(|p| gap.iter().any(|s| s.depth_m(&Point3::from(*p)) >= 0.0)));
        assert!(!hull_within(&bar, &gap, MAX_CUTS));
    }

    /// A shape poking out of its one solid by 2 µm is not enclosed.
    #[test]
    fn two_micrometres_outside_is_outside() {
        let solid = [hull_solid(&cube([0.0; 3], [1.0; 3]))];
        let mut shape = cube([0.1; 3], [0.9; 3]);
        assert!(hull_within(&points(&shape), &solid, MAX_CUTS));
        shape[7] = [1.0 + 2e-6, 0.9, 0.9];
        assert!(!hull_within(&points(&shape), &solid, MAX_CUTS));
    }
}
