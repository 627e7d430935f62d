//! POLYTOPE: a convex polytope's support function over its vertices in
//! structure-of-arrays form, eight lanes at a time.
//!
//! GJK spends most of its time in support queries, and a K-DOP body has
//! 40–80 vertices; parry3d's `ConvexPolyhedron` scans them one by one. The
//! same scan over separate x, y, z arrays in chunks of eight lets the
//! compiler use vector instructions. The answer is the same vertex set's
//! support point, so the shape is exactly the polyhedron's.

use parry3d::math::Vector;
use parry3d::shape::SupportMap;

const LANES: usize = 8;

/// The vertices of a convex polytope (mm, body frame).
#[derive(Clone, Debug)]
pub struct Polytope {
    xs: Vec<[f32; LANES]>,
    ys: Vec<[f32; LANES]>,
    zs: Vec<[f32; LANES]>,
    /// Face planes (outward unit normal, offset at the farthest vertex):
    /// a bar beyond one of them is clear without GJK.
    planes: Vec<(Vector, f32)>,
}

impl Polytope {
    /// `None` without vertices. The arrays are padded to whole chunks with
    /// copies of the first vertex (a copy changes no support point).
    pub fn new(vertices_mm: &[Vector]) -> Option<Polytope> {
        let first = *vertices_mm.first()?;
        let chunks = vertices_mm.len().div_ceil(LANES);
        let at = |i: usize| vertices_mm.get(i).copied().unwrap_or(first);
        let lanes = |f: &dyn Fn(Vector) -> f32| -> Vec<[f32; LANES]> {
            (0..chunks)
                .map(|c| std::array::from_fn(|l| f(at(c * LANES + l))))
                .collect()
        };
        Some(Polytope {
            xs: lanes(&|v| v.x),
            ys: lanes(&|v| v.y),
            zs: lanes(&|v| v.z),
            planes: face_planes(vertices_mm),
        })
    }

    /// A lower bound on the distance (mm) to the capsule with axis `a`–`b`
    /// (this polytope's frame) and `radius`: the farthest any face plane
    /// puts the capsule beyond it; ≤ 0 if none separates them.
    pub fn plane_gap_mm(&self, a: Vector, b: Vector, radius: f32) -> f32 {
        self.planes
            .iter()
            .map(|(n, h)| n.dot(a).min(n.dot(b)) - h - radius)
            .fold(f32::NEG_INFINITY, f32::max)
    }
}

/// At most this many face planes are kept for the rejection tests: a hull
/// of a tessellated mesh has thousands (the reference robot's link 1:
/// 13 391), and a bar test over all of them costs more than GJK. Any subset
/// of bounding planes still bounds the hull; a spread of 48 normals bounds
/// a smooth hull to within a few per cent of its size.
const MAX_PLANES: usize = 48;

/// A normal within this angle's cosine of a kept one adds nothing worth its
/// cost (about 3°).
const SAME_NORMAL_COS: f32 = 0.9986;

/// Face planes of the hull of `vertices_mm`, each offset to the farthest
/// vertex so that it bounds the polytope whatever round-off did to its
/// normal; none if the hull is flat. When the hull has more distinct
/// normals than [`MAX_PLANES`], a spread of them is kept: greedily, the
/// normal farthest from every one kept so far.
fn face_planes(vertices_mm: &[Vector]) -> Vec<(Vector, f32)> {
    let pts: Vec<nalgebra::Vector3<f64>> = vertices_mm
        .iter()
        .map(|v| nalgebra::Vector3::new(v.x as f64, v.y as f64, v.z as f64))
        .collect();
    let Some(hull) = super::convex_hull::convex_hull(&pts) else {
        return Vec::new();
    };
    let normals: Vec<Vector> = hull
        .planes()
        .into_iter()
        .map(|(n, _)| Vector::new(n.x as f32, n.y as f32, n.z as f32))
        .collect();
    // Per normal, its largest cosine to a kept one (how well it is covered).
    let mut covered = vec![f32::NEG_INFINITY; normals.len()];
    let mut kept: Vec<Vector> = Vec::new();
    let mut next = 0;
    while kept.len() < MAX_PLANES && next < normals.len() {
        let n = normals[next];
        kept.push(n);
        for (c, m) in covered.iter_mut().zip(&normals) {
            *c = c.max(m.dot(n));
        }
        // The least covered normal next, unless all are as good as kept.
        let (least, cos) =
            covered
                .iter()
                .enumerate()
                .fold((normals.len(), f32::INFINITY), |best, (i, &c)| {
                    if c < best.1 {
                        (i, c)
                    } else {
                        best
                    }
                });
        if cos > SAME_NORMAL_COS {
            break;
        }
        next = least;
    }
    kept.into_iter()
        .map(|n| {
            let h = vertices_mm
                .iter()
                .map(|v| n.dot(*v))
                .fold(f32::NEG_INFINITY, f32::max);
            (n, h)
        })
        .collect()
}

