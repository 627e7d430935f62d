//! K-DOP: the convex polytope bounded by planes of fixed directions, each
//! pushed out to the support of a point set plus a margin. It holds every
//! point by construction (each plane is at least `margin` beyond the
//! farthest point in its direction), and with directions tilted along a
//! tool axis it follows a taper that boxes and cylinders cannot.

use nalgebra::Vector3;

/// Plane directions about `axis` (unit): `±axis`, and `azimuths` directions
/// around it at each tilt of `tilts_rad` (0: perpendicular to the axis;
/// positive: leaning toward `+axis`). `None` for a zero axis or fewer than
/// three azimuths (the polytope would be unbounded).
pub fn directions_about(
    axis: Vector3<f64>,
    azimuths: usize,
    tilts_rad: &[f64],
) -> Option<Vec<Vector3<f64>>> {
    let a = axis.try_normalize(1e-12)?;
    if azimuths < 3 || tilts_rad.is_empty() {
        return None;
    }
    // Any unit vector not along the axis gives the perpendicular basis.
    let helper = if a.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let u = a.cross(&helper).normalize();
    let v = a.cross(&u);
    let mut dirs = vec![a, -a];
    for k in 0..azimuths {
        let theta = std::f64::consts::TAU * k as f64 / azimuths as f64;
        let r = u * theta.cos() + v * theta.sin();
        for &tilt in tilts_rad {
            dirs.push(r * tilt.cos() + a * tilt.sin());
        }
    }
    Some(dirs)
}

/// A K-DOP around a point set.
#[derive(Clone, Debug)]
pub struct Kdop {
    /// Its vertices (metres, rounded to f32 as an STL file stores them).
    pub vertices_m: Vec<Vector3<f64>>,
    /// Its volume (m³).
    pub volume_m3: f64,
}

/// Two vertices closer than this are one, and a point this far outside a
/// plane is on it (metres): where more than three planes meet, round-off
/// must neither drop the vertex nor leave slivers of near-copies.
const SAME_VERTEX_M: f64 = 1e-7;

/// The K-DOP of `points_m` with plane normals `dirs` (unit vectors that
/// bound a volume), each plane `margin_m` beyond the points' support.
/// `None` without points, or if the planes bound no volume.
pub fn enclosing_kdop(
    points_m: &[Vector3<f64>],
    dirs: &[Vector3<f64>],
    margin_m: f64,
) -> Option<Kdop> {
    if points_m.is_empty() {
        return None;
    }
    let offsets: Vec<f64> = dirs
        .iter()
        .map(|n| points_m.iter().map(|p| n.dot(p)).fold(f64::MIN, f64::max) + margin_m)
        .collect();
    let vertices = polytope_vertices(points_m, dirs, &offsets)?;
    // Rounded to f32: a shift of about 1e-8 m at a robot's size, four
    // orders of magnitude below any margin worth having.
    let vertices_m: Vec<Vector3<f64>> = vertices
        .iter()
        .map(|v| v.map(|c| c as f32 as f64))
        .collect();
    let volume_m3 = hull_volume_m3(&vertices_m)?;
    Some(Kdop {
        vertices_m,
        volume_m3,
    })
}

/// The vertices of `{x : n_i·x ≤ h_i}`, found as the faces of the dual
/// hull about an interior point `c` (the points' centroid): plane `i` is the
/// dual point `n_i / (h_i − n_i·c)`, and a face `m·q = d` of their hull is
/// the vertex `c + m / d`. Planes that touch no vertex fall inside the dual
/// hull and drop out. `None` if the planes bound no volume around `c`.
fn polytope_vertices(
    points_m: &[Vector3<f64>],
    dirs: &[Vector3<f64>],
    offsets: &[f64],
) -> Option<Vec<Vector3<f64>>> {
    let c = points_m.iter().sum::<Vector3<f64>>() / points_m.len() as f64;
    let dual: Vec<Vector3<f64>> = dirs
        .iter()
        .zip(offsets)
        .map(|(n, h)| {
            let slack = h - n.dot(&c);
            (slack > 0.0).then(|| n / slack)
        })
        .collect::<Option<_>>()?;
    let hull = super::convex_hull::convex_hull(&dual)?;
    let mut vertices: Vec<Vector3<f64>> = Vec::new();
    for t in &hull.triangles {
        let [a, b, q] = t.map(|i| hull.vertices[i as usize]);
        let Some(m) = (b - a).cross(&(q - a)).try_normalize(0.0) else {
            continue;
        };
        let d = m.dot(&a);
        // The origin (the centre) is inside a bounded polytope's dual hull.
        if d <= 0.0 {
            return None;
        }
        let x = c + m / d;
        // Where more than three planes meet, the dual hull has several
        // faces in one plane: one vertex.
        if dirs
            .iter()
            .zip(offsets)
            .all(|(n, h)| n.dot(&x) <= h + SAME_VERTEX_M)
            && !vertices.iter().any(|v| (v - x).norm() < SAME_VERTEX_M)
        {
            vertices.push(x);
        }
    }
    Some(vertices)
}

