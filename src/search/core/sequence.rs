//! The greedy best-first search over printed sets, PROGRESSION and
//! REGRESSION (paper Alg. 2 and 4), as a sans-IO state machine: it hands out
//! one [`Job`] at a time (deferred evaluation) and takes back its
//! [`Outcome`]. It knows nothing of how or where jobs are evaluated.

use std::collections::HashMap;

use super::job::{Blocker, Direction, Extrusion, Failure, Job, Joints, Outcome, Task, TaskOutcome};
use super::open_list::{OpenList, SearchNode};
use super::stats::SearchStats;
use super::SearchCore;
use crate::problem::DirectedElement;
use crate::problem::Problem;
use crate::problem::{PrintedNodes, PrintedSet};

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
    /// Eager transits: the root state's robot configuration q0. The robot's
    /// configuration becomes part of every state and every job.
    pub root_robot_at: Option<Joints>,
    /// Every expansion runs FORWARDCHECK (PROGRESSION only).
    pub forward_check: bool,
    /// Learn nogoods from [`Outcome::Blocked`] and try a node they predict
    /// to fail after the rest of its state. It overrides h within a state,
    /// so it is for heuristics that are a preference, not a plan: with
    /// StiffPlan's stiffness-valid order, and with FORWARDCHECK, it sent
    /// `auto` on compas_fea_beam_tree(_simp) and tre_foil_knot_S1.5 into
    /// plateaus (4.7 → 14 s, 9.9 s and 33 s → time-outs at 60 s).
    pub nogood_order: bool,
}

impl SearchConfig {
    /// The stiffness-only search (no robot, no persistence of successes).
    pub fn stiffness_only(direction: Direction) -> Self {
        SearchConfig {
            direction,
            persist_successes: false,
            root_robot_at: None,
            forward_check: false,
            nogood_order: false,
        }
    }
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
    /// The expansion between the parent and this state.
    via: Option<Extrusion>,
    /// Elements placed so far (printed going forward, removed going backward).
    depth: u32,
    robot_at: Option<Joints>,
    /// Rejected (a lazy transit through it failed), or below a rejected state.
    dead: bool,
    /// Its nodes of the current round (their attempts less `credit`) in
    /// the open list or in flight.
    pending: u32,
    /// Its nodes that failed (or succeeded, persisting) this round, each
    /// with the attempt of its next try, held until the round ends: none
    /// of them could be expanded before the round's last node is anyway.
    parked: Vec<(usize, u32)>,
    /// Rounds its nodes were tried again in place of backtracking (see
    /// `stays`): the attempt of a node is its round plus this.
    credit: u32,
    /// Whether the state can still be a dead end that backtracking cannot
    /// get out of (see [`SequenceSearch::end_round`]).
    stays: bool,
}

/// PROGRESSION / REGRESSION over printed sets with the open-list key
/// ⟨i, r, h(e)⟩, deferred evaluation, persistence and a visited set.
#[derive(Debug)]
pub struct SequenceSearch {
    config: SearchConfig,
    element_nodes: Vec<[usize; 2]>,
    states: Vec<State>,
    visited: HashMap<PrintedSet, StateId>,
    /// Holds h(e), negated for REGRESSION (`OpenList::priority`).
    open: OpenList,
    in_flight: Option<(SearchNode, Job)>,
    last_depth: Option<u32>,
    status: SearchStatus,
    goal: Option<StateId>,
    best: StateId,
    stats: SearchStats,
    /// N_P of the printed set being expanded (scratch).
    printed_nodes: PrintedNodes,
    /// The last failure of each element, for messages.
    last_failure: HashMap<usize, Failure>,
    /// Per element, what its failed extrusions ran into and at which
    /// attempt, newest last (at most [`NOGOODS_PER_ELEMENT`]).
    /// Indexed by element: the candidates' test reads it for every element
    /// of every state, and a hash lookup each time cost the bridge's
    /// search seconds.
    nogoods: Vec<Vec<Nogood>>,
    /// FORWARDCHECK's dead ends ([`Outcome::DeadEnd`]), PROGRESSION only.
    dead_ends: Vec<DeadEnd>,
}

