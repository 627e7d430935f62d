//! ENVELOPE: primitive shapes that enclose a robot's collision meshes.
//!
//! Each mesh's convex hull (the shape the collision model uses for a mesh)
//! is cut into slabs along the link axis that gives the least volume; every
//! slab of the hull gets a K-DOP (by default) or the smaller of an
//! axis-aligned box and a cylinder about that axis around it, grown by a
//! margin. The union of the slabs'
//! bodies holds the whole hull, so a plan that is clear of the envelope is
//! clear of the mesh model. Slabs are split where that removes the most
//! volume.
//!
//! The TCP's link (the hotend) is cut along the tool axis, and each slab
//! is enclosed by a K-DOP: planes of fixed directions, some leaning with
//! the nozzle's taper (see [`super::kdop`]), and the slab's own largest
//! face normals. The hotend's hull widens as a cone of about 53°
//! half-angle, which stacked cylinders follow only with a millimetre or
//! more of excess per slab and 45° planes with half a millimetre near the
//! TCP; the excess is what decides which bars the nozzle can reach
//! between. With the hull's own face planes a slab's K-DOP is the slab of
//! the hull, grown by the margin.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use super::kdop;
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
    /// The TCP link's slabs as K-DOPs (`None`: boxes and cylinders).
    pub tip_kdop: Option<KdopFit>,
    /// The other links' slabs as K-DOPs about the slab axis (`None`: boxes
    /// and cylinders).
    pub link_kdop: Option<KdopFit>,
}

/// The plane directions of the TCP link's K-DOPs: `azimuths` around the
/// tool axis at each tilt, and the two slab planes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KdopFit {
    pub azimuths: usize,
    /// Tilts toward the tool axis (radians; positive leans toward the tip).
    pub tilts_rad: &'static [f64],
    /// Also try the full set with up to this many of the slab's own hull
    /// face normals ([`kdop::face_directions`]); 0: fixed directions only.
    pub face_dirs: usize,
}

/// A K-DOP with tilted planes is kept only if it takes at most this share
/// of the volume of the one without: thin slabs gain little from them and
/// triple their vertices.
const KDOP_VOLUME_SLACK: f64 = 1.03;

impl KdopFit {
    /// The untilted set (azimuths at 0° only), then the full set.
    fn direction_sets(&self, axis: Vector3<f64>) -> Option<Vec<Vec<Vector3<f64>>>> {
        Some(vec![
            kdop::directions_about(axis, self.azimuths, &[0.0])?,
            kdop::directions_about(axis, self.azimuths, self.tilts_rad)?,
        ])
    }
}

/// 12 azimuths at 0° and ±45°: 38 planes, for every link, and up to 64 of
/// the slab's hull face normals.
const KDOP: KdopFit = KdopFit {
    azimuths: 12,
    tilts_rad: &[
        -std::f64::consts::FRAC_PI_4,
        0.0,
        std::f64::consts::FRAC_PI_4,
    ],
    face_dirs: FACE_DIRS,
};

/// Hull face normals a K-DOP may add to its fixed directions.
const FACE_DIRS: usize = 64;

impl Default for EnvelopeSettings {
    fn default() -> Self {
        EnvelopeSettings {
            margin_m: 0.0001,
            max_bodies_per_mesh: 12,
            split_gain: 0.95,
            min_slab_m: 0.004,
            tip_cuts_m: &TIP_CUTS_M,
            tip_kdop: Some(KDOP),
            link_kdop: Some(KDOP),
        }
    }
}

/// Cuts behind the TCP (metres). The slabs' K-DOPs take the hull's own face
/// normals, so they follow the taper without thin slabs; the cut at 4 mm
/// makes the last slab a nozzle-tip body (wholly within 1 cm of the TCP,
/// held to touching nothing rather than to the clearance), the one at
/// 30 mm keeps the hotend's wide body out of the GJK tests of the nozzle.
/// 20 thin slabs of fixed directions (0.5 mm apart near the TCP) let 552 of
/// the duck's 909 bars be extruded with everything else printed, and its
/// plan took 6.4 s; these 3 bodies: 560 (the mesh robot: 563), 3.0 s.
const TIP_CUTS_M: [f64; 2] = [0.004, 0.03];

