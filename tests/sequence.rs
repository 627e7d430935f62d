//! Stiffness-only sequence planning: every algorithm × heuristic solves the
//! generated structures with valid sequences, runs are reproducible, the
//! search core's persistence and visited set behave, and the sequence
//! checker catches each kind of corrupted sequence.

use std::path::Path;
use std::time::Duration;

use filament::problem::generate::{dome, lattice_tower};
use filament::problem::DirectedElement;
use filament::problem::{Element, Material, Problem};
use filament::search::core::open_list::OpenList;
use filament::search::{
    plan_stiffness, run_inline, Blocker, Direction, Evaluator, Failure, HeuristicKind, Job, Limits,
    Outcome, SearchConfig, SequenceError, SequenceRequest, SequenceSearch, StiffnessEvaluator,
    Termination,
};
use filament::sequence_file::{check_sequence, SequenceEntry, Violation};
use filament::stiffness::checker_for;

fn request(direction: Direction, heuristic: HeuristicKind, seed: u64) -> SequenceRequest {
    SequenceRequest {
        direction,
        heuristic,
        seed,
        timeout: Some(Duration::from_secs(60)),
        tolerance_m: 1.5e-3,
        max_evaluations: None,
    }
}

fn entries(seq: &[DirectedElement]) -> Vec<SequenceEntry> {
    seq.iter().map(|&d| d.into()).collect()
}

#[test]
fn every_algorithm_and_heuristic_solves_generated_structures_validly() {
    for p in [lattice_tower(5, 60.0, 40.0), dome(3, 8, 80.0)] {
        for dir in [Direction::Progression, Direction::Regression] {
            for h in [
                HeuristicKind::Random,
                HeuristicKind::EuclideanDist,
                HeuristicKind::GraphDist,
                HeuristicKind::StiffPlan,
            ] {
                let r = plan_stiffness(&p, &request(dir, h, 1)).unwrap();
                assert_eq!(r.termination, Termination::Solved, "{} {dir:?} {h}", p.name);
                assert!(r.complete);
                assert_eq!(r.sequence.len(), p.elements.len());
                let v = check_sequence(&p, &mut checker_for(&p, 1.5e-3), &entries(&r.sequence));
                assert!(v.is_empty(), "{} {dir:?} {h}: {v:?}", p.name);
                assert!(r.stats.evaluated >= p.elements.len() as u64);
                assert!(r.evaluator.stiffness_checks >= 1);
            }
        }
    }
}

#[test]
fn runs_are_reproducible_and_the_seed_matters_for_random() {
    let p = dome(3, 10, 80.0);
    for dir in [Direction::Progression, Direction::Regression] {
        let a = plan_stiffness(&p, &request(dir, HeuristicKind::Random, 7)).unwrap();
        let b = plan_stiffness(&p, &request(dir, HeuristicKind::Random, 7)).unwrap();
        assert_eq!(a.sequence, b.sequence);
        assert_eq!(a.stats, b.stats);
        let c = plan_stiffness(&p, &request(dir, HeuristicKind::Random, 8)).unwrap();
        assert_ne!(
            a.sequence, c.sequence,
            "{dir:?}: different seeds, different tie breaking"
        );
    }
}

#[test]
fn euclidean_progression_prints_bottom_up_and_regression_stiffplan_follows_the_stiff_plan() {
    let p = lattice_tower(4, 60.0, 40.0);
    let prog = plan_stiffness(
        &p,
        &request(Direction::Progression, HeuristicKind::EuclideanDist, 0),
    )
    .unwrap();
    let z = |e: usize| {
        let (a, b) = p.element_points(e);
        (a[2] + b[2]) / 2.0
    };
    // No backtracking needed on a tower: midpoints never go down by more than a storey.
    assert_eq!(prog.stats.backtracks, 0);
    assert!(prog
        .sequence
        .windows(2)
        .all(|w| z(w[1].element) >= z(w[0].element) - 0.040 - 1e-9));
    let reg = plan_stiffness(
        &p,
        &request(Direction::Regression, HeuristicKind::StiffPlan, 0),
    )
    .unwrap();
    let order = |s: &[DirectedElement]| s.iter().map(|d| d.element).collect::<Vec<_>>();
    assert_eq!(
        order(&reg.sequence),
        order(&prog.sequence),
        "regression with StiffPlan reproduces the stiff plan"
    );
    assert_eq!(reg.stats.backtracks, 0);
}

