//! STIFF against closed-form answers (Euler–Bernoulli with the fixed-end
//! equivalent loads is exact at the nodes for uniform load).

use filament::problem::generate::{cantilever, dome, lattice_tower};
use filament::problem::{Element, Material, Problem};
use filament::stiffness::{checker_for, NotStiff};

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn frame(points_mm: &[[f64; 3]], ground: &[usize], elements: &[[usize; 2]]) -> Problem {
    let pts = points_mm
        .iter()
        .enumerate()
        .map(|(i, p)| (*p, ground.contains(&i), [ground.contains(&i); 6]))
        .collect();
    let els = elements
        .iter()
        .map(|&nodes| Element {
            nodes,
            layer_id: None,
        })
        .collect();
    Problem::from_parts("test".into(), pts, els, Material::pla_rod(), [0.0; 3])
}

#[test]
fn horizontal_cantilever_matches_wl4_over_8ei() {
    let m = Material::pla_rod();
    let w = m.density_kn_m3 * m.area_m2;
    let ei = m.youngs_modulus_kn_m2 * m.iy_m4;
    for (segments, length_mm) in [(1, 100.0), (4, 100.0), (10, 250.0)] {
        let p = cantilever(segments, length_mm);
        let mut c = checker_for(&p, 1.0);
        let all: Vec<usize> = (0..p.elements.len()).collect();
        let r = c.check(&all);
        let l = length_mm * 1e-3;
        let expected = w * l.powi(4) / (8.0 * ei);
        assert!(r.stiff);
        assert_eq!(r.max_translation_node, Some(segments));
        assert!(
            rel(r.max_translation_m.unwrap(), expected) < 1e-9,
            "{r:?} vs {expected}"
        );
        // Tip rotation w·L³/(6EI) about y.
        let theta = w * l.powi(3) / (6.0 * ei);
        assert!(rel(r.max_rotation_rad.unwrap(), theta) < 1e-9);
        // The tip moves straight down.
        let u = c.displacements()[segments];
        assert!(u[2] < 0.0 && u[0].abs() < 1e-15 && u[1].abs() < 1e-15);
    }
}

#[test]
fn cantilever_along_any_horizontal_direction_gives_the_same_deflection() {
    let m = Material::pla_rod();
    let expected =
        m.density_kn_m3 * m.area_m2 * 0.12f64.powi(4) / (8.0 * m.youngs_modulus_kn_m2 * m.iy_m4);
    for deg in [0.0f64, 30.0, 90.0, 135.0, 210.0] {
        let a = deg.to_radians();
        let pts: Vec<[f64; 3]> = (0..=3)
            .map(|i| [40.0 * i as f64 * a.cos(), 40.0 * i as f64 * a.sin(), 0.0])
            .collect();
        let p = frame(&pts, &[0], &[[0, 1], [1, 2], [2, 3]]);
        let r = checker_for(&p, 1.0).check(&[0, 1, 2]);
        assert!(rel(r.max_translation_m.unwrap(), expected) < 1e-9, "{deg}°");
    }
}

#[test]
fn vertical_column_shortens_by_wl2_over_2ea() {
    let m = Material::pla_rod();
    let l: f64 = 0.2;
    for reversed in [false, true] {
        let pts = [[0.0, 0.0, 0.0], [0.0, 0.0, 100.0], [0.0, 0.0, 200.0]];
        let els = if reversed {
            [[1, 0], [2, 1]]
        } else {
            [[0, 1], [1, 2]]
        };
        let p = frame(&pts, &[0], &els);
        let r = checker_for(&p, 1.0).check(&[0, 1]);
        let expected =
            m.density_kn_m3 * m.area_m2 * l * l / (2.0 * m.youngs_modulus_kn_m2 * m.area_m2);
        assert!(rel(r.max_translation_m.unwrap(), expected) < 1e-9);
        assert_eq!(r.max_translation_node, Some(2));
    }
}

