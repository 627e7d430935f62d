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
    // Vertices are where three planes meet inside all the others.
    let mut vertices: Vec<Vector3<f64>> = Vec::new();
    for i in 0..dirs.len() {
        for j in i + 1..dirs.len() {
            for k in j + 1..dirs.len() {
                let m = nalgebra::Matrix3::from_rows(&[
                    dirs[i].transpose(),
                    dirs[j].transpose(),
                    dirs[k].transpose(),
                ]);
                if m.determinant().abs() < 1e-9 {
                    continue;
                }
                let Some(x) = m
                    .try_inverse()
                    .map(|inv| inv * Vector3::new(offsets[i], offsets[j], offsets[k]))
                else {
                    continue;
                };
                if dirs
                    .iter()
                    .zip(&offsets)
                    .all(|(n, h)| n.dot(&x) <= h + SAME_VERTEX_M)
                    && !vertices.iter().any(|v| (v - x).norm() < SAME_VERTEX_M)
                {
                    vertices.push(x);
                }
            }
        }
    }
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
                let support = k
                    .vertices_m
                    .iter()
                    .map(|v| n.dot(v))
                    .fold(f64::MIN, f64::max);
                assert!(n.dot(p) <= support - 0.001 + 1e-7);
            }
        }
        assert!(directions_about(Vector3::zeros(), 8, &[0.0]).is_none());
        assert!(enclosing_kdop(&[], &dirs, 0.0).is_none());
    }
}
