//! ENCLOSES: does one robot description hold another? Every vertex of every
//! collision shape of the reference, in its link's frame, must lie inside
//! the union of the model's shapes of the link with the same name.

use nalgebra::{Point3, Vector3};
use serde::Serialize;

use crate::robot::{CollisionGeometry, Geometry, Robot};

/// How far inside one link's model shapes the reference's vertices lie.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LinkEnclosure {
    pub link: String,
    /// Vertices checked.
    pub vertices: usize,
    /// Vertices not required to be inside (within the TCP exemption).
    pub exempt: usize,
    /// The smallest margin: depth of the worst vertex inside the model
    /// (metres, negative: outside by that much).
    pub min_margin_m: f64,
    /// The worst vertex, link frame, metres, and the shape it belongs to.
    pub worst_vertex_m: [f64; 3],
    pub worst_shape: String,
}

/// The answer for a whole robot.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct EnclosureReport {
    pub links: Vec<LinkEnclosure>,
    /// Reference links with shapes that the model lacks or leaves bare.
    pub missing_links: Vec<String>,
    /// Vertices of the TCP's link within this distance of the TCP were exempt (metres).
    pub exempt_radius_m: f64,
}

impl EnclosureReport {
    /// Whether every vertex is inside with margin ≥ 0.
    pub fn holds(&self) -> bool {
        self.missing_links.is_empty() && self.links.iter().all(|l| l.min_margin_m >= 0.0)
    }

    /// The smallest margin over all links (metres).
    pub fn min_margin_m(&self) -> f64 {
        self.links
            .iter()
            .map(|l| l.min_margin_m)
            .fold(f64::INFINITY, f64::min)
    }
}

/// A model shape that can say how deep a point lies inside it.
pub(super) enum Solid {
    Analytic(CollisionGeometry),
    /// The hull's face planes (outward unit normal, offset; metres).
    Hull(nalgebra::Isometry3<f64>, Vec<(Vector3<f64>, f64)>),
}

impl Solid {
    /// The face planes in the link frame (outward unit normal, offset;
    /// metres); none for round shapes.
    pub(super) fn planes_in_link(&self) -> Vec<(Vector3<f64>, f64)> {
        match self {
            Solid::Hull(origin, planes) => planes
                .iter()
                .map(|(n, h)| {
                    let n_link = origin.rotation * n;
                    (n_link, h + n_link.dot(&origin.translation.vector))
                })
                .collect(),
            Solid::Analytic(c) => match &c.geometry {
                Geometry::Box { half_extents_m: e } => (0..3)
                    .flat_map(|k| {
                        [1.0, -1.0].map(|sign| {
                            let mut n = Vector3::zeros();
                            n[k] = sign;
                            let n_link = c.origin.rotation * n;
                            (n_link, e[k] + n_link.dot(&c.origin.translation.vector))
                        })
                    })
                    .collect(),
                _ => Vec::new(),
            },
        }
    }
}

impl Solid {
    /// The solids of `robot`'s link named `link` (none when it has no such link).
    pub(super) fn of_link(robot: &Robot, link: &str) -> Vec<Solid> {
        robot
            .link_index(link)
            .map(|m| {
                robot.links[m]
                    .collision
                    .iter()
                    .filter_map(Solid::of)
                    .collect()
            })
            .unwrap_or_default()
    }

    pub(super) fn of(c: &CollisionGeometry) -> Option<Solid> {
        Some(match &c.geometry {
            Geometry::ConvexHull { points_m, .. } => Solid::Hull(c.origin, face_planes(points_m)?),
            _ => Solid::Analytic(c.clone()),
        })
    }

    /// Depth of `p` (link frame, metres) inside the shape: positive inside,
    /// negative outside (for boxes and cylinders outside, a lower bound of
    /// minus the distance, which is all the sign test needs).
    pub(super) fn depth_m(&self, p: &Point3<f64>) -> f64 {
        match self {
            Solid::Analytic(c) => {
                let l = c.origin.inverse_transform_point(p);
                match &c.geometry {
                    Geometry::Box { half_extents_m: h } => (0..3)
                        .map(|k| h[k] - l[k].abs())
                        .fold(f64::INFINITY, f64::min),
                    Geometry::Cylinder {
                        radius_m,
                        half_length_m,
                    } => (radius_m - l.x.hypot(l.y)).min(half_length_m - l.z.abs()),
                    Geometry::Capsule {
                        radius_m,
                        half_length_m,
                    } => {
                        let z = l.z.clamp(-half_length_m, *half_length_m);
                        radius_m - (l.coords - Vector3::new(0.0, 0.0, z)).norm()
                    }
                    Geometry::Sphere { radius_m } => radius_m - l.coords.norm(),
                    Geometry::ConvexHull { .. } => unreachable!("hulls are Solid::Hull"),
                }
            }
            // Exact inside (the nearest face plane); outside, the farthest
            // plane is a lower bound of the distance.
            Solid::Hull(origin, planes) => {
                let l = origin.inverse_transform_point(p).coords;
                planes
                    .iter()
                    .map(|(n, h)| h - n.dot(&l))
                    .fold(f64::INFINITY, f64::min)
            }
        }
    }
}