/// A beam between two supports: each half alone is a cantilever that
/// deflects more than the whole, clamped at both ends.
fn two_span_beam() -> Problem {
    let pts = vec![
        ([0.0, 0.0, 0.0], true, [true; 6]),
        ([150.0, 0.0, 0.0], false, [false; 6]),
        ([300.0, 0.0, 0.0], true, [true; 6]),
    ];
    let els = vec![
        Element {
            nodes: [0, 1],
            layer_id: None,
        },
        Element {
            nodes: [1, 2],
            layer_id: None,
        },
    ];
    Problem::from_parts("beam".into(), pts, els, Material::pla_rod(), [0.0; 3])
}

/// Max deflection (m) of the whole beam and of the first half alone.
fn beam_deflections(p: &Problem) -> (f64, f64) {
    let max = |set: &[usize]| checker_for(p, 1.0).check(set).max_translation_m.unwrap();
    (max(&[0, 1]), max(&[0]))
}

#[test]
fn exhausting_the_search_proves_no_sequence_exists() {
    let p = two_span_beam();
    let (whole, half) = beam_deflections(&p);
    // Cantilever of L/2: w(L/2)⁴/8EI; clamped–clamped midspan: wL⁴/384EI — 3× less.
    assert!((half / whole - 3.0).abs() < 1e-6, "{}", half / whole);
    let tol = (whole * half).sqrt();
    for dir in [Direction::Progression, Direction::Regression] {
        let mut req = request(dir, HeuristicKind::EuclideanDist, 0);
        req.tolerance_m = tol;
        let r = plan_stiffness(&p, &req).unwrap();
        assert_eq!(r.termination, Termination::Exhausted, "{dir:?}");
        assert!(!r.complete && r.sequence.is_empty());
    }
    let mut req = request(Direction::Progression, HeuristicKind::EuclideanDist, 0);
    req.tolerance_m = whole / 2.0;
    match plan_stiffness(&p, &req) {
        Err(SequenceError::CompleteStructureNotStiff(r)) => {
            assert!(r.max_translation_m.unwrap() > whole / 2.0)
        }
        other => panic!("expected CompleteStructureNotStiff, got {other:?}"),
    }
}

#[test]
fn a_stopped_search_returns_its_best_partial_sequence() {
    let p = lattice_tower(6, 60.0, 40.0);
    for (dir, kind) in [
        (Direction::Progression, "prefix"),
        (Direction::Regression, "suffix"),
    ] {
        let mut req = request(dir, HeuristicKind::GraphDist, 0);
        req.max_evaluations = Some(30);
        let r = plan_stiffness(&p, &req).unwrap();
        assert_eq!(r.termination, Termination::EvaluationLimit);
        assert!(!r.complete);
        assert_eq!(r.sequence.len(), r.stats.best_depth);
        assert!(
            r.sequence.len() > 10 && r.sequence.len() < p.elements.len(),
            "{kind}"
        );
        if dir == Direction::Progression {
            // A valid prefix: only the Missing violation remains.
            let v = check_sequence(&p, &mut checker_for(&p, 1.5e-3), &entries(&r.sequence));
            assert!(matches!(v.as_slice(), [Violation::Missing { .. }]), "{v:?}");
        }
    }
}

