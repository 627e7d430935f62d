//! STIFF against closed-form answers (Euler–Bernoulli with the fixed-end
//! equivalent loads is exact at the nodes for uniform load).

use filament::problem::generate::{cantilever, dome, lattice_tower};
use filament::problem::{Element, Material, Problem};
use filament::stiffness::{checker_for, NotStiff, StiffnessChecker};

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn frame(points_mm: &[[f64; 3]], ground: &[usize], elements: &[[usize; 2]]) -> Problem {
    let pts = points_mm
        .iter()
        .enumerate()
        .map(|(i, p)| (*p, ground.contains(&i), [ground.contains(&i); 6]))
        .collect();
    let els = elements
        .iter()
        .map(|&nodes| Element {
            nodes,
            layer_id: None,
        })
        .collect();
    Problem::from_parts("test".into(), pts, els, Material::pla_rod(), [0.0; 3])
}

#[test]
fn horizontal_cantilever_matches_wl4_over_8ei() {
    let m = Material::pla_rod();
    let w = m.density_kn_m3 * m.area_m2;
    let ei = m.youngs_modulus_kn_m2 * m.iy_m4;
    for (segments, length_mm) in [(1, 100.0), (4, 100.0), (10, 250.0)] {
        let p = cantilever(segments, length_mm);
        let mut c = checker_for(&p, 1.0);
        let all: Vec<usize> = (0..p.elements.len()).collect();
        let r = c.check(&all);
        let l = length_mm * 1e-3;
        let expected = w * l.powi(4) / (8.0 * ei);
        assert!(r.stiff);
        assert_eq!(r.max_translation_node, Some(segments));
        assert!(
            rel(r.max_translation_m.unwrap(), expected) < 1e-9,
            "{r:?} vs {expected}"
        );
        // Tip rotation w·L³/(6EI) about y.
        let theta = w * l.powi(3) / (6.0 * ei);
        assert!(rel(r.max_rotation_rad.unwrap(), theta) < 1e-9);
        // The tip moves straight down.
        let u = c.displacements()[segments];
        assert!(u[2] < 0.0 && u[0].abs() < 1e-15 && u[1].abs() < 1e-15);
    }
}

#[test]
fn cantilever_along_any_horizontal_direction_gives_the_same_deflection() {
    let m = Material::pla_rod();
    let expected =
        m.density_kn_m3 * m.area_m2 * 0.12f64.powi(4) / (8.0 * m.youngs_modulus_kn_m2 * m.iy_m4);
    for deg in [0.0f64, 30.0, 90.0, 135.0, 210.0] {
        let a = deg.to_radians();
        let pts: Vec<[f64; 3]> = (0..=3)
            .map(|i| [40.0 * i as f64 * a.cos(), 40.0 * i as f64 * a.sin(), 0.0])
            .collect();
        let p = frame(&pts, &[0], &[[0, 1], [1, 2], [2, 3]]);
        let r = checker_for(&p, 1.0).check(&[0, 1, 2]);
        assert!(rel(r.max_translation_m.unwrap(), expected) < 1e-9, "{deg}°");
    }
}

#[test]
fn vertical_column_shortens_by_wl2_over_2ea() {
    let m = Material::pla_rod();
    let l: f64 = 0.2;
    for reversed in [false, true] {
        let pts = [[0.0, 0.0, 0.0], [0.0, 0.0, 100.0], [0.0, 0.0, 200.0]];
        let els = if reversed {
            [[1, 0], [2, 1]]
        } else {
            [[0, 1], [1, 2]]
        };
        let p = frame(&pts, &[0], &els);
        let r = checker_for(&p, 1.0).check(&[0, 1]);
        let expected =
            m.density_kn_m3 * m.area_m2 * l * l / (2.0 * m.youngs_modulus_kn_m2 * m.area_m2);
        assert!(rel(r.max_translation_m.unwrap(), expected) < 1e-9);
        assert_eq!(r.max_translation_node, Some(2));
    }
}

