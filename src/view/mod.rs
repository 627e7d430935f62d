//! THE PLAN VIEWER: one self-contained HTML file (WebGL, no network) that
//! plays a plan in 3D: the structure growing bar by bar, the robot drawn
//! from the collision model the plan was made with, transits as the tool
//! path. `plan.html#step=K` opens paused just after bar K is printed.
//!
//! The viewer is our own small WebGL program (`viewer.js`, under 400 lines)
//! rather than three.js: a plan needs lines, flat-shaded hulls, an orbit
//! camera and a timeline, which is less code than a bundled 600 KB library
//! and keeps the duck's file near 1 MB.

use nalgebra::{Point3, Vector3};
use serde_json::json;

use crate::geometry::convex_hull::convex_hull;
use crate::plan::{MotionKind, PlanFile};
use crate::problem::Problem;
use crate::robot::{Geometry, JointMotion, Robot, DOF};
use crate::trajectory::{motion_paths, time_plan, TimingSettings};

const TEMPLATE: &str = include_str!("viewer.html");
const SCRIPT: &str = include_str!("viewer.js");

/// Hull vertices above this are clustered on a grid first (decimation).
const MAX_HULL_POINTS: usize = 1500;

/// Why a plan cannot be shown.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    #[error("field `robot.joints`: the plan has {plan} joints, the robot {robot}")]
    JointCount { plan: usize, robot: usize },
    #[error("field `motions[{motion}].path[{waypoint}]`: {reason}")]
    Waypoint {
        motion: usize,
        waypoint: usize,
        reason: String,
    },
    #[error(
        "field `sequence[{index}]`: element {element} is not in the problem ({elements} elements)"
    )]
    Element {
        index: usize,
        element: usize,
        elements: usize,
    },
}

/// The viewer page for `plan` on `problem`, with `robot` drawn.
/// `subtitle` is shown under the structure's name.
pub fn viewer_html(
    plan: &PlanFile,
    problem: &Problem,
    robot: &Robot,
    subtitle: &str,
) -> Result<String, ViewError> {
    let data = viewer_data(plan, problem, robot, subtitle)?;
    // `</` would end the script element early.
    let data = data.to_string().replace("</", "<\\/");
    let title = crate::render::structure::escape_text(&format!("{} — filament plan", problem.name));
    Ok(TEMPLATE
        .replace("{{TITLE}}", &title)
        .replace("{{DATA}}", &data)
        .replace("{{SCRIPT}}", SCRIPT))
}

