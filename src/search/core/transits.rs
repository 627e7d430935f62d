//! The full planner's search: PROGRESSION / REGRESSION over printed sets
//! with robot outcomes, and, for lazy transits (the reference's default),
//! the phase after the sequence and extrusions are fixed in which every
//! transit is planned. A transit that cannot be found sends the search back:
//! the state whose extrusion made it necessary is rejected and the search
//! resumes. Sans-IO like the sequence search it wraps.

use std::sync::Arc;

use super::job::{Direction, Extrusion, Joints, Task, TaskOutcome, TransitJob};
use super::sequence::{SearchStatus, SequenceSearch, StateId};
use super::SearchCore;
use crate::motion::{Motion, MotionKind};
use crate::problem::PrintedSet;
use crate::robot::Configuration;

/// When transits are planned.
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    serde::Serialize,
    strum::Display,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
)]
#[serde(rename_all = "snake_case")]
#[strum(serialize_all = "snake_case", ascii_case_insensitive)]
pub enum TransitMode {
    /// After the sequence is found (each a separate task, all independent).
    Lazy,
    /// During the search, inside each expansion (paper Alg. 2 l. 12, Alg. 4 l. 10).
    Eager,
}

/// Counters of the lazy transit phase.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct TransitPhaseStats {
    /// Transit tasks consumed (every attempt counts).
    pub transit_tasks: u64,
    /// Of those, failed attempts.
    pub transit_failures: u64,
    /// Times the whole sequence was rejected because a transit could not be found.
    pub rejections: u64,
}

/// One transit between consecutive extrusions of a found sequence.
#[derive(Clone, Debug)]
struct Leg {
    start: Joints,
    goal: Joints,
    printed: PrintedSet,
    /// The state rejected if this transit cannot be found: of the two
    /// extrusions it connects, the one the search decided last.
    blame: StateId,
}

#[derive(Clone, Debug)]
enum Phase {
    Search,
    Transits {
        legs: Vec<Leg>,
        next: usize,
        attempt: u32,
        paths: Vec<Arc<Vec<Configuration>>>,
    },
    Done {
        paths: Vec<Arc<Vec<Configuration>>>,
    },
}

/// The search of `filament plan`.
#[derive(Debug)]
pub struct PlanSearch {
    inner: SequenceSearch,
    mode: TransitMode,
    initial: Configuration,
    /// Attempts (growing budgets) a lazy transit gets before the sequence is rejected.
    pub max_transit_attempts: u32,
    phase: Phase,
    stats: TransitPhaseStats,
    /// Lazy REGRESSION: the states, root first, of the deepest path whose
    /// transit legs were already evaluated by speculation (see
    /// [`Self::speculative_legs`]).
    legs_known: Vec<StateId>,
    /// The path (root first) to the deepest state, as speculation last
    /// saw it: kept so that a search going deeper extends it by a state
    /// instead of walking it again from the root at every prediction.
    deepest_path: Vec<StateId>,
}

/// How many expansions behind the deepest state speculation plans lazy
/// transits: the decisions nearest the frontier are the ones a backtrack
/// undoes.
const LEG_SPECULATION_LAG: usize = 4;

impl PlanSearch {
    /// `inner` must have been configured with `root_robot_at = Some(q0)`
    /// exactly when `mode` is eager.
    pub fn new(inner: SequenceSearch, mode: TransitMode, initial: Configuration) -> Self {
        debug_assert_eq!(
            inner.config().root_robot_at.is_some(),
            mode == TransitMode::Eager
        );
        PlanSearch {
            inner,
            mode,
            initial,
            max_transit_attempts: 3,
            phase: Phase::Search,
            stats: TransitPhaseStats::default(),
            legs_known: Vec::new(),
            deepest_path: Vec::new(),
        }
    }

    pub fn inner(&self) -> &SequenceSearch {
        &self.inner
    }

    pub fn mode(&self) -> TransitMode {
        self.mode
    }

    pub fn transit_stats(&self) -> &TransitPhaseStats {
        &self.stats
    }

    /// Whether the search is in the lazy transit phase, and how far.
    pub fn transit_progress(&self) -> Option<(usize, usize)> {
        match &self.phase {
            Phase::Transits { legs, next, .. } => Some((*next, legs.len())),
            _ => None,
        }
    }

    fn extrusions(&self, s: StateId) -> Vec<(StateId, &Extrusion)> {
        self.inner.expansions_in_print_order(s)
    }