/// A FORWARDCHECK failure: in any state whose printed set holds every
/// element of `conflict`, not `element`, and the same ends of `element`
/// (`ends`, a mask over its two nodes), FORWARDCHECK fails for `element`
/// at attempts up to `attempt`: its look-ahead tries the same draws, and
/// each still meets a printed element (the refinement that follows the
/// draws depends on the state and might pass there: for it the record is
/// a prediction, kept because the draws dominate). Unlike [`Nogood`] it
/// is exact for the draws, so
/// the search skips the node as failed without evaluating it, and nodes in
/// the dead end are passed over in a row: the search jumps back to the
/// states that lack one of the conflict's elements.
#[derive(Clone, Debug)]
struct DeadEnd {
    element: usize,
    ends: u8,
    conflict: Vec<u32>,
    attempt: u32,
}

/// A failed SAMPLEEXTRUSION(e, P; i): with `blockers` printed, the same
/// samples fail the same way, and printed elements only add obstacles.
/// Seeds differ between states, so in another state whose printed set
/// holds `blockers` it predicts a failure at attempts up to i; it does not
/// prove one. The search neither prunes nor defers on it (starting such
/// nodes at attempt i + 1 sent it through every other attempt-0 node
/// first: on the duck, 18 k backtracks and a time-out): the node keeps its
/// attempt and is tried after the other nodes of its state and attempt.
///
/// It predicts the failure while the blockers gone from a state stopped at
/// most [`NOGOOD_SLACK`] of the branches, not only while all of them are
/// printed: the tool descent and the refinement meet many bars once each,
/// so on the duck (default robot) a bar blocked by its neighbours at a
/// crowded floor node carried 400–1200 branches over 20–60 elements, lost
/// one of them at almost every step of REGRESSION, and was tried again
/// and again, 100 times for one bar.
#[derive(Clone, Debug)]
struct Nogood {
    blockers: Vec<Blocker>,
    /// Branches a printed element stopped first, the element's own included.
    branches: u32,
    attempt: u32,
}

/// Nogoods kept per element: the newest, since REGRESSION's states shrink
/// and PROGRESSION's grow, so the newest are the nearest to where it stands.
const NOGOODS_PER_ELEMENT: usize = 8;

/// The share of a nogood's branches whose blockers may be gone while it
/// still predicts the failure. Duck, default robot, seeds 0–3 (with one
/// stay round): 0.01 → 8.5–11.2 s, 0.05 → 5.9–8.0 s, 0.2 → 6.0–9.8 s,
/// 0.5 → 7.2–11.0 s; all blockers printed (0) with no stay round 9.9–11.4 s.
const NOGOOD_SLACK: f64 = 0.05;

