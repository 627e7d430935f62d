//! CONVEX HULL in f64: the extreme vertices of a point set and an outward
//! triangulation of its boundary.
//!
//! parry3d's f32 hull drops extreme points of flat, wide point sets (a
//! 0.5 mm slab of a 60 mm hotend loses vertices up to 0.06 mm outside what
//! it keeps, and its faces no longer bound its points), which shrinks a
//! collision body that must enclose. This incremental hull works in f64 and
//! treats a point as inside a face only within a tolerance of 1e-10 of the
//! set's size, so what it drops lies within that distance of the hull.

use std::collections::HashMap;

use nalgebra::Vector3;

/// A convex hull: its vertices (a subset of the input) and triangles
/// (indices into `vertices`, counter-clockwise seen from outside).
#[derive(Clone, Debug)]
pub struct Hull3 {
    pub vertices: Vec<Vector3<f64>>,
    pub triangles: Vec<[u32; 3]>,
}

impl Hull3 {
    /// The outward unit normal and offset of each triangle's plane, except
    /// slivers (thinner than 1e-7 of the hull's size): their normals are
    /// round-off, and the planes of the faces beside them bound the hull to
    /// within their thickness.
    pub fn planes(&self) -> Vec<(Vector3<f64>, f64)> {
        let (mut lo, mut hi) = (self.vertices[0], self.vertices[0]);
        for p in &self.vertices {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        let thin = 1e-7 * (hi - lo).norm();
        self.triangles
            .iter()
            .filter_map(|t| {
                let [a, b, c] = t.map(|i| self.vertices[i as usize]);
                let cross = (b - a).cross(&(c - a));
                let longest = (b - a).norm().max((c - a).norm()).max((c - b).norm());
                if cross.norm() <= thin * longest {
                    return None;
                }
                let n = cross.normalize();
                Some((n, n.dot(&a)))
            })
            .collect()
    }

    /// The enclosed volume (cubic input units).
    pub fn volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.vertices[i as usize]);
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum()
    }

    /// The undirected edges, each once.
    pub fn edges(&self) -> Vec<[usize; 2]> {
        let mut out: Vec<[usize; 2]> = self
            .triangles
            .iter()
            .flat_map(|t| {
                (0..3).map(move |k| {
                    let (a, b) = (t[k] as usize, t[(k + 1) % 3] as usize);
                    [a.min(b), a.max(b)]
                })
            })
            .collect();
        out.sort_unstable();
        out.dedup();
        out
    }
}

struct Face {
    v: [usize; 3],
    n: Vector3<f64>,
    h: f64,
    alive: bool,
}

fn face(points: &[Vector3<f64>], v: [usize; 3]) -> Face {
    let [a, b, c] = v.map(|i| points[i]);
    // A sliver's normal is meaningless: it sees no point and is replaced
    // when a neighbour is.
    let n = (b - a)
        .cross(&(c - a))
        .try_normalize(0.0)
        .unwrap_or_else(Vector3::zeros);
    Face {
        v,
        n,
        h: n.dot(&a),
        alive: true,
    }
}