    /// The transits a found sequence needs, in execution order.
    fn legs(&self, goal: StateId) -> Vec<Leg> {
        let xs = self.extrusions(goal);
        let m = self.inner.element_count();
        let traj = |i: usize| {
            xs[i]
                .1
                .trajectory
                .as_ref()
                .expect("robot expansions carry a trajectory")
        };
        let forward = self.inner.config().direction == Direction::Progression;
        let n = xs.len();
        let mut legs = Vec::with_capacity(n + 1);
        let mut printed = PrintedSet::empty(m);
        for k in 0..=n {
            let start = if k == 0 {
                self.initial
            } else {
                *traj(k - 1).last()
            };
            let goal_q = if k == n {
                self.initial
            } else {
                *traj(k).first()
            };
            // The later decision of the search: the next print going forward,
            // the previous print going backward.
            let blame = if forward {
                xs[k.min(n - 1)].0
            } else {
                xs[k.saturating_sub(1)].0
            };
            legs.push(Leg {
                start: Joints(start),
                goal: Joints(goal_q),
                printed: printed.clone(),
                blame,
            });
            if k < n {
                printed.insert(xs[k].1.directed.element);
            }
        }
        legs
    }

    /// Lazy transits of a REGRESSION search that are already fixed while it
    /// runs, for idle evaluators: along the path to the deepest state
    /// (x₁ removed first, so printed last), the leg from x₁ to the initial
    /// configuration among every element, and the leg from x_{i+1} to x_i
    /// among what still stands once x₁ … x_i are removed. Where that path
    /// is the plan's, these are the very tasks its transit phase hands
    /// out (a task's seed is its content), so their outcomes are ready
    /// then; elsewhere they are wasted work, never a different plan.
    /// Top-down from the root, up to `limit` not yet `known`; the prefix
    /// whose legs are known is kept, so a call costs `limit` tasks (and a
    /// walk from the root only where the deepest state is not a child of
    /// the last one seen).
    fn speculative_legs(
        &mut self,
        known: &dyn Fn(&Task) -> Option<TaskOutcome>,
        limit: usize,
    ) -> Vec<Task> {
        let best = self.inner.best_state();
        if self.deepest_path.last() != Some(&best) {
            match self.inner.parent(best) {
                Some(p) if self.deepest_path.last() == Some(&p) => self.deepest_path.push(best),
                _ => self.deepest_path = self.inner.path_to(best),
            }
        }
        let path = std::mem::take(&mut self.deepest_path);
        let out = self.legs_along(&path[1..], known, limit);
        self.deepest_path = path;
        out
    }

    /// [`Self::speculative_legs`] along `states`, the deepest path's states
    /// below the root.
    fn legs_along(
        &mut self,
        states: &[StateId],
        known: &dyn Fn(&Task) -> Option<TaskOutcome>,
        limit: usize,
    ) -> Vec<Task> {
        let same = self
            .legs_known
            .iter()
            .zip(states)
            .take_while(|(a, b)| a == b)
            .count();
        self.legs_known.truncate(same);
        let ready = states.len().saturating_sub(LEG_SPECULATION_LAG);
        let mut out = Vec::new();
        for i in self.legs_known.len()..ready {
            if out.len() >= limit {
                break;
            }
            let Some(task) = self.regression_leg(states, i) else {
                break;
            };
            if out.is_empty() && i == self.legs_known.len() && known(&task).is_some() {
                self.legs_known.push(states[i]);
            } else {
                out.push(task);
            }
        }
        out
    }

    /// Leg `i` of [`Self::speculative_legs`] along `states` (the path's
    /// states, root excluded): it needs x_i and x_{i+1}, the expansions
    /// into `states[i - 1]` and `states[i]` (x₁ alone for leg 0).
    fn regression_leg(&self, states: &[StateId], i: usize) -> Option<Task> {
        let traj = |s: StateId| self.inner.via(s)?.trajectory.as_ref();
        let (start, goal, printed) = if i == 0 {
            let x1 = traj(states[0])?;
            let all = PrintedSet::full(self.inner.element_count());
            (*x1.last(), self.initial, all)
        } else {
            let (xi, next) = (traj(states[i - 1])?, traj(*states.get(i)?)?);
            (
                *next.last(),
                *xi.first(),
                self.inner.printed(states[i - 1]).clone(),
            )
        };
        let leg = Leg {
            start: Joints(start),
            goal: Joints(goal),
            printed,
            // As `legs` blames it: the later decision, x_{i+1} (x₁ for leg 0).
            blame: states[i],
        };
        Some(Self::leg_task(&leg, 0))
    }

    fn leg_task(leg: &Leg, attempt: u32) -> Task {
        Task::Transit(TransitJob {
            start: leg.start,
            goal: leg.goal,
            printed: leg.printed.clone(),
            attempt,
        })
    }

