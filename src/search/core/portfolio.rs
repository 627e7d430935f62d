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

use super::job::Direction;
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
    plateau_check: Option<PlateauCheck<'a>>,
    /// The plateau check said no plan exists: the search is over.
    stopped: bool,
}

/// Asked, with the member, each time a REGRESSION member ends a turn on a
/// plateau: `true` ends the whole search (it proved that no plan exists).
/// The moments are set by consumed outcomes alone, so the plan, where there
/// is one, does not depend on the executor.
pub type PlateauCheck<'a> = Box<dyn FnMut(&PlanSearch) -> bool + 'a>;

impl<'a> PortfolioSearch<'a> {
    /// The first member takes the first turn.
    pub fn new(members: Vec<Member<'a>>) -> Self {
        assert!(!members.is_empty(), "a portfolio needs a member");
        let mut p = PortfolioSearch {
            members,
            current: 0,
            round: 0,
            stats: PortfolioStats::default(),
            plateau_check: None,
            stopped: false,
        };
        p.begin_turn();
        p
    }

    /// With `check` asked at every REGRESSION plateau (see [`PlateauCheck`]).
    pub fn with_plateau_check(mut self, check: PlateauCheck<'a>) -> Self {
        self.plateau_check = Some(check);
        self
    }

    /// Whether the plateau check ended the search.
    pub fn stopped_by_check(&self) -> bool {
        self.stopped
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
        while !self.stopped && !self.all_finished() {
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
        if self.stopped {
            return;
        }
        let Some(s) = self.search_mut() else { return };
        s.complete_task(outcome);
        self.after_outcome();
        if self.turn_over() && !self.all_finished() {
            let s = self.members[self.current].search.as_ref();
            if let Some(s) = s.filter(|s| {
                s.inner().config().direction == Direction::Regression
                    && s.status() == SearchStatus::Running
            }) {
                if self.plateau_check.as_mut().is_some_and(|check| check(s)) {
                    self.stopped = true;
                    return;
                }
            }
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
        if self.stopped || self.all_finished() {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::generate::lattice_tower;
    use crate::search::core::job::{Direction, Failure, Outcome};
    use crate::search::core::{SearchConfig, SequenceSearch, TransitMode};

    fn member(direction: Direction, plateau: u64) -> Member<'static> {
        let problem = lattice_tower(2, 60.0, 40.0);
        let h = vec![0.0; problem.elements.len()];
        let config = SearchConfig::stiffness_only(direction);
        let search = PlanSearch::new(
            SequenceSearch::new(&problem, &h, config),
            TransitMode::Lazy,
            [0.0; 6],
        );
        Member::ready(format!("{direction}"), Allowance { plateau }, search)
    }

    fn direction_of(t: &Task) -> Direction {
        match t {
            Task::Expand(j) => j.direction,
            Task::Transit(_) => panic!("no transits here"),
        }
    }

    /// Every expansion fails (a member in a dead end): turns pass after the
    /// allowance, come back, and the allowance doubles every round.
    #[test]
    fn a_stuck_member_hands_over_and_allowances_double() {
        let mut p = PortfolioSearch::new(vec![
            member(Direction::Regression, 3),
            member(Direction::Progression, 2),
        ]);
        let mut seen = Vec::new();
        for _ in 0..20 {
            let t = p.next_task().expect("persistence never runs dry");
            seen.push(direction_of(&t));
            p.complete_task(TaskOutcome::Expand(Outcome::Failed(Failure::NoExtrusion)));
        }
        use Direction::{Progression as P, Regression as R};
        let want = [
            [R, R, R].as_slice(),
            &[P, P],
            &[R, R, R, R, R, R],
            &[P, P, P, P],
            &[R, R, R, R, R],
        ]
        .concat();
        assert_eq!(seen, want);
        assert_eq!(p.stats().rounds, 2);
        assert_eq!(p.stats().turns, 5);
        assert_eq!(p.evaluated(), 20);
    }

    /// A member that keeps placing bars keeps the turn: its plan is its own.
    #[test]
    fn a_member_making_progress_keeps_the_turn() {
        let mut p = PortfolioSearch::new(vec![
            member(Direction::Progression, 1),
            member(Direction::Regression, 1),
        ]);
        // Each success is a deeper state: even an allowance of 1 is never used up.
        for k in 0..10 {
            let t = p.next_task().expect("running");
            assert_eq!(direction_of(&t), Direction::Progression, "task {k}");
            let Task::Expand(job) = t else { unreachable!() };
            let directed = crate::problem::DirectedElement {
                element: job.element,
                from: 0,
                to: 0,
            };
            p.complete_task(TaskOutcome::Expand(Outcome::Extruded(
                crate::search::core::Extrusion {
                    directed,
                    trajectory: None,
                    transit: None,
                    final_transit: None,
                },
            )));
        }
        assert_eq!(p.current().label, "progression");
        assert_eq!(
            p.members()[0].search().unwrap().inner().stats().best_depth,
            10
        );
        assert!(p.members()[1].search().unwrap().evaluated() == 0);
        assert_eq!(p.stats().turns, 1);
    }
}
