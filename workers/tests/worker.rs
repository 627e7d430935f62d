use std::path::PathBuf;

use filament::motion::{RobotSpec, TransitSettings};
use filament::problem::PrintedSet;
use filament::protocol::{ProblemSource, Setup};
use filament::search::{Direction, Job, Outcome, Task, TaskOutcome};

fn setup(problem: &str, sha256: &str) -> Setup {
    Setup {
        run: "test".into(),
        session: 1,
        problem: ProblemSource {
            path: Some(PathBuf::from(problem)),
            sha256: sha256.into(),
        },
        robot: RobotSpec::default(),
        robot_sha256: None,
        tolerance_m: 1.5e-3,
        seed: 0,
        transit_settings: TransitSettings::default(),
        coordinator_pid: std::process::id(),
        files: Default::default(),
    }
}

const FOUR_FRAME: &str = "../../shared/problems/extrusion/four-frame.json";

#[test]
fn a_worker_loads_an_announced_setup_and_evaluates_jobs() {
    let bytes = std::fs::read(FOUR_FRAME).expect("../shared is beside the checkout");
    let sha = filament::sequence_file::sha256_hex(&bytes);
    let mut loaded = filament_worker::load_setup(&setup(FOUR_FRAME, &sha)).unwrap();
    let m = loaded.bounds.elements;
    use filament::search::Evaluator;
    // Regression from the full structure: removing any one bar of a small
    // frame either succeeds with a trajectory or fails for a named reason.
    let job = Task::Expand(Job {
        element: 0,
        attempt: 0,
        direction: Direction::Regression,
        printed_before: PrintedSet::full(m).without(0),
        robot_at: None,
        forward_check: false,
    });
    match loaded.evaluator.run(&job) {
        TaskOutcome::Expand(Outcome::Extruded(x)) => assert!(x.trajectory.is_some()),
        TaskOutcome::Expand(_) => {}
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_worker_refuses_a_problem_whose_hash_differs() {
    let err = filament_worker::load_setup(&setup(FOUR_FRAME, "00"))
        .err()
        .unwrap();
    let msg = format!("{err:#}");
    assert!(
        msg.contains("four-frame.json") && msg.contains("differs"),
        "{msg}"
    );
}