/// The face planes of the convex hull of `points_m` (outward unit normal
/// and offset, metres), from the f64 hull: depths are exact.
fn face_planes(points_m: &[[f64; 3]]) -> Option<Vec<(Vector3<f64>, f64)>> {
    let pts: Vec<Vector3<f64>> = points_m.iter().map(|p| Vector3::from(*p)).collect();
    Some(super::convex_hull::convex_hull(&pts)?.planes())
}

/// Points that stand for a reference shape: a mesh's vertices, a box's
/// corners, rings on round primitives (link frame, metres).
fn shape_points(c: &CollisionGeometry) -> Vec<Point3<f64>> {
    let local: Vec<Point3<f64>> = match &c.geometry {
        Geometry::ConvexHull { .. } | Geometry::Box { .. } => {
            return corner_points(c).unwrap_or_default()
        }
        Geometry::Sphere { radius_m } => ring_points(*radius_m, 0.0, true),
        Geometry::Cylinder {
            radius_m,
            half_length_m,
        } => {
            let mut v = ring_points(*radius_m, *half_length_m, false);
            v.extend(ring_points(*radius_m, -half_length_m, false));
            v
        }
        Geometry::Capsule {
            radius_m,
            half_length_m,
        } => {
            let mut v = ring_points(*radius_m, *half_length_m, true);
            v.extend(ring_points(*radius_m, -half_length_m, true));
            v
        }
    };
    local.into_iter().map(|p| c.origin * p).collect()
}

/// The vertices of a mesh's hull or a box, in the link frame (metres),
/// whose hull is the shape; `None` for round shapes.
pub(super) fn corner_points(c: &CollisionGeometry) -> Option<Vec<Point3<f64>>> {
    let local: Vec<Point3<f64>> = match &c.geometry {
        Geometry::ConvexHull { points_m, .. } => {
            points_m.iter().map(|p| Point3::from(*p)).collect()
        }
        Geometry::Box { half_extents_m: h } => (0..8)
            .map(|i| {
                let s = |b: usize| if i & (1 << b) == 0 { -1.0 } else { 1.0 };
                Point3::new(s(0) * h[0], s(1) * h[1], s(2) * h[2])
            })
            .collect(),
        _ => return None,
    };
    Some(local.into_iter().map(|p| c.origin * p).collect())
}

/// 32 points on a circle of `radius` at height `z`; with `sphere`, a
/// sphere of points around (0, 0, z) instead.
fn ring_points(radius: f64, z: f64, sphere: bool) -> Vec<Point3<f64>> {
    let mut out = Vec::new();
    let rings: &[f64] = if sphere {
        &[-1.0, -0.7, -0.35, 0.0, 0.35, 0.7, 1.0]
    } else {
        &[0.0]
    };
    for &s in rings {
        let (r, dz) = (radius * (1.0 - s * s).sqrt(), radius * s);
        for k in 0..32 {
            let a = k as f64 * std::f64::consts::TAU / 32.0;
            out.push(Point3::new(r * a.cos(), r * a.sin(), z + dz));
        }
    }
    out
}

/// Checks that `model` encloses `reference`, link by link (matched by name).
/// Vertices of the reference's TCP link (or its first ancestor with shapes)
/// within `exempt_radius_m` of the TCP are counted but not required.
pub fn check_enclosure(model: &Robot, reference: &Robot, exempt_radius_m: f64) -> EnclosureReport {
    let mut report = EnclosureReport {
        exempt_radius_m,
        ..EnclosureReport::default()
    };
    let nozzle = reference.nozzle_link();
    let tcp = reference.tcp_in_nozzle_link().translation.vector;
    for (li, link) in reference.links.iter().enumerate() {
        if link.collision.is_empty() {
            continue;
        }
        let solids = Solid::of_link(model, &link.name);
        if solids.is_empty() {
            report.missing_links.push(link.name.clone());
            continue;
        }
        let mut e = LinkEnclosure {
            link: link.name.clone(),
            vertices: 0,
            exempt: 0,
            min_margin_m: f64::INFINITY,
            worst_vertex_m: [0.0; 3],
            worst_shape: String::new(),
        };
        for (ci, c) in link.collision.iter().enumerate() {
            let shape_name = match &c.geometry {
                Geometry::ConvexHull { mesh, .. } => mesh.clone(),
                other => format!("collision {ci} ({})", geometry_kind(other)),
            };
            for p in shape_points(c) {
                e.vertices += 1;
                if li == nozzle && (p.coords - tcp).norm() <= exempt_radius_m {
                    e.exempt += 1;
                    continue;
                }
                let margin = solids
                    .iter()
                    .map(|s| s.depth_m(&p))
                    .fold(f64::NEG_INFINITY, f64::max);
                if margin < e.min_margin_m {
                    e.min_margin_m = margin;
                    e.worst_vertex_m = p.coords.into();
                    e.worst_shape = shape_name.clone();
                }
            }
        }
        report.links.push(e);
    }
    report
}

fn geometry_kind(g: &Geometry) -> &'static str {
    match g {
        Geometry::Box { .. } => "box",
        Geometry::Cylinder { .. } => "cylinder",
        Geometry::Sphere { .. } => "sphere",
        Geometry::Capsule { .. } => "capsule",
        Geometry::ConvexHull { .. } => "mesh",
    }
}
