//! Squared distance between two 3D segments (Ericson, Real-Time Collision
//! Detection, §5.1.9), with a parallelism test relative to the segments'
//! lengths.
//!
//! parry3d 0.31's `closest_points_segment_segment_with_locations_nD` tests
//! parallelism against an absolute epsilon on squared lengths, so two
//! non-parallel segments a few millimetres long (a nozzle capsule and a
//! shortened bar, in metres) are treated as parallel and a wrong pair of
//! points comes back. This is why capsule pairs do not use it.

use parry3d::math::Vector;

/// Distance from `p` to the segment `a`–`b` (f64, in the points' unit).
pub fn point_segment_distance(
    p: &nalgebra::Vector3<f64>,
    a: &nalgebra::Vector3<f64>,
    b: &nalgebra::Vector3<f64>,
) -> f64 {
    let ab = b - a;
    let t = if ab.norm_squared() > 0.0 {
        ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + ab * t - p).norm()
}

/// Squared distance between segments `p1–q1` and `p2–q2`.
pub fn segment_segment_distance_sq(p1: Vector, q1: Vector, p2: Vector, q2: Vector) -> f32 {
    let d1 = q1 - p1;
    let d2 = q2 - p2;
    let r = p1 - p2;
    let a = d1.length_squared();
    let e = d2.length_squared();
    let f = d2.dot(r);
    let tiny = f32::MIN_POSITIVE;
    let (s, t) = if a <= tiny && e <= tiny {
        (0.0, 0.0)
    } else if a <= tiny {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(r);
        if e <= tiny {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(d2);
            let denom = a * e - b * b;
            // Parallel when sin² of the angle between them is below ~1e-10.
            let mut s = if denom > 1e-10 * a * e {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    ((p1 + d1 * s) - (p2 + d2 * t)).length_squared()
}