#[test]
fn open_list_orders_by_attempts_then_remaining_then_doubt_then_h() {
    let mut o = OpenList::new();
    o.push(1, 0, false, 0.0, 0, 10); // retried: last
    o.push(0, 5, false, -1.0, 0, 11);
    o.push(0, 3, false, 9.0, 0, 12); // fewest remaining: first
    o.push(0, 5, false, -2.0, 0, 13);
    o.push(0, 5, true, -3.0, 0, 14); // a nogood predicts it fails: after its state's others
    let order: Vec<usize> = std::iter::from_fn(|| o.pop().map(|n| n.element)).collect();
    assert_eq!(order, vec![12, 13, 11, 14, 10]);
}

/// A state's successors pushed as one batch pop exactly as if each had
/// been pushed alone: a random mix of batches, single pushes (persistence's
/// re-queues), pops and look-aheads, with ties in h and doubtful members,
/// small batches and large (kept as a list or as bits), against a list that
/// gets every node on its own.
#[test]
fn batched_successors_pop_in_the_order_of_single_pushes() {
    use rand::{Rng, SeedableRng};
    // Batches of under 200 / 32 members are kept as lists, larger ones as bits.
    let n_elements = 200;
    for seed in 0..20u64 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        // Few distinct h values, so that ties are decided by the element.
        let priority: Vec<f64> = (0..n_elements)
            .map(|_| rng.random_range(0..6) as f64 * 0.5 - 1.0)
            .collect();
        let mut batched = OpenList::with_priority(priority.clone());
        let mut single = OpenList::new();
        let key = |n: &filament::search::core::open_list::SearchNode| {
            let k = n.key;
            (
                k.attempts,
                k.remaining,
                k.doubtful,
                k.h.to_bits(),
                k.element,
                n.state,
                n.element,
            )
        };
        let mut popped = 0;
        for step in 0..300 {
            match rng.random_range(0..10) {
                0..=2 => {
                    let state = step as u32;
                    let remaining = rng.random_range(0..4);
                    let mut elements: Vec<usize> = (0..n_elements).collect();
                    let density = [0.01, 0.03, 0.2, 0.6][rng.random_range(0..4)];
                    elements.retain(|_| rng.random_bool(density));
                    let successors: Vec<(usize, bool)> = elements
                        .iter()
                        .map(|&e| (e, rng.random_bool(0.2)))
                        .collect();
                    batched.push_successors(remaining, state, &successors);
                    for &(e, doubtful) in &successors {
                        single.push(0, remaining, doubtful, priority[e], state, e);
                    }
                }
                3 => {
                    let (attempts, remaining) = (rng.random_range(0..3), rng.random_range(0..4));
                    let (e, doubtful) = (rng.random_range(0..n_elements), rng.random_bool(0.2));
                    let state = rng.random_range(0..(step as u32 + 1));
                    batched.push(attempts, remaining, doubtful, priority[e], state, e);
                    single.push(attempts, remaining, doubtful, priority[e], state, e);
                }
                4 => {
                    let k = rng.random_range(1..6);
                    let a: Vec<_> = batched.peek_sorted(k).iter().map(key).collect();
                    let b: Vec<_> = single.peek_sorted(k).iter().map(key).collect();
                    assert_eq!(a, b, "seed {seed} step {step}: look-ahead");
                }
                _ => {
                    let (a, b) = (batched.pop(), single.pop());
                    assert_eq!(
                        a.as_ref().map(key),
                        b.as_ref().map(key),
                        "seed {seed} step {step}"
                    );
                    popped += a.is_some() as usize;
                }
            }
            assert_eq!(batched.len(), single.len());
            assert_eq!(batched.peek().map(key), single.peek().map(key));
        }
        while let Some(b) = single.pop() {
            assert_eq!(
                batched.pop().as_ref().map(key),
                Some(key(&b)),
                "seed {seed}: the rest"
            );
            popped += 1;
        }
        assert!(
            batched.is_empty() && popped > 100,
            "seed {seed}: {popped} popped"
        );
    }
}

/// Fails every element's first attempt (as a sampler would), then delegates.
struct FlakyEvaluator {
    inner: StiffnessEvaluator,
    attempts_seen: Vec<u32>,
}

