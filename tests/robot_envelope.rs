//! The embedded default robot encloses the reference robot's collision
//! meshes (../shared/robots/kuka_kr6_r900, read by path when present), and
//! the enclosure check catches a description that does not.

use std::path::{Path, PathBuf};

use filament::geometry::{check_enclosure, envelope_robot, EnvelopeSettings};
use filament::robot::{Geometry, Robot};

mod common;

fn reference_urdf() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/robots/kuka_kr6_r900/urdf/kuka_kr6_r900_extrusion.urdf");
    if p.exists() {
        Some(p)
    } else {
        eprintln!("skipping: ../shared not present");
        None
    }
}

/// Scales every body about its centre (its vertices' mean, or its origin).
fn shrink(bodies: &mut [filament::robot::CollisionGeometry], factor: f64) {
    for c in bodies {
        match &mut c.geometry {
            Geometry::ConvexHull { points_m, .. } => {
                let n = points_m.len() as f64;
                let centre = points_m.iter().fold([0.0; 3], |a, p| {
                    [a[0] + p[0] / n, a[1] + p[1] / n, a[2] + p[2] / n]
                });
                for p in points_m.iter_mut() {
                    for k in 0..3 {
                        p[k] = centre[k] + (p[k] - centre[k]) * factor;
                    }
                }
            }
            Geometry::Box { half_extents_m } => {
                for h in half_extents_m.iter_mut() {
                    *h *= factor;
                }
            }
            Geometry::Cylinder {
                radius_m,
                half_length_m,
            } => {
                *radius_m *= factor;
                *half_length_m *= factor;
            }
            _ => {}
        }
    }
}

#[test]
fn the_default_robot_encloses_every_reference_mesh_vertex() {
    let Some(urdf) = reference_urdf() else { return };
    let reference = Robot::from_urdf_file(&urdf, None).unwrap();
    let model = Robot::default_robot().unwrap();
    let report = check_enclosure(&model, &reference, 0.0);
    assert!(
        report.missing_links.is_empty(),
        "{:?}",
        report.missing_links
    );
    // Every reference link with a mesh, the feeder and the hotend included.
    for name in [
        "robot_link_2",
        "material_feeder_material_feeder",
        "eef_base_link",
    ] {
        let l = report.links.iter().find(|l| l.link == name).expect(name);
        assert!(l.vertices > 50, "{name}: {} vertices", l.vertices);
        assert_eq!(l.exempt, 0, "nothing is exempt");
    }
    assert!(report.holds(), "{report:#?}");
    assert!(report.min_margin_m() >= 0.0, "{}", report.min_margin_m());
}

#[test]
fn a_description_with_a_body_too_small_is_not_an_envelope() {
    let Some(urdf) = reference_urdf() else { return };
    let reference = Robot::from_urdf_file(&urdf, None).unwrap();
    let mut model = Robot::default_robot().unwrap();
    // Shrink the upper arm's bodies by a tenth about their centres.
    let l2 = model.link_index("robot_link_2").unwrap();
    shrink(&mut model.links[l2].collision, 0.9);
    let report = check_enclosure(&model, &reference, 0.0);
    assert!(!report.holds());
    let l = report
        .links
        .iter()
        .find(|l| l.link == "robot_link_2")
        .unwrap();
    assert!(l.min_margin_m < -0.001, "{l:?}");
    // A model without the feeder names it.
    let mut bare = Robot::default_robot().unwrap();
    let f = bare.link_index("material_feeder_material_feeder").unwrap();
    bare.links[f].collision.clear();
    let report = check_enclosure(&bare, &reference, 0.0);
    assert_eq!(report.missing_links, ["material_feeder_material_feeder"]);
}

#[test]
fn a_fitted_envelope_encloses_its_reference_and_round_trips_through_urdf() {
    let Some(urdf) = reference_urdf() else { return };
    let reference = Robot::from_urdf_file(&urdf, None).unwrap();
    let settings = EnvelopeSettings {
        margin_m: 0.0002,
        ..EnvelopeSettings::default()
    };
    let env = envelope_robot(&reference, &settings).unwrap();
    let report = check_enclosure(&env, &reference, 0.0);
    assert!(report.holds(), "{report:#?}");
    assert!(
        (report.min_margin_m() - 0.0002).abs() < 2e-5,
        "{}",
        report.min_margin_m()
    );
    // Written and read back (the URDF with its K-DOPs' STL files beside
    // it), it is the same model.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("env.urdf");
    std::fs::write(&path, env.to_urdf_string("test")).unwrap();
    let files = env.hull_stl_files().unwrap();
    assert!(files.len() > 10, "{} K-DOPs", files.len());
    for (name, bytes) in &files {
        let p = dir.path().join(name);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, bytes).unwrap();
    }
    let back = Robot::from_urdf_file(&path, None).unwrap();
    assert_eq!(back.joint_names, reference.joint_names);
    assert_eq!(back.limits, reference.limits);
    let again = check_enclosure(&back, &reference, 0.0);
    assert!((again.min_margin_m() - report.min_margin_m()).abs() < 1e-6);
}

