use filament::problem::generate::lattice_tower;
use filament::search::{Direction, Job, Outcome, PrintedSet};

#[test]
fn a_worker_evaluates_jobs_like_the_inline_search() {
    let p = lattice_tower(2, 60.0, 40.0);
    let mut w = filament_worker::Worker::new(&p, 1.5e-3);
    // A first-storey column from the ground: printable and stiff.
    let job = Job {
        element: 0,
        attempt: 0,
        direction: Direction::Progression,
        printed_before: PrintedSet::empty(p.elements.len()),
        robot_at: None,
    };
    assert!(
        matches!(w.evaluate(&job), Outcome::Extruded(x) if x.directed.element == 0 && p.nodes[x.directed.from].is_grounded)
    );
    // A top ring bar with nothing printed: neither end is printed or grounded.
    let job = Job { element: 20, ..job };
    assert!(matches!(w.evaluate(&job), Outcome::Pruned(_)));
    assert_eq!(w.jobs_done(), 2);
}