impl SupportMap for Polytope {
    fn local_support_point(&self, dir: Vector) -> Vector {
        // Per lane, the best dot product and the chunk it came from: plain
        // selects, which the compiler turns into vector instructions.
        let mut best = [f32::NEG_INFINITY; LANES];
        let mut chunk = [0u32; LANES];
        for (c, ((x, y), z)) in self.xs.iter().zip(&self.ys).zip(&self.zs).enumerate() {
            for l in 0..LANES {
                let d = x[l] * dir.x + y[l] * dir.y + z[l] * dir.z;
                let better = d > best[l];
                best[l] = if better { d } else { best[l] };
                chunk[l] = if better { c as u32 } else { chunk[l] };
            }
        }
        let mut k = 0;
        for l in 1..LANES {
            if best[l] > best[k] {
                k = l;
            }
        }
        let c = chunk[k] as usize;
        Vector::new(self.xs[c][k], self.ys[c][k], self.zs[c][k])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::shape::ConvexPolyhedron;

    #[test]
    fn the_support_point_is_the_polyhedrons() {
        let pts: Vec<Vector> = (0..37)
            .map(|i| {
                let a = i as f32 * 0.7;
                Vector::new(30.0 * a.cos(), 20.0 * a.sin(), (i % 5) as f32 * 3.0 - 6.0)
            })
            .collect();
        let hull = ConvexPolyhedron::from_convex_hull(&pts).unwrap();
        let p = Polytope::new(hull.points()).unwrap();
        for k in 0..200 {
            let t = k as f32 * 0.37;
            let dir = Vector::new(t.cos() * (t * 0.3).sin(), t.sin(), (t * 0.3).cos());
            let ours = p.local_support_point(dir);
            let theirs = hull.local_support_point(dir);
            assert!((ours.dot(dir) - theirs.dot(dir)).abs() < 1e-4, "{dir:?}");
        }
        assert!(Polytope::new(&[]).is_none());
    }

    /// A finely tessellated ellipsoid: far more hull faces than are kept.
    fn ellipsoid(n: usize) -> Vec<Vector> {
        (0..n)
            .map(|i| {
                let (u, v) = (i as f32 * 2.399_963, (i as f32 + 0.5) / n as f32);
                let z = 1.0 - 2.0 * v;
                let r = (1.0 - z * z).sqrt();
                Vector::new(30.0 * r * u.cos(), 18.0 * r * u.sin(), 12.0 * z)
            })
            .collect()
    }

    #[test]
    fn a_smooth_hull_keeps_a_spread_of_its_planes() {
        let p = Polytope::new(&ellipsoid(2000)).unwrap();
        assert_eq!(p.planes.len(), MAX_PLANES);
        // Every kept plane bounds every vertex.
        for v in ellipsoid(2000) {
            for (n, h) in &p.planes {
                assert!(n.dot(v) <= h + 1e-4);
            }
        }
        // Spread: no two kept normals within 10°.
        for (i, (a, _)) in p.planes.iter().enumerate() {
            for (b, _) in &p.planes[i + 1..] {
                assert!(a.dot(*b) < 0.985, "{a:?} and {b:?}");
            }
        }
    }

    #[test]
    fn the_plane_gap_never_exceeds_the_distance_and_separates_far_bars() {
        let ring: Vec<Vector> = (0..40)
            .map(|i| {
                let a = i as f32 * 0.9;
                Vector::new(25.0 * a.cos(), 15.0 * a.sin(), (i % 7) as f32 * 2.0)
            })
            .collect();
        for pts in [ring, ellipsoid(2000)] {
            let hull = ConvexPolyhedron::from_convex_hull(&pts).unwrap();
            let p = Polytope::new(hull.points()).unwrap();
            gaps_bound_distances(&p);
        }
    }

    fn gaps_bound_distances(p: &Polytope) {
        let mut separated = 0;
        for k in 0..300 {
            let t = k as f32 * 0.61;
            let a = Vector::new(
                60.0 * t.cos(),
                60.0 * (t * 1.3).sin(),
                40.0 * (t * 0.7).cos(),
            );
            let b = a + Vector::new(20.0 * (t * 2.1).sin(), -30.0, 10.0);
            let r = 0.8;
            let segment = parry3d::shape::Segment::new(a, b);
            let d = parry3d::query::details::distance_support_map_support_map(
                &parry3d::math::Pose::IDENTITY,
                p,
                &segment,
            ) - r;
            let gap = p.plane_gap_mm(a, b, r);
            assert!(gap <= d.max(0.0) + 1e-3, "gap {gap} > distance {d}");
            if gap > 0.0 {
                separated += 1;
            }
        }
        assert!(separated > 100, "{separated} of 300 far bars separated");
    }
}
