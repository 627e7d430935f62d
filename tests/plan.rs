//! `filament plan`, `validate` and `export` end to end on small catalogue
//! structures (read from ../shared by path): valid plans, the same plan for
//! every thread count, and the validator catching each kind of corruption.

use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::{Arc, OnceLock};

use filament::geometry::CheckMethod;
use filament::plan::{validate_plan, PlanFile, PlanViolation, ValidationSettings};
use filament::problem::{read_problem_file, Problem};
use filament::robot::Robot;
use filament::Named;
use serde_json::Value;

mod common;
use common::{filament, stderr, write_tower};

fn catalogue(name: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/problems/extrusion")
        .join(name);
    if p.exists() {
        Some(p)
    } else {
        eprintln!("skipping: {} not present", p.display());
        None
    }
}

/// Plans `problem` with the CLI and returns the plan file's JSON.
fn plan(problem: &Path, out: &Path, extra: &[&str]) -> (Output, Value) {
    let mut args = vec![
        "plan",
        problem.to_str().unwrap(),
        "-q",
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = filament(&args);
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    let text = std::fs::read_to_string(out)
        .unwrap_or_else(|e| panic!("no plan written ({e}): {}", stderr(&o)));
    (o, serde_json::from_str(&text).unwrap())
}

/// One valid four-frame plan, planned once for all the corruption tests.
fn four_frame_plan() -> Option<&'static (Problem, PlanFile)> {
    static PLAN: OnceLock<Option<(Problem, PlanFile)>> = OnceLock::new();
    PLAN.get_or_init(|| {
        let problem_path = catalogue("four-frame.json")?;
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("four.plan.json");
        let (o, v) = plan(&problem_path, &out, &["--threads", "1"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let file: PlanFile = serde_json::from_value(v).unwrap();
        Some((read_problem_file(&problem_path).unwrap(), file))
    })
    .as_ref()
}

fn violations(problem: &Problem, plan: &PlanFile) -> Vec<PlanViolation> {
    let robot = Arc::new(Robot::default_robot().unwrap());
    validate_plan(plan, problem, robot, &ValidationSettings::default()).0
}

/// Asserts that the corrupted plan has a violation matching `want`.
fn caught(what: &str, corrupt: impl FnOnce(&mut PlanFile), want: impl Fn(&PlanViolation) -> bool) {
    let Some((problem, plan)) = four_frame_plan() else {
        return;
    };
    let mut bad = plan.clone();
    corrupt(&mut bad);
    assert_ne!(&bad, plan, "{what}: the corruption changed nothing");
    let found = violations(problem, &bad);
    assert!(
        found.iter().any(&want),
        "{what}: not caught; violations: {found:#?}"
    );
}

fn motion_index(plan: &PlanFile, kind: &str, nth: usize) -> usize {
    plan.motions
        .iter()
        .enumerate()
        .filter(|(_, m)| m.kind.name() == kind)
        .nth(nth)
        .unwrap_or_else(|| panic!("no {kind} motion #{nth}"))
        .0
}

#[test]
fn four_frame_plan_is_valid_and_well_formed() {
    let Some((problem, plan)) = four_frame_plan() else {
        return;
    };
    assert!(plan.complete);
    assert_eq!(plan.format, "filament-plan/1");
    assert_eq!(plan.sequence.len(), problem.elements.len());
    assert_eq!(plan.robot.joints.len(), 6);
    // transit, then approach/extrusion/retreat/transit per element.
    assert_eq!(plan.motions.len(), 1 + 4 * problem.elements.len());
    assert_eq!(plan.motions[0].kind.name(), "transit");
    assert_eq!(plan.motions.last().unwrap().kind.name(), "transit");
    let initial = &plan.robot.initial_configuration;
    assert_eq!(&plan.motions[0].path[0], initial);
    assert_eq!(plan.motions.last().unwrap().path.last().unwrap(), initial);
    for w in plan.motions.windows(2) {
        assert_eq!(w[0].path.last(), w[1].path.first());
    }
    let found = violations(problem, plan);
    assert!(found.is_empty(), "{found:#?}");
    let stats = serde_json::to_value(&plan.stats).unwrap();
    for key in ["seconds", "evaluated_nodes", "backtracks", "phase_seconds"] {
        assert!(!stats[key].is_null(), "stats.{key} missing");
    }
    assert!(plan.stats.seconds > 0.0 && plan.stats.evaluated_nodes > 0);
}

#[test]
fn validator_catches_a_duplicate_element() {
    caught(
        "duplicate",
        |p| p.sequence[1] = p.sequence[0].clone(),
        |v| matches!(v, PlanViolation::Sequence { .. }),
    );
}

#[test]
fn validator_catches_a_missing_element() {
    caught(
        "missing",
        |p| {
            p.sequence.pop();
        },
        |v| matches!(v, PlanViolation::Sequence { .. }),
    );
}

#[test]
fn validator_catches_a_print_from_an_unprinted_node() {
    // Reverse the first element in the sequence: it now starts at a free node.
    caught(
        "unprinted start",
        |p| {
            let s = &mut p.sequence[0];
            std::mem::swap(&mut s.from, &mut s.to);
        },
        |v| matches!(v, PlanViolation::Sequence { .. }),
    );
}

#[test]
fn validator_catches_a_prefix_that_is_not_stiff() {
    caught(
        "not stiff",
        |p| p.settings.tolerance_m = 1e-9,
        |v| matches!(v, PlanViolation::Sequence { .. }),
    );
}

#[test]
fn validator_catches_an_extrusion_waypoint_off_the_element() {
    caught(
        "off segment",
        |p| {
            let i = motion_index(p, "extrusion", 1);
            let path = &mut p.motions[i].path;
            let w = path.len() / 2;
            path[w][0] += 0.05;
        },
        |v| matches!(v, PlanViolation::OffSegment { .. }),
    );
}

#[test]
fn validator_catches_a_tool_orientation_change() {
    caught(
        "orientation",
        |p| {
            let i = motion_index(p, "extrusion", 0);
            let path = &mut p.motions[i].path;
            let w = path.len() / 2;
            path[w][5] += 0.1;
        },
        |v| matches!(v, PlanViolation::OrientationChanged { .. }),
    );
}

#[test]
fn validator_catches_a_tool_in_the_wrong_hemisphere() {
    // Print one element backwards along the same joint path: the tool axis
    // now points along the print direction.
    caught(
        "hemisphere",
        |p| {
            let i = motion_index(p, "extrusion", 2);
            let e = p.motions[i].element.unwrap();
            let s = p.sequence.iter_mut().find(|s| s.element == e).unwrap();
            std::mem::swap(&mut s.from, &mut s.to);
            p.motions[i].path.reverse();
        },
        |v| matches!(v, PlanViolation::WrongHemisphere { .. }),
    );
}

#[test]
fn validator_catches_a_joint_limit_violation() {
    caught(
        "joint limit",
        |p| {
            let i = motion_index(p, "transit", 1);
            let path = &mut p.motions[i].path;
            let w = path.len() / 2;
            path[w][0] = 100.0;
        },
        |v| matches!(v, PlanViolation::JointLimit { joint: 0, .. }),
    );
}

#[test]
fn validator_catches_a_collision_with_a_printed_element() {
    // Send the last transit (everything printed) through the middle of the
    // first element's extrusion: the nozzle sits inside a printed bar.
    let Some((problem, _)) = four_frame_plan() else {
        return;
    };
    // The longest element: four-frame's short ones are within the 1 cm end
    // shrink and have no collision body.
    let length = |e: usize| {
        let [a, b] = problem.elements[e].nodes;
        let (pa, pb) = (problem.nodes[a].position_m, problem.nodes[b].position_m);
        (0..3).map(|k| (pa[k] - pb[k]).powi(2)).sum::<f64>()
    };
    caught(
        "collision",
        |p| {
            let e = (0..p.motions.len())
                .filter(|&i| p.motions[i].kind.name() == "extrusion")
                .max_by(|&i, &j| {
                    let (a, b) = (p.motions[i].element.unwrap(), p.motions[j].element.unwrap());
                    length(a).total_cmp(&length(b))
                })
                .unwrap();
            let path = &p.motions[e].path;
            let inside = path[path.len() / 2].clone();
            let last = p.motions.len() - 1;
            let transit = &mut p.motions[last].path;
            let at = transit.len() / 2;
            // Twice: the zero-length segment between the copies checks
            // exactly that configuration (the way there may hit the floor first).
            transit.insert(at.max(1), inside.clone());
            transit.insert(at.max(1), inside);
        },
        |v| matches!(v, PlanViolation::Collision { with, .. } if with.contains("element")),
    );
}

#[test]
fn validator_catches_a_discontinuity_between_motions() {
    caught(
        "discontinuity",
        |p| {
            let i = motion_index(p, "approach", 1);
            p.motions[i].path[0][2] += 1e-3;
        },
        |v| matches!(v, PlanViolation::Discontinuity { .. }),
    );
}

#[test]
fn validator_catches_a_plan_that_does_not_start_or_end_at_home() {
    caught(
        "start",
        |p| p.motions[0].path[0][3] += 0.01,
        |v| matches!(v, PlanViolation::StartNotInitial { .. }),
    );
    caught(
        "end",
        |p| {
            let last = p.motions.last_mut().unwrap();
            last.path.last_mut().unwrap()[3] += 0.01;
        },
        |v| matches!(v, PlanViolation::EndNotInitial { .. }),
    );
}

#[test]
fn validator_catches_a_missing_motion_and_a_foreign_robot() {
    caught(
        "missing motion",
        |p| {
            let i = motion_index(p, "retreat", 0);
            p.motions.remove(i);
        },
        |v| matches!(v, PlanViolation::MotionOrder { .. }),
    );
    caught(
        "robot",
        |p| p.robot.joints[2] = "elbow".into(),
        |v| matches!(v, PlanViolation::Robot { .. }),
    );
}

/// The plan-defining parts of a plan file: everything but stats and the
/// recorded thread count.
fn plan_body(v: &Value) -> (Value, Value, Value) {
    (
        v["sequence"].clone(),
        v["motions"].clone(),
        v["complete"].clone(),
    )
}

fn same_plan_for_every_thread_count(problem: &str, extra: &[&str]) {
    let Some(path) = catalogue(problem) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let mut bodies = Vec::new();
    for threads in ["0", "1", "2", "3"] {
        let out = dir.path().join(format!("t{threads}.plan.json"));
        let mut args = vec!["--threads", threads, "--seed", "3"];
        args.extend_from_slice(extra);
        let (o, v) = plan(&path, &out, &args);
        assert!(o.status.success(), "threads {threads}: {}", stderr(&o));
        assert_eq!(v["complete"], true);
        bodies.push((threads, plan_body(&v)));
    }
    for (threads, b) in &bodies[1..] {
        assert!(
            b == &bodies[0].1,
            "{problem}: --threads {threads} planned differently from --threads 0"
        );
    }
}

#[test]
fn regression_plans_the_same_for_every_thread_count() {
    // topopt-101_tiny backtracks (dozens of times) and re-plans transits.
    same_plan_for_every_thread_count("topopt-101_tiny.json", &["--algorithm", "regression"]);
}

#[test]
fn forwardcheck_plans_the_same_for_every_thread_count() {
    same_plan_for_every_thread_count(
        "simple_frame.json",
        &["--algorithm", "forwardcheck", "--heuristic", "graph"],
    );
}

#[test]
fn eager_progression_plans_the_same_for_every_thread_count() {
    same_plan_for_every_thread_count(
        "simple_frame.json",
        &["--algorithm", "progression", "--transit", "eager"],
    );
}

#[test]
fn every_algorithm_produces_a_valid_plan() {
    let Some(path) = catalogue("simple_frame.json") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    for algorithm in ["progression", "forwardcheck", "regression"] {
        for transit in ["lazy", "eager"] {
            let out = dir.path().join(format!("{algorithm}-{transit}.plan.json"));
            let (o, _) = plan(
                &path,
                &out,
                &["--algorithm", algorithm, "--transit", transit],
            );
            assert!(o.status.success(), "{algorithm} {transit}: {}", stderr(&o));
            let o = filament(&["validate", out.to_str().unwrap(), "--json"]);
            let v: Value = serde_json::from_slice(&o.stdout)
                .unwrap_or_else(|_| panic!("{algorithm}: {}", stderr(&o)));
            assert_eq!(v["valid"], true, "{algorithm} {transit}: {v:#}");
            assert!(o.status.success());
        }
    }
}

#[test]
fn a_failed_run_writes_its_partial_result_and_exits_non_zero() {
    let Some(path) = catalogue("simple_frame.json") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("partial.plan.json");
    let (o, v) = plan(&path, &out, &["--max-evaluations", "3"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("max-evaluations"), "{}", stderr(&o));
    assert_eq!(v["complete"], false);
    let placed = v["sequence"].as_array().unwrap().len();
    assert!(
        placed > 0 && placed < 20,
        "{placed} elements in the partial plan"
    );
    // The validator refuses a partial plan (exit 3) without erroring out.
    let o = filament(&["validate", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("partial"));
}

#[test]
fn export_writes_one_csv_row_per_waypoint() {
    let Some(path) = catalogue("four-frame.json") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("four.plan.json");
    let (o, v) = plan(&path, &out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = dir.path().join("four.csv");
    let o = filament(&[
        "export",
        out.to_str().unwrap(),
        "--csv",
        "-o",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        &header[..5],
        ["motion", "kind", "element", "waypoint", "time_s"]
    );
    assert_eq!(header.len(), 5 + 6);
    let waypoints: usize = v["motions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["path"].as_array().unwrap().len())
        .sum();
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), waypoints);
    // The first row is the initial configuration, value for value.
    let first: Vec<f64> = rows[0]
        .split(',')
        .skip(5)
        .map(|x| x.parse().unwrap())
        .collect();
    let initial: Vec<f64> =
        serde_json::from_value(v["robot"]["initial_configuration"].clone()).unwrap();
    assert_eq!(first, initial);
}

#[test]
fn validate_rejects_bad_plan_files_with_a_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.plan.json");
    std::fs::write(&bad, "{ not json").unwrap();
    let o = filament(&["validate", bad.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("bad.plan.json") && stderr(&o).contains("malformed JSON"));
    std::fs::write(&bad, r#"{"format": "filament-plan/9"}"#).unwrap();
    let o = filament(&["validate", bad.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("`format`"), "{}", stderr(&o));
    std::fs::write(&bad, r#"{"format": "filament-plan/1", "problem": 3}"#).unwrap();
    let o = filament(&["validate", bad.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("bad.plan.json"), "{}", stderr(&o));
    assert!(!stderr(&o).contains("panicked"));

    // A plan validated against another problem: the hash does not match.
    let (Some(four), Some(simple)) = (catalogue("four-frame.json"), catalogue("simple_frame.json"))
    else {
        return;
    };
    let out = dir.path().join("four.plan.json");
    let (o, _) = plan(&four, &out, &[]);
    assert!(o.status.success());
    let o = filament(&[
        "validate",
        out.to_str().unwrap(),
        "--problem",
        simple.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("sha256"), "{}", stderr(&o));
}

/// The 909-bar duck with the embedded robot, validated. Run with
/// `cargo test --release --test plan -- --ignored`.
#[test]
#[ignore]
fn duck_plans_and_validates() {
    // With the reference mesh robot: the enveloped default does not yet get
    // through the duck's last ~80 bars (issue 13's closing note).
    let Some(path) = catalogue("duck.json") else {
        return;
    };
    let robot = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/robots/kuka_kr6_r900/urdf/kuka_kr6_r900_extrusion.urdf");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("duck.plan.json");
    let (o, v) = plan(
        &path,
        &out,
        &["--timeout", "1200", "--robot", robot.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(v["sequence"].as_array().unwrap().len(), 909);
    let o = filament(&["validate", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
}

#[test]
fn a_structure_out_of_reach_is_refused_before_searching() {
    let dir = tempfile::tempdir().unwrap();
    let tower = write_tower(dir.path(), 1);
    // Move it 3 m in front of the robot (reach: 0.9 m).
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(&tower).unwrap()).unwrap();
    v["base_frame_in_rob_base"]["Origin"]["X"] = serde_json::json!(3000.0);
    let far = dir.path().join("far.json");
    std::fs::write(&far, v.to_string()).unwrap();
    let out = dir.path().join("far.plan.json");
    let o = filament(&[
        "plan",
        far.to_str().unwrap(),
        "-q",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("far.json") && err.contains("element 0") && err.contains("cannot be extruded"),
        "{err}"
    );
    assert!(!err.contains("panicked"));
}

#[test]
fn validator_reports_the_clearance_and_enforces_a_required_one() {
    let Some((problem, plan)) = four_frame_plan() else {
        return;
    };
    assert_eq!(
        plan.settings.collision_check,
        CheckMethod::ConservativeAdvancement
    );
    assert_eq!(plan.settings.clearance_m, 0.0);
    assert!(plan.robot.urdf_sha256.is_some(), "the plan names its model");
    let robot = Arc::new(Robot::default_robot().unwrap());
    let (found, summary) =
        validate_plan(plan, problem, robot.clone(), &ValidationSettings::default());
    assert!(found.is_empty(), "{found:#?}");
    assert_eq!(summary.method, "conservative-advancement");
    let min = summary.min_clearance.clone().expect("a minimum clearance");
    assert!(min.distance_mm > 0.0 && min.distance_mm < 60.0, "{min:?}");
    assert!(
        summary.min_clearance_by_kind.contains_key("extrusion"),
        "{summary:?}"
    );
    for c in summary.min_clearance_by_kind.values() {
        assert!(c.distance_mm >= min.distance_mm);
    }
    // Requiring more than the plan keeps: the place is named.
    let strict = ValidationSettings {
        clearance_m: Some((min.distance_mm + 1.0) * 1e-3),
        ..ValidationSettings::default()
    };
    let (found, _) = validate_plan(plan, problem, robot.clone(), &strict);
    assert!(
        found
            .iter()
            .any(|v| matches!(v, PlanViolation::TooClose { required_mm, .. } if *required_mm > min.distance_mm)),
        "{found:#?}"
    );
    // Requiring less passes.
    let lax = ValidationSettings {
        clearance_m: Some(min.distance_mm * 0.5 * 1e-3),
        ..ValidationSettings::default()
    };
    assert!(validate_plan(plan, problem, robot, &lax).0.is_empty());
}

#[test]
fn clearance_settings_are_checked_and_recorded() {
    let Some(problem) = catalogue("four-frame.json") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c.plan.json");
    let p = problem.to_str().unwrap();
    let o = filament(&[
        "plan",
        p,
        "-q",
        "--clearance-mm",
        "-1",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--clearance-mm"), "{}", stderr(&o));
    let o = filament(&[
        "plan",
        p,
        "-q",
        "--clearance-mm",
        "500",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("initial configuration") && stderr(&o).contains("--clearance-mm"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists(), "nothing written");
    let (o, v) = plan(&problem, &out, &["--clearance-mm", "1", "--threads", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(v["settings"]["clearance_m"], 0.001);
    assert_eq!(v["settings"]["collision_check"], "conservative-advancement");
    let o = filament(&["validate", out.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}");
    assert!(text.contains("clearance (required 1 mm)"), "{text}");
    // Validated against another model: said plainly.
    if let Some(mesh) = catalogue("../../robots/kuka_kr6_r900/urdf/kuka_kr6_r900_extrusion.urdf") {
        let o = filament(&[
            "validate",
            out.to_str().unwrap(),
            "--robot",
            mesh.to_str().unwrap(),
        ]);
        assert!(
            stderr(&o).contains("another model than the planner used"),
            "{}",
            stderr(&o)
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    }
}

#[test]
fn explain_says_what_blocks_a_stuck_run() {
    let dir = tempfile::tempdir().unwrap();
    let problem = write_tower(dir.path(), 3);
    let out = dir.path().join("stuck.plan.json");
    // Stopped after a few evaluations: a partial plan with a deepest state.
    let (o, v) = plan(
        Path::new(&problem),
        &out,
        &["--threads", "1", "--max-evaluations", "8"],
    );
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert_eq!(v["complete"], Value::Bool(false));
    assert!(
        stderr(&o).contains("filament explain"),
        "the failure points to explain: {}",
        stderr(&o)
    );
    let o = filament(&[
        "explain",
        out.to_str().unwrap(),
        "--orientations",
        "40",
        "--elements",
        "5",
        "--json",
        "--render",
        dir.path().join("why.svg").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: Value = serde_json::from_slice(&o.stdout).unwrap();
    let decided: Vec<u64> = v["sequence"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["element"].as_u64().unwrap())
        .collect();
    let stuck = r["stuck"].as_array().unwrap();
    assert_eq!(stuck.len(), 5);
    for s in stuck {
        let e = s["element"].as_u64().unwrap();
        assert!(
            !decided.contains(&e),
            "a stuck element is one not yet decided"
        );
        assert_eq!(s["orientations"], 40);
        // Every colliding branch hits something; a regression state's obstacles
        // are the bars still standing (printed before), never the decided ones.
        for c in s["first_contacts"].as_array().unwrap() {
            if let Some(x) = c["obstacle"].as_str().unwrap().strip_prefix("element ") {
                let x: u64 = x.parse().unwrap();
                assert!(
                    !decided.contains(&x) && x != e,
                    "element {x} blocks {e} but is not standing then"
                );
            }
        }
        let counted = s["left_workspace"].as_u64().unwrap()
            + s["discontinuous"].as_u64().unwrap()
            + s["first_contacts"]
                .as_array()
                .unwrap()
                .iter()
                .map(|c| c["branches"].as_u64().unwrap())
                .sum::<u64>();
        assert!(counted <= s["branches"].as_u64().unwrap());
    }
    let svg = std::fs::read_to_string(dir.path().join("why.svg")).unwrap();
    // The default portfolio's member that got deepest is named.
    assert!(
        svg.contains("stuck (5)") && svg.contains("why auto (regression/euclidean) got stuck"),
        "{svg}"
    );
    // A complete plan has nothing to explain.
    let done = dir.path().join("done.plan.json");
    let (o, _) = plan(Path::new(&problem), &done, &["--threads", "1"]);
    assert!(o.status.success());
    let o = filament(&["explain", done.to_str().unwrap()]);
    assert!(o.status.success() && String::from_utf8_lossy(&o.stdout).contains("complete"));
}

/// Two bars lying on the floor that cross (without a shared node) block
/// each other: whichever is printed last runs its nozzle through the other.
/// A third bar beside them is free. REGRESSION cannot remove either of the
/// pair, and its failure names them as a blocking core, proven to block for
/// every tool orientation.
/// Two crossing bars on the floor (elements 0 and 1) and `free` more lying
/// apart from them and from one another, written as a problem into `dir`.
fn crossing_structure(dir: &Path, free: usize) -> Option<PathBuf> {
    let header = catalogue("four-frame.json")?;
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(header).unwrap()).unwrap();
    let mut nodes = vec![(-40.0, 0.0), (40.0, 0.0), (0.0, -40.0), (0.0, 40.0)];
    for k in 0..free {
        let x = -40.0 + 40.0 * (k % 3) as f64;
        let y = 70.0 + 30.0 * (k / 3) as f64;
        nodes.extend([(x - 12.0, y), (x + 12.0, y)]);
    }
    v["base_frame_in_rob_base"]["Origin"] = serde_json::json!({"X": 500.0, "Y": 0.0, "Z": 25.0});
    v["node_list"] = nodes
        .iter()
        .enumerate()
        .map(|(i, (x, y))| {
            serde_json::json!({"point": {"X": x, "Y": y, "Z": 0.0}, "node_id": i,
                "is_grounded": 1, "fixities": [1, 1, 1, 1, 1, 1]})
        })
        .collect();
    v["element_list"] = (0..2 + free)
        .map(|i| {
            serde_json::json!({"end_node_ids": [2 * i, 2 * i + 1], "element_id": i, "layer_id": 0})
        })
        .collect();
    v["node_num"] = nodes.len().into();
    v["element_num"] = (2 + free).into();
    let problem = dir.join("crossing.json");
    std::fs::write(&problem, v.to_string()).unwrap();
    Some(problem)
}

#[test]
fn crossing_bars_are_reported_as_a_blocking_core() {
    let dir = tempfile::tempdir().unwrap();
    let Some(problem) = crossing_structure(dir.path(), 1) else {
        return;
    };

    // `reach` finds the pair by peeling; every bar alone is reachable.
    let o = filament(&[
        "reach",
        problem.to_str().unwrap(),
        "--json",
        "--attempt",
        "2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["reachable_empty"], 3);
    assert_eq!(r["blocking_core"], serde_json::json!([0, 1]));
    assert_eq!(r["blocking_core_proven"], true);

    let limit = ["--threads", "1", "--max-evaluations", "12"];
    let out = dir.path().join("stuck.plan.json");
    let (o, plan_v) = plan(&problem, &out, &limit);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert_eq!(plan_v["complete"], false);
    assert!(
        err.contains("no plan exists (proven): 2 bars block one another"),
        "{err}"
    );
    assert_eq!(plan_v["stats"]["blocking_core_proven"], true);
    assert!(
        err.contains("element 0 is blocked by 1") && err.contains("element 1 is blocked by 0"),
        "{err}"
    );
    // A forward search that fails is checked over every bar: the same pair.
    let mut args = limit.to_vec();
    args.extend(["--algorithm", "progression"]);
    let (o, _) = plan(&problem, &out, &args);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("no plan exists (proven): 2 bars block one another"),
        "{}",
        stderr(&o)
    );
    // Without the check the same run says nothing of the kind.
    let mut args = limit.to_vec();
    args.push("--no-blocking-check");
    let (o, _) = plan(&problem, &out, &args);
    assert_eq!(o.status.code(), Some(3));
    assert!(!stderr(&o).contains("no plan"), "{}", stderr(&o));
    assert!(
        !stderr(&o).contains("try: --algorithm auto"),
        "{}",
        stderr(&o)
    );
    // REGRESSION alone, not knowing better, suggests the portfolio.
    args.extend(["--algorithm", "regression"]);
    let (o, _) = plan(&problem, &out, &args);
    assert_eq!(o.status.code(), Some(3));
    assert!(!stderr(&o).contains("likely no plan"), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("try: --algorithm auto"),
        "{}",
        stderr(&o)
    );
}

/// `auto` stops as soon as its first REGRESSION turn ends on a plateau with
/// few bars standing and those bars are proven to block one another: "no
/// plan exists" long before the time limit, with the proof, whatever the
/// thread count. Without the check it searches on to the limit.
#[test]
fn auto_stops_early_where_no_plan_exists() {
    let dir = tempfile::tempdir().unwrap();
    let Some(problem) = crossing_structure(dir.path(), 16) else {
        return;
    };
    let out = dir.path().join("early.plan.json");
    let mut evaluated = Vec::new();
    for threads in ["1", "2"] {
        let (o, v) = plan(&problem, &out, &["--threads", threads, "--timeout", "600"]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(3), "{err}");
        assert!(err.contains("stopped early, as no plan exists"), "{err}");
        assert!(
            err.contains("no plan exists (proven): 2 bars block one another"),
            "{err}"
        );
        assert_eq!(v["stats"]["termination"], "no_plan");
        assert_eq!(v["stats"]["blocking_core_proven"], true);
        // The 16 free bars are removed, the pair stays.
        assert_eq!(v["sequence"].as_array().unwrap().len(), 16);
        evaluated.push(v["stats"]["evaluated_nodes"].clone());
    }
    assert_eq!(
        evaluated[0], evaluated[1],
        "the same stop for any thread count"
    );
    // Without the check it goes on past where it stopped.
    let past = (3 * evaluated[0].as_u64().unwrap()).to_string();
    let (o, v) = plan(
        &problem,
        &out,
        &[
            "--threads",
            "2",
            "--max-evaluations",
            &past,
            "--no-blocking-check",
        ],
    );
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert_eq!(v["stats"]["termination"], "evaluation_limit");
}

/// `auto` on a structure REGRESSION with EuclideanDist cannot finish (its
/// stiffness-only order walls itself in): a later member solves it, the
/// plan says which, validates, and is the same for every thread count.
#[test]
fn auto_hands_over_and_plans_the_same_for_every_thread_count() {
    let Some(path) = catalogue("compas_fea_beam_tree.json") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let mut bodies = Vec::new();
    for threads in ["0", "2"] {
        let out = dir.path().join(format!("t{threads}.plan.json"));
        let (o, v) = plan(&path, &out, &["--threads", threads, "--algorithm", "auto"]);
        assert!(o.status.success(), "threads {threads}: {}", stderr(&o));
        assert_eq!(v["settings"]["algorithm"], "auto");
        let planner = v["settings"]["planner"].as_str().unwrap().to_owned();
        assert_ne!(
            planner, "regression/euclidean",
            "the first member does not solve it"
        );
        let o = filament(&["validate", out.to_str().unwrap()]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
        bodies.push((planner, plan_body(&v)));
    }
    assert!(
        bodies[0] == bodies[1],
        "--threads 2 planned differently from --threads 0"
    );
}

/// `plan`'s default is `auto`, and on a structure that REGRESSION plans
/// without walling itself in, the portfolio never hands over: the default
/// plans exactly what `--algorithm regression` does, and says which member.
#[test]
fn the_default_portfolio_plans_what_regression_plans_where_regression_plans() {
    let Some(path) = catalogue("topopt-101_tiny.json") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let default_out = dir.path().join("default.plan.json");
    let (o, default) = plan(&path, &default_out, &["--threads", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(default["settings"]["algorithm"], "auto");
    assert_eq!(default["settings"]["planner"], "regression/euclidean");
    let (o, regression) = plan(
        &path,
        &dir.path().join("regression.plan.json"),
        &["--threads", "2", "--algorithm", "regression"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(regression["settings"]["algorithm"], "regression");
    assert!(regression["settings"]["planner"].is_null());
    assert!(
        plan_body(&default) == plan_body(&regression),
        "the default planned differently from REGRESSION"
    );
    let o = filament(&["validate", default_out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
}