    /// The motions of the plan, in execution order, once solved.
    pub fn motions(&self) -> Option<Vec<Motion>> {
        let goal = self.inner.goal()?;
        let xs = self.extrusions(goal);
        let transit = |p: &Arc<Vec<Configuration>>| Motion {
            kind: MotionKind::Transit,
            element: None,
            tool_orientation: None,
            path: p.as_ref().clone(),
        };
        let mut out = Vec::new();
        match (&self.phase, self.mode) {
            (Phase::Done { paths }, TransitMode::Lazy) => {
                for (k, (_, x)) in xs.iter().enumerate() {
                    out.push(transit(&paths[k]));
                    out.extend(extrusion_motions(x));
                }
                out.push(transit(paths.last()?));
            }
            (_, TransitMode::Eager) => {
                let forward = self.inner.config().direction == Direction::Progression;
                if forward {
                    for (_, x) in &xs {
                        out.push(transit(x.transit.as_ref()?));
                        out.extend(extrusion_motions(x));
                    }
                    out.push(transit(xs.last()?.1.final_transit.as_ref()?));
                } else {
                    out.push(transit(xs.first()?.1.final_transit.as_ref()?));
                    for (_, x) in &xs {
                        out.extend(extrusion_motions(x));
                        out.push(transit(x.transit.as_ref()?));
                    }
                }
            }
            _ => return None,
        }
        Some(out)
    }

    /// The extrusions (and eager transits) of the deepest state, in print
    /// order: what a failed run still found.
    pub fn partial_motions(&self) -> Vec<Motion> {
        let xs = self.extrusions(self.inner.best_state());
        let mut out = Vec::new();
        for (_, x) in &xs {
            out.extend(extrusion_motions(x));
        }
        out
    }
}

/// Approach, extrusion and retreat of one expansion.
fn extrusion_motions(x: &Extrusion) -> Vec<Motion> {
    let Some(t) = &x.trajectory else {
        return Vec::new();
    };
    [
        (MotionKind::Approach, &t.approach),
        (MotionKind::Extrusion, &t.extrusion),
        (MotionKind::Retreat, &t.retreat),
    ]
    .into_iter()
    .map(|(kind, path)| Motion {
        kind,
        element: Some(t.element),
        tool_orientation: Some(t.tool_orientation),
        path: path.clone(),
    })
    .collect()
}

impl SearchCore for PlanSearch {
    fn next_task(&mut self) -> Option<Task> {
        match &self.phase {
            Phase::Search => self.inner.next_task(),
            Phase::Transits {
                legs,
                next,
                attempt,
                ..
            } => Some(Self::leg_task(&legs[*next], *attempt)),
            Phase::Done { .. } => None,
        }
    }

    fn complete_task(&mut self, outcome: TaskOutcome) {
        match (&mut self.phase, outcome) {
            (Phase::Search, o @ TaskOutcome::Expand(_)) => {
                self.inner.complete_task(o);
                if self.inner.status() == SearchStatus::Solved && self.mode == TransitMode::Lazy {
                    let goal = self.inner.goal().expect("solved");
                    self.phase = Phase::Transits {
                        legs: self.legs(goal),
                        next: 0,
                        attempt: 0,
                        paths: Vec::new(),
                    };
                }
            }
            (
                Phase::Transits {
                    legs,
                    next,
                    attempt,
                    paths,
                },
                TaskOutcome::Transit(found),
            ) => {
                self.stats.transit_tasks += 1;
                match found {
                    Some(p) => {
                        paths.push(p);
                        *next += 1;
                        *attempt = 0;
                        if *next == legs.len() {
                            self.phase = Phase::Done {
                                paths: std::mem::take(paths),
                            };
                        }
                    }
                    None => {
                        self.stats.transit_failures += 1;
                        *attempt += 1;
                        if *attempt >= self.max_transit_attempts {
                            let blame = legs[*next].blame;
                            self.stats.rejections += 1;
                            self.phase = Phase::Search;
                            self.inner.reject(blame);
                        }
                    }
                }
            }
            _ => debug_assert!(false, "outcome does not match the task handed out"),
        }
    }

    fn predict_tasks(
        &mut self,
        known: &dyn Fn(&Task) -> Option<TaskOutcome>,
        limit: usize,
    ) -> Vec<Task> {
        match &self.phase {
            Phase::Search => {
                let mut out = self.inner.predict_tasks(known, limit);
                // After the search's own guesses: the scheduler starts
                // these only on evaluators those leave idle.
                if self.mode == TransitMode::Lazy
                    && self.inner.config().direction == Direction::Regression
                {
                    out.extend(self.speculative_legs(known, limit));
                }
                out
            }
            Phase::Transits {
                legs,
                next,
                attempt,
                ..
            } => {
                // The legs still to come first (all needed), then a retry of
                // the current leg in case its attempt fails (rarely needed).
                let mut out: Vec<Task> = legs[next + 1..]
                    .iter()
                    .take(limit)
                    .map(|l| Self::leg_task(l, 0))
                    .collect();
                if out.len() < limit {
                    out.push(Self::leg_task(&legs[*next], attempt + 1));
                }
                out
            }
            Phase::Done { .. } => Vec::new(),
        }
    }

