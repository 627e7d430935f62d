//! PLANSTIFFNESS's evaluator: connectivity and STIFF(G, P), memoised on P.

use std::collections::HashMap;
use std::time::Instant;

use super::Evaluator;
use crate::problem::{DirectedElement, PrintedNodes, PrintedSet, Problem};
use crate::search::core::job::{Extrusion, Failure, Job, Outcome};
use crate::stiffness::{NotStiff, StiffnessChecker};

/// Counters of an evaluator, for the run's statistics.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EvaluatorStats {
    /// STIFF calls that ran the FEA (cache misses).
    pub stiffness_checks: u64,
    /// STIFF answers served from the cache.
    pub stiffness_cache_hits: u64,
    /// Seconds spent in STIFF.
    pub stiffness_seconds: f64,
    /// Of the checks, those answered from a modified factor
    /// ([`StiffnessChecker::check_verdict`]) rather than refactorised.
    #[serde(default)]
    pub stiffness_fast_verdicts: u64,
}

impl EvaluatorStats {
    /// Adds another evaluator's counters.
    pub fn add(&mut self, s: &EvaluatorStats) {
        self.stiffness_checks += s.stiffness_checks;
        self.stiffness_cache_hits += s.stiffness_cache_hits;
        self.stiffness_seconds += s.stiffness_seconds;
        self.stiffness_fast_verdicts += s.stiffness_fast_verdicts;
    }
}

/// PLANSTIFFNESS's evaluator: connectivity and STIFF only, no robot
/// (the paper's stiffness-only search, Fig. 7 left). Deterministic.
pub struct StiffnessEvaluator {
    checker: StiffnessChecker,
    node_z: Vec<f64>,
    printed_nodes: PrintedNodes,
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
            node_z: problem.nodes.iter().map(|n| n.position_m[2]).collect(),
            printed_nodes: PrintedNodes::new(problem),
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

    /// Adds the counters of evaluators that worked for this one (a pool's).
    pub fn absorb(&mut self, s: &EvaluatorStats) {
        self.stats.add(s);
    }

    /// STIFF(G, P), memoised on P.
    pub fn verdict(&mut self, set: &PrintedSet) -> Verdict {
        if let Some(&v) = self.cache.get(set) {
            self.stats.stiffness_cache_hits += 1;
            return v;
        }
        let t = Instant::now();
        set.collect_into(&mut self.scratch);
        let fast_before = self.checker.stats().fast_verdicts;
        let verdict = self.checker.check_verdict(&self.scratch);
        self.stats.stiffness_seconds += t.elapsed().as_secs_f64();
        self.stats.stiffness_checks += 1;
        self.stats.stiffness_fast_verdicts += self.checker.stats().fast_verdicts - fast_before;
        let v = match verdict {
            Ok(()) => Verdict::Stiff,
            Err(NotStiff::Disconnected { .. }) => Verdict::Disconnected,
            Err(_) => Verdict::NotStiff,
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
        self.printed_nodes.set(printed_before);
        let [a, b] = self.printed_nodes.ends(e);
        let ok = |n: usize| self.printed_nodes.contains(n);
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