/// Rounds a state may run ahead of the rest of the open list when every
/// one of its elements is blocked (see [`SequenceSearch::end_round`]).
/// Duck, default robot, seeds 0–3: none 8.1–14.2 s (35–234 backtracks),
/// 1 round 5.9–8.0 s (0–44), unbounded 6.0–8.8 s (none).
const STAY_ROUNDS: u32 = 1;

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
        let root_robot_at = config.root_robot_at;
        let mut s = SequenceSearch {
            element_nodes: problem.elements.iter().map(|e| e.nodes).collect(),
            states: Vec::new(),
            visited: HashMap::new(),
            open: OpenList::with_priority(h.iter().map(|v| sign * v).collect()),
            in_flight: None,
            last_depth: None,
            status: SearchStatus::Running,
            goal: None,
            best: 0,
            stats: SearchStats::default(),
            printed_nodes: PrintedNodes::new(problem),
            last_failure: HashMap::new(),
            nogoods: vec![Vec::new(); m],
            dead_ends: Vec::new(),
            config,
        };
        let root = s.add_state(root_set, None, None, 0, root_robot_at);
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

    /// The goal state, once solved.
    pub fn goal(&self) -> Option<StateId> {
        self.goal
    }

    /// The deepest state reached (the goal once solved).
    pub fn best_state(&self) -> StateId {
        self.goal.unwrap_or(self.best)
    }

    /// The last failure recorded for `element`, if any.
    pub fn last_failure(&self, element: usize) -> Option<Failure> {
        self.last_failure.get(&element).copied()
    }

    /// The printed set of state `s`.
    pub fn printed(&self, s: StateId) -> &PrintedSet {
        &self.states[s as usize].printed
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
            if state.dead {
                continue;
            }
            let job = self.job_for(&node);
            let depth = state.depth;
            // Visited set: a successor state already reached is not evaluated again.
            if self.visited.contains_key(&self.successor_set(&job)) {
                self.stats.revisits += 1;
                self.states[node.state as usize].stays = false;
                self.node_done(node.state);
                continue;
            }
            if let Some(x) = self.dead_end(&job) {
                // FORWARDCHECK would fail: as if it had, without evaluating.
                self.stats.dead_end_skips += 1;
                self.last_failure
                    .insert(node.element, Failure::ForwardCheck { element: x });
                self.requeue(&node);
                self.node_done(node.state);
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

    fn job_for(&self, node: &SearchNode) -> Job {
        let state = &self.states[node.state as usize];
        let printed_before = match self.config.direction {
            Direction::Progression => state.printed.clone(),
            Direction::Regression => state.printed.without(node.element),
        };
        Job {
            element: node.element,
            attempt: node.key.attempts + state.credit,
            direction: self.config.direction,
            printed_before,
            robot_at: state.robot_at,
            forward_check: self.config.forward_check,
        }
    }

    /// Applies the outcome of the job last returned by [`next_job`](Self::next_job).
    pub fn complete(&mut self, outcome: Outcome) {
        let Some((node, job)) = self.in_flight.take() else {
            return;
        };
        let s = node.state;
        if !matches!(outcome, Outcome::Blocked(_)) {
            self.states[s as usize].stays = false;
        }
        self.apply(node, job, outcome);
        self.node_done(s);
    }

    fn apply(&mut self, node: SearchNode, job: Job, outcome: Outcome) {
        self.stats.evaluated += 1;
        let requeue = |s: &mut Self| s.requeue(&node);
        match outcome {
            Outcome::Extruded(extrusion) => {
                self.stats.successes += 1;
                let set = self.successor_set(&job);
                if self.visited.contains_key(&set) {
                    self.stats.revisits += 1;
                } else {
                    let depth = self.states[node.state as usize].depth + 1;
                    let robot_at = self.config.root_robot_at.and_then(|_| {
                        let t = extrusion.trajectory.as_ref()?;
                        Some(Joints(match self.config.direction {
                            Direction::Progression => *t.last(),
                            Direction::Regression => *t.first(),
                        }))
                    });
                    let id =
                        self.add_state(set, Some(node.state), Some(extrusion), depth, robot_at);
                    if self.is_goal(id) {
                        self.goal = Some(id);
                        self.status = SearchStatus::Solved;
                        if self.config.persist_successes {
                            requeue(self);
                        }
                        return;
                    }
                    self.push_successors(id);
                }
                if self.config.persist_successes {
                    requeue(self);
                }
            }
            Outcome::Pruned(f) => {
                self.stats.pruned += 1;
                self.stats.count_failure(f);
                self.last_failure.insert(job.element, f);
            }
            Outcome::Failed(f) => {
                self.stats.failed += 1;
                self.stats.count_failure(f);
                self.last_failure.insert(job.element, f);
                requeue(self);
            }
            Outcome::DeadEnd { element, conflict } => {
                let x = element as usize;
                let f = Failure::ForwardCheck { element: x };
                self.stats.failed += 1;
                self.stats.count_failure(f);
                self.last_failure.insert(job.element, f);
                let ends = self.printed_nodes.ends_in(x, &job.checked_set());
                match self
                    .dead_ends
                    .iter_mut()
                    .find(|d| d.element == x && d.ends == ends && d.conflict == conflict)
                {
                    Some(d) => d.attempt = d.attempt.max(job.attempt),
                    None => self.dead_ends.push(DeadEnd {
                        element: x,
                        ends,
                        conflict,
                        attempt: job.attempt,
                    }),
                }
                requeue(self);
            }
            Outcome::Blocked(mut blockers) => {
                let f = Failure::NoExtrusion;
                self.stats.failed += 1;
                self.stats.count_failure(f);
                self.last_failure.insert(job.element, f);
                // The element itself is an obstacle of its own retreat, in every state.
                let branches = blockers.iter().map(|b| b.branches).sum();
                blockers.retain(|b| b.element as usize != job.element);
                if !self.config.nogood_order {
                    requeue(self);
                    return;
                }
                let list = &mut self.nogoods[job.element];
                list.retain(|n| n.blockers != blockers);
                if list.len() == NOGOODS_PER_ELEMENT {
                    list.remove(0);
                }
                list.push(Nogood {
                    blockers,
                    branches,
                    attempt: job.attempt,
                });
                requeue(self);
            }
        }
    }

    /// The element a recorded dead end says FORWARDCHECK fails for in `job`, if any.
    fn dead_end(&self, job: &Job) -> Option<usize> {
        if !job.forward_check || self.dead_ends.is_empty() {
            return None;
        }
        let after = job.checked_set();
        self.dead_ends
            .iter()
            .find(|d| {
                d.attempt >= job.attempt
                    && !after.contains(d.element)
                    && d.conflict.iter().all(|&y| after.contains(y as usize))
                    && self.printed_nodes.ends_in(d.element, &after) == d.ends
            })
            .map(|d| d.element)
    }

    /// Holds `node` for its next attempt (persistence) until its state's round ends.
    fn requeue(&mut self, node: &SearchNode) {
        let st = &mut self.states[node.state as usize];
        st.parked
            .push((node.element, node.key.attempts + st.credit + 1));
    }

    /// One node of state `s` at its round was expanded or passed over.
    fn node_done(&mut self, s: StateId) {
        let st = &mut self.states[s as usize];
        st.pending -= 1;
        if st.pending == 0 {
            self.end_round(s);
        }
    }

    /// The round of state `s` is over: its held nodes go back into the
    /// open list at their next attempt. Normally that is the next round,
    /// behind every node of this round elsewhere, the parents' included
    /// (persistence). But a REGRESSION state that is a dead end only for
    /// collisions (every printed element was a candidate, none succeeded,
    /// and each failed because SAMPLEEXTRUSION was blocked) is tried again
    /// first, at the next attempt, for up to [`STAY_ROUNDS`] rounds, before
    /// the search backtracks. Printed elements only add obstacles, and
    /// every plan removes one of these elements first from a state above
    /// this one, so from more obstacles: where an element's ends are both
    /// printed here, no state above is easier for it, and were all its
    /// failures exact no plan would exist. An element with one end printed
    /// here could be extruded from its other end above, so the rounds
    /// ahead are bounded: persistence still reaches every node. On the
    /// duck with the default robot, the floor nodes where six bars meet
    /// left 24 such bars; backtracking from them tried the parents'
    /// nodes, the same bars again, state after state.
    fn end_round(&mut self, s: StateId) {
        let st = &mut self.states[s as usize];
        let parked = std::mem::take(&mut st.parked);
        let Some(&(_, attempt)) = parked.first() else {
            return;
        };
        if st.stays && st.credit < STAY_ROUNDS {
            st.credit += 1;
            self.stats.stays += 1;
        }
        let round = attempt - st.credit;
        st.pending = parked.len() as u32;
        let r = self.remaining(s);
        for (e, attempt) in parked {
            debug_assert_eq!(attempt - self.states[s as usize].credit, round);
            let doubtful = self.behind(e, &self.states[s as usize].printed, attempt);
            self.open
                .push(round, r, doubtful, self.open.priority(e), s, e);
            self.stats.pushed += 1;
        }
    }

    /// Whether node ⟨state, e⟩ at `attempt` goes behind the other nodes of
    /// its state and attempt: a nogood predicts it fails.
    fn behind(&self, e: usize, state: &PrintedSet, attempt: u32) -> bool {
        !self.nogoods[e].is_empty() && self.first_attempt(e, state) > attempt
    }

    /// One past the latest attempt at which e failed with its blockers
    /// printed in `state`, up to [`NOGOOD_SLACK`] of its branches (0 when
    /// none did): node ⟨state, e⟩ at a lower attempt is predicted to fail.
    /// Blockers never hold e itself, so REGRESSION's printed-before set
    /// (`state` without e) holds them iff `state` does.
    fn first_attempt(&self, e: usize, state: &PrintedSet) -> u32 {
        self.nogoods[e]
            .iter()
            .filter(|n| {
                let gone: u32 = (n.blockers.iter())
                    .filter(|b| !state.contains(b.element as usize))
                    .map(|b| b.branches)
                    .sum();
                gone as f64 <= NOGOOD_SLACK * n.branches as f64
            })
            .map(|n| n.attempt + 1)
            .max()
            .unwrap_or(0)
    }

    /// Rejects state `s` and everything below it (a lazy transit through it
    /// failed): their open-list entries are skipped and their printed sets
    /// may be reached again. The search resumes if it was solved.
    pub fn reject(&mut self, s: StateId) {
        self.stats.rejected += 1;
        self.states[s as usize].dead = true;
        // Children are created after their parents: one forward pass marks the subtree.
        for i in (s as usize + 1)..self.states.len() {
            if let Some(p) = self.states[i].parent {
                if self.states[p as usize].dead {
                    self.states[i].dead = true;
                }
            }
        }
        for st in self.states.iter().filter(|st| st.dead) {
            self.visited.remove(&st.printed);
        }
        if self.goal.is_some_and(|g| self.states[g as usize].dead) {
            self.goal = None;
            self.status = SearchStatus::Running;
        }
        if self.states[self.best as usize].dead {
            let mut best = 0;
            for (i, st) in self.states.iter().enumerate() {
                if !st.dead && st.depth > self.states[best].depth {
                    best = i;
                }
            }
            self.best = best as StateId;
        }
        if self.status == SearchStatus::Exhausted {
            self.status = SearchStatus::Running;
        }
    }

    /// The state `s` was expanded from (`None` for the root).
    pub fn parent(&self, s: StateId) -> Option<StateId> {
        self.states[s as usize].parent
    }

    /// The states from the root to `s`, root first.
    pub fn path_to(&self, mut s: StateId) -> Vec<StateId> {
        let mut out = vec![s];
        while let Some(p) = self.states[s as usize].parent {
            out.push(p);
            s = p;
        }
        out.reverse();
        out
    }

    /// The expansion that created state `s` (`None` for the root).
    pub fn via(&self, s: StateId) -> Option<&Extrusion> {
        self.states[s as usize].via.as_ref()
    }

    /// The solution in print order, if solved.
    pub fn solution(&self) -> Option<Vec<DirectedElement>> {
        self.goal.map(|g| self.print_order(g))
    }

    /// The deepest state's elements in print order: a prefix of a sequence
    /// for PROGRESSION, a suffix for REGRESSION.
    pub fn best_partial(&self) -> Vec<DirectedElement> {
        self.print_order(self.best_state())
    }

    /// The expansions leading to `s`, in print order (with the state each created).
    pub fn expansions_in_print_order(&self, s: StateId) -> Vec<(StateId, &Extrusion)> {
        let mut out: Vec<(StateId, &Extrusion)> = self
            .path_to(s)
            .into_iter()
            .filter_map(|id| self.via(id).map(|x| (id, x)))
            .collect();
        // The root-first path is print order going forward; going backward the
        // first removal is the last print.
        if self.config.direction == Direction::Regression {
            out.reverse();
        }
        out
    }

    fn print_order(&self, s: StateId) -> Vec<DirectedElement> {
        self.expansions_in_print_order(s)
            .into_iter()
            .map(|(_, x)| x.directed)
            .collect()
    }

    fn successor_set(&self, job: &Job) -> PrintedSet {
        match self.config.direction {
            Direction::Progression => job.printed_before.with(job.element),
            Direction::Regression => job.printed_before.clone(),
        }
    }

    fn set_is_goal(&self, p: &PrintedSet) -> bool {
        match self.config.direction {
            Direction::Progression => p.len() == self.element_nodes.len(),
            Direction::Regression => p.is_empty(),
        }
    }

    fn is_goal(&self, s: StateId) -> bool {
        self.set_is_goal(&self.states[s as usize].printed)
    }

    fn remaining_of(&self, p: &PrintedSet) -> u32 {
        match self.config.direction {
            Direction::Progression => (self.element_nodes.len() - p.len()) as u32,
            Direction::Regression => p.len() as u32,
        }
    }

    /// r(P): elements still to plan.
    fn remaining(&self, s: StateId) -> u32 {
        self.remaining_of(&self.states[s as usize].printed)
    }

    fn add_state(
        &mut self,
        printed: PrintedSet,
        parent: Option<StateId>,
        via: Option<Extrusion>,
        depth: u32,
        robot_at: Option<Joints>,
    ) -> StateId {
        let id = self.states.len() as StateId;
        self.visited.insert(printed.clone(), id);
        self.states.push(State {
            printed,
            parent,
            via,
            depth,
            robot_at,
            dead: false,
            pending: 0,
            parked: Vec::new(),
            credit: 0,
            stays: false,
        });
        self.stats.states += 1;
        if depth as usize > self.stats.best_depth || self.states.len() == 1 {
            self.stats.best_depth = depth as usize;
            self.best = id;
        }
        id
    }

    /// Elements that may come next from `printed` under the connectivity
    /// rule: a directed element ⟨n, n'⟩ needs n grounded or printed.
    fn candidates(&mut self, printed: &PrintedSet) -> Vec<usize> {
        self.printed_nodes.set(printed);
        let mut candidates = Vec::new();
        match self.config.direction {
            Direction::Progression => {
                for (e, &[a, b]) in self.element_nodes.iter().enumerate() {
                    let touches = |n: usize| self.printed_nodes.contains(n);
                    if !printed.contains(e) && (touches(a) || touches(b)) {
                        candidates.push(e);
                    }
                }
            }
            Direction::Regression => {
                for e in printed.iter() {
                    let [a, b] = self.element_nodes[e];
                    // Without e, one of its ends must still be printed or grounded.
                    let touches = |n: usize| self.printed_nodes.contains_without_one(n);
                    if touches(a) || touches(b) {
                        candidates.push(e);
                    }
                }
            }
        }
        candidates
    }

    /// The successor of `printed` its batch pops first: the least
    /// (doubtful, h, element) among [`Self::candidates`]. Scans the open
    /// list's element order and stops at the first candidate no nogood
    /// predicts to fail, instead of testing every element: the chain of
    /// predictions asks this for several sets per outcome, and on the
    /// 6427-bar bridge the full test took the search's thread seconds
    /// that the evaluators then waited for.
    fn best_candidate(&self, printed: &PrintedSet) -> Option<(bool, f64, usize)> {
        // The open list is built with every element's priority (`new`).
        debug_assert_eq!(self.open.element_order().len(), self.element_nodes.len());
        let mut first_doubtful = None;
        for &e in self.open.element_order() {
            let e = e as usize;
            if !self.is_candidate(e, printed) {
                continue;
            }
            if !self.behind(e, printed, 0) {
                return Some((false, self.open.priority(e), e));
            }
            first_doubtful.get_or_insert((true, self.open.priority(e), e));
        }
        first_doubtful
    }

    /// Whether `e` is one of [`Self::candidates`] of `printed`, without recounting N_P.
    fn is_candidate(&self, e: usize, printed: &PrintedSet) -> bool {
        let [a, b] = self.element_nodes[e];
        let nodes = &self.printed_nodes;
        match self.config.direction {
            Direction::Progression => {
                !printed.contains(e) && (nodes.in_set(a, printed) || nodes.in_set(b, printed))
            }
            Direction::Regression => {
                printed.contains(e)
                    && (nodes.in_set_without(a, printed, e) || nodes.in_set_without(b, printed, e))
            }
        }
    }

    fn push_successors(&mut self, s: StateId) {
        let r = self.remaining(s);
        let printed = self.states[s as usize].printed.clone();
        let successors: Vec<(usize, bool)> = self
            .candidates(&printed)
            .into_iter()
            .map(|e| (e, self.behind(e, &printed, 0)))
            .collect();
        self.stats.deferred += successors.iter().filter(|&&(_, d)| d).count() as u64;
        self.stats.pushed += successors.len() as u64;
        let st = &mut self.states[s as usize];
        st.pending = successors.len() as u32;
        st.stays =
            self.config.direction == Direction::Regression && successors.len() == printed.len();
        self.open.push_successors(r, s, &successors);
    }

    /// Jobs the search is likely to ask for after the one in flight, most
    /// likely first (DESIGN.md "The search is written once"): the predicted
    /// greedy chain below it (assuming each step succeeds) interleaved with
    /// the next open-list entries (needed when it fails), the likelier
    /// first by the search's success rate so far. `known` gives the
    /// outcomes already evaluated: a known failure ends the chain, a known
    /// success supplies the robot configuration eager transits need.
    pub fn predict(&mut self, known: &dyn Fn(&Job) -> Option<Outcome>, limit: usize) -> Vec<Job> {
        let Some((node, job)) = self.in_flight.clone() else {
            return Vec::new();
        };
        let failed_before = !self.nogoods[job.element].is_empty();
        let chain = self.predict_chain(&node, job, known, limit);
        let siblings: Vec<Job> = self
            .open
            .peek_sorted(limit)
            .iter()
            .filter(|n| !self.states[n.state as usize].dead)
            .map(|n| self.job_for(n))
            .filter(|j| !self.visited.contains_key(&self.successor_set(j)))
            .filter(|j| self.dead_end(j).is_none())
            .collect();
        // Most likely first: while more evaluations have failed than
        // succeeded, the open list's next entry is what the search asks for
        // after the one in flight more often than the chain below it is
        // (REGRESSION on the duck: about 3 in 4 fail).
        //
        // The same holds for an element that failed before, in whatever
        // state: REGRESSION on the duck retried the six bars of one crowded
        // floor node at attempt 0 in state after state (their nogoods
        // lapsing as neighbours went), and 86 % of such retries failed.
        let failures_first = 2 * self.stats.successes < self.stats.evaluated || failed_before;
        let mut out = Vec::with_capacity(limit);
        let (mut c, mut s) = (chain.into_iter(), siblings.into_iter());
        while out.len() < limit {
            let (a, b) = (c.next(), s.next());
            if a.is_none() && b.is_none() {
                break;
            }
            if failures_first {
                out.extend(b.into_iter().chain(a));
            } else {
                out.extend(a.into_iter().chain(b));
            }
        }
        out.truncate(limit);
        out
    }

    fn predict_chain(
        &mut self,
        node: &SearchNode,
        mut job: Job,
        known: &dyn Fn(&Job) -> Option<Outcome>,
        limit: usize,
    ) -> Vec<Job> {
        let mut chain = Vec::new();
        let mut remaining = self.remaining(node.state);
        let open_top = self.open.peek().map(|n| n.key);
        while chain.len() < limit {
            let robot_at = match known(&job) {
                Some(Outcome::Extruded(x)) => match (self.config.root_robot_at, &x.trajectory) {
                    (Some(_), Some(t)) => Some(Joints(match self.config.direction {
                        Direction::Progression => *t.last(),
                        Direction::Regression => *t.first(),
                    })),
                    _ => None,
                },
                Some(_) => break,
                // Eager transits need the configuration the unknown outcome will give.
                None if self.config.root_robot_at.is_some() => break,
                None => None,
            };
            let set = self.successor_set(&job);
            if self.set_is_goal(&set) || self.visited.contains_key(&set) {
                break;
            }
            remaining -= 1;
            let Some((doubtful, h, e)) = self.best_candidate(&set) else {
                break;
            };
            // An existing entry with a lower key would be expanded first.
            if let Some(k) = open_top {
                let lower = (k.attempts, k.remaining, k.doubtful)
                    .cmp(&(0, remaining, doubtful))
                    .then(k.h.total_cmp(&h))
                    .then((k.element as usize).cmp(&e))
                    .is_lt();
                if lower {
                    break;
                }
            }
            let printed_before = match self.config.direction {
                Direction::Progression => set,
                Direction::Regression => set.without(e),
            };
            job = Job {
                element: e,
                attempt: 0,
                direction: self.config.direction,
                printed_before,
                robot_at,
                forward_check: self.config.forward_check,
            };
            chain.push(job.clone());
        }
        chain
    }
}

impl SearchCore for SequenceSearch {
    fn next_task(&mut self) -> Option<Task> {
        self.next_job().map(Task::Expand)
    }

    fn complete_task(&mut self, outcome: TaskOutcome) {
        match outcome {
            TaskOutcome::Expand(o) => self.complete(o),
            TaskOutcome::Transit(_) => debug_assert!(false, "a sequence search plans no transits"),
        }
    }

    fn predict_tasks(
        &mut self,
        known: &dyn Fn(&Task) -> Option<TaskOutcome>,
        limit: usize,
    ) -> Vec<Task> {
        let known = |j: &super::Job| match known(&Task::Expand(j.clone())) {
            Some(TaskOutcome::Expand(o)) => Some(o),
            _ => None,
        };
        self.predict(&known, limit)
            .into_iter()
            .map(Task::Expand)
            .collect()
    }

    fn status(&self) -> SearchStatus {
        SequenceSearch::status(self)
    }

    fn evaluated(&self) -> u64 {
        self.stats().evaluated
    }
}