#[test]
fn l_frame_combines_bending_and_torsion() {
    // Arm 1 along x (length a) fixed at the origin, arm 2 along y (length b)
    // from its tip. Tip of arm 2 drops by: joint deflection + twist of arm 1
    // times b + arm 2's own cantilever deflection.
    let m = Material::pla_rod();
    let (a, b): (f64, f64) = (0.08, 0.05);
    let w = m.density_kn_m3 * m.area_m2;
    let ei = m.youngs_modulus_kn_m2 * m.iy_m4;
    let gj = m.shear_modulus_kn_m2 * m.jx_m4;
    let p_end = w * b;
    let torque = w * b * b / 2.0;
    let joint = w * a.powi(4) / (8.0 * ei) + p_end * a.powi(3) / (3.0 * ei);
    let twist = torque * a / gj;
    let tip = joint + twist * b + w * b.powi(4) / (8.0 * ei);
    let p = frame(
        &[[0.0, 0.0, 0.0], [80.0, 0.0, 0.0], [80.0, 50.0, 0.0]],
        &[0],
        &[[0, 1], [1, 2]],
    );
    let mut c = checker_for(&p, 1.0);
    let r = c.check(&[0, 1]);
    assert_eq!(r.max_translation_node, Some(2));
    assert!(
        rel(-c.displacements()[2][2], tip) < 1e-9,
        "{} vs {tip}",
        -c.displacements()[2][2]
    );
    assert!(rel(-c.displacements()[1][2], joint) < 1e-9);
}

#[test]
fn subset_on_the_full_pattern_equals_a_fresh_model_of_the_subset() {
    let p = lattice_tower(4, 60.0, 40.0);
    let subset: Vec<usize> = (0..20).collect();
    let mut full = checker_for(&p, 1.0);
    let r_full = full.check(&subset);
    let mut small = p.clone();
    small.elements.truncate(20);
    let mut fresh = checker_for(&small, 1.0);
    let r_fresh = fresh.check(&subset);
    assert!(
        rel(
            r_full.max_translation_m.unwrap(),
            r_fresh.max_translation_m.unwrap()
        ) < 1e-10
    );
    let scale = r_fresh.max_translation_m.unwrap();
    for (a, b) in full.displacements().iter().zip(fresh.displacements()) {
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() < 1e-10 * scale);
        }
    }
}

#[test]
fn floating_subset_is_not_stiff_with_a_reason_never_nan() {
    let p = lattice_tower(3, 60.0, 40.0);
    // Element 8 is a ring bar at level 1: on its own it touches no ground node.
    let mut c = checker_for(&p, 1.0);
    let r = c.check(&[8, 9]);
    assert!(!r.stiff);
    assert_eq!(
        r.failure,
        Some(NotStiff::Disconnected {
            elements: vec![8, 9]
        })
    );
    assert!(r.max_translation_m.is_none());
    // The checker recovers on the next call.
    assert!(c.check(&[0, 1, 2, 3, 8]).stiff);
}

#[test]
fn tolerance_decides_the_verdict_and_empty_set_is_stiff() {
    let p = cantilever(5, 300.0);
    let all: Vec<usize> = (0..5).collect();
    let d = checker_for(&p, 1.0).check(&all).max_translation_m.unwrap();
    assert!(checker_for(&p, d * 1.01).check(&all).stiff);
    let r = checker_for(&p, d * 0.99).check(&all);
    assert!(!r.stiff && r.failure == Some(NotStiff::Deflection));
    assert!(checker_for(&p, 1e-9).check(&[]).stiff);
}

#[test]
fn generated_structures_are_stiff_when_complete() {
    for p in [lattice_tower(6, 60.0, 40.0), dome(3, 10, 80.0)] {
        let all: Vec<usize> = (0..p.elements.len()).collect();
        let r = checker_for(&p, 1.5e-3).check(&all);
        assert!(r.stiff, "{}: {}", p.name, r.reason());
    }
}
