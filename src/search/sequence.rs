//! The greedy best-first search over printed sets, PROGRESSION and
//! REGRESSION (paper Alg. 2 and 4), as a sans-IO state machine: it hands out
//! one [`Job`] at a time (deferred evaluation) and takes back its
//! [`Outcome`]. It knows nothing of how or where jobs are evaluated.

use std::collections::HashMap;

use super::job::{DirectedElement, Direction, Job, Outcome};
use super::open_list::{OpenList, SearchNode};
use super::stats::SearchStats;
use super::PrintedSet;
use crate::problem::Problem;

/// Index of a state in the search's arena.
pub type StateId = u32;

/// How a search runs.
#[derive(Clone, Debug, PartialEq)]
pub struct SearchConfig {
    pub direction: Direction,
    /// Re-queue a node with i + 1 after it succeeded too (paper Alg. 2 l. 22).
    /// Only useful when outcomes are sampled: a deterministic evaluator
    /// would reproduce the same successor.
    pub persist_successes: bool,
}

/// Where a search stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SearchStatus {
    Running,
    /// A complete valid sequence was found.
    Solved,
    /// The open list ran empty: with deterministic outcomes, no valid sequence exists.
    Exhausted,
}

#[derive(Clone, Debug)]
struct State {
    printed: PrintedSet,
    parent: Option<StateId>,
    /// The element placed between the parent and this state.
    via: Option<DirectedElement>,
    /// Elements placed so far (printed going forward, removed going backward).
    depth: u32,
}

/// PROGRESSION / REGRESSION over printed sets with the open-list key
/// ⟨i, r, h(e)⟩, deferred evaluation, persistence and a visited set.
#[derive(Debug)]
pub struct SequenceSearch {
    config: SearchConfig,
    element_nodes: Vec<[usize; 2]>,
    grounded: Vec<bool>,
    /// h(e), negated for REGRESSION.
    priority: Vec<f64>,
    states: Vec<State>,
    visited: HashMap<PrintedSet, StateId>,
    open: OpenList,
    in_flight: Option<(SearchNode, Job)>,
    last_depth: Option<u32>,
    status: SearchStatus,
    goal: Option<StateId>,
    best: StateId,
    stats: SearchStats,
    node_degree: Vec<u32>,
}

impl SequenceSearch {
    /// A search for `problem` with heuristic values `h` (one per element).
    pub fn new(problem: &Problem, h: &[f64], config: SearchConfig) -> Self {
        let m = problem.elements.len();
        assert_eq!(h.len(), m, "one heuristic value per element");
        let sign = match config.direction {
            Direction::Progression => 1.0,
            Direction::Regression => -1.0,
        };
        let root_set = match config.direction {
            Direction::Progression => PrintedSet::empty(m),
            Direction::Regression => PrintedSet::full(m),
        };
        let mut s = SequenceSearch {
            element_nodes: problem.elements.iter().map(|e| e.nodes).collect(),
            grounded: problem.nodes.iter().map(|n| n.is_grounded).collect(),
            priority: h.iter().map(|v| sign * v).collect(),
            states: Vec::new(),
            visited: HashMap::new(),
            open: OpenList::new(),
            in_flight: None,
            last_depth: None,
            status: SearchStatus::Running,
            goal: None,
            best: 0,
            stats: SearchStats::default(),
            node_degree: vec![0; problem.nodes.len()],
            config,
        };
        let root = s.add_state(root_set, None, None, 0);
        s.push_successors(root);
        s
    }

    pub fn config(&self) -> &SearchConfig {
        &self.config
    }

    pub fn status(&self) -> SearchStatus {
        self.status
    }

    pub fn stats(&self) -> &SearchStats {
        &self.stats
    }

    pub fn open_len(&self) -> usize {
        self.open.len()
    }

    pub fn element_count(&self) -> usize {
        self.element_nodes.len()
    }

    /// The next job to evaluate, or `None` when the search is over. Until
    /// [`complete`](Self::complete) is called, it returns the same job.
    pub fn next_job(&mut self) -> Option<Job> {
        if self.status != SearchStatus::Running {
            return None;
        }
        if let Some((_, job)) = &self.in_flight {
            return Some(job.clone());
        }
        loop {
            let Some(node) = self.open.pop() else {
                self.status = SearchStatus::Exhausted;
                return None;
            };
            let state = &self.states[node.state as usize];
            let printed_before = match self.config.direction {
                Direction::Progression => state.printed.clone(),
                Direction::Regression => state.printed.without(node.element),
            };
            let depth = state.depth;
            let job = Job {
                state: node.state,
                element: node.element,
                attempt: node.key.attempts,
                direction: self.config.direction,
                printed_before,
            };
            // Visited set: a successor state already reached is not evaluated again.
            if self.visited.contains_key(&self.successor_set(&job)) {
                self.stats.revisits += 1;
                continue;
            }
            if self.last_depth.is_some_and(|d| depth < d) {
                self.stats.backtracks += 1;
            }
            self.last_depth = Some(depth);
            self.in_flight = Some((node, job.clone()));
            return Some(job);
        }
    }

