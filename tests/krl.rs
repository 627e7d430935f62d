//! Running a plan on a robot: the timed trajectory keeps the joint limits,
//! the KRL program reads back to the plan, the axis conventions are
//! KUKA's, bad input is refused, and shortened transits stay valid.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use filament::plan::PlanFile;
use filament::robot::{Configuration, Robot, DOF};
use filament::trajectory::krl::{pose_of_kuka_frame, DEFAULT_MODULE_LINES};
use filament::trajectory::timing::{DEFAULT_ACCEL_TIME_S, TRANSIT_SAMPLE_S};
use filament::trajectory::{
    check_krl_syntax, motion_paths, read_krl, time_plan, JointLimits, KrlFile, KrlMove,
    TimingSettings,
};
use filament::Named;
use serde_json::Value;

mod common;
use common::{filament, stderr};

/// The planned 36-bar tower, made once for all tests here.
fn tower_plan() -> &'static PathBuf {
    static PLAN: OnceLock<PathBuf> = OnceLock::new();
    PLAN.get_or_init(|| common::planned_tower("krl-tower").1)
}

fn read_plan(p: &Path) -> PlanFile {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn settings(robot: &Robot, scale: f64) -> TimingSettings {
    TimingSettings {
        limits: JointLimits::from_robot(robot, DEFAULT_ACCEL_TIME_S)
            .unwrap()
            .scaled(scale),
        print_speed_m_s: 0.005,
        approach_speed_m_s: 0.02,
        tcp_accel_m_s2: 0.2,
        transit_sample_s: TRANSIT_SAMPLE_S,
    }
}

#[test]
fn every_step_of_the_timed_plan_keeps_the_joint_limits() {
    let plan = read_plan(tower_plan());
    let robot = Robot::default_robot().unwrap();
    let paths: Vec<Vec<Configuration>> = plan
        .motions
        .iter()
        .map(|m| m.configurations().unwrap())
        .collect();
    let motions = motion_paths(&plan, &paths);
    for scale in [0.5, 1.0] {
        let s = settings(&robot, scale);
        let timed = time_plan(&motions, &robot, &s).unwrap();
        assert_eq!(timed.motions.len(), plan.motions.len());
        let (mut worst_v, mut worst_a) = (0.0f64, 0.0f64);
        for (mi, m) in timed.motions.iter().enumerate() {
            let smp = &timed.samples[m.samples.clone()];
            // Times rise; the motion starts where it says and lasts what it says.
            assert!(
                smp.windows(2).all(|w| w[1].time_s > w[0].time_s),
                "motion {mi}: times must rise"
            );
            assert!((smp[0].time_s - m.start_s).abs() < 1e-12);
            assert!((smp.last().unwrap().time_s - m.start_s - m.duration_s).abs() < 1e-9);
            // Every plan waypoint is a sample, at its configuration.
            for (w, q) in paths[mi].iter().enumerate() {
                assert!(
                    smp.iter().any(|x| x.waypoint == Some(w) && x.q == *q)
                        || (w > 0 && paths[mi][w - 1] == *q),
                    "motion {mi} waypoint {w} has no sample"
                );
            }
            // Velocities of segments, accelerations between them; at rest before and after.
            let mut prev = [0.0; DOF];
            let mut prev_dt = 0.0;
            for w in smp.windows(2) {
                let dt = w[1].time_s - w[0].time_s;
                for k in 0..DOF {
                    let v = (w[1].q[k] - w[0].q[k]) / dt;
                    let a = (v - prev[k]) / ((dt + prev_dt) / 2.0);
                    worst_v = worst_v.max(v.abs() / s.limits.velocity_rad_s[k]);
                    worst_a = worst_a.max(a.abs() / s.limits.acceleration_rad_s2[k]);
                    prev[k] = v;
                }
                prev_dt = dt;
            }
            for k in 0..DOF {
                worst_a = worst_a
                    .max((prev[k] / (prev_dt / 2.0)).abs() / s.limits.acceleration_rad_s2[k]);
            }
            // Extrusion: the TCP never faster than the print speed.
            if m.kind.name() == "extrusion" {
                for w in smp.windows(2) {
                    let d = (robot.tcp_pose(&w[1].q).translation.vector
                        - robot.tcp_pose(&w[0].q).translation.vector)
                        .norm();
                    assert!(d / (w[1].time_s - w[0].time_s) <= s.print_speed_m_s * (1.0 + 1e-9));
                }
            }
        }
        assert!(
            worst_v <= 1.0 + 1e-9 && worst_a <= 1.0 + 1e-9,
            "scale {scale}: velocity {worst_v}, acceleration {worst_a} of the limits"
        );
        assert!(
            worst_v > 0.3 || worst_a > 0.3,
            "scale {scale}: the timing uses its limits (v {worst_v}, a {worst_a})"
        );
        // Extruding takes about bar length / print speed (ramps add little).
        let p = timed.print_time();
        let length: f64 = plan
            .sequence
            .iter()
            .map(|s| {
                let e = plan
                    .motions
                    .iter()
                    .find(|m| m.element == Some(s.element) && m.kind.name() == "extrusion")
                    .unwrap();
                let q = e.configurations().unwrap();
                (robot.tcp_pose(q.last().unwrap()).translation.vector
                    - robot.tcp_pose(&q[0]).translation.vector)
                    .norm()
            })
            .sum();
        let ideal = length / s.print_speed_m_s;
        assert!(
            p.extruding_s >= ideal && p.extruding_s < ideal * 1.1,
            "extruding {} s against {ideal} s",
            p.extruding_s
        );
        assert!((p.total_s - p.extruding_s - p.transit_s - p.approach_retreat_s).abs() < 1e-6);
    }
}

fn krl_files(dir: &Path) -> Vec<KrlFile> {
    let mut files: Vec<KrlFile> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            KrlFile {
                name: p.file_name().unwrap().to_string_lossy().into_owned(),
                text: std::fs::read_to_string(&p).unwrap(),
            }
        })
        .collect();
    files.sort_by(|a, b| a.name.cmp(&b.name));
    files
}