#[test]
fn l_frame_combines_bending_and_torsion() {
    // Arm 1 along x (length a) fixed at the origin, arm 2 along y (length b)
    // from its tip. Tip of arm 2 drops by: joint deflection + twist of arm 1
    // times b + arm 2's own cantilever deflection.
    let m = Material::pla_rod();
    let (a, b): (f64, f64) = (0.08, 0.05);
    let w = m.density_kn_m3 * m.area_m2;
    let ei = m.youngs_modulus_kn_m2 * m.iy_m4;
    let gj = m.shear_modulus_kn_m2 * m.jx_m4;
    let p_end = w * b;
    let torque = w * b * b / 2.0;
    let joint = w * a.powi(4) / (8.0 * ei) + p_end * a.powi(3) / (3.0 * ei);
    let twist = torque * a / gj;
    let tip = joint + twist * b + w * b.powi(4) / (8.0 * ei);
    let p = frame(
        &[[0.0, 0.0, 0.0], [80.0, 0.0, 0.0], [80.0, 50.0, 0.0]],
        &[0],
        &[[0, 1], [1, 2]],
    );
    let mut c = checker_for(&p, 1.0);
    let r = c.check(&[0, 1]);
    assert_eq!(r.max_translation_node, Some(2));
    assert!(
        rel(-c.displacements()[2][2], tip) < 1e-9,
        "{} vs {tip}",
        -c.displacements()[2][2]
    );
    assert!(rel(-c.displacements()[1][2], joint) < 1e-9);
}

#[test]
fn subset_equals_a_fresh_model_of_the_subset() {
    let p = lattice_tower(4, 60.0, 40.0);
    let subset: Vec<usize> = (0..20).collect();
    let mut full = checker_for(&p, 1.0);
    let r_full = full.check(&subset);
    let mut small = p.clone();
    small.elements.truncate(20);
    let mut fresh = checker_for(&small, 1.0);
    let r_fresh = fresh.check(&subset);
    assert!(
        rel(
            r_full.max_translation_m.unwrap(),
            r_fresh.max_translation_m.unwrap()
        ) < 1e-10
    );
    let scale = r_fresh.max_translation_m.unwrap();
    for (a, b) in full.displacements().iter().zip(fresh.displacements()) {
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() < 1e-10 * scale);
        }
    }
}

#[test]
fn floating_subset_is_not_stiff_with_a_reason_never_nan() {
    let p = lattice_tower(3, 60.0, 40.0);
    // Element 8 is a ring bar at level 1: on its own it touches no ground node.
    let mut c = checker_for(&p, 1.0);
    let r = c.check(&[8, 9]);
    assert!(!r.stiff);
    assert_eq!(
        r.failure,
        Some(NotStiff::Disconnected {
            elements: vec![8, 9]
        })
    );
    assert!(r.max_translation_m.is_none());
    // The checker recovers on the next call.
    assert!(c.check(&[0, 1, 2, 3, 8]).stiff);
}

#[test]
fn tolerance_decides_the_verdict_and_empty_set_is_stiff() {
    let p = cantilever(5, 300.0);
    let all: Vec<usize> = (0..5).collect();
    let d = checker_for(&p, 1.0).check(&all).max_translation_m.unwrap();
    assert!(checker_for(&p, d * 1.01).check(&all).stiff);
    let r = checker_for(&p, d * 0.99).check(&all);
    assert!(!r.stiff && r.failure == Some(NotStiff::Deflection));
    assert!(checker_for(&p, 1e-9).check(&[]).stiff);
}

#[test]
fn generated_structures_are_stiff_when_complete() {
    for p in [lattice_tower(6, 60.0, 40.0), dome(3, 10, 80.0)] {
        let all: Vec<usize> = (0..p.elements.len()).collect();
        let r = checker_for(&p, 1.5e-3).check(&all);
        assert!(r.stiff, "{}: {}", p.name, r.reason());
    }
}

/// Prefixes of the tower's elements in order of height, each also without
/// one element: connected sets of many sizes and active-node sets.
fn tower_subsets(p: &Problem) -> Vec<Vec<usize>> {
    let top = |e: usize| {
        let [a, b] = p.elements[e].nodes;
        p.nodes[a].position_m[2].max(p.nodes[b].position_m[2])
    };
    let mut order: Vec<usize> = (0..p.elements.len()).collect();
    order.sort_by(|&a, &b| top(a).total_cmp(&top(b)).then(a.cmp(&b)));
    let mut sets = Vec::new();
    for len in (4..=order.len()).step_by(7) {
        let prefix = order[..len].to_vec();
        let mut without_last = prefix.clone();
        without_last.pop();
        sets.push(prefix);
        sets.push(without_last);
    }
    sets.push(order);
    sets
}

