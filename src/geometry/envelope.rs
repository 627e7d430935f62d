//! ENVELOPE: primitive shapes that enclose a robot's collision meshes.
//!
//! Each mesh's convex hull (the shape the collision model uses for a mesh)
//! is cut into slabs along the link axis it is longest on; every slab of the
//! hull gets the smaller of an axis-aligned box and a cylinder about that
//! axis around it, grown by a margin. The union of the slabs' bodies holds
//! the whole hull, so a plan that is clear of the envelope is clear of the
//! mesh model. Slabs are split where that removes the most volume, and the
//! TCP's link is cut finely near the TCP along the tool axis, where the
//! nozzle's taper decides which nodes can be reached.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d::shape::ConvexPolyhedron;

use super::convert;
use crate::robot::{CollisionGeometry, Geometry, Robot, RobotError};

/// How finely the envelope follows the meshes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvelopeSettings {
    /// Every body is grown by this beyond the hull (metres): f32 round-off
    /// of the collision model is four orders of magnitude below it.
    pub margin_m: f64,
    /// At most this many bodies per mesh.
    pub max_bodies_per_mesh: usize,
    /// A slab is split only if its two halves take at most this share of its volume.
    pub split_gain: f64,
    /// Slabs are never thinner than this (metres).
    pub min_slab_m: f64,
    /// Cuts along the tool axis at these distances behind the TCP (metres),
    /// for the mesh of the TCP's link.
    pub tip_cuts_m: &'static [f64],
}

impl Default for EnvelopeSettings {
    fn default() -> Self {
        EnvelopeSettings {
            margin_m: 0.0001,
            max_bodies_per_mesh: 12,
            split_gain: 0.95,
            min_slab_m: 0.004,
            tip_cuts_m: &TIP_CUTS_M,
        }
    }
}

/// Cuts behind the TCP (metres): every 0.5 mm over the nozzle's last 6 mm,
/// where its taper decides which nodes it reaches, every 1 mm to 20 mm,
/// 2.5 mm to 40 mm and 5 mm to 100 mm, where the hotend widens as a cone
/// that the structure's nearby bars pass close to.
const TIP_CUTS_M: [f64; 46] = [
    0.0005, 0.0010, 0.0015, 0.0020, 0.0025, 0.0030, 0.0035, 0.0040, 0.0045, 0.0050, 0.0055, 0.0060,
    0.0070, 0.0080, 0.0090, 0.0100, 0.0110, 0.0120, 0.0130, 0.0140, 0.0150, 0.0160, 0.0170, 0.0180,
    0.0190, 0.0200, 0.0225, 0.0250, 0.0275, 0.0300, 0.0325, 0.0350, 0.0375, 0.0400, 0.0450, 0.0500,
    0.0550, 0.0600, 0.0650, 0.0700, 0.0750, 0.0800, 0.0850, 0.0900, 0.0950, 0.1000,
];

/// Where a slab may be split, as a share of its thickness.
const SPLIT_AT: [f64; 7] = [0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875];

/// A slab of a hull: `[lo, hi]` along `axis` of the link frame.
struct Slab {
    lo: f64,
    hi: f64,
    body: CollisionGeometry,
    volume: f64,
}

/// The vertices of a convex hull (link frame, metres) and its edges.
struct Hull {
    points: Vec<Vector3<f64>>,
    edges: Vec<[usize; 2]>,
}

impl Hull {
    fn of(points_m: &[Vector3<f64>]) -> Option<Hull> {
        let pts: Vec<_> = points_m
            .iter()
            .map(|p| convert::vector((*p).into()))
            .collect();
        let h = ConvexPolyhedron::from_convex_hull(&pts)?;
        let points = h
            .points()
            .iter()
            .map(|p| Vector3::new(p.x as f64, p.y as f64, p.z as f64) / convert::MM_PER_M)
            .collect();
        let edges = h
            .edges()
            .iter()
            .map(|e| [e.vertices[0] as usize, e.vertices[1] as usize])
            .collect();
        Some(Hull { points, edges })
    }

