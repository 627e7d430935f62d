//! An evaluation's outcome is a function of its job alone, never of what
//! the evaluating thread or evaluator did before: that is what makes the
//! plan the same for every thread and worker count, since which thread
//! gets which job depends on timing.

use std::path::Path;
use std::sync::Arc;

use filament::motion::{RobotSpec, TransitSettings};
use filament::problem::{read_problem_file, PrintedSet};
use filament::search::{plan_evaluator, Direction, Evaluator, Job, Outcome};
use filament::stiffness::StiffnessModel;

/// A REGRESSION job on tre_foil_knot_S1.5 (element 257 with these 66 bars
/// standing) whose self-pair tests skim contact: while the first GJK of
/// each pair was started from the axis kept by the previous query on that
/// thread, a fresh thread found it blocked and the same thread, asked
/// again, extruded it, so two runs with `--threads 2` planned differently.
const STANDING: [usize; 66] = [
    3, 12, 18, 21, 27, 28, 30, 31, 39, 40, 42, 54, 56, 57, 58, 64, 70, 72, 73, 74, 80, 89, 91, 93,
    101, 106, 108, 128, 142, 154, 161, 175, 184, 185, 186, 195, 199, 200, 203, 210, 216, 217, 220,
    228, 234, 235, 237, 239, 242, 248, 253, 254, 264, 265, 271, 272, 275, 276, 277, 278, 279, 280,
    281, 282, 283, 284,
];

#[test]
fn an_outcome_does_not_depend_on_what_the_thread_evaluated_before() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/problems/extrusion/tre_foil_knot_S1.5.json");
    if !path.exists() {
        eprintln!("skipping: {} not present", path.display());
        return;
    }
    let problem = read_problem_file(&path).unwrap();
    let planner = RobotSpec::default().extrusion_planner(&problem).unwrap();
    let model = Arc::new(StiffnessModel::new(&problem));
    let mut printed_before = PrintedSet::empty(problem.elements.len());
    STANDING.iter().for_each(|&e| {
        printed_before.insert(e);
    });
    let job = Job {
        element: 257,
        attempt: 0,
        direction: Direction::Regression,
        printed_before,
        robot_at: None,
        forward_check: false,
    };
    // Each evaluation sequence on a thread of its own (fresh thread-local
    // state) with an evaluator of its own.
    let on_a_new_thread = |times: usize| -> Vec<Outcome> {
        std::thread::scope(|s| {
            s.spawn(|| {
                let mut ev = plan_evaluator(
                    &problem,
                    model.clone(),
                    &planner,
                    1.5e-3,
                    TransitSettings::default(),
                    0,
                );
                (0..times).map(|_| ev.evaluate(&job)).collect()
            })
            .join()
            .unwrap()
        })
    };
    let twice = on_a_new_thread(2);
    let once = on_a_new_thread(1);
    let describe = |o: &Outcome| match o {
        Outcome::Extruded(x) => format!("extruded {:?}", x.directed),
        other => format!("{other:?}"),
    };
    assert!(
        twice[0] == twice[1],
        "the same thread answered {} and then {}",
        describe(&twice[0]),
        describe(&twice[1])
    );
    assert!(twice[0] == once[0], "two fresh threads disagree");
}