/// The folder, beside the URDF, of the K-DOP bodies' STL files.
pub const POLYTOPE_DIR: &str = "meshes";

/// Where a slab may be split, as a share of its thickness.
const SPLIT_AT: [f64; 7] = [0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875];

/// How a slab is enclosed.
enum Fit {
    /// The least-volume box (link axes) or cylinder about a link axis.
    Primitive,
    /// A K-DOP with one of these sets of plane normals (fewest planes
    /// first), or the last with up to `face_dirs` of the slab's own hull
    /// face normals: the first whose volume is within
    /// [`KDOP_VOLUME_SLACK`] of the tightest, since every vertex costs in
    /// every support query.
    Kdop {
        sets: Vec<Vec<Vector3<f64>>>,
        face_dirs: usize,
        slack: f64,
    },
}

/// A slab of a hull: `lo ≤ p·dir ≤ hi`.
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
        let h = super::convex_hull::convex_hull(points_m)?;
        let edges = h.edges();
        Some(Hull {
            points: h.vertices,
            edges,
        })
    }

    /// The vertices of the hull cut to `lo ≤ p·dir ≤ hi` (`dir` a unit
    /// vector): hull vertices inside, and where the hull's edges cross the
    /// two planes.
    fn slab_points(&self, dir: &Vector3<f64>, lo: f64, hi: f64) -> Vec<Vector3<f64>> {
        let mut out: Vec<Vector3<f64>> = self
            .points
            .iter()
            .filter(|p| (lo..=hi).contains(&p.dot(dir)))
            .copied()
            .collect();
        for &[a, b] in &self.edges {
            let (pa, pb) = (self.points[a], self.points[b]);
            for plane in [lo, hi] {
                let (da, db) = (pa.dot(dir) - plane, pb.dot(dir) - plane);
                if (da < 0.0 && db > 0.0) || (da > 0.0 && db < 0.0) {
                    let t = da / (da - db);
                    let p = pa + (pb - pa) * t;
                    // Exactly on the plane, against round-off.
                    out.push(p - dir * (p.dot(dir) - plane));
                }
            }
        }
        out
    }
}