    /// The vertices of the hull cut to `lo ≤ p[axis] ≤ hi`: hull vertices
    /// inside, and where the hull's edges cross the two planes.
    fn slab_points(&self, axis: usize, lo: f64, hi: f64) -> Vec<Vector3<f64>> {
        let mut out: Vec<Vector3<f64>> = self
            .points
            .iter()
            .filter(|p| p[axis] >= lo && p[axis] <= hi)
            .copied()
            .collect();
        for &[a, b] in &self.edges {
            let (pa, pb) = (self.points[a], self.points[b]);
            for plane in [lo, hi] {
                let (da, db) = (pa[axis] - plane, pb[axis] - plane);
                if (da < 0.0 && db > 0.0) || (da > 0.0 && db < 0.0) {
                    let t = da / (da - db);
                    let mut p = pa + (pb - pa) * t;
                    p[axis] = plane;
                    out.push(p);
                }
            }
        }
        out
    }
}

/// The least-volume body holding `points` (link frame): their box, or a
/// cylinder about one of the link axes, grown by `margin`; with the volume.
/// `None` without points.
fn enclosing_body(points: &[Vector3<f64>], margin: f64) -> Option<(CollisionGeometry, f64)> {
    let first = points.first()?;
    let (mut lo, mut hi) = (*first, *first);
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let centre = (lo + hi) / 2.0;
    let half = (hi - lo) / 2.0 + Vector3::repeat(margin);
    let mut best = (
        CollisionGeometry {
            origin: Isometry3::from_parts(Translation3::from(centre), UnitQuaternion::identity()),
            geometry: Geometry::Box {
                half_extents_m: half.into(),
            },
        },
        8.0 * half.x * half.y * half.z,
    );
    for axis in 0..3 {
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        let radius = points
            .iter()
            .map(|p| (p[u] - centre[u]).hypot(p[v] - centre[v]))
            .fold(0.0, f64::max)
            + margin;
        let volume = std::f64::consts::PI * radius * radius * 2.0 * half[axis];
        if volume < best.1 {
            // URDF cylinders run along their z: turn z onto the axis.
            let rotation = match axis {
                0 => UnitQuaternion::from_euler_angles(0.0, std::f64::consts::FRAC_PI_2, 0.0),
                1 => UnitQuaternion::from_euler_angles(-std::f64::consts::FRAC_PI_2, 0.0, 0.0),
                _ => UnitQuaternion::identity(),
            };
            best = (
                CollisionGeometry {
                    origin: Isometry3::from_parts(Translation3::from(centre), rotation),
                    geometry: Geometry::Cylinder {
                        radius_m: radius,
                        half_length_m: half[axis],
                    },
                },
                volume,
            );
        }
    }
    Some(best)
}

fn slab(hull: &Hull, axis: usize, lo: f64, hi: f64, margin: f64) -> Option<Slab> {
    let pts = hull.slab_points(axis, lo, hi);
    enclosing_body(&pts, margin).map(|(body, volume)| Slab {
        lo,
        hi,
        body,
        volume,
    })
}

/// Bodies enclosing the convex hull of `points_m` (link frame, metres).
/// `tip`: the TCP as (position, tool axis) in the link frame, when this is
/// the TCP's link. `None` if the points span no volume.
pub fn enclose_hull(
    points_m: &[Vector3<f64>],
    tip: Option<(Vector3<f64>, Vector3<f64>)>,
    s: &EnvelopeSettings,
) -> Option<Vec<CollisionGeometry>> {
    let hull = Hull::of(points_m)?;
    let (mut lo, mut hi) = (Vector3::repeat(f64::MAX), Vector3::repeat(f64::MIN));
    for p in &hull.points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    // Along the tool axis when it is a link axis (cut near the TCP), else
    // along whichever link axis gives the least volume.
    let tool_axis = tip.and_then(|(tcp, z)| {
        (0..3)
            .find(|&k| z[k].abs() > 0.999)
            .map(|k| (k, tcp[k], z[k].signum()))
    });
    let candidates: Vec<usize> = match tool_axis {
        Some((k, _, _)) => vec![k],
        None => vec![0, 1, 2],
    };
    candidates
        .into_iter()
        .filter_map(|axis| {
            let mut cuts = vec![lo[axis], hi[axis]];
            // With a tool axis it is the only candidate.
            if let Some((_, tcp, sign)) = tool_axis {
                let inside = |c: &f64| *c > lo[axis] && *c < hi[axis];
                cuts.extend(s.tip_cuts_m.iter().map(|d| tcp - sign * d).filter(inside));
            }
            split_slabs(&hull, axis, cuts, s)
        })
        .min_by(|a, b| total_volume(a).total_cmp(&total_volume(b)))
        .map(|slabs| slabs.into_iter().map(|s| s.body).collect())
}

