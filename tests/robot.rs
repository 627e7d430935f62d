//! Robot description, forward and inverse kinematics.

use std::path::{Path, PathBuf};

use filament::robot::{Configuration, MeshSource, Robot, RobotError, DOF};
use nalgebra::Isometry3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn shared_robot_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/robots/kuka_kr6_r900")
}

fn mesh_robot() -> Robot {
    let urdf = shared_robot_dir().join("urdf/kuka_kr6_r900_extrusion_simple.urdf");
    Robot::from_urdf_file(&urdf, None).expect("the reference mesh description loads")
}

fn random_configuration(robot: &Robot, rng: &mut ChaCha8Rng) -> Configuration {
    let mut q = [0.0; DOF];
    for (v, l) in q.iter_mut().zip(&robot.limits) {
        *v = rng.random_range(l.lower_rad..l.upper_rad);
    }
    q
}

fn pose_gap(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    (
        (a.translation.vector - b.translation.vector).norm(),
        a.rotation.angle_to(&b.rotation),
    )
}

#[test]
fn default_robot_loads_with_its_srdf() {
    let r = Robot::default_robot().unwrap();
    assert_eq!(r.joint_names.len(), DOF);
    assert_eq!(r.links[r.tcp_link].name, "eef_tcp_frame");
    let q0 = r.initial_configuration;
    assert!((q0[1] + std::f64::consts::FRAC_PI_4).abs() < 1e-12);
    assert!((r.limits[0].upper_rad - 1.57).abs() < 1e-12);
    let l3 = r.link_index("robot_link_3").unwrap();
    let tool = r.link_index("eef_base_link").unwrap();
    assert!(r.is_disabled_pair(l3, tool));
    let base = r.link_index("robot_base_link").unwrap();
    assert!(!r.is_disabled_pair(base, tool));
}

#[test]
fn mesh_description_loads_with_hulls_and_srdf() {
    let r = mesh_robot();
    let hulls: usize = r
        .links
        .iter()
        .flat_map(|l| &l.collision)
        .filter(|c| matches!(c.geometry, filament::robot::Geometry::ConvexHull { .. }))
        .count();
    assert_eq!(hulls, 8, "seven arm links and the hotend");
    let l2 = r.link_index("robot_link_2").unwrap();
    let l6 = r.link_index("robot_link_6").unwrap();
    assert!(r.is_disabled_pair(l2, l6), "SRDF pair found by robot name");
}

#[test]
fn both_descriptions_have_the_same_forward_kinematics() {
    let a = Robot::default_robot().unwrap();
    let b = mesh_robot();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..200 {
        let q = random_configuration(&a, &mut rng);
        let pa = a.link_poses(&q);
        let pb = b.link_poses(&q);
        // The simple reference has no material feeder: compare the links both have.
        for (i, link) in a.links.iter().enumerate() {
            let Some(j) = b.link_index(&link.name) else {
                assert!(
                    link.name.starts_with("material_feeder") || link.name == "base_link",
                    "{} missing",
                    link.name
                );
                continue;
            };
            let (dt, dr) = pose_gap(&pa[i], &pb[j]);
            assert!(
                // The default is written by `robot envelope` with angles to
                // 1e-12 rad; rpy near pitch π/2 round-trips to ~5e-12.
                dt < 1e-12 && dr < 1e-10,
                "{} differs by {dt} m {dr} rad",
                link.name
            );
        }
    }
}

#[test]
fn fk_ik_fk_round_trip_over_random_reachable_poses() {
    let r = Robot::default_robot().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut sols = Vec::new();
    let mut total = 0;
    for _ in 0..2000 {
        let q = random_configuration(&r, &mut rng);
        let target = r.tcp_pose(&q);
        r.ik().solve(&target, &r.limits, &mut sols);
        assert!(!sols.is_empty(), "the pose of {q:?} is reachable");
        let mut found_original = false;
        for s in &sols {
            assert!(r.within_limits(s), "{s:?} violates the limits");
            let (dt, dr) = pose_gap(&r.tcp_pose(s), &target);
            assert!(dt < 1e-9 && dr < 1e-9, "FK(IK) off by {dt} m {dr} rad");
            let d: f64 = s
                .iter()
                .zip(&q)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            found_original |= d < 1e-6;
            total += 1;
        }
        assert!(
            found_original,
            "the original configuration {q:?} is among the solutions"
        );
        let c = r.ik().closest(&target, &r.limits, &q).unwrap();
        let d: f64 = c
            .iter()
            .zip(&q)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(d < 1e-6, "closest to q is q itself, got {c:?} for {q:?}");
    }
    assert!(total > 2000);
}