    fn status(&self) -> SearchStatus {
        match self.phase {
            Phase::Search => match self.inner.status() {
                // Lazy: solved only once every transit is found.
                SearchStatus::Solved if self.mode == TransitMode::Lazy => SearchStatus::Running,
                s => s,
            },
            Phase::Transits { .. } => SearchStatus::Running,
            Phase::Done { .. } => SearchStatus::Solved,
        }
    }

    fn evaluated(&self) -> u64 {
        self.inner.stats().evaluated + self.stats.transit_tasks
    }
}

#[cfg(test)]
mod tests {
    use std::collections::HashSet;

    use super::*;
    use crate::motion::ExtrusionTrajectory;
    use crate::problem::generate::lattice_tower;
    use crate::problem::DirectedElement;
    use crate::search::core::job::Outcome;
    use crate::search::core::SearchConfig;

    /// A trajectory per element whose three configurations name it.
    fn trajectory(e: usize) -> Arc<ExtrusionTrajectory> {
        let q = |k: f64| [e as f64, k, 0.0, 0.0, 0.0, 0.0];
        Arc::new(ExtrusionTrajectory {
            element: e,
            from: 0,
            to: 0,
            tool_orientation: nalgebra::UnitQuaternion::identity(),
            approach: vec![q(0.0)],
            extrusion: vec![q(0.0), q(1.0)],
            retreat: vec![q(1.0), q(2.0)],
        })
    }

    /// Along a REGRESSION that never backtracks, the legs speculated while
    /// it searches are exactly the transit tasks its lazy phase then hands
    /// out, every one of them but the few nearest the last decisions; none
    /// is wasted.
    #[test]
    fn speculated_legs_are_the_transit_phase_tasks() {
        let problem = lattice_tower(3, 60.0, 40.0);
        let n = problem.elements.len();
        // Highest midpoint first: the search takes the tower down from the
        // top, never leaving a bar without support, so it never backtracks.
        let z = |v: usize| problem.nodes[v].position_m[2];
        let h: Vec<f64> = (problem.elements.iter())
            .map(|e| z(e.nodes[0]) + z(e.nodes[1]))
            .collect();
        let config = SearchConfig::stiffness_only(Direction::Regression);
        let mut search = PlanSearch::new(
            SequenceSearch::new(&problem, &h, config),
            TransitMode::Lazy,
            [9.0; 6],
        );
        let mut speculated: HashSet<Task> = HashSet::new();
        let mut phase_tasks = Vec::new();
        let mut steps = 0;
        while search.status() == SearchStatus::Running {
            steps += 1;
            assert!(steps <= 4 * n, "{steps} tasks");
            let task = search.next_task().expect("running");
            let emitted = speculated.clone();
            let known = |t: &Task| emitted.contains(t).then_some(TaskOutcome::Transit(None));
            let searching = search.transit_progress().is_none();
            for t in search.predict_tasks(&known, 4) {
                if searching && matches!(t, Task::Transit(_)) {
                    speculated.insert(t);
                }
            }
            let outcome = match &task {
                Task::Expand(job) => TaskOutcome::Expand(Outcome::Extruded(Extrusion {
                    directed: DirectedElement {
                        element: job.element,
                        from: 0,
                        to: 0,
                    },
                    trajectory: Some(trajectory(job.element)),
                    transit: None,
                    final_transit: None,
                })),
                Task::Transit(j) => {
                    phase_tasks.push(task.clone());
                    TaskOutcome::Transit(Some(Arc::new(vec![j.start.0, j.goal.0])))
                }
            };
            search.complete_task(outcome);
        }
        assert_eq!(search.status(), SearchStatus::Solved);
        assert_eq!(phase_tasks.len(), n + 1);
        let used = phase_tasks
            .iter()
            .filter(|t| speculated.contains(t))
            .count();
        assert_eq!(
            used,
            speculated.len(),
            "a speculated leg the plan does not use"
        );
        // All but leg 0 (from the initial configuration) and the legs
        // among the last decisions, which speculation lags behind.
        assert!(
            used + LEG_SPECULATION_LAG + 1 >= n,
            "{used} of {} legs",
            n + 1
        );
        // The last leg, among every element, back to the initial configuration.
        let Some(Task::Transit(last)) = phase_tasks.last() else {
            unreachable!()
        };
        assert_eq!(last.goal.0, [9.0; 6]);
        assert_eq!(last.printed, PrintedSet::full(n));
    }
}
