//! The linear 3D Euler–Bernoulli frame element (12 DOF, rigid joints, no
//! shear deformation) and its self-weight load, in global coordinates.
//! DOF order per node: (u_x, u_y, u_z, θ_x, θ_y, θ_z); units kN, m, rad.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::problem::{Material, Problem};

pub type Matrix12 = SMatrix<f64, 12, 12>;
pub type Vector12 = SVector<f64, 12>;

/// Rotation whose rows are the element's local axes in global coordinates.
/// Local x runs from the first to the second end. Local y is horizontal
/// (ẑ × x̂) unless the element is vertical, then it is x̂_global × x̂.
/// Returns `None` for a zero-length element.
pub fn local_axes(p0: [f64; 3], p1: [f64; 3]) -> Option<Matrix3<f64>> {
    let d = Vector3::from(p1) - Vector3::from(p0);
    let len = d.norm();
    if !(len > 0.0) {
        return None;
    }
    let x = d / len;
    let reference = if x.z.abs() > 1.0 - 1e-9 {
        Vector3::x()
    } else {
        Vector3::z()
    };
    let y = reference.cross(&x).normalize();
    let z = x.cross(&y);
    Some(Matrix3::from_rows(&[
        x.transpose(),
        y.transpose(),
        z.transpose(),
    ]))
}

/// Element stiffness in local coordinates (McGuire, Gallagher & Ziemian).
pub fn local_stiffness(m: &Material, len_m: f64) -> Matrix12 {
    let (e, g) = (m.youngs_modulus_kn_m2, m.shear_modulus_kn_m2);
    let l = len_m;
    let (l2, l3) = (l * l, l * l * l);
    let mut k = Matrix12::zeros();
    let mut set = |i: usize, j: usize, v: f64| {
        k[(i, j)] = v;
        k[(j, i)] = v;
    };
    let ea = e * m.area_m2 / l;
    set(0, 0, ea);
    set(6, 6, ea);
    set(0, 6, -ea);
    let gj = g * m.jx_m4 / l;
    set(3, 3, gj);
    set(9, 9, gj);
    set(3, 9, -gj);
    // Bending in the local x–y plane (v, θ_z) uses I_z.
    let iz = m.iz_m4;
    set(1, 1, 12.0 * e * iz / l3);
    set(7, 7, 12.0 * e * iz / l3);
    set(1, 7, -12.0 * e * iz / l3);
    set(1, 5, 6.0 * e * iz / l2);
    set(1, 11, 6.0 * e * iz / l2);
    set(5, 7, -6.0 * e * iz / l2);
    set(7, 11, -6.0 * e * iz / l2);
    set(5, 5, 4.0 * e * iz / l);
    set(11, 11, 4.0 * e * iz / l);
    set(5, 11, 2.0 * e * iz / l);
    // Bending in the local x–z plane (w, θ_y) uses I_y; θ_y = −dw/dx.
    let iy = m.iy_m4;
    set(2, 2, 12.0 * e * iy / l3);
    set(8, 8, 12.0 * e * iy / l3);
    set(2, 8, -12.0 * e * iy / l3);
    set(2, 4, -6.0 * e * iy / l2);
    set(2, 10, -6.0 * e * iy / l2);
    set(4, 8, 6.0 * e * iy / l2);
    set(8, 10, 6.0 * e * iy / l2);
    set(4, 4, 4.0 * e * iy / l);
    set(10, 10, 4.0 * e * iy / l);
    set(4, 10, 2.0 * e * iy / l);
    k
}

/// Global stiffness Tᵀ k T of element `e`; `None` for zero length.
pub fn global_stiffness(p: &Problem, e: usize) -> Option<Matrix12> {
    let (p0, p1) = p.element_points(e);
    let r = local_axes(p0, p1)?;
    let len = p.element_length_m(e);
    let mut t = Matrix12::zeros();
    for b in 0..4 {
        t.fixed_view_mut::<3, 3>(3 * b, 3 * b).copy_from(&r);
    }
    let k = local_stiffness(&p.material, len);
    Some(t.transpose() * k * t)
}

/// Equivalent nodal load of the element's self-weight, gravity (0, 0, −1):
/// line load w⃗ = density·A, a force w⃗·L/2 at each end and the fixed-end
/// moments M₁ = (L²/12)(x̂ × w⃗), M₂ = −M₁ (paper §III-A). Global, kN and kN·m.
pub fn self_weight_load(p: &Problem, e: usize) -> Vector12 {
    let (p0, p1) = p.element_points(e);
    let d = Vector3::from(p1) - Vector3::from(p0);
    let len = d.norm();
    let mut f = Vector12::zeros();
    if !(len > 0.0) {
        return f;
    }
    let x = d / len;
    let w = Vector3::new(0.0, 0.0, -p.material.density_kn_m3 * p.material.area_m2);
    let force = w * (len / 2.0);
    let m1 = x.cross(&w) * (len * len / 12.0);
    f.fixed_rows_mut::<3>(0).copy_from(&force);
    f.fixed_rows_mut::<3>(3).copy_from(&m1);
    f.fixed_rows_mut::<3>(6).copy_from(&force);
    f.fixed_rows_mut::<3>(9).copy_from(&(-m1));
    f
}