#[test]
fn answers_do_not_depend_on_the_calls_before() {
    // Several height blocks, so that sets are solved on cut-out systems
    // with pinned nodes as well as on the complete one.
    let p = lattice_tower(12, 60.0, 40.0);
    let sets = tower_subsets(&p);
    // A tolerance that some sets pass and some fail.
    let mut probe = checker_for(&p, 1.0);
    let mut d: Vec<f64> = sets
        .iter()
        .map(|s| probe.check(s).max_translation_m.unwrap())
        .collect();
    d.sort_by(f64::total_cmp);
    let tolerance = d[d.len() / 2];
    // Each set alone, on a fresh checker.
    let alone: Vec<_> = sets
        .iter()
        .map(|s| {
            let mut c = checker_for(&p, tolerance);
            let r = c.check(s);
            (r, c.displacements().to_vec())
        })
        .collect();
    // All sets through one checker with a small cache, in a scrambled order
    // with repeats, so systems are built, reused and evicted.
    let mut shared = checker_for(&p, tolerance).with_system_cache(2);
    for round in 0..3 {
        for k in 0..sets.len() {
            let i = (k * 7 + round * 3) % sets.len();
            let r = shared.check(&sets[i]);
            assert_eq!(r, alone[i].0, "set {i}, round {round}");
            assert_eq!(shared.displacements(), &alone[i].1[..], "set {i}");
        }
    }
    assert!(alone.iter().any(|(r, _)| r.stiff) && alone.iter().any(|(r, _)| !r.stiff));
}

#[test]
fn active_node_system_equals_the_whole_pattern_with_pinned_dofs() {
    let p = dome(4, 10, 60.0);
    let order: Vec<usize> = filament::search::plan_stiffness(
        &p,
        &filament::search::SequenceRequest {
            direction: filament::search::Direction::Progression,
            heuristic: filament::search::HeuristicKind::EuclideanDist,
            seed: 0,
            timeout: None,
            tolerance_m: 1.0,
            max_evaluations: None,
        },
    )
    .unwrap()
    .sequence
    .iter()
    .map(|d| d.element)
    .collect();
    let mut cut = checker_for(&p, 1.0);
    let mut whole = checker_for(&p, 1.0).with_whole_pattern(true);
    for len in 1..=order.len() {
        let set = &order[..len];
        let (a, b) = (cut.check(set), whole.check(set));
        assert_eq!(a.stiff, b.stiff);
        let scale = b.max_translation_m.unwrap();
        // Symmetric nodes may tie for the maximum; the one named must reach it.
        let u = whole.displacements()[a.max_translation_node.unwrap()];
        let t = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
        assert!(rel(t, scale) < 1e-10, "{len}");
        assert!(rel(a.max_translation_m.unwrap(), scale) < 1e-10, "{len}");
        for (u, v) in cut.displacements().iter().zip(whole.displacements()) {
            for k in 0..6 {
                assert!((u[k] - v[k]).abs() <= 1e-10 * scale.max(1e-12), "{len}");
            }
        }
    }
}

#[test]
fn systems_are_built_once_per_set_of_height_blocks() {
    let p = lattice_tower(12, 60.0, 40.0);
    let all: Vec<usize> = (0..p.elements.len()).collect();
    let mut c = checker_for(&p, 1.0);
    assert!(c.model().blocks() >= 3, "the test needs several blocks");
    c.check(&all);
    assert_eq!(
        c.stats().systems_built,
        0,
        "the complete structure's is prebuilt"
    );
    let sets = tower_subsets(&p);
    let model = c.model().clone();
    let blocks_of = |s: &Vec<usize>| -> std::collections::BTreeSet<usize> {
        s.iter()
            .flat_map(|&e| p.elements[e].nodes)
            .filter_map(|n| model.node_block(n))
            .collect()
    };
    let every_block = |s: &Vec<usize>| blocks_of(s).len() == model.blocks();
    let distinct: std::collections::HashSet<_> = sets
        .iter()
        .filter(|s| !every_block(s))
        .map(blocks_of)
        .collect();
    for s in &sets {
        c.check(s);
    }
    // One system per set of blocks touched, whatever the nodes within.
    assert_eq!(c.stats().systems_built, distinct.len() as u64);
    assert!(distinct.len() >= 2 && distinct.len() < sets.len() / 2);
    for s in &sets {
        c.check(s);
    }
    // A cache of 8 is smaller than the number of sets, so some are rebuilt,
    // but never more than one per call.
    assert!(c.stats().systems_built <= distinct.len() as u64 + sets.len() as u64);
    let mut none: StiffnessChecker = checker_for(&p, 1.0).with_system_cache(0);
    let proper: Vec<&Vec<usize>> = sets.iter().filter(|s| !every_block(s)).collect();
    for s in &proper {
        none.check(s);
        none.check(s);
    }
    assert_eq!(none.stats().systems_built, 2 * proper.len() as u64);
}

