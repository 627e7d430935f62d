//! A portfolio of searches that take turns (deterministic restarts without
//! forgetting): each member is a complete [`PlanSearch`] with its own
//! algorithm and heuristic. A member keeps the turn while it makes
//! progress; once it has gone its allowance of evaluations without placing
//! more bars than before (a plateau: a dead end it is re-trying), it hands
//! over to the next. Allowances double every round, so every member gets a
//! growing share. Members pause and resume where they stopped. Turns are
//! counted in consumed outcomes, never in time, so the plan does not depend
//! on the executor or worker count. A member that makes steady progress
//! keeps the turn to the end: its plan is the one it would find alone.
//! Sans-IO like the searches it holds.

use super::job::{Task, TaskOutcome};
use super::sequence::SearchStatus;
use super::transits::PlanSearch;
use super::SearchCore;

/// A member's allowance per turn in round 0 (doubled every round).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Allowance {
    /// Evaluations in a row without a deeper state than the member's best.
    pub plateau: u64,
}

impl Allowance {
    /// A turn that never ends (a portfolio of one).
    pub const UNLIMITED: Allowance = Allowance { plateau: u64::MAX };
}

/// One search of the portfolio, created when its first turn comes (a
/// StiffPlan member computes its heuristic then, not up front).
pub struct Member<'a> {
    /// What it is, e.g. `regression/euclidean`.
    pub label: String,
    pub allowance: Allowance,
    make: Option<Box<dyn FnOnce() -> Option<PlanSearch> + 'a>>,
    search: Option<PlanSearch>,
    /// It cannot run: its heuristic could not be built.
    unavailable: bool,
    /// Its evaluations when its best depth last grew, and that depth.
    improved_at: (u64, usize),
}

impl<'a> Member<'a> {
    pub fn new(
        label: impl Into<String>,
        allowance: Allowance,
        make: impl FnOnce() -> Option<PlanSearch> + 'a,
    ) -> Self {
        Member {
            label: label.into(),
            allowance,
            make: Some(Box::new(make)),
            search: None,
            unavailable: false,
            improved_at: (0, 0),
        }
    }

    /// A member whose search already exists.
    pub fn ready(label: impl Into<String>, allowance: Allowance, search: PlanSearch) -> Self {
        Member {
            label: label.into(),
            allowance,
            make: None,
            search: Some(search),
            unavailable: false,
            improved_at: (0, 0),
        }
    }

    pub fn search(&self) -> Option<&PlanSearch> {
        self.search.as_ref()
    }

    fn finished(&self) -> bool {
        self.unavailable
            || self
                .search
                .as_ref()
                .is_some_and(|s| s.status() == SearchStatus::Exhausted)
    }
}

/// Counters of the portfolio itself.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct PortfolioStats {
    /// Turns taken (the first included).
    pub turns: u64,
    /// Rounds completed (every member had a turn).
    pub rounds: u32,
    /// The longest plateau any member went through (evaluations).
    pub longest_plateau: u64,
}

/// Members in turns; see the module documentation.
pub struct PortfolioSearch<'a> {
    members: Vec<Member<'a>>,
    current: usize,
    round: u32,
    stats: PortfolioStats,
}

impl<'a> PortfolioSearch<'a> {
    /// The first member takes the first turn.
    pub fn new(members: Vec<Member<'a>>) -> Self {
        assert!(!members.is_empty(), "a portfolio needs a member");
        let mut p = PortfolioSearch {
            members,
            current: 0,
            round: 0,
            stats: PortfolioStats::default(),
        };
        p.begin_turn();
        p
    }

    pub fn members(&self) -> &[Member<'a>] {
        &self.members
    }

    pub fn stats(&self) -> &PortfolioStats {
        &self.stats
    }

