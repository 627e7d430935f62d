//! Element heuristics h(e) (paper §V-C): lower values are printed earlier.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::problem::{DirectedElement, Problem};
use crate::search::core::{Direction, SearchConfig, SequenceSearch};
use crate::search::evaluators::StiffnessEvaluator;
use crate::search::executors::{run_inline, run_pool, Limits, Termination};
use crate::stiffness::StiffnessChecker;

/// Which tiebreaker orders the successors of a state.
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    Hash,
    strum::Display,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
)]
#[strum(ascii_case_insensitive)]
pub enum HeuristicKind {
    /// h(e) ~ U(0, 1), from the run seed.
    #[strum(serialize = "random")]
    Random,
    /// Height of the element's midpoint above the ground plane.
    #[strum(to_string = "euclidean", serialize = "euclideandist")]
    EuclideanDist,
    /// Shortest path from any ground node to the element's midpoint through the frame.
    #[strum(to_string = "graph", serialize = "graphdist")]
    GraphDist,
    /// Index of the element in a stiffness-only PROGRESSION plan (EuclideanDist tiebreak).
    #[strum(to_string = "stiffplan", serialize = "stiff-plan")]
    StiffPlan,
}

/// h(e) for every element.
#[derive(Clone, Debug, PartialEq)]
pub struct Heuristic {
    pub kind: HeuristicKind,
    pub values: Vec<f64>,
}

impl Heuristic {
    /// Random values from `seed`.
    pub fn random(problem: &Problem, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6865_7572_6973_7469);
        Heuristic {
            kind: HeuristicKind::Random,
            values: (0..problem.elements.len())
                .map(|_| rng.random::<f64>())
                .collect(),
        }
    }

    /// z of each element's midpoint, metres.
    pub fn euclidean(problem: &Problem) -> Self {
        let values = (0..problem.elements.len())
            .map(|e| {
                let (p, q) = problem.element_points(e);
                (p[2] + q[2]) / 2.0
            })
            .collect();
        Heuristic {
            kind: HeuristicKind::EuclideanDist,
            values,
        }
    }

    /// Graph distance from ground to each element's midpoint, metres
    /// (Dijkstra from all ground nodes over element lengths).
    pub fn graph(problem: &Problem) -> Self {
        let d = ground_distances_m(problem);
        let values = (0..problem.elements.len())
            .map(|e| {
                let [a, b] = problem.elements[e].nodes;
                d[a].min(d[b]) + problem.element_length_m(e) / 2.0
            })
            .collect();
        Heuristic {
            kind: HeuristicKind::GraphDist,
            values,
        }
    }

    /// Position of each element in a given stiff sequence.
    pub fn from_sequence(element_count: usize, order: &[usize]) -> Self {
        let mut values = vec![f64::INFINITY; element_count];
        for (j, &e) in order.iter().enumerate() {
            values[e] = j as f64;
        }
        Heuristic {
            kind: HeuristicKind::StiffPlan,
            values,
        }
    }

    pub fn value(&self, e: usize) -> f64 {
        self.values[e]
    }
}

/// Dijkstra distances (metres) from the set of ground nodes; ∞ if unreachable.
pub fn ground_distances_m(problem: &Problem) -> Vec<f64> {
    let n = problem.nodes.len();
    let mut adj: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
    for (e, el) in problem.elements.iter().enumerate() {
        let l = problem.element_length_m(e);
        adj[el.nodes[0]].push((el.nodes[1], l));
        adj[el.nodes[1]].push((el.nodes[0], l));
    }
    #[derive(PartialEq)]
    struct Item(f64, usize);
    impl Eq for Item {}
    impl Ord for Item {
        fn cmp(&self, o: &Self) -> Ordering {
            o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
        }
    }
    impl PartialOrd for Item {
        fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
            Some(self.cmp(o))
        }
    }
    let mut dist = vec![f64::INFINITY; n];
    let mut heap = BinaryHeap::new();
    for g in problem.ground_nodes() {
        dist[g] = 0.0;
        heap.push(Item(0.0, g));
    }
    while let Some(Item(d, u)) = heap.pop() {
        if d > dist[u] {
            continue;
        }
        for &(v, w) in &adj[u] {
            if d + w < dist[v] {
                dist[v] = d + w;
                heap.push(Item(d + w, v));
            }
        }
    }
    dist
}

/// h(e) for every element; StiffPlan runs its stiffness-only search with
/// `evaluator`, or with `threads` ≥ 2 on a pool of that many evaluators
/// like it (the same plan: see [`stiff_plan`]). `Err`: how that search
/// ended without a plan.
pub fn build_heuristic(
    problem: &Problem,
    kind: HeuristicKind,
    seed: u64,
    evaluator: &mut StiffnessEvaluator,
    limits: &Limits,
    threads: usize,
) -> Result<Heuristic, Termination> {
    Ok(match kind {
        HeuristicKind::Random => Heuristic::random(problem, seed),
        HeuristicKind::EuclideanDist => Heuristic::euclidean(problem),
        HeuristicKind::GraphDist => Heuristic::graph(problem),
        HeuristicKind::StiffPlan => {
            let order = stiff_plan(problem, evaluator, limits, threads)?;
            let order: Vec<usize> = order.iter().map(|d| d.element).collect();
            Heuristic::from_sequence(problem.elements.len(), &order)
        }
    })
}

/// The StiffPlan heuristic's plan: PROGRESSION with EuclideanDist, stiffness
/// only. With `threads` ≥ 2 its STIFF calls are spread over a pool of
/// evaluators with `evaluator`'s model and tolerance (their counters are
/// added to `evaluator`'s). The search consumes outcomes in its own order
/// and a verdict does not depend on what a checker saw before, so the plan
/// is the same for any thread count; on the knot this search backtracks
/// thousands of times, and StiffPlan's build was most of `auto`'s time.
pub fn stiff_plan(
    problem: &Problem,
    evaluator: &mut StiffnessEvaluator,
    limits: &Limits,
    threads: usize,
) -> Result<Vec<DirectedElement>, Termination> {
    let h = Heuristic::euclidean(problem);
    let config = SearchConfig::stiffness_only(Direction::Progression);
    let mut search = SequenceSearch::new(problem, &h.values, config);
    let termination = if threads >= 2 {
        let model = evaluator.checker_mut().model().clone();
        let tolerance_m = evaluator.checker_mut().tolerance_m();
        let make = |_| {
            StiffnessEvaluator::new(
                problem,
                StiffnessChecker::new(model.clone()).with_tolerance(tolerance_m),
            )
        };
        let (t, evaluators, _) = run_pool(&mut search, threads, make, limits, &mut |_| {}, None);
        for e in &evaluators {
            evaluator.absorb(e.stats());
        }
        t
    } else {
        run_inline(&mut search, evaluator, limits, &mut |_| {}, None)
    };
    match termination {
        Termination::Solved => Ok(search.solution().expect("solved")),
        other => Err(other),
    }
}