#[test]
fn the_cli_reports_an_enclosure_that_fails_naming_the_link() {
    let Some(urdf) = reference_urdf() else { return };
    let dir = tempfile::tempdir().unwrap();
    let slim = dir.path().join("slim.urdf");
    // The default with every body a tenth smaller.
    let mut robot = Robot::default_robot().unwrap();
    for l in &mut robot.links {
        shrink(&mut l.collision, 0.9);
    }
    std::fs::write(&slim, robot.to_urdf_string("slim")).unwrap();
    for (name, bytes) in robot.hull_stl_files().unwrap() {
        let p = dir.path().join(name);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, bytes).unwrap();
    }
    let o = common::filament(&[
        "robot",
        "encloses",
        urdf.to_str().unwrap(),
        "--model",
        slim.to_str().unwrap(),
    ]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(3), "{out}");
    assert!(out.contains("NOT ENCLOSED"), "{out}");
    assert!(out.contains("robot_link_1"), "{out}");
    let o = common::filament(&["robot", "encloses", urdf.to_str().unwrap()]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let o = common::filament(&[
        "robot",
        "encloses",
        urdf.to_str().unwrap(),
        "--exempt-tip-mm",
        "-1",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        common::stderr(&o).contains("--exempt-tip-mm"),
        "{}",
        common::stderr(&o)
    );
}

#[test]
fn the_default_robot_is_what_robot_envelope_writes_for_the_reference() {
    // The committed numbers are reproducible from the reference meshes.
    let Some(urdf) = reference_urdf() else { return };
    let reference = Robot::from_urdf_file(&urdf, None).unwrap();
    let env = envelope_robot(&reference, &EnvelopeSettings::default()).unwrap();
    let written = env.to_urdf_string("x");
    let body = |t: &str| t[t.find("<robot name").unwrap()..].to_string();
    assert_eq!(body(&written), body(filament::robot::DEFAULT_URDF));
    let mut files = env.hull_stl_files().unwrap();
    files.sort();
    let embedded = filament::robot::DEFAULT_MESHES;
    assert_eq!(files.len(), embedded.len());
    for ((name, bytes), (e_name, e_bytes)) in files.iter().zip(embedded) {
        assert_eq!(name, e_name);
        assert!(bytes == e_bytes, "{name} differs from configs/{name}");
    }
}

/// The vertices of `link`'s collision bodies in the link frame (metres).
fn link_points_m(robot: &Robot, link: usize) -> Vec<nalgebra::Vector3<f64>> {
    robot.links[link]
        .collision
        .iter()
        .flat_map(|c| match &c.geometry {
            Geometry::ConvexHull { points_m, .. } => points_m
                .iter()
                .map(|p| (c.origin * nalgebra::Point3::from(*p)).coords)
                .collect::<Vec<_>>(),
            _ => panic!("the default robot's bodies are polytopes"),
        })
        .collect()
}

/// The point of triangle `abc` nearest `p` (by the triangle's Voronoi
/// regions: a vertex, an edge, or the inside).
fn nearest_on_triangle(
    p: &nalgebra::Vector3<f64>,
    [a, b, c]: [nalgebra::Vector3<f64>; 3],
) -> nalgebra::Vector3<f64> {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}

/// The distance from `x` to a convex hull (metres): 0 inside, else to the
/// nearest of its boundary triangles.
fn distance_outside(
    hull: &filament::geometry::convex_hull::Hull3,
    x: &nalgebra::Vector3<f64>,
) -> f64 {
    if hull.planes().iter().all(|(n, h)| n.dot(x) <= *h) {
        return 0.0;
    }
    hull.triangles
        .iter()
        .map(|t| (x - nearest_on_triangle(x, t.map(|i| hull.vertices[i as usize]))).norm())
        .fold(f64::MAX, f64::min)
}

#[test]
fn the_default_nozzle_follows_the_reference_hull_near_the_tcp() {
    // Which bars the nozzle reaches between is decided within a few
    // millimetres of the TCP: there the envelope may exceed the mesh's
    // hull by little more than its margin (0.1 mm). Fixed plane directions
    // alone (45° tilts against the hotend's ~53° taper, in 21 slabs)
    // exceeded it by 0.45 mm within 5 mm of the TCP and by 2.3 mm within
    // 30 mm; with the slabs' own face normals added: 0.11 and 0.13 mm.
    let Some(urdf) = reference_urdf() else { return };
    let reference = Robot::from_urdf_file(&urdf, None).unwrap();
    let model = Robot::default_robot().unwrap();
    let nozzle = reference.nozzle_link();
    assert_eq!(model.links[nozzle].name, reference.links[nozzle].name);
    let tcp = reference.tcp_in_nozzle_link().translation.vector;
    let hull =
        filament::geometry::convex_hull::convex_hull(&link_points_m(&reference, nozzle)).unwrap();
    let mut worst = [(0.0f64, 0.0f64); 3];
    for x in link_points_m(&model, nozzle) {
        let d = distance_outside(&hull, &x);
        let r = (x - tcp).norm();
        for (k, within) in [0.005, 0.03, f64::MAX].iter().enumerate() {
            if r <= *within && d > worst[k].0 {
                worst[k] = (d, r);
            }
        }
    }
    eprintln!("largest excess over the reference hull (mm) within 5 mm / 30 mm of the TCP / anywhere: {:.3} / {:.3} / {:.3}", worst[0].0 * 1e3, worst[1].0 * 1e3, worst[2].0 * 1e3);
    assert!(
        worst[0].0 <= 0.2e-3,
        "within 5 mm of the TCP: {:?}",
        worst[0]
    );
    assert!(
        worst[1].0 <= 0.3e-3,
        "within 30 mm of the TCP: {:?}",
        worst[1]
    );
}

/// The reference mesh robot stands in for the default in proofs of "no
/// plan" (the default was fitted around it), and not the other way round;
/// a stand-in with narrower joint limits, a self pair the robot leaves out,
/// or a shape a little larger than the robot's does not stand in.
#[test]
fn the_reference_stands_in_for_the_default_and_each_difference_is_caught() {
    use filament::geometry::stands_in_for;
    let Some(urdf) = reference_urdf() else { return };
    let reference = Robot::from_urdf_file(&urdf, None).unwrap();
    let default = Robot::default_robot().unwrap();
    assert_eq!(stands_in_for(&default, &reference), Ok(()));
    assert_eq!(stands_in_for(&default, &default), Ok(()));
    let why = stands_in_for(&reference, &default).unwrap_err();
    assert!(why.starts_with("link "), "{why}");

    let mut narrow = reference.clone();
    narrow.limits[0].lower_rad += 0.1;
    let why = stands_in_for(&default, &narrow).unwrap_err();
    assert!(why.contains(&default.joint_names[0]), "{why}");

    let mut lax = default.clone();
    let (a, b) = (
        lax.link_index("robot_link_1").unwrap(),
        lax.link_index("robot_link_4").unwrap(),
    );
    assert!(!lax.is_disabled_pair(a, b));
    lax.disabled_pairs.push((a.min(b), a.max(b)));
    lax.disabled_pairs.sort_unstable();
    let why = stands_in_for(&lax, &reference).unwrap_err();
    assert!(
        why.contains("robot_link_1") && why.contains("robot_link_4"),
        "{why}"
    );

    // The hotend's hull lies across three of the default's bodies, with
    // 0.1 mm to spare: 1 % larger about its centre, it pokes out.
    let mut grown = reference.clone();
    let nozzle = grown.nozzle_link();
    shrink(&mut grown.links[nozzle].collision, 1.01);
    let why = stands_in_for(&default, &grown).unwrap_err();
    assert!(why.contains(&grown.links[nozzle].name), "{why}");

    let mut moved = reference.clone();
    let l = moved.link_index("robot_link_3").unwrap();
    moved.links[l]
        .parent
        .as_mut()
        .unwrap()
        .origin
        .translation
        .vector
        .z += 1e-6;
    let why = stands_in_for(&default, &moved).unwrap_err();
    assert!(why.contains("robot_link_3"), "{why}");
}

/// A sub-structure of 13 bars of bunny_full_tri_dense (from ../shared)
/// that block one another, where one bar (8 here, 672 in the whole
/// structure) has a free tool orientation the arm does not get through:
/// the proof sets it aside with the others not shown blocked and proves
/// the 7 left. `reach` refuses a --proof-robot that does not stand in,
/// before any work, naming the link.
#[test]
fn a_core_is_proven_without_the_bars_not_shown_blocked() {
    let Some(urdf) = reference_urdf() else { return };
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/problems/extrusion/bunny_full_tri_dense.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let bars = [
        495, 563, 589, 593, 594, 661, 662, 667, 672, 716, 717, 718, 719,
    ];
    let all = v["element_list"].as_array().unwrap().clone();
    let picked: Vec<serde_json::Value> = bars
        .iter()
        .enumerate()
        .map(|(i, &e)| {
            let mut x = all[e].clone();
            x["element_id"] = i.into();
            x
        })
        .collect();
    v["element_num"] = picked.len().into();
    v["element_list"] = picked.into();
    let dir = tempfile::tempdir().unwrap();
    let sub = dir.path().join("bunny_core.json");
    std::fs::write(&sub, v.to_string()).unwrap();
    let sub = sub.to_str().unwrap();

    let o = common::filament(&["reach", sub, "--json"]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["blocking_core_proven"], true, "{r}");
    let core: Vec<u64> = r["blocking_core"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect();
    assert_eq!(core, [0, 1, 2, 3, 4, 5, 6], "{r}");

    let default_urdf =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/filament_kr6_r900_extruder.urdf");
    let o = common::filament(&[
        "reach",
        sub,
        "--robot",
        urdf.to_str().unwrap(),
        "--proof-robot",
        default_urdf.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = common::stderr(&o);
    assert!(
        err.contains("cannot stand in") && err.contains("link robot_base_link"),
        "{err}"
    );
}