impl Evaluator for FlakyEvaluator {
    fn evaluate(&mut self, job: &Job) -> Outcome {
        self.attempts_seen.push(job.attempt);
        if job.attempt == 0 {
            return Outcome::Failed(Failure::NotStiff);
        }
        self.inner.evaluate(job)
    }
}

#[test]
fn persistence_requeues_failed_nodes_with_one_more_attempt() {
    let p = lattice_tower(2, 60.0, 40.0);
    let h = filament::search::Heuristic::euclidean(&p);
    let config = SearchConfig::stiffness_only(Direction::Progression);
    let mut search = SequenceSearch::new(&p, &h.values, config);
    // The same job comes back until it is completed.
    let j1 = search.next_job().unwrap();
    assert_eq!(search.next_job().unwrap(), j1);
    let mut ev = FlakyEvaluator {
        inner: StiffnessEvaluator::new(&p, checker_for(&p, 1.5e-3)),
        attempts_seen: vec![],
    };
    search.complete(ev.evaluate(&j1));
    let t = run_inline(&mut search, &mut ev, &Limits::default(), &mut |_| {}, None);
    assert_eq!(t, Termination::Solved);
    assert!(search.stats().failed > 0);
    assert!(ev.attempts_seen.contains(&1));
    let seq = search.solution().unwrap();
    assert!(check_sequence(&p, &mut checker_for(&p, 1.5e-3), &entries(&seq)).is_empty());
}

#[test]
fn checker_catches_each_kind_of_corrupted_sequence() {
    let p = lattice_tower(3, 60.0, 40.0);
    let good = entries(
        &plan_stiffness(
            &p,
            &request(Direction::Progression, HeuristicKind::EuclideanDist, 0),
        )
        .unwrap()
        .sequence,
    );
    let check = |s: &[SequenceEntry]| check_sequence(&p, &mut checker_for(&p, 1.5e-3), s);
    assert!(check(&good).is_empty());

    let mut s = good.clone();
    s[5] = s[2];
    assert!(check(&s).iter().any(|v| matches!(
        v,
        Violation::Repeated {
            index: 5,
            first: 2,
            ..
        }
    )));
    assert!(check(&s)
        .iter()
        .any(|v| matches!(v, Violation::Missing { .. })));

    let mut s = good.clone();
    s[4].to = (s[4].to + 1) % p.nodes.len();
    assert!(check(&s)
        .iter()
        .any(|v| matches!(v, Violation::WrongEnds { index: 4, .. })));

    let mut s = good.clone();
    s[3].element = 999;
    assert!(check(&s).iter().any(|v| matches!(
        v,
        Violation::UnknownElement {
            index: 3,
            element: 999
        }
    )));

    // Print the top ring first: its start node is neither grounded nor printed.
    let mut s = good.clone();
    let last = s.len() - 1;
    s.swap(0, last);
    let v = check(&s);
    assert!(
        v.iter()
            .any(|v| matches!(v, Violation::StartNotPrinted { index: 0, .. })),
        "{v:?}"
    );
    assert!(
        v.iter()
            .any(|v| matches!(v, Violation::Disconnected { index: 0, .. })),
        "{v:?}"
    );

    let mut s = good.clone();
    s.truncate(10);
    assert!(
        matches!(check(&s).as_slice(), [Violation::Missing { elements }] if elements.len() == p.elements.len() - 10)
    );

    // Reversed direction of a first-storey column: starts at an unprinted node.
    let mut s = good.clone();
    let e0 = s[0];
    s[0] = SequenceEntry {
        element: e0.element,
        from: e0.to,
        to: e0.from,
    };
    assert!(check(&s)
        .iter()
        .any(|v| matches!(v, Violation::StartNotPrinted { index: 0, .. })));
}

