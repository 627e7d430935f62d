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
        })
    }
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
}