fn viewer_data(
    plan: &PlanFile,
    problem: &Problem,
    robot: &Robot,
    subtitle: &str,
) -> Result<serde_json::Value, ViewError> {
    if plan.robot.joints.len() != DOF || robot.joint_names.len() != DOF {
        return Err(ViewError::JointCount {
            plan: plan.robot.joints.len(),
            robot: robot.joint_names.len(),
        });
    }
    let m = problem.elements.len();
    for (index, s) in plan.sequence.iter().enumerate() {
        if s.element >= m || s.from >= problem.nodes.len() || s.to >= problem.nodes.len() {
            return Err(ViewError::Element {
                index,
                element: s.element,
                elements: m,
            });
        }
    }
    // Joint values, quantised to 16 bits over each joint's range in the plan.
    let mut lo = [f64::INFINITY; DOF];
    let mut hi = [f64::NEG_INFINITY; DOF];
    for (mi, motion) in plan.motions.iter().enumerate() {
        if let Some(e) = motion.element.filter(|&e| e >= m) {
            return Err(ViewError::Element {
                index: mi,
                element: e,
                elements: m,
            });
        }
        for (wi, q) in motion.path.iter().enumerate() {
            if q.len() != DOF || !q.iter().all(|v| v.is_finite()) {
                return Err(ViewError::Waypoint {
                    motion: mi,
                    waypoint: wi,
                    reason: format!("expected {DOF} finite joint values"),
                });
            }
            for k in 0..DOF {
                lo[k] = lo[k].min(q[k]);
                hi[k] = hi[k].max(q[k]);
            }
        }
    }
    for k in 0..DOF {
        if !lo[k].is_finite() {
            (lo[k], hi[k]) = (
                robot.initial_configuration[k],
                robot.initial_configuration[k],
            );
        }
        if hi[k] - lo[k] < 1e-9 {
            hi[k] = lo[k] + 1e-9;
        }
    }
    // When each waypoint is reached at the default speeds (print time), as
    // steps in milliseconds; `None` if the robot has no velocity limits.
    let times = print_times(plan, robot);
    let mut path = Vec::new();
    let mut counts = Vec::with_capacity(plan.motions.len());
    for motion in &plan.motions {
        counts.push(motion.path.len());
        for q in &motion.path {
            for k in 0..DOF {
                let u = ((q[k] - lo[k]) / (hi[k] - lo[k]) * 65535.0).round() as i64 - 32768;
                path.extend_from_slice(&(u.clamp(-32768, 32767) as i16).to_le_bytes());
            }
        }
    }
    let kind = |k: MotionKind| match k {
        MotionKind::Transit => 0,
        MotionKind::Approach => 1,
        MotionKind::Extrusion => 2,
        MotionKind::Retreat => 3,
    };
    let round = |v: f64| (v * 1e5).round() / 1e5;
    let nodes: Vec<f64> = problem
        .nodes
        .iter()
        .flat_map(|n| n.position_m.map(round))
        .collect();
    let links: Vec<serde_json::Value> = robot
        .links
        .iter()
        .map(|link| {
            let (parent, origin, joint, axis) = match &link.parent {
                None => (
                    -1i64,
                    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
                    -1i64,
                    [0.0, 0.0, 1.0],
                ),
                Some(p) => {
                    let t = p.origin.translation.vector;
                    let r = p.origin.rotation;
                    let (j, a) = match &p.motion {
                        JointMotion::Fixed => (-1, [0.0, 0.0, 1.0]),
                        JointMotion::Revolute { index, axis } => {
                            (*index as i64, [axis.x, axis.y, axis.z])
                        }
                    };
                    (p.link as i64, [t.x, t.y, t.z, r.i, r.j, r.k, r.w], j, a)
                }
            };
            json!({
                "name": link.name,
                "parent": parent,
                "origin": origin,
                "joint": joint,
                "axis": axis,
                "mesh": base64(&link_triangles(link)),
            })
        })
        .collect();
    Ok(json!({
        "name": problem.name,
        "subtitle": subtitle,
        "complete": plan.complete,
        "nodes": nodes,
        "grounded": problem.nodes.iter().enumerate().filter(|(_, n)| n.is_grounded).map(|(i, _)| i).collect::<Vec<_>>(),
        "elements": problem.elements.iter().flat_map(|e| e.nodes).collect::<Vec<_>>(),
        "sequence": plan.sequence.iter().flat_map(|s| [s.element, s.from, s.to]).collect::<Vec<_>>(),
        "joints": plan.robot.joints,
        "q_lo": lo,
        "q_hi": hi,
        "motions": {
            "kind": plan.motions.iter().map(|mo| kind(mo.kind)).collect::<Vec<_>>(),
            "element": plan.motions.iter().map(|mo| mo.element.map(|e| e as i64).unwrap_or(-1)).collect::<Vec<_>>(),
            "waypoints": counts,
        },
        "path": base64(&path),
        "time_steps_ms": times.as_ref().map(|t| base64(&t.0)),
        "print_time_s": times.as_ref().map(|t| t.1),
        "robot": {"name": robot.name, "links": links, "tcp": robot.tcp_link},
    }))
}

/// Per waypoint, the milliseconds since the previous one (u16 LE; the
/// first of the plan 0), and the total print time (s), at the default
/// speeds of [`TimingSettings::defaults`].
fn print_times(plan: &PlanFile, robot: &Robot) -> Option<(Vec<u8>, f64)> {
    let settings = TimingSettings::defaults(robot)?;
    let paths: Vec<Vec<crate::robot::Configuration>> = plan
        .motions
        .iter()
        .map(|m| m.configurations())
        .collect::<Option<_>>()?;
    let timed = time_plan(&motion_paths(plan, &paths), robot, &settings).ok()?;
    let mut out = Vec::new();
    let mut last_ms = 0.0f64;
    for (i, m) in plan.motions.iter().enumerate() {
        for t in timed.waypoint_times(i, m.path.len()) {
            let ms = (t * 1e3).round();
            let step = (ms - last_ms).clamp(0.0, 65535.0);
            out.extend_from_slice(&(step as u16).to_le_bytes());
            last_ms += step;
        }
    }
    Some((out, timed.print_time().total_s))
}

