//! The coordinator's check of a worker's outcome against its task, with a
//! real robot: a genuine extrusion passes; the same outcome tampered with
//! in ways that still fit every index range is rejected.

use std::sync::Arc;

use filament::motion::{RobotSpec, TransitSettings};
use filament::problem::generate::lattice_tower;
use filament::problem::{DirectedElement, PrintedSet};
use filament::protocol::OutcomeVerifier;
use filament::search::{
    plan_evaluator, Direction, Evaluator, Extrusion, Job, Joints, Outcome, Task, TaskOutcome,
    TransitJob,
};
use filament::stiffness::StiffnessModel;

/// A genuine extrusion of some bar with nothing printed, and its task.
fn genuine() -> (Task, Extrusion, OutcomeVerifier) {
    let problem = lattice_tower(2, 60.0, 40.0);
    let planner = RobotSpec::default().extrusion_planner(&problem).unwrap();
    let mut ev = plan_evaluator(
        &problem,
        Arc::new(StiffnessModel::new(&problem)),
        &planner,
        1.5e-3,
        TransitSettings::default(),
        0,
    );
    let verifier = OutcomeVerifier::new(&problem, planner.checker().robot().clone());
    for element in 0..problem.elements.len() {
        let job = Job {
            element,
            attempt: 3,
            direction: Direction::Progression,
            printed_before: PrintedSet::empty(problem.elements.len()),
            robot_at: None,
            forward_check: false,
        };
        if let Outcome::Extruded(x) = ev.evaluate(&job) {
            if x.trajectory.is_some() {
                return (Task::Expand(job), x, verifier);
            }
        }
    }
    panic!("no element of the tower can be extruded first");
}

fn verdict(v: &OutcomeVerifier, task: &Task, x: Extrusion) -> Result<(), String> {
    v.verify(task, &TaskOutcome::Expand(Outcome::Extruded(x)))
        .map_err(|e| e.to_string())
}

#[test]
fn a_genuine_extrusion_passes_and_tampered_ones_do_not() {
    let (task, x, v) = genuine();
    assert_eq!(verdict(&v, &task, x.clone()), Ok(()));

    // No motion at all.
    let bare = Extrusion::direction_only(x.directed);
    assert!(verdict(&v, &task, bare)
        .unwrap_err()
        .contains("without its trajectory"));

    // Ends that are valid node indices but not the bar's.
    let mut wrong = x.clone();
    let d = x.directed;
    wrong.directed = DirectedElement {
        element: d.element,
        from: d.from,
        to: (0..100).find(|&n| n != d.from && n != d.to).unwrap(),
    };
    assert!(verdict(&v, &task, wrong).is_err());

    // The extrusion moved away from the bar (finite, in range, joined).
    let mut shifted = x.clone();
    let t = Arc::make_mut(shifted.trajectory.as_mut().unwrap());
    for q in t
        .approach
        .iter_mut()
        .chain(t.extrusion.iter_mut())
        .chain(t.retreat.iter_mut())
    {
        q[0] += 0.2;
    }
    assert!(verdict(&v, &task, shifted)
        .unwrap_err()
        .contains("mm from node"));

    // Approach and extrusion not joined.
    let mut torn = x.clone();
    let t = Arc::make_mut(torn.trajectory.as_mut().unwrap());
    t.approach.last_mut().unwrap()[2] += 0.1;
    assert!(verdict(&v, &task, torn).unwrap_err().contains("not joined"));
}

#[test]
fn a_transit_must_run_between_the_configurations_asked_for() {
    let (_, _, v) = genuine();
    let (a, b) = (
        [0.0, -0.7, 0.7, 0.0, 0.0, 0.0],
        [0.3, -0.7, 0.7, 0.0, 0.2, 0.0],
    );
    let task = Task::Transit(TransitJob {
        start: Joints(a),
        goal: Joints(b),
        printed: PrintedSet::empty(lattice_tower(2, 60.0, 40.0).elements.len()),
        attempt: 0,
    });
    let ok = TaskOutcome::Transit(Some(Arc::new(vec![a, b])));
    assert!(v.verify(&task, &ok).is_ok());
    let elsewhere = TaskOutcome::Transit(Some(Arc::new(vec![a, [0.9; 6]])));
    assert!(v.verify(&task, &elsewhere).is_err());
    // "No path found" is always an acceptable answer.
    assert!(v.verify(&task, &TaskOutcome::Transit(None)).is_ok());
}