fn deg(q: &Configuration) -> [f64; DOF] {
    q.map(f64::to_degrees)
}

#[test]
fn krl_reads_back_to_the_plans_joint_values_with_the_extruder_on_exactly_while_extruding() {
    let plan_path = tower_plan();
    let plan = read_plan(plan_path);
    let robot = Robot::default_robot().unwrap();
    for module_lines in [DEFAULT_MODULE_LINES, 300] {
        let dir = tempfile::tempdir().unwrap();
        let o = filament(&[
            "export",
            plan_path.to_str().unwrap(),
            "--krl",
            dir.path().to_str().unwrap(),
            "--krl-name",
            "tower",
            "--extruder-output",
            "7",
            "--module-lines",
            &module_lines.to_string(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let files = krl_files(dir.path());
        let problems = check_krl_syntax(&files, module_lines);
        assert!(problems.is_empty(), "{problems:?}");
        let modules = files
            .iter()
            .filter(|f| f.name.starts_with("tower_") && f.name.ends_with(".src"))
            .count();
        if module_lines == 300 {
            assert!(modules > 1, "a long plan is split into modules");
        }
        assert!(
            files.iter().any(|f| f.name == "tower.src")
                && files.iter().any(|f| f.name == "tower.dat")
        );
        let moves = read_krl(&files, "tower", 7).unwrap();
        // Expected: the initial configuration, then every waypoint that moves.
        let mut expected: Vec<(Configuration, bool, bool)> = Vec::new(); // (q, linear, extruding)
        let mut last = plan.motions[0].configurations().unwrap()[0];
        expected.push((last, false, false));
        for m in &plan.motions {
            for q in m.configurations().unwrap() {
                if q.iter().zip(&last).any(|(a, b)| (a - b).abs() > 1e-12) {
                    expected.push((q, m.kind.name() != "transit", m.kind.name() == "extrusion"));
                    last = q;
                }
            }
        }
        assert_eq!(moves.len(), expected.len(), "one move per waypoint");
        let mut current = expected[0].0;
        let mut worst_deg = 0.0f64;
        for (i, (mv, (q, linear, extruding))) in moves.iter().zip(&expected).enumerate() {
            let (got, on) = match mv {
                KrlMove::Ptp {
                    axes_deg,
                    extruder_on,
                } => {
                    assert!(!linear, "move {i}: a transit waypoint is a PTP");
                    (*axes_deg, *extruder_on)
                }
                KrlMove::Lin {
                    frame, extruder_on, ..
                } => {
                    assert!(linear, "move {i}: approach/extrusion/retreat are LIN");
                    // The controller continues from where it is: the IK
                    // solution nearest the current configuration.
                    let pose = pose_of_kuka_frame(frame);
                    let back = robot
                        .ik()
                        .closest(&pose, &robot.limits, &current)
                        .expect("the frame is reachable");
                    (deg(&back), *extruder_on)
                }
            };
            let want = deg(q);
            for k in 0..DOF {
                worst_deg = worst_deg.max((got[k] - want[k]).abs());
            }
            assert_eq!(
                on,
                *extruding,
                "move {i}: extruder {} during a {} move",
                if on { "on" } else { "off" },
                if *extruding {
                    "extrusion"
                } else {
                    "non-extrusion"
                }
            );
            current = got.map(f64::to_radians);
        }
        assert!(
            worst_deg < 1e-3,
            "joint values differ by up to {worst_deg}°"
        );
    }
}

#[test]
fn the_syntax_check_catches_broken_programs() {
    let plan_path = tower_plan();
    let dir = tempfile::tempdir().unwrap();
    let o = filament(&[
        "export",
        plan_path.to_str().unwrap(),
        "--krl",
        dir.path().to_str().unwrap(),
        "--krl-name",
        "tower",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let files = krl_files(dir.path());
    assert!(check_krl_syntax(&files, DEFAULT_MODULE_LINES).is_empty());
    let module = files
        .iter()
        .position(|f| f.name == "tower_001.src")
        .unwrap();
    let corrupt = |f: &dyn Fn(&str) -> String, want: &str| {
        let mut bad = files.clone();
        bad[module].text = f(&bad[module].text);
        let problems = check_krl_syntax(&bad, DEFAULT_MODULE_LINES);
        assert!(
            problems.iter().any(|p| p.contains(want)),
            "wanted `{want}` in {problems:?}"
        );
    };
    corrupt(&|t| t.replacen("\nEND\n", "\n", 1), "not closed");
    corrupt(
        &|t| t.replacen("PTP {", "PTP SOMEWHERE {", 1),
        "`SOMEWHERE` is not declared",
    );
    corrupt(
        &|t| t.replacen("DEF tower_001", "DEF tower_01", 1),
        "DEF tower_01 in a file named tower_001",
    );
    corrupt(
        &|t| t.replacen("; motion 0", &format!("; {}", "x".repeat(300)), 1),
        "characters (limit",
    );
    corrupt(&|t| format!("{t}$OUT[1] = TRUE\n"), "outside DEF");
    let mut bad = files.clone();
    bad.retain(|f| f.name != "tower_001.dat");
    assert!(check_krl_syntax(&bad, DEFAULT_MODULE_LINES)
        .iter()
        .any(|p| p.contains("no tower_001.dat")));
    assert!(check_krl_syntax(&files, 20)
        .iter()
        .any(|p| p.contains("lines (limit 20)")));
}

#[test]
fn the_axes_follow_kukas_a1_to_a6_conventions() {
    // ROS-Industrial's KR6 R900 sixx (and KUKA's mechanical zero): with all
    // axes at 0 the flange frame tool0 is at (0.980, 0, 0.435) m, its z
    // along +x; A1, A4 and A6 turn clockwise about +z / +x (their URDF
    // axes are −z, −x, −x), A2, A3 and A5 about +y.
    let mut robots = vec![("embedded default", Robot::default_robot().unwrap())];
    let reference = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/robots/kuka_kr6_r900/urdf/kuka_kr6_r900_extrusion.urdf");
    if reference.exists() {
        robots.push((
            "reference",
            Robot::from_urdf_file(&reference, None).unwrap(),
        ));
    } else {
        eprintln!(
            "skipping the reference URDF: {} not present",
            reference.display()
        );
    }
    for (name, robot) in &robots {
        let tool0 = robot
            .link_index("robot_tool0")
            .unwrap_or_else(|| panic!("{name}: no robot_tool0"));
        let flange = filament::trajectory::krl::flange_link(robot).unwrap();
        let zero = [0.0; DOF];
        let p = robot.link_poses(&zero);
        let t = p[tool0].translation.vector;
        assert!(
            (t - nalgebra::Vector3::new(0.980, 0.0, 0.435)).norm() < 1e-6,
            "{name}: tool0 at zero is {t:?}"
        );
        let z = p[tool0].rotation * nalgebra::Vector3::z();
        assert!(
            (z - nalgebra::Vector3::x()).norm() < 1e-6,
            "{name}: tool0's z at zero is {z:?}"
        );
        let moved = |k: usize, d: f64| {
            let mut q = zero;
            q[k] = d;
            robot.link_poses(&q)
        };
        let d = 0.1;
        // +A1: clockwise seen from above, the flange goes to −y.
        assert!(moved(0, d)[flange].translation.y < -0.05, "{name}: A1");
        // +A2 and +A3 lower the wrist.
        assert!(
            moved(1, d)[flange].translation.z < p[flange].translation.z - 0.05,
            "{name}: A2"
        );
        assert!(
            moved(2, d)[flange].translation.z < p[flange].translation.z - 0.02,
            "{name}: A3"
        );
        // +A5 tilts the flange's axis (x) down.
        assert!(
            (moved(4, d)[flange].rotation * nalgebra::Vector3::x()).z < -0.05,
            "{name}: A5"
        );
        // +A4 and +A6 turn clockwise about +x, seen from behind: y goes down.
        assert!(
            (moved(3, d)[flange].rotation * nalgebra::Vector3::y()).z < -0.05,
            "{name}: A4"
        );
        assert!(
            (moved(5, d)[flange].rotation * nalgebra::Vector3::y()).z < -0.05,
            "{name}: A6"
        );
    }
}

#[test]
fn export_refuses_bad_input_with_clear_errors() {
    let plan_path = tower_plan();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("k");
    let p = plan_path.to_str().unwrap();
    let d = d.to_str().unwrap();
    for (args, want) in [
        (
            vec!["--krl", d, "--print-speed-mm-s", "0"],
            "--print-speed-mm-s 0: must be in (0, 2000]",
        ),
        (
            vec!["--krl", d, "--print-speed-mm-s", "-3"],
            "--print-speed-mm-s -3",
        ),
        (
            vec!["--krl", d, "--print-speed-mm-s", "5000"],
            "must be in (0, 2000]",
        ),
        (
            vec!["--krl", d, "--speed-scale", "1.5"],
            "--speed-scale 1.5: must be in (0, 1]",
        ),
        (
            vec!["--krl", d, "--extruder-output", "0"],
            "--extruder-output 0: digital outputs are numbered 1–4096",
        ),
        (
            vec!["--krl", d, "--extruder-output", "5000"],
            "--extruder-output 5000",
        ),
        (vec!["--krl", d, "--tool", "17"], "--tool 17"),
        (vec!["--krl", d, "--base", "40"], "--base 40"),
        (
            vec!["--krl", d, "--krl-name", "9lives"],
            "--krl-name `9lives`",
        ),
        (vec![], "say what to export"),
    ] {
        let mut all = vec!["export", p];
        all.extend(args);
        let o = filament(&all);
        assert_eq!(o.status.code(), Some(1), "{all:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(want),
            "{all:?}: wanted `{want}` in {}",
            stderr(&o)
        );
    }
    assert!(
        !Path::new(d).exists(),
        "nothing is written for refused settings"
    );
    // A partial plan is refused, not cut.
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(plan_path).unwrap()).unwrap();
    v["complete"] = Value::Bool(false);
    let partial = dir.path().join("partial.plan.json");
    std::fs::write(&partial, v.to_string()).unwrap();
    let o = filament(&["export", partial.to_str().unwrap(), "--krl", d]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("field `complete`: the plan is partial"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn the_csv_and_the_joint_trajectory_carry_time() {
    let plan_path = tower_plan();
    let plan = read_plan(plan_path);
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("t.csv");
    let traj = dir.path().join("t.json");
    let o = filament(&[
        "export",
        plan_path.to_str().unwrap(),
        "--csv",
        "-o",
        csv.to_str().unwrap(),
        "--trajectory-json",
        traj.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("print time"), "{}", stderr(&o));
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        &header[..5],
        ["motion", "kind", "element", "waypoint", "time_s"]
    );
    let times: Vec<f64> = lines
        .map(|l| l.split(',').nth(4).unwrap().parse().unwrap())
        .collect();
    let waypoints: usize = plan.motions.iter().map(|m| m.path.len()).sum();
    assert_eq!(times.len(), waypoints);
    assert!(
        times.windows(2).all(|w| w[1] >= w[0]) && times[0] == 0.0 && *times.last().unwrap() > 60.0
    );
    let t: Value = serde_json::from_str(&std::fs::read_to_string(&traj).unwrap()).unwrap();
    assert_eq!(t["joint_names"].as_array().unwrap().len(), 6);
    let points = t["points"].as_array().unwrap();
    let robot = Robot::default_robot().unwrap();
    let mut last = -1.0;
    for p in points {
        let tf = p["time_from_start"]["sec"].as_f64().unwrap()
            + p["time_from_start"]["nanosec"].as_f64().unwrap() * 1e-9;
        assert!(tf > last, "time_from_start rises");
        last = tf;
        for (k, v) in p["velocities"].as_array().unwrap().iter().enumerate() {
            assert!(
                v.as_f64().unwrap().abs() <= robot.limits[k].velocity_rad_s * 0.5 * (1.0 + 1e-6)
            );
        }
        assert_eq!(p["positions"].as_array().unwrap().len(), 6);
    }
    assert!((last - times.last().unwrap()).abs() < 1e-3);
}

#[test]
fn shortened_transits_stay_valid_and_take_no_longer() {
    let plan_path = tower_plan();
    let dir = tempfile::tempdir().unwrap();
    let short = dir.path().join("short.plan.json");
    let o = filament(&[
        "shorten",
        plan_path.to_str().unwrap(),
        "-o",
        short.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = filament(&["validate", short.to_str().unwrap()]);
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        stderr(&o)
    );
    let time = |p: &Path| -> f64 {
        let o = filament(&["export", p.to_str().unwrap(), "--print-time", "--json"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: Value = serde_json::from_slice(&o.stdout).unwrap();
        v["print_time"]["transit_s"].as_f64().unwrap()
    };
    let (before, after) = (time(plan_path), time(&short));
    assert!(after <= before + 1e-9, "transits {before} s → {after} s");
}
