//! Evaluators turn a [`Job`] into an [`Outcome`]. They own the expensive
//! per-problem structures (FEA model, later the collision model) and are
//! built once per process or thread.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use std::sync::Arc;

use super::job::{Extrusion, Failure, Job, Outcome, Task, TaskOutcome, TransitJob};
use crate::problem::{DirectedElement, PrintedSet, Problem};
use crate::robot::Configuration;
use crate::stiffness::{NotStiff, StiffnessChecker};

/// Evaluates search jobs. Outcomes must depend only on the problem, the
/// job and the run seed, so that any executor gives the same plan.
pub trait Evaluator {
    fn evaluate(&mut self, job: &Job) -> Outcome;

    /// PLANMOTION for a lazy transit; an evaluator without a robot has none.
    fn plan_transit(&mut self, _job: &TransitJob) -> Option<Arc<Vec<Configuration>>> {
        None
    }

    fn run(&mut self, task: &Task) -> TaskOutcome {
        match task {
            Task::Expand(j) => TaskOutcome::Expand(self.evaluate(j)),
            Task::Transit(t) => TaskOutcome::Transit(self.plan_transit(t)),
        }
    }
}

/// Counters of an evaluator, for the run's statistics.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EvaluatorStats {
    /// STIFF calls that ran the FEA (cache misses).
    pub stiffness_checks: u64,
    /// STIFF answers served from the cache.
    pub stiffness_cache_hits: u64,
    /// Seconds spent in STIFF.
    pub stiffness_seconds: f64,
}

impl EvaluatorStats {
    /// Adds another evaluator's counters.
    pub fn add(&mut self, s: &EvaluatorStats) {
        self.stiffness_checks += s.stiffness_checks;
        self.stiffness_cache_hits += s.stiffness_cache_hits;
        self.stiffness_seconds += s.stiffness_seconds;
    }
}

/// PLANSTIFFNESS's evaluator: connectivity and STIFF only, no robot
/// (the paper's stiffness-only search, Fig. 7 left). Deterministic.
pub struct StiffnessEvaluator {
    checker: StiffnessChecker,
    element_nodes: Vec<[usize; 2]>,
    grounded: Vec<bool>,
    node_z: Vec<f64>,
    node_printed: Vec<bool>,
    scratch: Vec<usize>,
    cache: HashMap<PrintedSet, Verdict>,
    stats: EvaluatorStats,
}

/// Cache entries kept before the STIFF cache is cleared.
const CACHE_LIMIT: usize = 1 << 20;

impl StiffnessEvaluator {
    pub fn new(problem: &Problem, checker: StiffnessChecker) -> Self {
        StiffnessEvaluator {
            checker,
            element_nodes: problem.elements.iter().map(|e| e.nodes).collect(),
            grounded: problem.nodes.iter().map(|n| n.is_grounded).collect(),
            node_z: problem.nodes.iter().map(|n| n.position_m[2]).collect(),
            node_printed: vec![false; problem.nodes.len()],
            scratch: Vec::new(),
            cache: HashMap::new(),
            stats: EvaluatorStats::default(),
        }
    }

    pub fn stats(&self) -> &EvaluatorStats {
        &self.stats
    }

    pub fn checker_mut(&mut self) -> &mut StiffnessChecker {
        &mut self.checker
    }

    /// STIFF(G, P), memoised on P.
    pub fn verdict(&mut self, set: &PrintedSet) -> Verdict {
        if let Some(&v) = self.cache.get(set) {
            self.stats.stiffness_cache_hits += 1;
            return v;
        }
        let t = Instant::now();
        set.collect_into(&mut self.scratch);
        let report = self.checker.check(&self.scratch);
        self.stats.stiffness_seconds += t.elapsed().as_secs_f64();
        self.stats.stiffness_checks += 1;
        let v = match report.failure {
            None => Verdict::Stiff,
            Some(NotStiff::Disconnected { .. }) => Verdict::Disconnected,
            Some(_) => Verdict::NotStiff,
        };
        if self.cache.len() >= CACHE_LIMIT {
            self.cache.clear();
        }
        self.cache.insert(set.clone(), v);
        v
    }

    /// The start node for `e` given what is printed before it: an end that
    /// is grounded or printed; the lower one when both are (printing upwards).
    pub fn choose_direction(
        &mut self,
        printed_before: &PrintedSet,
        e: usize,
    ) -> Option<DirectedElement> {
        self.node_printed.fill(false);
        for p in printed_before.iter() {
            for n in self.element_nodes[p] {
                self.node_printed[n] = true;
            }
        }
        let [a, b] = self.element_nodes[e];
        let ok = |n: usize| self.grounded[n] || self.node_printed[n];
        let from = match (ok(a), ok(b)) {
            (false, false) => return None,
            (true, false) => a,
            (false, true) => b,
            (true, true) => {
                if self.node_z[b] < self.node_z[a] {
                    b
                } else {
                    a
                }
            }
        };
        let to = if from == a { b } else { a };
        Some(DirectedElement {
            element: e,
            from,
            to,
        })
    }
}

impl Evaluator for StiffnessEvaluator {
    fn evaluate(&mut self, job: &Job) -> Outcome {
        let Some(directed) = self.choose_direction(&job.printed_before, job.element) else {
            return Outcome::Pruned(Failure::NotConnected);
        };
        match self.verdict(&job.checked_set()) {
            Verdict::Stiff => Outcome::Extruded(Extrusion::direction_only(directed)),
            Verdict::NotStiff => Outcome::Pruned(Failure::NotStiff),
            Verdict::Disconnected => Outcome::Pruned(Failure::Disconnected),
        }
    }
}

/// STIFF's answer for one printed set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    Stiff,
    NotStiff,
    Disconnected,
}

/// Time limit and evaluation budget for an executor run.
#[derive(Clone, Copy, Debug, Default)]
pub struct Limits {
    pub deadline: Option<Instant>,
    pub max_evaluations: Option<u64>,
}

impl Limits {
    pub fn with_timeout(timeout: Option<Duration>) -> Self {
        Limits {
            deadline: timeout.map(|t| Instant::now() + t),
            max_evaluations: None,
        }
    }
}