    /// Applies the outcome of the job last returned by [`next_job`](Self::next_job).
    pub fn complete(&mut self, outcome: Outcome) {
        let Some((node, job)) = self.in_flight.take() else {
            return;
        };
        self.stats.evaluated += 1;
        let requeue = |s: &mut Self| {
            let r = s.remaining(node.state);
            s.open.push(
                node.key.attempts + 1,
                r,
                node.key.h,
                node.state,
                node.element,
            );
            s.stats.pushed += 1;
        };
        match outcome {
            Outcome::Extruded(directed) => {
                self.stats.successes += 1;
                let set = self.successor_set(&job);
                if self.visited.contains_key(&set) {
                    self.stats.revisits += 1;
                } else {
                    let depth = self.states[node.state as usize].depth + 1;
                    let id = self.add_state(set, Some(node.state), Some(directed), depth);
                    if self.is_goal(id) {
                        self.goal = Some(id);
                        self.status = SearchStatus::Solved;
                        return;
                    }
                    self.push_successors(id);
                }
                if self.config.persist_successes {
                    requeue(self);
                }
            }
            Outcome::Pruned(_) => self.stats.pruned += 1,
            Outcome::Failed(_) => {
                self.stats.failed += 1;
                requeue(self);
            }
        }
    }

    /// The solution in print order, if solved.
    pub fn solution(&self) -> Option<Vec<DirectedElement>> {
        self.goal.map(|g| self.print_order(g))
    }

    /// The deepest state's elements in print order: a prefix of a sequence
    /// for PROGRESSION, a suffix for REGRESSION.
    pub fn best_partial(&self) -> Vec<DirectedElement> {
        self.print_order(self.goal.unwrap_or(self.best))
    }

    fn print_order(&self, mut s: StateId) -> Vec<DirectedElement> {
        let mut out = Vec::new();
        while let Some(via) = self.states[s as usize].via {
            out.push(via);
            s = self.states[s as usize]
                .parent
                .expect("a state with `via` has a parent");
        }
        // Walking up from a PROGRESSION state gives the last printed first;
        // from a REGRESSION state, the last removed (= first printed) first.
        if self.config.direction == Direction::Progression {
            out.reverse();
        }
        out
    }

    fn successor_set(&self, job: &Job) -> PrintedSet {
        match self.config.direction {
            Direction::Progression => job.printed_before.with(job.element),
            Direction::Regression => job.printed_before.clone(),
        }
    }

    fn is_goal(&self, s: StateId) -> bool {
        let p = &self.states[s as usize].printed;
        match self.config.direction {
            Direction::Progression => p.len() == self.element_nodes.len(),
            Direction::Regression => p.is_empty(),
        }
    }

    /// r(P): elements still to plan.
    fn remaining(&self, s: StateId) -> u32 {
        let p = &self.states[s as usize].printed;
        match self.config.direction {
            Direction::Progression => (self.element_nodes.len() - p.len()) as u32,
            Direction::Regression => p.len() as u32,
        }
    }

    fn add_state(
        &mut self,
        printed: PrintedSet,
        parent: Option<StateId>,
        via: Option<DirectedElement>,
        depth: u32,
    ) -> StateId {
        let id = self.states.len() as StateId;
        self.visited.insert(printed.clone(), id);
        self.states.push(State {
            printed,
            parent,
            via,
            depth,
        });
        self.stats.states += 1;
        if depth as usize > self.stats.best_depth || self.states.len() == 1 {
            self.stats.best_depth = depth as usize;
            self.best = id;
        }
        id
    }

    /// Pushes ⟨s, e⟩ for every element that may come next under the
    /// connectivity rule: a directed element ⟨n, n'⟩ needs n grounded or printed.
    fn push_successors(&mut self, s: StateId) {
        let r = self.remaining(s);
        let printed = &self.states[s as usize].printed;
        self.node_degree.fill(0);
        for e in printed.iter() {
            for n in self.element_nodes[e] {
                self.node_degree[n] += 1;
            }
        }
        let mut candidates = Vec::new();
        match self.config.direction {
            Direction::Progression => {
                for (e, &[a, b]) in self.element_nodes.iter().enumerate() {
                    let touches = |n: usize| self.grounded[n] || self.node_degree[n] > 0;
                    if !printed.contains(e) && (touches(a) || touches(b)) {
                        candidates.push(e);
                    }
                }
            }
            Direction::Regression => {
                for e in printed.iter() {
                    let [a, b] = self.element_nodes[e];
                    // Without e, one of its ends must still be printed or grounded.
                    let touches = |n: usize| self.grounded[n] || self.node_degree[n] > 1;
                    if touches(a) || touches(b) {
                        candidates.push(e);
                    }
                }
            }
        }
        for e in candidates {
            self.open.push(0, r, self.priority[e], s, e);
            self.stats.pushed += 1;
        }
    }
}