/// The convex hull of `points`; `None` for fewer than four points or a set
/// with no volume (all within the tolerance of a plane).
pub fn convex_hull(points: &[Vector3<f64>]) -> Option<Hull3> {
    if points.len() < 4 || points.iter().any(|p| !p.iter().all(|c| c.is_finite())) {
        return None;
    }
    let (mut lo, mut hi) = (points[0], points[0]);
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let eps = 1e-10 * (hi - lo).norm();
    // The initial tetrahedron: extreme points along x, then farthest from
    // that point, that line and that plane.
    let far = |f: &dyn Fn(&Vector3<f64>) -> f64| {
        (0..points.len())
            .max_by(|&i, &j| f(&points[i]).total_cmp(&f(&points[j])))
            .expect("points are not empty")
    };
    let i0 = far(&|p| -p.x);
    let p0 = points[i0];
    let i1 = far(&|p| (p - p0).norm());
    let p1 = points[i1];
    let d01 = (p1 - p0).try_normalize(0.0)?;
    let i2 = far(&|p| (p - p0).cross(&d01).norm());
    let p2 = points[i2];
    let n012 = (p1 - p0).cross(&(p2 - p0)).try_normalize(0.0)?;
    let i3 = far(&|p| n012.dot(&(p - p0)).abs());
    if n012.dot(&(points[i3] - p0)).abs() <= eps || (p2 - p0).cross(&d01).norm() <= eps {
        return None;
    }
    let mut faces: Vec<Face> = Vec::new();
    // Directed edge (a, b) → the face that has it.
    let mut edge_face: HashMap<(usize, usize), usize> = HashMap::new();
    let centre = (p0 + p1 + p2 + points[i3]) / 4.0;
    for v in [[i0, i1, i2], [i0, i1, i3], [i0, i2, i3], [i1, i2, i3]] {
        let mut f = face(points, v);
        if f.n.dot(&centre) > f.h {
            f = face(points, [v[0], v[2], v[1]]);
        }
        let id = faces.len();
        for k in 0..3 {
            edge_face.insert((f.v[k], f.v[(k + 1) % 3]), id);
        }
        faces.push(f);
    }
    // Each point outside the hull waits on one face it sees (its conflict
    // list); a point inside every face is done with.
    let mut conflicts: Vec<Vec<usize>> = vec![Vec::new(); faces.len()];
    let seed = [i0, i1, i2, i3];
    for (pi, p) in points.iter().enumerate() {
        if seed.contains(&pi) {
            continue;
        }
        if let Some(f) = (0..faces.len()).find(|&f| faces[f].n.dot(p) - faces[f].h > eps) {
            conflicts[f].push(pi);
        }
    }
    let mut visible = Vec::new();
    let mut stack = Vec::new();
    let mut horizon = Vec::new();
    let mut waiting = Vec::new();
    let mut next = 0;
    while next < faces.len() {
        if !faces[next].alive || conflicts[next].is_empty() {
            next += 1;
            continue;
        }
        let start = next;
        // The farthest point of this face's list goes in first.
        let f0 = &faces[start];
        let pi = *conflicts[start]
            .iter()
            .max_by(|&&a, &&b| (f0.n.dot(&points[a])).total_cmp(&f0.n.dot(&points[b])))
            .expect("not empty");
        let p = points[pi];
        // The connected region of faces that see `p`, and its rim.
        visible.clear();
        horizon.clear();
        stack.clear();
        stack.push(start);
        faces[start].alive = false;
        while let Some(fi) = stack.pop() {
            visible.push(fi);
            for k in 0..3 {
                let (a, b) = (faces[fi].v[k], faces[fi].v[(k + 1) % 3]);
                let nb = edge_face[&(b, a)];
                if !faces[nb].alive {
                    continue;
                }
                if faces[nb].n.dot(&p) - faces[nb].h > eps {
                    faces[nb].alive = false;
                    stack.push(nb);
                } else {
                    horizon.push((a, b));
                }
            }
        }
        waiting.clear();
        for &fi in &visible {
            waiting.extend(conflicts[fi].drain(..).filter(|&q| q != pi));
            for k in 0..3 {
                let key = (faces[fi].v[k], faces[fi].v[(k + 1) % 3]);
                if edge_face.get(&key) == Some(&fi) {
                    edge_face.remove(&key);
                }
            }
        }
        let first_new = faces.len();
        for &(a, b) in &horizon {
            let f = face(points, [a, b, pi]);
            let id = faces.len();
            for k in 0..3 {
                edge_face.insert((f.v[k], f.v[(k + 1) % 3]), id);
            }
            faces.push(f);
            conflicts.push(Vec::new());
        }
        // A waiting point outside the new hull sees one of the new faces
        // (it lay above the removed ones); else it is inside.
        for &q in &waiting {
            let pq = &points[q];
            if let Some(f) =
                (first_new..faces.len()).find(|&f| faces[f].n.dot(pq) - faces[f].h > eps)
            {
                conflicts[f].push(q);
            }
        }
        next = start.min(first_new);
    }
    let mut index = vec![u32::MAX; points.len()];
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    for f in faces.iter().filter(|f| f.alive) {
        triangles.push(f.v.map(|i| {
            if index[i] == u32::MAX {
                index[i] = vertices.len() as u32;
                vertices.push(points[i]);
            }
            index[i]
        }));
    }
    Some(Hull3 {
        vertices,
        triangles,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hull_of_a_thin_wide_slab_keeps_every_corner_and_bounds_every_point() {
        // A 0.5 × 60 × 40 slab of a 16-sided prism with points inside it
        // too: the shape on which f32 hulls drop corners.
        let mut pts = Vec::new();
        for k in 0..16 {
            let a = k as f64 * std::f64::consts::TAU / 16.0;
            for z in [0.1004, 0.1009] {
                pts.push(Vector3::new(0.03 * a.cos(), 0.02 * a.sin(), z));
            }
        }
        for k in 0..50 {
            let t = k as f64 / 50.0;
            pts.push(Vector3::new(0.01 * t, -0.005 * t, 0.10065));
        }
        let h = convex_hull(&pts).unwrap();
        assert_eq!(h.vertices.len(), 32);
        // Euler: a closed triangulated sphere has 2V − 4 triangles.
        assert_eq!(h.triangles.len(), 2 * 32 - 4);
        for (n, off) in h.planes() {
            for p in &pts {
                assert!(n.dot(p) <= off + 1e-12, "{}", n.dot(p) - off);
            }
        }
        // The prism's volume: polygon area × thickness.
        let area = 16.0 / 2.0 * 0.03 * 0.02 * (std::f64::consts::TAU / 16.0).sin();
        assert!((h.volume() - area * 0.0005).abs() < 1e-12, "{}", h.volume());
        assert_eq!(h.edges().len(), 32 + h.triangles.len() - 2);
        // Flat or too few points: no hull.
        assert!(convex_hull(&pts[..3]).is_none());
        let flat: Vec<_> = pts.iter().map(|p| Vector3::new(p.x, p.y, 0.1)).collect();
        assert!(convex_hull(&flat).is_none());
    }
}