/// Up to `max_dirs` outward face normals of the convex hull of `points_m`,
/// largest faces first, no two within the smallest angle of
/// [`CLUSTER_ANGLES_RAD`] that keeps the count within `max_dirs` (past the
/// widest, the first `max_dirs`): with
/// these as a K-DOP's directions, its planes lie on the hull's own faces
/// (or within that angle of them), so it encloses the hull with almost no
/// excess where fixed directions cut a taper's corners. Empty for a flat set.
pub fn face_directions(points_m: &[Vector3<f64>], max_dirs: usize) -> Vec<Vector3<f64>> {
    let Some(hull) = super::convex_hull::convex_hull(points_m) else {
        return Vec::new();
    };
    let mut faces: Vec<(f64, Vector3<f64>)> = hull
        .triangles
        .iter()
        .filter_map(|t| {
            let [a, b, c] = t.map(|i| hull.vertices[i as usize]);
            let cross = (b - a).cross(&(c - a));
            let area = cross.norm();
            cross.try_normalize(1e-18).map(|n| (area, n))
        })
        .collect();
    faces.sort_by(|x, y| y.0.total_cmp(&x.0));
    let mut dirs: Vec<Vector3<f64>> = Vec::new();
    for angle in CLUSTER_ANGLES_RAD {
        let cos = angle.cos();
        dirs.clear();
        for (_, n) in &faces {
            if dirs.iter().all(|d| d.dot(n) < cos) {
                dirs.push(*n);
            }
        }
        if dirs.len() <= max_dirs {
            return dirs;
        }
    }
    // Still too many at the widest angle: the largest faces' normals.
    dirs.truncate(max_dirs);
    dirs
}

/// Face normals closer than this are one direction (radians), the first
/// angle that keeps a hull within its direction budget.
const CLUSTER_ANGLES_RAD: [f64; 6] = [0.02, 0.04, 0.07, 0.1, 0.15, 0.25];

