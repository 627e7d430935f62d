//! OPW: the closed-form inverse kinematics of an ortho-parallel arm with a
//! spherical wrist (Brandstötter, Angerer and Hofbaur, 2014), written from
//! the paper's equations in the parameters `rs-opw-kinematics` uses (so the
//! crate's forward kinematics checks ours).
//!
//! Why our own: the crate validates each of its eight candidates by forward
//! kinematics, twice, on every call; SAMPLEEXTRUSION solves IK at every
//! 1 mm waypoint, and those checks were most of its IK time. The formulas
//! are exact; `tests` (below and in `ik.rs`) check them against forward
//! kinematics instead, once.

use std::f64::consts::PI;

use nalgebra::Isometry3;
use rs_opw_kinematics::parameters::opw_kinematics::Parameters;

use super::{Configuration, DOF};

/// Below this |sin q5| the wrist is singular: only q4 ± q6 is determined,
/// and q4 is taken from the reference (or 0) so that a path through the
/// singularity stays continuous.
const WRIST_SINGULAR: f64 = 1e-9;

/// How far past ±1 a cosine may land by round-off and still count as ±1.
const COS_ROUND_OFF: f64 = 1e-12;

/// Every solution (up to 8, in joint angles wrapped to (−π, π]) that puts
/// the flange at `flange` (in the arm's base frame, metres), each passed to
/// `emit`. `reference` picks q4 at a wrist singularity.
pub(super) fn solutions(
    p: &Parameters,
    flange: &Isometry3<f64>,
    reference: Option<&Configuration>,
    mut emit: impl FnMut(&Configuration),
) {
    let r = flange.rotation.to_rotation_matrix();
    let r = r.matrix();
    // The wrist centre: c4 back along the flange's z axis.
    let centre = flange.translation.vector - p.c4 * r.column(2);
    let (cx, cy, cz) = (centre.x, centre.y, centre.z);
    let rho_sq = cx * cx + cy * cy - p.b * p.b;
    if !(rho_sq >= 0.0) {
        return;
    }
    let nx1 = rho_sq.sqrt() - p.a1;
    let dz = cz - p.c1;
    let k = (p.a2 * p.a2 + p.c3 * p.c3).sqrt();
    let psi3 = p.a2.atan2(p.c3);
    let toward = cy.atan2(cx);
    let lean = p.b.atan2(nx1 + p.a1);
    // Shoulder forward (θ1) and backward (θ1 − π, reaching over: the wrist
    // centre then lies nx1 + 2·a1 from joint 2).
    let shoulders = [
        (toward - lean, nx1, nx1.atan2(dz)),
        (
            toward + lean - PI,
            nx1 + 2.0 * p.a1,
            -(nx1 + 2.0 * p.a1).atan2(dz),
        ),
    ];
    let reference_q4 = reference.map(|q| q[3] * p.sign_corrections[3] as f64 - p.offsets[3]);
    for (q1, reach, phi) in shoulders {
        let s_sq = reach * reach + dz * dz;
        let s = s_sq.sqrt();
        let cos2 = (s_sq + p.c2 * p.c2 - k * k) / (2.0 * s * p.c2);
        let cos3 = (s_sq - p.c2 * p.c2 - k * k) / (2.0 * p.c2 * k);
        let (Some(a2), Some(a3)) = (clamped_acos(cos2), clamped_acos(cos3)) else {
            continue;
        };
        // Elbow up and down.
        for (q2, q3) in [(phi - a2, a3 - psi3), (phi + a2, -a3 - psi3)] {
            let (s1, c1) = q1.sin_cos();
            let (s23, c23) = (q2 + q3).sin_cos();
            // The arm's rotation R_0c (columns), and the wrist's R_ce = R_0cᵀ·R,
            // a z-y-z rotation by q4, q5, q6.
            let x = nalgebra::Vector3::new(c1 * c23, s1 * c23, -s23);
            let y = nalgebra::Vector3::new(-s1, c1, 0.0);
            let z = nalgebra::Vector3::new(c1 * s23, s1 * s23, c23);
            let e = |row: &nalgebra::Vector3<f64>, col: usize| row.dot(&r.column(col));
            let (r13, r23, r33) = (e(&x, 2), e(&y, 2), e(&z, 2));
            let (r11, r21, r31, r32) = (e(&x, 0), e(&y, 0), e(&z, 0), e(&z, 1));
            let s5 = (r13 * r13 + r23 * r23).sqrt();
            let wrists: [(f64, f64, f64); 2] = if s5 < WRIST_SINGULAR {
                let q4 = reference_q4.unwrap_or(0.0);
                if r33 > 0.0 {
                    // q5 = 0: R_ce = Rz(q4 + q6).
                    [(q4, 0.0, r21.atan2(r11) - q4); 2]
                } else {
                    // q5 = π: R_ce = Rz(q4)·Ry(π)·Rz(q6), r21 = sin(q6 − q4).
                    [(q4, PI, q4 + r21.atan2(-r11)); 2]
                }
            } else {
                let q4 = r23.atan2(r13);
                let q5 = s5.atan2(r33);
                let q6 = r32.atan2(-r31);
                [(q4, q5, q6), (q4 + PI, -q5, q6 + PI)]
            };
            let count = if s5 < WRIST_SINGULAR { 1 } else { 2 };
            for &(q4, q5, q6) in &wrists[..count] {
                let internal = [q1, q2, q3, q4, q5, q6];
                let mut q = [0.0; DOF];
                for j in 0..DOF {
                    q[j] = wrap((internal[j] + p.offsets[j]) * p.sign_corrections[j] as f64);
                }
                if q.iter().all(|v| v.is_finite()) {
                    emit(&q);
                }
            }
        }
    }
}

fn clamped_acos(c: f64) -> Option<f64> {
    if !(c.abs() <= 1.0 + COS_ROUND_OFF) {
        return None;
    }
    Some(c.clamp(-1.0, 1.0).acos())
}

/// `a` in (−π, π].
fn wrap(a: f64) -> f64 {
    let w = a - 2.0 * PI * ((a + PI) / (2.0 * PI)).floor();
    if w <= -PI {
        w + 2.0 * PI
    } else {
        w
    }
}