#[test]
fn unreachable_pose_has_no_solution() {
    let r = Robot::default_robot().unwrap();
    let far = Isometry3::translation(3.0, 0.0, 0.5);
    let mut sols = Vec::new();
    r.ik().solve(&far, &r.limits, &mut sols);
    assert!(sols.is_empty());
    assert!(r
        .ik()
        .closest(&far, &r.limits, &r.initial_configuration)
        .is_none());
}

/// The first `<geometry>…</geometry>` of a URDF text.
fn first_geometry(urdf: &str) -> String {
    let start = urdf.find("<geometry>").expect("a geometry");
    let end = start + urdf[start..].find("</geometry>").unwrap() + "</geometry>".len();
    urdf[start..end].to_string()
}

/// The default's meshes (its K-DOPs), for URDF texts derived from it.
const EMBEDDED: MeshSource = MeshSource::Embedded(filament::robot::DEFAULT_MESHES);

fn load_str(urdf: &str) -> Result<Robot, RobotError> {
    Robot::from_urdf_parts(urdf, Path::new("bad.urdf"), EMBEDDED, None, "eef_tcp_frame")
}

#[test]
fn bad_urdfs_are_errors_naming_the_problem() {
    let good = filament::robot::DEFAULT_URDF;
    let first_box = first_geometry(good);
    // A box with a negative size in its place.
    let negative_box = "<geometry><box size=\"-0.1 0.1 0.1\"/></geometry>";
    let cases: Vec<(String, &str)> = vec![
        ("<robot name=\"x\"><link".to_string(), "not a valid URDF"),
        (good.replace("eef_tcp_frame", "nozzle"), "no TCP link"),
        (
            good.replace("<parent link=\"robot_link_5\"/>", "<parent link=\"robot_link_55\"/>"),
            "does not exist",
        ),
        (
            good.replace("<axis xyz=\"0 1 0\"/>\n    <limit lower=\"-2.09439510239\" upper=\"2.72271363311\"", "<axis xyz=\"0 0 1\"/>\n    <limit lower=\"-2.09439510239\" upper=\"2.72271363311\""),
            "OPW",
        ),
        (good.replacen(&first_box, negative_box, 1), "positive"),
        (good.replace("lower=\"-1.57\" upper=\"1.57\"", "lower=\"1.57\" upper=\"-1.57\""), "lower < upper"),
        (
            good.replacen(&first_box, "<geometry><mesh filename=\"x.stl\"/></geometry>", 1),
            "mesh",
        ),
    ];
    for (text, needle) in cases {
        let err = load_str(&text).expect_err(needle).to_string();
        assert!(err.contains(needle), "`{err}` should mention `{needle}`");
        assert!(err.contains("bad.urdf"), "`{err}` names the file");
    }
}

#[test]
fn missing_mesh_file_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let good = filament::robot::DEFAULT_URDF;
    let text = good.replacen(
        &first_geometry(good),
        "<geometry><mesh filename=\"meshes/link_1.stl\"/></geometry>",
        1,
    );
    let path = dir.path().join("r.urdf");
    std::fs::write(&path, text).unwrap();
    let err = Robot::from_urdf_file(&path, None).unwrap_err().to_string();
    assert!(
        err.contains("meshes/link_1.stl") && err.contains("does not exist"),
        "{err}"
    );
}

#[test]
fn srdf_initial_state_and_errors() {
    let urdf = filament::robot::DEFAULT_URDF;
    let label = Path::new("r.urdf");
    let srdf = filament::robot::DEFAULT_SRDF.replace(
        "<joint name=\"robot_joint_a2\" value=\"-0.7853981633974483\"/>",
        "<joint name=\"robot_joint_a2\" value=\"-0.5\"/>",
    );
    let r = Robot::from_urdf_parts(
        urdf,
        label,
        EMBEDDED,
        Some((&srdf, Path::new("r.srdf"))),
        "eef_tcp_frame",
    )
    .unwrap();
    assert_eq!(r.initial_configuration[1], -0.5);
    let bad_value = filament::robot::DEFAULT_SRDF.replace("value=\"0\"/>", "value=\"zero\"/>");
    let malformed = "<robot name=\"x\"><disable_collisions link1=\"a\"";
    let out_of_limits = filament::robot::DEFAULT_SRDF.replace(
        "<joint name=\"robot_joint_a1\" value=\"0\"/>",
        "<joint name=\"robot_joint_a1\" value=\"2.5\"/>",
    );
    for (text, needle) in [
        (bad_value.as_str(), "not a number"),
        (malformed, "SRDF"),
        (out_of_limits.as_str(), "outside the limits"),
    ] {
        let err = Robot::from_urdf_parts(
            urdf,
            label,
            EMBEDDED,
            Some((text, Path::new("r.srdf"))),
            "eef_tcp_frame",
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains(needle), "`{err}` should mention `{needle}`");
    }
}
