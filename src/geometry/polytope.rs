//! POLYTOPE: a convex polytope's support function over its vertices in
//! structure-of-arrays form, eight lanes at a time.
//!
//! GJK spends most of its time in support queries, and a K-DOP body has
//! 40–80 vertices; parry3d's `ConvexPolyhedron` scans them one by one. The
//! same scan over separate x, y, z arrays in chunks of eight lets the
//! compiler use vector instructions. The answer is the same vertex set's
//! support point, so the shape is exactly the polyhedron's.
//!
//! A hull of a tessellated mesh has thousands of vertices (the reference
//! robot's link 1: 9 560), and scanning them all for each of GJK's support
//! queries was a quarter of a mesh robot's planning time. Such a hull
//! answers by climbing instead: from the best of a few fixed extreme
//! vertices along its edges to a neighbour farther along the direction,
//! until none is. On a convex polytope a vertex no neighbour beats is the
//! farthest, so the answer is the same support value (ties aside).

use parry3d::math::Vector;
use parry3d::shape::SupportMap;

use super::convex_hull::{convex_hull, Hull3};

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
    /// For a hull of more than [`CLIMB_MIN_VERTICES`]: its edge graph,
    /// which support queries climb instead of scanning.
    climb: Option<Climb>,
}

/// Hulls with more vertices than this answer support queries by climbing
/// their edges; a scan of fewer, eight at a time, costs about as much.
const CLIMB_MIN_VERTICES: usize = 192;

/// A hull's vertices and edges, for support queries that climb.
#[derive(Clone, Debug)]
struct Climb {
    /// The hull's vertices (mm), as given and in f64 for the comparisons
    /// (so that round-off cannot stop a climb short of the top).
    vertices: Vec<Vector>,
    exact: Vec<[f64; 3]>,
    /// Neighbours of vertex `i`: `neighbours[offsets[i]..offsets[i + 1]]`.
    offsets: Vec<u32>,
    neighbours: Vec<u32>,
    /// The farthest vertices along a fixed spread of directions: a climb
    /// starts at the best of them.
    seeds: Vec<u32>,
}

impl Climb {
    fn new(hull: &Hull3) -> Option<Climb> {
        let n = hull.vertices.len();
        if n < 4 {
            return None;
        }
        let mut adjacent: Vec<Vec<u32>> = vec![Vec::new(); n];
        for [a, b] in hull.edges() {
            adjacent[a].push(b as u32);
            adjacent[b].push(a as u32);
        }
        let mut offsets = Vec::with_capacity(n + 1);
        let mut neighbours = Vec::new();
        offsets.push(0);
        for a in &adjacent {
            neighbours.extend_from_slice(a);
            offsets.push(neighbours.len() as u32);
        }
        let exact: Vec<[f64; 3]> = hull.vertices.iter().map(|v| [v.x, v.y, v.z]).collect();
        let vertices = hull
            .vertices
            .iter()
            .map(|v| Vector::new(v.x as f32, v.y as f32, v.z as f32))
            .collect();
        // The 26 directions to a cube's faces, edges and corners.
        let mut seeds: Vec<u32> = Vec::new();
        for i in 0..27 {
            let d = [
                (i % 3) as f64 - 1.0,
                ((i / 3) % 3) as f64 - 1.0,
                (i / 9) as f64 - 1.0,
            ];
            if d == [0.0; 3] {
                continue;
            }
            let top = (0..n)
                .max_by(|&a, &b| dot(&exact[a], &d).total_cmp(&dot(&exact[b], &d)))
                .expect("not empty") as u32;
            if !seeds.contains(&top) {
                seeds.push(top);
            }
        }
        Some(Climb {
            vertices,
            exact,
            offsets,
            neighbours,
            seeds,
        })
    }

    fn support(&self, dir: Vector) -> Vector {
        let d = [dir.x as f64, dir.y as f64, dir.z as f64];
        let (mut at, mut best) = (self.seeds[0] as usize, f64::NEG_INFINITY);
        for &s in &self.seeds {
            let v = dot(&self.exact[s as usize], &d);
            if v > best {
                (at, best) = (s as usize, v);
            }
        }
        // Strictly uphill only, so a climb ends; to the best neighbour, so
        // it ends soon.
        loop {
            let mut next = at;
            let (lo, hi) = (self.offsets[at] as usize, self.offsets[at + 1] as usize);
            for &u in &self.neighbours[lo..hi] {
                let v = dot(&self.exact[u as usize], &d);
                if v > best {
                    (next, best) = (u as usize, v);
                }
            }
            if next == at {
                return self.vertices[at];
            }
            at = next;
        }
    }
}

#[inline(always)]
fn dot(v: &[f64; 3], d: &[f64; 3]) -> f64 {
    v[0] * d[0] + v[1] * d[1] + v[2] * d[2]
}