#[test]
fn partial_refactorisation_gives_the_bits_of_a_full_one() {
    let p = lattice_tower(6, 60.0, 40.0);
    let m = p.elements.len();
    let all: Vec<usize> = (0..m).collect();
    // Sets on the complete structure's nodes: all elements but one or two,
    // so consecutive calls share the system and differ in a few columns.
    let mut sets = vec![all.clone()];
    for e in (0..m).step_by(5) {
        sets.push(all.iter().copied().filter(|&x| x != e).collect());
        sets.push(
            all.iter()
                .copied()
                .filter(|&x| x != e && x != (e * 7 + 3) % m)
                .collect(),
        );
    }
    let mut partial = checker_for(&p, 1.0);
    let mut full = checker_for(&p, 1.0).with_partial_refactor(false);
    for s in &sets {
        let (a, b) = (partial.check(s), full.check(s));
        assert_eq!(a, b);
        assert_eq!(partial.displacements(), full.displacements());
    }
    let st = partial.stats();
    assert!(
        st.supernodes_computed < st.supernodes_total,
        "some supernodes were reused: {st:?}"
    );
    assert_eq!(
        full.stats().supernodes_computed,
        full.stats().supernodes_total
    );
}

#[test]
fn updated_assembly_gives_the_bits_of_a_whole_one() {
    // A walk over sets that each differ from the last by one to three
    // elements (removed or added back), now and then a far jump or an
    // unsorted slice: one checker that updates its assembly must give, at
    // every step, the very report and displacement bits of a fresh checker.
    let p = lattice_tower(6, 60.0, 40.0);
    let m = p.elements.len();
    let mut member = vec![true; m];
    let mut state = 12345u64;
    let mut next = |n: usize| {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 33) as usize) % n
    };
    let mut long_lived = checker_for(&p, 1.0);
    let (mut stiff, mut not_stiff) = (0, 0);
    for step in 0..300 {
        if step % 50 == 49 {
            for x in member.iter_mut() {
                *x = next(4) != 0;
            }
        } else {
            for _ in 0..1 + next(3) {
                let e = next(m);
                member[e] = !member[e];
            }
        }
        let mut set: Vec<usize> = (0..m).filter(|&e| member[e]).collect();
        if step % 37 == 36 {
            set.reverse();
        }
        let mut fresh = checker_for(&p, 1.0);
        let (a, b) = (long_lived.check(&set), fresh.check(&set));
        assert_eq!(a, b, "step {step}");
        let bits = |c: &StiffnessChecker| -> Vec<u64> {
            c.displacements()
                .iter()
                .flatten()
                .map(|v| v.to_bits())
                .collect()
        };
        assert_eq!(bits(&long_lived), bits(&fresh), "step {step}");
        if a.stiff {
            stiff += 1;
        } else {
            not_stiff += 1;
        }
    }
    assert!(stiff > 50, "{stiff} stiff, {not_stiff} not");
}

#[test]
fn a_singular_set_between_two_good_ones_leaves_no_stale_factor() {
    // Node 0 is a pin (translations fixed), node 1 fully fixed. Without the
    // bar to node 1 the frame swings about the pin: singular. Node 1 has no
    // free DOF, so all three sets share one system.
    let pts = vec![
        (
            [0.0, 0.0, 0.0],
            true,
            [true, true, true, false, false, false],
        ),
        ([400.0, 0.0, 0.0], true, [true; 6]),
        ([0.0, 0.0, 300.0], false, [false; 6]),
        ([400.0, 0.0, 300.0], false, [false; 6]),
    ];
    let els = [[0, 2], [2, 3], [1, 3]]
        .iter()
        .map(|&nodes| Element {
            nodes,
            layer_id: None,
        })
        .collect();
    let p = Problem::from_parts("pin".into(), pts, els, Material::pla_rod(), [0.0; 3]);
    let mut c = checker_for(&p, 1.0);
    let good = c.check(&[0, 1, 2]);
    assert!(good.stiff, "{}", good.reason());
    let swinging = c.check(&[0, 1]);
    assert_eq!(swinging.failure, Some(NotStiff::Singular));
    assert!(swinging.max_translation_m.is_none());
    let again = c.check(&[0, 1, 2]);
    assert_eq!(again, good);
    assert_eq!(c.stats().systems_built, 0, "one system throughout");
}

