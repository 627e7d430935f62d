//! The boundary between filament's f64 nalgebra types in metres and
//! parry3d's f32 glam types, which the collision model uses in
//! **millimetres**.
//!
//! Why millimetres: parry3d 0.31.1's GJK has a scale-dependent tolerance.
//! Two capsules 1.7 mm apart, of radii 8 mm and 0.8 mm, are reported as
//! intersecting (distance 0) when given in metres, and at the right
//! distance (to 1e-4 relative) when given in millimetres
//! (`tests/motion.rs`, `parry_gjk_is_exact_in_millimetres`). Element bodies
//! are 1.6 mm thick, so the model works at the scale where GJK is exact. In
//! f32, millimetre coordinates up to a few metres keep ~0.1 µm precision.

use nalgebra::Isometry3;
use parry3d::math::{Pose, Rotation, Vector};

/// Millimetres per metre.
pub const MM_PER_M: f64 = 1000.0;

/// A length in metres, as collision-model millimetres.
pub fn length(m: f64) -> f32 {
    (m * MM_PER_M) as f32
}

/// A point or vector in metres, as collision-model millimetres.
pub fn vector(p_m: [f64; 3]) -> Vector {
    Vector::new(length(p_m[0]), length(p_m[1]), length(p_m[2]))
}

/// A rigid transform (translation in metres), as a collision-model pose.
pub fn pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        Vector::new(length(t.x), length(t.y), length(t.z)),
        Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}
