//! STL collision meshes: the vertices a mesh contributes (its convex hull is
//! the collision shape), and a convex body written back as a binary STL.

use nalgebra::Vector3;

use crate::geometry::convex_hull::convex_hull;

/// The distinct vertices of an STL file's bytes (the file's own units), or
/// why they are unusable.
pub fn stl_points(bytes: &[u8]) -> Result<Vec<[f64; 3]>, String> {
    let mesh = stl_io::read_stl(&mut std::io::Cursor::new(bytes))
        .map_err(|e| format!("not a readable STL: {e}"))?;
    let points: Vec<[f64; 3]> = mesh
        .vertices
        .iter()
        .map(|v| [v.0[0] as f64, v.0[1] as f64, v.0[2] as f64])
        .collect();
    if points.len() < 4 || points.iter().any(|p| p.iter().any(|c| !c.is_finite())) {
        return Err("fewer than 4 finite vertices".into());
    }
    Ok(points)
}

/// A binary STL (metres) of the convex hull of `points_m`, whose triangles'
/// corners are the hull's vertices among the given points rounded to f32.
/// `None` if the points span no volume.
pub fn hull_stl(points_m: &[[f64; 3]]) -> Option<Vec<u8>> {
    let pts: Vec<Vector3<f64>> = points_m.iter().map(|p| Vector3::from(*p)).collect();
    let hull = convex_hull(&pts)?;
    let corners: Vec<Vector3<f32>> = hull.vertices.iter().map(|v| v.map(|c| c as f32)).collect();
    let triangles: Vec<stl_io::Triangle> = hull
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| corners[i as usize]);
            let n = (b - a)
                .cross(&(c - a))
                .try_normalize(0.0)
                .unwrap_or_default();
            stl_io::Triangle {
                normal: stl_io::Normal::new(n.into()),
                vertices: [a, b, c].map(|v| stl_io::Vertex::new(v.into())),
            }
        })
        .collect();
    let mut out = Vec::new();
    stl_io::write_stl(&mut out, triangles.iter()).ok()?;
    Some(out)
}