/// The volume of the convex hull of `points_m` (m³); `None` if flat.
pub fn hull_volume_m3(points_m: &[Vector3<f64>]) -> Option<f64> {
    let v = super::convex_hull::convex_hull(points_m)?.volume();
    (v > 0.0).then_some(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_kdop_holds_its_points_and_a_cube_gives_a_cube() {
        let pts: Vec<Vector3<f64>> = (0..8)
            .map(|i| {
                Vector3::new(
                    (i & 1) as f64 * 0.02,
                    ((i >> 1) & 1) as f64 * 0.02,
                    ((i >> 2) & 1) as f64 * 0.02,
                )
            })
            .collect();
        // Four azimuths at tilt 0 about z, and ±z: the axis-aligned box.
        let dirs = directions_about(Vector3::z(), 4, &[0.0]).unwrap();
        let k = enclosing_kdop(&pts, &dirs, 0.001).unwrap();
        assert_eq!(k.vertices_m.len(), 8);
        assert!(
            (k.volume_m3 - 0.022f64.powi(3)).abs() < 1e-9,
            "{}",
            k.volume_m3
        );
        // Tilted planes cut the corners: a smaller volume, still holding every point.
        let dirs = directions_about(Vector3::z(), 8, &[-0.6, 0.0, 0.6]).unwrap();
        let k = enclosing_kdop(&pts, &dirs, 0.001).unwrap();
        assert!(k.volume_m3 < 0.022f64.powi(3));
        for p in &pts {
            for n in &dirs {
                assert!(n.dot(p) <= support_m(&k.vertices_m, n) - 0.001 + 1e-7);
            }
        }
        assert!(directions_about(Vector3::zeros(), 8, &[0.0]).is_none());
        assert!(enclosing_kdop(&[], &dirs, 0.0).is_none());
    }

    /// The farthest of `vertices_m` along `n` (metres).
    fn support_m(vertices_m: &[Vector3<f64>], n: &Vector3<f64>) -> f64 {
        vertices_m.iter().map(|v| n.dot(v)).fold(f64::MIN, f64::max)
    }

    /// Every point where three planes meet inside all the others: the
    /// definition, by brute force.
    fn vertices_by_triples(dirs: &[Vector3<f64>], offsets: &[f64]) -> Vec<Vector3<f64>> {
        let mut out: Vec<Vector3<f64>> = Vec::new();
        for i in 0..dirs.len() {
            for j in i + 1..dirs.len() {
                for k in j + 1..dirs.len() {
                    let m = nalgebra::Matrix3::from_rows(&[
                        dirs[i].transpose(),
                        dirs[j].transpose(),
                        dirs[k].transpose(),
                    ]);
                    let Some(inv) = m.try_inverse() else { continue };
                    if m.determinant().abs() < 1e-9 {
                        continue;
                    }
                    let x = inv * Vector3::new(offsets[i], offsets[j], offsets[k]);
                    if dirs.iter().zip(offsets).all(|(n, h)| n.dot(&x) <= h + 1e-9)
                        && !out.iter().any(|v| (v - x).norm() < 1e-7)
                    {
                        out.push(x);
                    }
                }
            }
        }
        out
    }

    #[test]
    fn the_dual_hull_finds_the_vertices_three_planes_give() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for trial in 0..20 {
            let pts: Vec<Vector3<f64>> = (0..40)
                .map(|_| {
                    Vector3::new(
                        rng.random_range(-0.03..0.03),
                        rng.random_range(-0.01..0.01),
                        rng.random_range(0.0..0.05),
                    )
                })
                .collect();
            let mut dirs = directions_about(Vector3::z(), 8, &[-0.7, 0.0, 0.7]).unwrap();
            // Random extra directions: some cut corners, some touch nothing.
            for _ in 0..trial {
                let v = Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                dirs.push(v.normalize());
            }
            let offsets: Vec<f64> = dirs
                .iter()
                .map(|n| pts.iter().map(|p| n.dot(p)).fold(f64::MIN, f64::max) + 1e-4)
                .collect();
            let got = polytope_vertices(&pts, &dirs, &offsets).unwrap();
            let want = vertices_by_triples(&dirs, &offsets);
            assert_eq!(got.len(), want.len(), "trial {trial}");
            for v in &want {
                assert!(
                    got.iter().any(|g| (g - v).norm() < 1e-9),
                    "trial {trial}: {v:?} missing"
                );
            }
        }
        // Planes that bound nothing (all leaning one way) give no polytope.
        let pts = [Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::z()];
        let dirs = [Vector3::x(), Vector3::y(), Vector3::z()];
        assert!(polytope_vertices(&pts, &dirs, &[1.0, 1.0, 1.0]).is_none());
    }

    #[test]
    fn a_cones_own_faces_enclose_it_tighter_than_fixed_directions() {
        // A 24-sided cone of 53° half-angle, 20 mm long, apex at the origin
        // pointing down -z (a nozzle's taper); fixed directions tilt 45°.
        let (half, len) = (53f64.to_radians(), 0.02);
        let mut pts = vec![Vector3::zeros()];
        for k in 0..24 {
            let a = std::f64::consts::TAU * k as f64 / 24.0;
            let r = len * half.tan();
            pts.push(Vector3::new(r * a.cos(), r * a.sin(), len));
        }
        let hull_volume = hull_volume_m3(&pts).unwrap();
        let fixed = directions_about(Vector3::z(), 12, &[-0.785, 0.0, 0.785]).unwrap();
        let loose = enclosing_kdop(&pts, &fixed, 0.0).unwrap();
        let mut adapted = fixed.clone();
        let faces = face_directions(&pts, 64);
        assert_eq!(faces.len(), 25, "24 sides and the base");
        adapted.extend(faces);
        let tight = enclosing_kdop(&pts, &adapted, 0.0).unwrap();
        assert!(
            loose.volume_m3 > 1.2 * hull_volume,
            "{} {}",
            loose.volume_m3,
            hull_volume
        );
        assert!(
            tight.volume_m3 < hull_volume * (1.0 + 1e-5),
            "{} {}",
            tight.volume_m3,
            hull_volume
        );
        // Every point inside, every vertex on the hull: the apex is a vertex.
        for n in &adapted {
            let support = support_m(&tight.vertices_m, n);
            assert!(pts.iter().all(|p| n.dot(p) <= support + 1e-7));
        }
        assert!(tight.vertices_m.iter().any(|v| v.norm() < 1e-7));
        // A budget below the face count clusters the normals instead.
        assert_eq!(face_directions(&pts, 10).len(), 10);
        assert!(face_directions(&pts[..3], 10).is_empty());
    }
}