impl Polytope {
    /// `None` without vertices. The arrays are padded to whole chunks with
    /// copies of the first vertex (a copy changes no support point).
    pub fn new(vertices_mm: &[Vector]) -> Option<Polytope> {
        let first = *vertices_mm.first()?;
        let pts: Vec<nalgebra::Vector3<f64>> = vertices_mm
            .iter()
            .map(|v| nalgebra::Vector3::new(v.x as f64, v.y as f64, v.z as f64))
            .collect();
        let hull = convex_hull(&pts);
        let climb = hull
            .as_ref()
            .filter(|h| h.vertices.len() > CLIMB_MIN_VERTICES)
            .and_then(Climb::new);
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
            planes: face_planes(vertices_mm, hull.as_ref()),
            climb,
        })
    }

    /// The vertices (mm, body frame), padding copies included.
    pub fn vertices(&self) -> Vec<Vector> {
        let mut out = Vec::with_capacity(self.xs.len() * LANES);
        for ((x, y), z) in self.xs.iter().zip(&self.ys).zip(&self.zs) {
            for l in 0..LANES {
                out.push(Vector::new(x[l], y[l], z[l]));
            }
        }
        out
    }

    /// A lower bound on the distance (mm) to the capsule with axis `a`–`b`
    /// (this polytope's frame) and `radius`: the farthest any face plane
    /// puts the capsule beyond it; ≤ 0 if none separates them.
    pub fn plane_gap_mm(&self, a: Vector, b: Vector, radius: f32) -> f32 {
        self.planes
            .iter()
            .map(|(n, h)| Self::gap_beyond(n, *h, a, b, radius))
            .fold(f32::NEG_INFINITY, f32::max)
    }

    /// Whether `beyond` holds for some face plane's gap (what
    /// [`Self::plane_gap_mm`] takes the largest of): the same answer as
    /// `beyond(plane_gap_mm(..))` for a monotone `beyond`, found at the
    /// first plane that separates enough (a far bar seldom needs all 48).
    #[inline]
    pub fn some_plane_gap(
        &self,
        a: Vector,
        b: Vector,
        radius: f32,
        beyond: impl Fn(f32) -> bool,
    ) -> bool {
        // Eight planes at a time: the gaps vectorise, the test is per chunk.
        self.planes.chunks(8).any(|chunk| {
            let mut widest = f32::NEG_INFINITY;
            for (n, h) in chunk {
                let g = Self::gap_beyond(n, *h, a, b, radius);
                widest = if g > widest { g } else { widest };
            }
            beyond(widest)
        })
    }

    #[inline(always)]
    fn gap_beyond(n: &Vector, h: f32, a: Vector, b: Vector, radius: f32) -> f32 {
        n.dot(a).min(n.dot(b)) - h - radius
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
fn face_planes(vertices_mm: &[Vector], hull: Option<&Hull3>) -> Vec<(Vector, f32)> {
    let Some(hull) = hull else {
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
        match &self.climb {
            Some(c) => c.support(dir),
            None => self.scanned_support(dir),
        }
    }
}

impl Polytope {
    /// The support point by a scan of every vertex.
    fn scanned_support(&self, dir: Vector) -> Vector {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { self.scanned_support_avx2(dir) };
        }
        self.scanned_support_portable(dir)
    }

    /// [`Self::scanned_support`] compiled for AVX2: eight lanes in one
    /// register instead of two. The same operations (Rust never fuses a
    /// multiply and an add), so the same point on every CPU.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn scanned_support_avx2(&self, dir: Vector) -> Vector {
        self.scanned_support_portable(dir)
    }

    #[inline(always)]
    fn scanned_support_portable(&self, dir: Vector) -> Vector {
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

    /// A hull of thousands of vertices climbs to the support value that a
    /// scan of all of them finds, in every direction; a small one scans.
    #[test]
    fn a_large_hull_climbs_to_the_scanned_support() {
        assert!(Polytope::new(&ellipsoid(100)).unwrap().climb.is_none());
        // An ellipsoid, and a lumpy one (flat patches, uneven vertices).
        let lumpy: Vec<Vector> = ellipsoid(6000)
            .into_iter()
            .enumerate()
            .map(|(i, v)| v * (1.0 + 0.03 * ((i * 7919) % 13) as f32 / 13.0))
            .map(|v| Vector::new(v.x.clamp(-25.0, 25.0), v.y, v.z.max(-8.0)))
            .collect();
        for pts in [ellipsoid(6000), lumpy] {
            let p = Polytope::new(&pts).unwrap();
            let c = p.climb.as_ref().expect("a large hull climbs");
            assert!(
                c.vertices.len() > 2 * CLIMB_MIN_VERTICES,
                "{}",
                c.vertices.len()
            );
            for k in 0..4000 {
                let t = k as f32 * 0.754_877_7;
                let z = 1.0 - 2.0 * (k as f32 + 0.5) / 4000.0;
                let r = (1.0 - z * z).sqrt();
                let dir = Vector::new(r * t.cos(), r * t.sin(), z) * (0.5 + (k % 5) as f32);
                let (climbed, scanned) = (p.local_support_point(dir), p.scanned_support(dir));
                let (a, b) = (climbed.dot(dir), scanned.dot(dir));
                assert!(
                    a >= b - 1e-4 * dir.length(),
                    "{k}: climbed {a}, scanned {b}"
                );
            }
        }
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
            for w in [0.0, 2.5, 10.0] {
                assert_eq!(p.some_plane_gap(a, b, r, |g| g > w), gap > w);
                assert_eq!(p.some_plane_gap(a, b, r, |g| g >= w), gap >= w);
            }
            assert!(gap <= d.max(0.0) + 1e-3, "gap {gap} > distance {d}");
            if gap > 0.0 {
                separated += 1;
            }
        }
        assert!(separated > 100, "{separated} of 300 far bars separated");
    }
}