/// A search's walk: remove elements one at a time from the complete
/// tower (REGRESSION's order, the highest first), trying a sibling at
/// each step (the set without the next element, then that element back),
/// so that consecutive sets differ by one or two elements.
fn regression_walk(p: &Problem) -> Vec<Vec<usize>> {
    let top = |e: usize| {
        let [a, b] = p.elements[e].nodes;
        p.nodes[a].position_m[2].max(p.nodes[b].position_m[2])
    };
    let mut order: Vec<usize> = (0..p.elements.len()).collect();
    order.sort_by(|&a, &b| top(b).total_cmp(&top(a)).then(a.cmp(&b)));
    let mut standing: Vec<usize> = (0..p.elements.len()).collect();
    let mut sets = vec![standing.clone()];
    for k in 0..order.len() - 4 {
        if let Some(&sibling) = order.get(k + 1) {
            sets.push(standing.iter().copied().filter(|&e| e != sibling).collect());
        }
        standing.retain(|&e| e != order[k]);
        sets.push(standing.clone());
    }
    sets
}

/// `check_verdict` (a factor modified by each change, see
/// `updated_factor`) gives `check`'s verdict for every set and call
/// history, with tolerances right at sets' exact translations (where only
/// the exact path may answer) and between them; and it does answer from
/// the modified factor most of the time.
#[test]
fn fast_verdicts_are_the_exact_verdicts() {
    let p = lattice_tower(10, 60.0, 40.0);
    let sets = regression_walk(&p);
    let mut exact = checker_for(&p, 1.0);
    // (Some sets are disconnected: the verdicts must agree on those too.)
    let mut d: Vec<f64> = sets
        .iter()
        .filter_map(|s| exact.check(s).max_translation_m)
        .collect();
    d.sort_by(f64::total_cmp);
    // At a set's translation exactly, a hair above and below it, and far
    // from all of them.
    let at = d[d.len() / 2];
    let tolerances = [
        at,
        at * (1.0 + 1e-12),
        at * (1.0 - 1e-12),
        d[d.len() / 4],
        10.0 * d[d.len() - 1],
    ];
    for &tolerance in &tolerances {
        let fresh = |s: &[usize]| checker_for(&p, tolerance).check(s).failure;
        let mut fast = checker_for(&p, tolerance);
        // The walk, then the walk again backwards: updates and downdates.
        for (i, s) in sets.iter().chain(sets.iter().rev()).enumerate() {
            let want = fresh(s).map_or(Ok(()), Err);
            assert_eq!(
                fast.check_verdict(s),
                want,
                "set {i}, tolerance {tolerance:e}"
            );
        }
        let stats = fast.stats();
        assert!(
            stats.fast_verdicts > stats.calls / 2,
            "tolerance {tolerance:e}: {stats:?}"
        );
        // With fast verdicts off, the same answers from the exact path alone.
        let mut off = checker_for(&p, tolerance).with_fast_verdicts(false);
        for s in &sets {
            assert_eq!(off.check_verdict(s), fresh(s).map_or(Ok(()), Err));
        }
        assert_eq!(off.stats().fast_verdicts, 0);
    }
}

/// The solutions behind fast verdicts (a factor modified call after call,
/// answering unrefined where its last refinement measured it accurate)
/// are the exact path's to 1e-8 of each set's largest translation over a
/// long walk of updates and downdates; the exact path is checked against
/// faer's own factorisation on the whole pattern. With refinement forced
/// only after a single call that cancelled 1e-4 of a pivot, 8 % of the
/// translation was wrong at some sets.
#[test]
fn fast_verdicts_stand_on_accurate_solutions() {
    let p = lattice_tower(10, 60.0, 40.0);
    let sets = regression_walk(&p);
    let mut exact = checker_for(&p, 1.0);
    let mut faer = StiffnessChecker::new(exact.model().clone())
        .with_tolerance(1.0)
        .with_whole_pattern(true);
    let mut fast = checker_for(&p, 1.0);
    let (mut worst_fast, mut worst_faer) = (0.0f64, 0.0f64);
    for s in sets.iter().chain(sets.iter().rev()) {
        let want = exact.check(s);
        if want.failure.is_some() {
            continue;
        }
        faer.check(s);
        fast.check_verdict(s).unwrap();
        let scale = want.max_translation_m.unwrap();
        let rows = fast
            .displacements()
            .iter()
            .zip(exact.displacements())
            .zip(faer.displacements());
        for ((u, v), w) in rows {
            for k in 0..3 {
                worst_fast = worst_fast.max((u[k] - v[k]).abs() / scale);
                worst_faer = worst_faer.max((w[k] - v[k]).abs() / scale);
            }
        }
    }
    assert!(
        worst_faer < 1e-12,
        "exact path against faer: {worst_faer:e}"
    );
    assert!(fast.stats().fast_verdicts > fast.stats().calls / 2);
    assert!(worst_fast < 1e-8, "fast path against exact: {worst_fast:e}");
}
