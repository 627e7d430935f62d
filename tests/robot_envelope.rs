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
    // Shrink the upper arm's largest box by 5 mm a side.
    let l2 = model.link_index("robot_link_2").unwrap();
    let biggest = model.links[l2]
        .collision
        .iter_mut()
        .filter_map(|c| match &mut c.geometry {
            Geometry::Box { half_extents_m } => Some(half_extents_m),
            _ => None,
        })
        .max_by(|a, b| (a[0] * a[1] * a[2]).total_cmp(&(b[0] * b[1] * b[2])))
        .expect("a box");
    for h in biggest.iter_mut() {
        *h -= 0.005;
    }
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
    // Written and read back, it is the same model.
    let text = env.to_urdf_string("test").unwrap();
    let back = Robot::from_urdf_str(
        &text,
        Path::new("test:env.urdf"),
        None,
        None,
        "eef_tcp_frame",
    )
    .unwrap();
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
    // The default with every box 20 mm thinner.
    let mut robot = Robot::default_robot().unwrap();
    for l in &mut robot.links {
        for c in &mut l.collision {
            if let Geometry::Box { half_extents_m } = &mut c.geometry {
                for h in half_extents_m.iter_mut() {
                    *h = (*h - 0.01).max(0.001);
                }
            }
        }
    }
    std::fs::write(&slim, robot.to_urdf_string("slim").unwrap()).unwrap();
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
    let written = env.to_urdf_string("x").unwrap();
    let body = |t: &str| t[t.find("<robot name").unwrap()..].to_string();
    assert_eq!(body(&written), body(filament::robot::DEFAULT_URDF));
}