#[test]
fn checker_catches_a_prefix_that_is_not_stiff() {
    let p = two_span_beam();
    let (whole, half) = beam_deflections(&p);
    let tol = (whole * half).sqrt();
    let s = [
        SequenceEntry {
            element: 0,
            from: 0,
            to: 1,
        },
        SequenceEntry {
            element: 1,
            from: 1,
            to: 2,
        },
    ];
    let v = check_sequence(&p, &mut checker_for(&p, tol), &s);
    assert!(
        matches!(
            v.as_slice(),
            [Violation::NotStiff {
                index: 0,
                element: 0,
                node: 1,
                ..
            }]
        ),
        "{v:?}"
    );
}

#[test]
fn catalogue_four_frame_and_simple_frame_solve_in_every_cell() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/problems/extrusion");
    for name in [
        "four-frame.json",
        "simple_frame.json",
        "topopt-101_tiny.json",
    ] {
        let path = dir.join(name);
        if !path.exists() {
            eprintln!("skipping {name}: ../shared not present");
            continue;
        }
        let p = filament::problem::read_problem_file(&path).unwrap();
        for d in [Direction::Progression, Direction::Regression] {
            for h in [
                HeuristicKind::EuclideanDist,
                HeuristicKind::GraphDist,
                HeuristicKind::StiffPlan,
            ] {
                let r = plan_stiffness(&p, &request(d, h, 0)).unwrap();
                assert!(r.complete, "{name} {d:?} {h}");
                assert!(
                    check_sequence(&p, &mut checker_for(&p, 1.5e-3), &entries(&r.sequence))
                        .is_empty()
                );
            }
        }
    }
}

/// A failed extrusion whose blockers are all still printed predicts the
/// same failure in the next state: the element goes behind the others of
/// that state (not out of it), where a plain failure keeps its place.
#[test]
fn a_nogood_sends_its_element_behind_the_rest_of_the_next_state() {
    let p = lattice_tower(2, 60.0, 40.0);
    let h = filament::search::Heuristic::euclidean(&p);
    let mut stiff = StiffnessEvaluator::new(&p, checker_for(&p, 1.5e-3));
    let mut next_after = |first_failure: Outcome, nogood_order: bool| {
        let config = SearchConfig {
            nogood_order,
            ..SearchConfig::stiffness_only(Direction::Progression)
        };
        let mut search = SequenceSearch::new(&p, &h.values, config);
        let a = search.next_job().unwrap();
        search.complete(first_failure);
        // The next node succeeds: a new state, where `a` is a candidate again.
        let b = search.next_job().unwrap();
        assert_ne!(b.element, a.element);
        search.complete(stiff.evaluate(&b));
        assert_eq!(search.stats().states, 2);
        let c = search.next_job().unwrap();
        (a.element, c, search.stats().deferred)
    };
    // A plain failure: the best element is tried again first in the new state.
    let (a, c, deferred) = next_after(Outcome::Failed(Failure::NoExtrusion), true);
    assert_eq!((c.element, c.attempt, deferred), (a, 0, 0));
    // Blocked by nothing that is printed (the floor, the robot itself):
    // predicted to fail anywhere at attempt 0, so tried last there.
    let (a, c, deferred) = next_after(Outcome::Blocked(vec![]), true);
    assert_ne!(c.element, a);
    assert_eq!(c.attempt, 0);
    assert_eq!(deferred, 1);
    // Unless the search is told not to learn them (StiffPlan, FORWARDCHECK).
    let (a, c, deferred) = next_after(Outcome::Blocked(vec![]), false);
    assert_eq!((c.element, c.attempt, deferred), (a, 0, 0));
    // Blocked by an element that is not printed in the new state: no prediction.
    let top = Blocker {
        element: (p.elements.len() - 1) as u32,
        branches: 1,
    };
    let (a, c, _) = next_after(Outcome::Blocked(vec![top]), true);
    assert_eq!(c.element, a);
}