    /// The member whose turn it is (the solver, once solved).
    pub fn current(&self) -> &Member<'a> {
        &self.members[self.current]
    }

    /// The member that got deepest (the one to report on a failure).
    pub fn deepest(&self) -> &Member<'a> {
        let depth = |m: &Member| m.search.as_ref().map(|s| s.inner().stats().best_depth);
        let mut best = &self.members[self.current];
        for m in self.members.iter().rev() {
            // The first member among equals: the one asked for.
            if depth(m) >= depth(best) {
                best = m;
            }
        }
        best
    }

    /// Creates the current member if needed; skips members that cannot run.
    fn begin_turn(&mut self) {
        for _ in 0..self.members.len() {
            let m = &mut self.members[self.current];
            if m.search.is_none() && !m.unavailable {
                match m.make.take().and_then(|make| make()) {
                    Some(s) => m.search = Some(s),
                    None => m.unavailable = true,
                }
            }
            if !m.finished() {
                self.stats.turns += 1;
                let s = m.search.as_ref().expect("created");
                // A plateau is counted within the turn.
                m.improved_at = (s.evaluated(), s.inner().stats().best_depth);
                return;
            }
            self.advance();
        }
    }

    fn advance(&mut self) {
        self.current += 1;
        if self.current == self.members.len() {
            self.current = 0;
            self.round += 1;
            self.stats.rounds += 1;
        }
    }

    /// Whether the current member has used its turn.
    fn turn_over(&self) -> bool {
        let m = &self.members[self.current];
        let Some(s) = &m.search else { return true };
        match s.status() {
            SearchStatus::Solved => return false,
            SearchStatus::Exhausted => return true,
            SearchStatus::Running => {}
        }
        // A member planning the transits of a found sequence finishes them.
        if s.transit_progress().is_some() {
            return false;
        }
        let scale = 1u64 << self.round.min(40);
        s.evaluated() - m.improved_at.0 >= m.allowance.plateau.saturating_mul(scale)
    }

    /// Tracks the current member's plateau.
    fn after_outcome(&mut self) {
        let m = &mut self.members[self.current];
        let Some(s) = &m.search else { return };
        let (evaluated, depth) = (s.evaluated(), s.inner().stats().best_depth);
        if depth > m.improved_at.1 {
            m.improved_at = (evaluated, depth);
        }
        let plateau = evaluated - m.improved_at.0;
        self.stats.longest_plateau = self.stats.longest_plateau.max(plateau);
    }

    fn all_finished(&self) -> bool {
        self.members.iter().all(Member::finished)
    }

    fn search_mut(&mut self) -> Option<&mut PlanSearch> {
        self.members[self.current].search.as_mut()
    }
}

impl SearchCore for PortfolioSearch<'_> {
    fn next_task(&mut self) -> Option<Task> {
        // A member may find its open list empty only when asked for a task.
        while !self.all_finished() {
            let s = self.search_mut()?;
            if let Some(t) = s.next_task() {
                return Some(t);
            }
            if s.status() == SearchStatus::Solved {
                return None;
            }
            self.advance();
            self.begin_turn();
        }
        None
    }

    fn complete_task(&mut self, outcome: TaskOutcome) {
        let Some(s) = self.search_mut() else { return };
        s.complete_task(outcome);
        self.after_outcome();
        if self.turn_over() && !self.all_finished() {
            self.advance();
            self.begin_turn();
        }
    }

    fn predict_tasks(
        &mut self,
        known: &dyn Fn(&Task) -> Option<TaskOutcome>,
        limit: usize,
    ) -> Vec<Task> {
        match self.search_mut() {
            Some(s) => s.predict_tasks(known, limit),
            None => Vec::new(),
        }
    }

    fn status(&self) -> SearchStatus {
        if self.all_finished() {
            return SearchStatus::Exhausted;
        }
        match &self.members[self.current].search {
            Some(s) if s.status() == SearchStatus::Solved => SearchStatus::Solved,
            _ => SearchStatus::Running,
        }
    }

    fn evaluated(&self) -> u64 {
        self.members
            .iter()
            .filter_map(|m| m.search.as_ref())
            .map(|s| s.evaluated())
            .sum()
    }
}