/// The link's collision shapes as flat triangles (x, y, z f32 per corner,
/// little-endian) in the link frame: each shape's convex hull, which is
/// what the collision model checks.
fn link_triangles(link: &crate::robot::Link) -> Vec<u8> {
    let mut out = Vec::new();
    for shape in &link.collision {
        let local = shape_points(&shape.geometry);
        let mut pts: Vec<Vector3<f64>> = local
            .iter()
            .map(|p| (shape.origin * Point3::from(*p)).coords)
            .collect();
        if pts.len() > MAX_HULL_POINTS {
            pts = cluster(&pts, 48);
        }
        let Some(hull) = convex_hull(&pts) else {
            continue;
        };
        for t in &hull.triangles {
            for &i in t {
                for c in hull.vertices[i as usize].iter() {
                    out.extend_from_slice(&(*c as f32).to_le_bytes());
                }
            }
        }
    }
    out
}

/// Points describing a shape (its hull is the shape or holds it within a
/// few per cent: cylinders, spheres and capsules are polygonised).
fn shape_points(g: &Geometry) -> Vec<Vector3<f64>> {
    const SEG: usize = 24;
    let ring = |r: f64, z: f64, out: &mut Vec<Vector3<f64>>| {
        for k in 0..SEG {
            let a = k as f64 / SEG as f64 * std::f64::consts::TAU;
            out.push(Vector3::new(r * a.cos(), r * a.sin(), z));
        }
    };
    let mut out = Vec::new();
    match g {
        Geometry::Box { half_extents_m: h } => {
            for k in 0..8 {
                out.push(Vector3::new(
                    if k & 1 == 0 { -h[0] } else { h[0] },
                    if k & 2 == 0 { -h[1] } else { h[1] },
                    if k & 4 == 0 { -h[2] } else { h[2] },
                ));
            }
        }
        Geometry::Cylinder {
            radius_m,
            half_length_m,
        } => {
            ring(*radius_m, -half_length_m, &mut out);
            ring(*radius_m, *half_length_m, &mut out);
        }
        Geometry::Sphere { radius_m } => sphere(*radius_m, 0.0, 0.0, &mut out),
        Geometry::Capsule {
            radius_m,
            half_length_m,
        } => sphere(*radius_m, -half_length_m, *half_length_m, &mut out),
        Geometry::ConvexHull { points_m, .. } => {
            out.extend(points_m.iter().map(|p| Vector3::new(p[0], p[1], p[2])))
        }
    }
    out
}

/// A polygonised sphere of radius `r`, its lower half centred at z = `z0`
/// and upper half at z = `z1` (a capsule when they differ).
fn sphere(r: f64, z0: f64, z1: f64, out: &mut Vec<Vector3<f64>>) {
    for i in 0..=8 {
        let phi = (i as f64 / 8.0 - 0.5) * std::f64::consts::PI;
        let zc = if phi < 0.0 { z0 } else { z1 };
        for k in 0..16 {
            let a = k as f64 / 16.0 * std::f64::consts::TAU;
            out.push(Vector3::new(
                r * phi.cos() * a.cos(),
                r * phi.cos() * a.sin(),
                zc + r * phi.sin(),
            ));
        }
    }
}

/// One point per occupied cell of a `cells`³ grid over the points' box:
/// the extreme point of each cell along the cell's outward direction would
/// be better, but a viewer only needs the shape.
fn cluster(pts: &[Vector3<f64>], cells: usize) -> Vec<Vector3<f64>> {
    let (mut lo, mut hi) = (pts[0], pts[0]);
    for p in pts {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let size = (hi - lo).max() / cells as f64;
    let mut seen = std::collections::HashSet::new();
    pts.iter()
        .filter(|p| {
            let c = ((*p - lo) / size.max(1e-12)).map(|v| v as i64);
            seen.insert((c.x, c.y, c.z))
        })
        .copied()
        .collect()
}

/// Standard base64 (RFC 4648) with padding.
fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= chunk.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc_4648_vectors() {
        for (raw, enc) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(raw.as_bytes()), enc);
        }
    }

    #[test]
    fn every_default_link_with_a_body_gets_triangles() {
        let robot = Robot::default_robot().unwrap();
        for link in &robot.links {
            let tris = link_triangles(link);
            assert_eq!(tris.len() % 36, 0);
            assert_eq!(link.collision.is_empty(), tris.is_empty(), "{}", link.name);
        }
    }
}