/// REGRESSION: a nogood still predicts the failure where the blockers
/// gone from the state stopped few of its branches (at most 5 %), and
/// stops predicting it where they stopped more.
#[test]
fn a_nogood_holds_while_the_blockers_gone_stopped_few_branches() {
    let p = lattice_tower(2, 60.0, 40.0);
    let h = filament::search::Heuristic::euclidean(&p);
    let mut stiff = StiffnessEvaluator::new(&p, checker_for(&p, 1.5e-3));
    let config = SearchConfig {
        nogood_order: true,
        ..SearchConfig::stiffness_only(Direction::Regression)
    };
    // The node after the first one when that one fails.
    let b = {
        let mut search = SequenceSearch::new(&p, &h.values, config.clone());
        search.next_job().unwrap();
        search.complete(Outcome::Failed(Failure::NoExtrusion));
        search.next_job().unwrap().element
    };
    let mut next_after = |blocked_by_next: u32, blocked_by_other: u32| {
        let mut search = SequenceSearch::new(&p, &h.values, config.clone());
        let a = search.next_job().unwrap();
        // An element printed in both states.
        let other = (0..p.elements.len())
            .find(|&x| x != a.element && x != b)
            .unwrap();
        let mut blockers = vec![
            Blocker {
                element: b as u32,
                branches: blocked_by_next,
            },
            Blocker {
                element: other as u32,
                branches: blocked_by_other,
            },
        ];
        blockers.sort_by_key(|x| x.element);
        search.complete(Outcome::Blocked(blockers));
        let j = search.next_job().unwrap();
        assert_eq!(j.element, b);
        search.complete(stiff.evaluate(&j));
        assert_eq!(search.stats().states, 2, "removing {b} is stiff");
        (a.element, search.next_job().unwrap())
    };
    // b (gone now) stopped 1 of 20 branches: still predicted, tried last.
    let (a, c) = next_after(1, 19);
    assert_ne!(c.element, a);
    // b stopped 1 of 2: the element is tried first again.
    let (a, c) = next_after(1, 1);
    assert_eq!(c.element, a);
}

/// A REGRESSION state whose every element is blocked (a dead end for
/// collisions alone) is tried again at the next attempt before the
/// search backtracks to its parent, for one round; a state where a node
/// failed otherwise is backtracked from at once.
#[test]
fn a_state_blocked_everywhere_is_tried_again_before_backtracking() {
    let p = lattice_tower(2, 60.0, 40.0);
    let m = p.elements.len();
    let h = filament::search::Heuristic::euclidean(&p);
    let mut stiff = StiffnessEvaluator::new(&p, checker_for(&p, 1.5e-3));
    // The jobs of the child state after one removal, until one of the root's comes.
    let mut run = |other_failure: Option<Outcome>| {
        let mut search = SequenceSearch::new(
            &p,
            &h.values,
            SearchConfig {
                nogood_order: true,
                ..SearchConfig::stiffness_only(Direction::Regression)
            },
        );
        let first = search.next_job().unwrap();
        search.complete(stiff.evaluate(&first));
        assert_eq!(search.stats().states, 2);
        let mut attempts = Vec::new();
        let mut other = other_failure;
        loop {
            let j = search.next_job().unwrap();
            if j.printed_before.len() != m - 2 {
                return (attempts, j);
            }
            attempts.push(j.attempt);
            let o = match other.take() {
                Some(o) => o,
                None => Outcome::Blocked(vec![]),
            };
            search.complete(o);
        }
    };
    let count = |a: &[u32], k: u32| a.iter().filter(|&&x| x == k).count();
    // Every child node blocked: a second round at attempt 1, then the
    // root's next node at attempt 0.
    let (attempts, root) = run(None);
    assert_eq!(count(&attempts, 0), m - 1, "{attempts:?}");
    assert_eq!(count(&attempts, 1), m - 1, "{attempts:?}");
    assert_eq!(attempts.len(), 2 * (m - 1));
    assert_eq!((root.printed_before.len(), root.attempt), (m - 1, 0));
    // One child node failed for another reason: the root's next node
    // comes straight after the child's first round.
    let (attempts, root) = run(Some(Outcome::Failed(Failure::NoTransit)));
    assert_eq!(attempts, vec![0; m - 1]);
    assert_eq!((root.printed_before.len(), root.attempt), (m - 1, 0));
}