fn total_volume(slabs: &[Slab]) -> f64 {
    slabs.iter().map(|s| s.volume).sum()
}

/// Slabs between `cuts` along `axis`, then split where that removes the
/// most volume, up to the body budget.
fn split_slabs(
    hull: &Hull,
    axis: usize,
    mut cuts: Vec<f64>,
    s: &EnvelopeSettings,
) -> Option<Vec<Slab>> {
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    let mut slabs: Vec<Slab> = cuts
        .windows(2)
        .filter_map(|w| slab(hull, axis, w[0], w[1], s.margin_m))
        .collect();
    if slabs.is_empty() {
        return None;
    }
    let budget = s.max_bodies_per_mesh.max(slabs.len());
    while slabs.len() < budget {
        // The split that removes the most volume.
        let mut best: Option<(usize, Slab, Slab, f64)> = None;
        for (i, sl) in slabs.iter().enumerate() {
            for f in SPLIT_AT {
                let cut = sl.lo + (sl.hi - sl.lo) * f;
                if cut - sl.lo < s.min_slab_m || sl.hi - cut < s.min_slab_m {
                    continue;
                }
                let (Some(a), Some(b)) = (
                    slab(hull, axis, sl.lo, cut, s.margin_m),
                    slab(hull, axis, cut, sl.hi, s.margin_m),
                ) else {
                    continue;
                };
                let after = a.volume + b.volume;
                let gain = sl.volume - after;
                if after <= s.split_gain * sl.volume && best.as_ref().is_none_or(|x| gain > x.3) {
                    best = Some((i, a, b, gain));
                }
            }
        }
        let Some((i, a, b, _)) = best else { break };
        slabs.splice(i..=i, [a, b]);
    }
    Some(slabs)
}

/// The collision shapes of every link of `reference` replaced by their
/// envelope: meshes by [`enclose_hull`], primitives kept as they are.
pub fn envelope_robot(reference: &Robot, s: &EnvelopeSettings) -> Result<Robot, RobotError> {
    let mut out = reference.clone();
    let nozzle_link = reference.nozzle_link();
    let tcp_in_nozzle = reference.tcp_in_nozzle_link();
    for (li, link) in reference.links.iter().enumerate() {
        let mut shapes = Vec::new();
        for c in &link.collision {
            match &c.geometry {
                Geometry::ConvexHull { mesh, points_m } => {
                    let pts: Vec<Vector3<f64>> = points_m
                        .iter()
                        .map(|p| (c.origin * Point3::from(*p)).coords)
                        .collect();
                    let tip = (li == nozzle_link).then(|| {
                        (
                            tcp_in_nozzle.translation.vector,
                            tcp_in_nozzle.rotation * Vector3::z(),
                        )
                    });
                    let bodies = enclose_hull(&pts, tip, s).ok_or_else(|| RobotError::Mesh {
                        file: reference.source.clone(),
                        mesh: mesh.clone(),
                        reason: "its vertices do not span a volume (no convex hull)".into(),
                    })?;
                    shapes.extend(bodies);
                }
                _ => shapes.push(c.clone()),
            }
        }
        out.links[li].collision = shapes;
    }
    Ok(out)
}