/// The least-volume body holding `points` (link frame): their box, or a
/// cylinder about one of the link axes, grown by `margin`; with the volume.
/// `None` without points.
fn enclosing_primitive(points: &[Vector3<f64>], margin: f64) -> Option<(CollisionGeometry, f64)> {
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

fn slab(hull: &Hull, dir: &Vector3<f64>, lo: f64, hi: f64, margin: f64, fit: &Fit) -> Option<Slab> {
    let pts = hull.slab_points(dir, lo, hi);
    let (body, volume) = match fit {
        Fit::Primitive => enclosing_primitive(&pts, margin)?,
        Fit::Kdop {
            sets,
            face_dirs,
            slack,
        } => {
            let mut sets = sets.clone();
            if *face_dirs > 0 {
                let mut adapted = sets.last().cloned().unwrap_or_default();
                adapted.extend(kdop::face_directions(&pts, *face_dirs));
                sets.push(adapted);
            }
            let fits: Vec<kdop::Kdop> = sets
                .iter()
                .filter_map(|dirs| kdop::enclosing_kdop(&pts, dirs, margin))
                .collect();
            let tightest = fits.iter().map(|k| k.volume_m3).fold(f64::MAX, f64::min);
            let k = fits.into_iter().find(|k| k.volume_m3 <= tightest * slack)?;
            (
                CollisionGeometry {
                    origin: Isometry3::identity(),
                    geometry: Geometry::ConvexHull {
                        // Named by [`envelope_robot`].
                        mesh: String::new(),
                        points_m: k.vertices_m.iter().map(|v| (*v).into()).collect(),
                    },
                },
                k.volume_m3,
            )
        }
    };
    Some(Slab {
        lo,
        hi,
        body,
        volume,
    })
}

/// Bodies enclosing the convex hull of `points_m` (link frame, metres).
/// `tip`: the TCP as (position, unit tool axis) in the link frame, when this
/// is the TCP's link. `None` if the points span no volume.
pub fn enclose_hull(
    points_m: &[Vector3<f64>],
    tip: Option<(Vector3<f64>, Vector3<f64>)>,
    s: &EnvelopeSettings,
) -> Option<Vec<CollisionGeometry>> {
    let hull = Hull::of(points_m)?;
    let extent = |dir: &Vector3<f64>| {
        hull.points
            .iter()
            .map(|p| p.dot(dir))
            .fold((f64::MAX, f64::MIN), |(lo, hi), x| (lo.min(x), hi.max(x)))
    };
    // The TCP's link: along the tool axis, cut near the TCP; as K-DOPs the
    // axis may be any direction, as primitives it must be a link axis.
    if let Some((tcp, z)) = tip {
        let fit = match s.tip_kdop {
            Some(k) => Some(Fit::Kdop {
                sets: k.direction_sets(z)?,
                face_dirs: k.face_dirs,
                slack: 1.0,
            }),
            None => (0..3).any(|k| z[k].abs() > 0.999).then_some(Fit::Primitive),
        };
        if let Some(fit) = fit {
            let dir = match fit {
                Fit::Kdop { .. } => z,
                Fit::Primitive => {
                    let k = (0..3).find(|&k| z[k].abs() > 0.999)?;
                    Vector3::ith(k, 1.0)
                }
            };
            let (lo, hi) = extent(&dir);
            let at_tcp = tcp.dot(&dir);
            let sign = z.dot(&dir).signum();
            let mut cuts = vec![lo, hi];
            cuts.extend(
                s.tip_cuts_m
                    .iter()
                    .map(|d| at_tcp - sign * d)
                    .filter(|c| *c > lo && *c < hi),
            );
            return split_slabs(&hull, &dir, cuts, s, &fit)
                .map(|slabs| slabs.into_iter().map(|s| s.body).collect());
        }
    }
    (0..3)
        .filter_map(|axis| {
            let dir = Vector3::ith(axis, 1.0);
            let (lo, hi) = extent(&dir);
            let fit = match s.link_kdop {
                Some(k) => Fit::Kdop {
                    sets: k.direction_sets(dir)?,
                    face_dirs: k.face_dirs,
                    slack: KDOP_VOLUME_SLACK,
                },
                None => Fit::Primitive,
            };
            split_slabs(&hull, &dir, vec![lo, hi], s, &fit)
        })
        .min_by(|a, b| total_volume(a).total_cmp(&total_volume(b)))
        .map(|slabs| slabs.into_iter().map(|s| s.body).collect())
}

fn total_volume(slabs: &[Slab]) -> f64 {
    slabs.iter().map(|s| s.volume).sum()
}

/// Slabs between `cuts` along `dir`, then split where that removes the
/// most volume, up to the body budget.
fn split_slabs(
    hull: &Hull,
    dir: &Vector3<f64>,
    mut cuts: Vec<f64>,
    s: &EnvelopeSettings,
    fit: &Fit,
) -> Option<Vec<Slab>> {
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    let mut slabs: Vec<Slab> = cuts
        .windows(2)
        .filter_map(|w| slab(hull, dir, w[0], w[1], s.margin_m, fit))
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
                    slab(hull, dir, sl.lo, cut, s.margin_m, fit),
                    slab(hull, dir, cut, sl.hi, s.margin_m, fit),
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
        // K-DOPs are written as STL files beside the URDF: named, and with
        // their vertices as such a file gives them back.
        let mut n = 0;
        for c in &mut shapes {
            if let Geometry::ConvexHull { mesh, points_m } = &mut c.geometry {
                if mesh.is_empty() {
                    *mesh = format!("{POLYTOPE_DIR}/{}_{n:02}.stl", link.name);
                    n += 1;
                    let bytes = crate::robot::stl::hull_stl(points_m);
                    *points_m = bytes
                        .and_then(|b| crate::robot::stl::stl_points(&b).ok())
                        .ok_or_else(|| RobotError::Mesh {
                            file: reference.source.clone(),
                            mesh: mesh.clone(),
                            reason: "its envelope spans no volume".into(),
                        })?;
                }
            }
        }
        out.links[li].collision = shapes;
    }
    Ok(out)
}