/// A FORWARDCHECK dead end is exact: a node whose state after it holds the
/// whole conflict (the blocked element still unprinted, its ends the same)
/// is passed over as failed without being evaluated, and comes back at
/// the next attempt; one whose state lacks part of the conflict is not.
#[test]
fn a_forward_check_dead_end_passes_over_every_node_that_holds_its_conflict() {
    let p = lattice_tower(2, 60.0, 40.0);
    let h = filament::search::Heuristic::euclidean(&p);
    let mut stiff = StiffnessEvaluator::new(&p, checker_for(&p, 1.5e-3));
    let top = p.elements.len() - 1;
    let mut next_after = |first: &dyn Fn(usize) -> Outcome| {
        let config = SearchConfig {
            forward_check: true,
            ..SearchConfig::stiffness_only(Direction::Progression)
        };
        let mut search = SequenceSearch::new(&p, &h.values, config);
        let a = search.next_job().unwrap();
        assert_ne!(a.element, top);
        search.complete(first(a.element));
        let b = search.next_job().unwrap();
        assert_ne!(b.element, a.element);
        search.complete(stiff.evaluate(&b));
        assert_eq!(search.stats().states, 2);
        let c = search.next_job().unwrap();
        (a.element, c, search.stats().dead_end_skips)
    };
    // Without a dead end, the best element is tried again first in the new state.
    let (a, c, skips) = next_after(&|_| Outcome::Failed(Failure::ForwardCheck { element: top }));
    assert_eq!((c.element, c.attempt, skips), (a, 0, 0));
    // "With a printed, the top bar cannot be extruded": the node that
    // prints a in the new state holds the conflict, and is passed over.
    let (a, c, skips) = next_after(&|a| Outcome::DeadEnd {
        element: top as u32,
        conflict: vec![a as u32],
    });
    assert_ne!(c.element, a);
    assert_eq!((c.attempt, skips), (0, 1));
    // A conflict that also needs a bar unprinted there: nothing is skipped.
    let (a, c, skips) = next_after(&|a| Outcome::DeadEnd {
        element: top as u32,
        conflict: vec![a as u32, (top - 1) as u32],
    });
    assert_eq!((c.element, c.attempt, skips), (a, 0, 0));
}

/// StiffPlan's stiffness-only search spread over a pool plans what it
/// plans inline, and the pool's STIFF calls are counted in the caller's
/// evaluator. compas_fea_beam_tree's PROGRESSION rejects more nodes than
/// it accepts (about 600 evaluated for 190 bars), so an outcome consumed
/// out of order would change the plan.
#[test]
fn stiff_plan_on_a_pool_is_the_inline_stiff_plan() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/problems/extrusion/compas_fea_beam_tree.json");
    let generated = lattice_tower(6, 60.0, 40.0);
    let catalogue = path
        .exists()
        .then(|| filament::problem::read_problem_file(&path).unwrap());
    if catalogue.is_none() {
        eprintln!(
            "skipping the catalogue structure: {} not present",
            path.display()
        );
    }
    for p in std::iter::once(&generated).chain(catalogue.as_ref()) {
        let limits = Limits::default();
        let mut plans = Vec::new();
        for threads in [1, 3] {
            let mut ev = StiffnessEvaluator::new(p, checker_for(p, 1.5e-3));
            let order = filament::search::heuristic::stiff_plan(p, &mut ev, &limits, threads)
                .expect("a stiff plan exists");
            let calls = ev.stats().stiffness_checks + ev.stats().stiffness_cache_hits;
            assert!(
                calls >= p.elements.len() as u64,
                "{}: {calls} STIFF answers counted with {threads} threads",
                p.name
            );
            plans.push(order);
        }
        assert_eq!(
            plans[0], plans[1],
            "{}: the pool planned differently",
            p.name
        );
    }
}
