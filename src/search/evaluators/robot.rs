//! The evaluator with everything switched on (paper Alg. 2–4): STIFF, then
//! FORWARDCHECK (optional), SAMPLEEXTRUSION and, with eager transits,
//! PLANMOTION; and PLANMOTION alone for lazy transits. Every outcome is a
//! pure function of the problem, the robot, the task and the run seed.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::Instant;

use serde::Serialize;

use crate::motion::{
    plan_motion, DrawWindow, ExtrusionPlanner, ExtrusionTrajectory, ObstructionStream,
    TransitSettings,
};
use crate::problem::DirectedElement;
use crate::problem::PrintedSet;
use crate::robot::Configuration;
use crate::search::core::job::{Blocker, Direction, Extrusion, Failure, Job, Outcome, TransitJob};
use crate::search::evaluators::{Evaluator, StiffnessEvaluator, Verdict};

/// Counters and time per phase of one evaluator (one thread or process).
#[derive(Clone, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct RobotEvaluatorStats {
    pub expansions: u64,
    pub extrusion_samples: u64,
    pub extrusion_seconds: f64,
    pub transits: u64,
    pub transit_seconds: f64,
    /// Of the transits: the straight joint motion proven clear (no search);
    /// one of the fixed detours proven clear (no search); found by
    /// RRT-Connect with quick checks and proven after; found only by the
    /// fallback that proves every edge; not found.
    #[serde(default)]
    pub transits_direct: u64,
    #[serde(default)]
    pub transits_via: u64,
    #[serde(default)]
    pub transits_proven_after: u64,
    #[serde(default)]
    pub transits_fallback: u64,
    #[serde(default)]
    pub transits_failed: u64,
    /// FORWARDCHECK calls (one per expansion that reached it).
    pub forward_checks: u64,
    /// Elements the forward checks looked at.
    pub forward_check_elements: u64,
    /// Of those, answered from draws already computed (no new draw).
    pub forward_check_cache_hits: u64,
    /// Tool orientations FORWARDCHECK drew and computed the hit sets of.
    #[serde(default)]
    pub forward_check_draws: u64,
    /// Refinements run after the draws found nothing, and those that found an extrusion.
    pub forward_check_refinements: u64,
    pub forward_check_refined: u64,
    pub forward_check_seconds: f64,
}

impl RobotEvaluatorStats {
    /// Adds another evaluator's counters (threads or worker processes).
    pub fn add(&mut self, s: &RobotEvaluatorStats) {
        self.expansions += s.expansions;
        self.extrusion_samples += s.extrusion_samples;
        self.extrusion_seconds += s.extrusion_seconds;
        self.transits += s.transits;
        self.transit_seconds += s.transit_seconds;
        self.transits_direct += s.transits_direct;
        self.transits_via += s.transits_via;
        self.transits_proven_after += s.transits_proven_after;
        self.transits_fallback += s.transits_fallback;
        self.transits_failed += s.transits_failed;
        self.forward_checks += s.forward_checks;
        self.forward_check_elements += s.forward_check_elements;
        self.forward_check_cache_hits += s.forward_check_cache_hits;
        self.forward_check_draws += s.forward_check_draws;
        self.forward_check_refinements += s.forward_check_refinements;
        self.forward_check_refined += s.forward_check_refined;
        self.forward_check_seconds += s.forward_check_seconds;
    }
}

/// Evaluates expansions and transits with the robot.
pub struct RobotEvaluator {
    stiffness: StiffnessEvaluator,
    planner: ExtrusionPlanner,
    transit_settings: TransitSettings,
    run_seed: u64,
    initial: Configuration,
    element_nodes: Vec<[usize; 2]>,
    /// FORWARDCHECK's draws (see `extrudable`).
    fc_streams: ForwardCheckDraws,
    stats: RobotEvaluatorStats,
}

impl RobotEvaluator {
    pub fn new(
        stiffness: StiffnessEvaluator,
        planner: ExtrusionPlanner,
        transit_settings: TransitSettings,
        run_seed: u64,
    ) -> Self {
        let initial = planner.checker().robot().initial_configuration;
        let element_nodes = planner.element_nodes().to_vec();
        RobotEvaluator {
            stiffness,
            planner,
            transit_settings,
            run_seed,
            initial,
            element_nodes,
            fc_streams: ForwardCheckDraws::default(),
            stats: RobotEvaluatorStats::default(),
        }
    }

    /// Shares FORWARDCHECK's draws with the other evaluators that hold `draws`.
    pub fn with_forward_check_draws(mut self, draws: ForwardCheckDraws) -> Self {
        self.fc_streams = draws;
        self
    }

    pub fn stats(&self) -> &RobotEvaluatorStats {
        &self.stats
    }

    pub fn stiffness_stats(&self) -> &crate::search::evaluators::EvaluatorStats {
        self.stiffness.stats()
    }

    /// The ends of `e` that are printed or grounded, as a list and a mask.
    fn starts(&self, e: usize, printed: &PrintedSet) -> (Vec<usize>, u8) {
        let [a, b] = self.element_nodes[e];
        let mut starts = Vec::with_capacity(2);
        let mut mask = 0;
        for (bit, n) in [(1, a), (2, b)] {
            if self.planner.node_is_printed(n, printed) {
                starts.push(n);
                mask |= bit;
            }
        }
        (starts, mask)
    }

    fn fc_seed(&self, e: usize) -> u64 {
        let mut h = (self.run_seed ^ 0x3c6e_f372_fe94_f82b).wrapping_add(e as u64);
        h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
        h ^ (h >> 33)
    }

    /// SAMPLEEXTRUSION's budget at `attempt`, as FORWARDCHECK's window.
    fn fc_window(&self, attempt: u32) -> DrawWindow {
        let budget = self.planner.settings.orientations_per_attempt * (attempt as usize + 1);
        DrawWindow {
            budget,
            max_draws: budget * self.planner.settings.max_draws_factor.max(1),
        }
    }

    /// e's draws from its ends printed or grounded in `printed`.
    fn fc_stream(&self, e: usize, printed: &PrintedSet) -> Arc<Mutex<ObstructionStream>> {
        let (starts, mask) = self.starts(e, printed);
        let seed = self.fc_seed(e);
        locked(&self.fc_streams.0)
            .entry((e, mask))
            .or_insert_with(|| Arc::new(Mutex::new(ObstructionStream::new(e, starts, seed))))
            .clone()
    }

    /// Whether e can still be extruded under P at attempt i, as FORWARDCHECK
    /// asks it: some IK branch among the first budget(i) drawn tool
    /// orientations (e's own fixed sequence of draws from its allowed
    /// starts) runs into no element of P. Each draw's hit sets are computed
    /// once, against every other element, and kept, so the answer for any
    /// P is a few set tests (see [`ObstructionStream`]); it is the same
    /// whatever was asked before: outcomes stay pure.
    fn extrudable(&mut self, e: usize, printed: &PrintedSet, attempt: u32) -> Result<(), Vec<u32>> {
        let window = self.fc_window(attempt);
        let stream = self.fc_stream(e, printed);
        let mut stream = locked(&stream);
        let stats = &mut self.stats;
        stats.forward_check_elements += 1;
        let t = Instant::now();
        let (found, computed) = stream.free_draw(&self.planner, printed, window, 0);
        let free = found.is_some();
        if computed == 0 {
            stats.forward_check_cache_hits += 1;
        } else {
            stats.forward_check_draws += computed as u64;
            stats.extrusion_seconds += t.elapsed().as_secs_f64();
        }
        drop(stream);
        if free {
            return Ok(());
        }
        if self.refine_from_draws(e, printed, attempt).is_some() {
            self.stats.forward_check_refined += 1;
            return Ok(());
        }
        // The window's draws are all computed by now: the same ones as above.
        Err(locked(&self.fc_stream(e, printed)).conflict(printed, window))
    }

    /// SAMPLEEXTRUSION's refinement against `printed`, from the branch of
    /// e's FORWARDCHECK draws that meets the fewest printed bars, with
    /// refinement's budget at `attempt` and a sequence of its own for e
    /// and `printed`: so the look-ahead that keeps e alive in a state and
    /// the expansion of e in that state find the same extrusion. The
    /// free cones of bars crowded at a node are often a few parts in 10⁴,
    /// out of reach of the fixed draws: without this the look-ahead walls
    /// in a structure wherever such bars meet (the duck).
    fn refine_from_draws(
        &mut self,
        e: usize,
        printed: &PrintedSet,
        attempt: u32,
    ) -> Option<ExtrusionTrajectory> {
        let window = self.fc_window(attempt);
        let steps = self.planner.settings.refine_steps_per_attempt * (attempt as usize + 1);
        let seed = refine_seed(self.fc_seed(e), printed);
        let t = Instant::now();
        let (from, orientation, q0) = {
            let stream = self.fc_stream(e, printed);
            let stream = locked(&stream);
            let (draw, q0) = stream.nearest_branch(printed, window)?;
            (draw.from, draw.orientation, *q0)
        };
        let found = self
            .planner
            .refine_from(e, from, &orientation, &q0, steps, printed, seed);
        self.stats.forward_check_refinements += 1;
        self.stats.extrusion_seconds += t.elapsed().as_secs_f64();
        found
    }

    /// The node's own element from FORWARDCHECK's draws, when
    /// SAMPLEEXTRUSION's own draws found nothing: each draw whose branch
    /// meets nothing printed, in order, checked as SAMPLEEXTRUSION checks
    /// (between waypoints too). The look-ahead has already shown, with
    /// its larger budget, that such a draw exists; without this a bar on
    /// a crowded floor node that the look-ahead keeps alive fails at its
    /// own attempt, waits for attempt 1, and is walled in by the bars
    /// printed meanwhile.
    fn extrude_from_draws(
        &mut self,
        e: usize,
        printed: &PrintedSet,
        attempt: u32,
    ) -> Option<ExtrusionTrajectory> {
        let window = self.fc_window(attempt);
        let stream = self.fc_stream(e, printed);
        let mut stream = locked(&stream);
        let planner = &self.planner;
        let mut first = 0;
        loop {
            let (found, computed) = stream.free_draw(planner, printed, window, first);
            self.stats.forward_check_draws += computed as u64;
            let Some((k, draw)) = found else {
                break;
            };
            let q0 = draw
                .free_branch(printed)
                .expect("a free draw has a free branch");
            if let Some(t) = planner.extrusion_along(e, draw.from, &draw.orientation, q0, printed) {
                return Some(t);
            }
            first = k + 1;
        }
        drop(stream);
        self.refine_from_draws(e, printed, attempt)
    }

    /// FORWARDCHECK(E, G, P'; i): every unprinted element with an end in
    /// N_P' can still be extruded. Returns the first one that cannot, with
    /// the printed elements that block it (see [`ObstructionStream::conflict`]).
    fn forward_check(&mut self, printed: &PrintedSet, attempt: u32) -> Option<(usize, Vec<u32>)> {
        self.stats.forward_checks += 1;
        let t = Instant::now();
        let m = self.element_nodes.len();
        let mut blocked = None;
        for e in 0..m {
            if printed.contains(e) {
                continue;
            }
            let [a, b] = self.element_nodes[e];
            if !(self.planner.node_is_printed(a, printed)
                || self.planner.node_is_printed(b, printed))
            {
                continue;
            }
            if let Err(conflict) = self.extrudable(e, printed, attempt) {
                blocked = Some((e, conflict));
                break;
            }
        }
        self.stats.forward_check_seconds += t.elapsed().as_secs_f64();
        blocked
    }

    fn transit(
        &mut self,
        start: &Configuration,
        goal: &Configuration,
        printed: &PrintedSet,
        attempt: u32,
        seed: u64,
    ) -> Option<Arc<Vec<Configuration>>> {
        let t = Instant::now();
        let (path, stats) = plan_motion(
            self.planner.checker(),
            start,
            goal,
            printed,
            attempt,
            seed,
            &self.transit_settings,
        );
        self.stats.transits += 1;
        self.stats.transit_seconds += t.elapsed().as_secs_f64();
        let counter = match (&path, stats.direct, stats.via, stats.proven_after) {
            (Err(_), ..) => &mut self.stats.transits_failed,
            (Ok(_), true, ..) => &mut self.stats.transits_direct,
            (Ok(_), _, true, _) => &mut self.stats.transits_via,
            (Ok(_), _, _, true) => &mut self.stats.transits_proven_after,
            (Ok(_), ..) => &mut self.stats.transits_fallback,
        };
        *counter += 1;
        path.ok().map(Arc::new)
    }
}

/// FORWARDCHECK's draws per element and allowed-start mask, shared by the
/// evaluators of one process: each stream is a pure function of its key
/// and the run seed, so every evaluator gets the same answers whoever
/// computed a draw, and the threads of a pool compute each draw once
/// instead of once per thread.
#[derive(Clone, Default)]
pub struct ForwardCheckDraws(Arc<Mutex<HashMap<(usize, u8), Arc<Mutex<ObstructionStream>>>>>);

/// A shared stream or map, locked. A thread that panicked while holding it
/// left it consistent: streams only grow by whole draws.
fn locked<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The seed of FORWARDCHECK's refinement of an element (whose draws'
/// seed is `element_seed`) against `printed`.
fn refine_seed(element_seed: u64, printed: &PrintedSet) -> u64 {
    let h = (element_seed ^ printed.digest()).wrapping_mul(0xc2b2_ae3d_27d4_eb4f);
    h ^ (h >> 29)
}

/// FORWARDCHECK looks ahead at the node's attempt plus this (10× the
/// orientations of attempt 0): a spurious look-ahead failure prunes a good
/// state and sends PROGRESSION backtracking, while a spurious expansion
/// failure only delays one node, and a larger window costs only draws for
/// the elements that are really walled in, computed once. Measured: with
/// the node's own budget C_shape timed out at 60 s; with +4 (the old
/// sampler) it solved, but with the draws of `ObstructionStream`
/// klein_bottle_S1.5 timed out (10 652 evaluations, a bar whose free
/// orientations are a few in 200 looked walled in); with +9 it solves in
/// 17.8 s (249 evaluations).
const FC_EXTRA_ATTEMPTS: u32 = 9;

impl Evaluator for RobotEvaluator {
    fn evaluate(&mut self, job: &Job) -> Outcome {
        // Hints from the thread's earlier jobs would move where proofs measure.
        crate::geometry::forget_separating_axes();
        self.stats.expansions += 1;
        let (starts, _) = self.starts(job.element, &job.printed_before);
        if starts.is_empty() {
            return Outcome::Pruned(Failure::NotConnected);
        }
        match self.stiffness.verdict(&job.checked_set()) {
            Verdict::Stiff => {}
            Verdict::NotStiff => return Outcome::Pruned(Failure::NotStiff),
            Verdict::Disconnected => return Outcome::Pruned(Failure::Disconnected),
        }
        if job.forward_check && job.direction == Direction::Progression {
            let checked = job.checked_set();
            if let Some((e, conflict)) =
                self.forward_check(&checked, job.attempt + FC_EXTRA_ATTEMPTS)
            {
                return Outcome::DeadEnd {
                    element: e as u32,
                    conflict,
                };
            }
        }
        let seed = job.seed(self.run_seed);
        let t = Instant::now();
        let mut blockers = Vec::new();
        let (found, _) = self.planner.sample_extrusion_recording(
            job.element,
            &starts,
            &job.printed_before,
            job.attempt,
            seed,
            &mut |x| blockers.push(x as u32),
        );
        let found = match found {
            Err(_) if job.forward_check && job.direction == Direction::Progression => self
                .extrude_from_draws(
                    job.element,
                    &job.printed_before,
                    job.attempt + FC_EXTRA_ATTEMPTS,
                )
                .ok_or(()),
            found => found.map_err(|_| ()),
        };
        self.stats.extrusion_samples += 1;
        self.stats.extrusion_seconds += t.elapsed().as_secs_f64();
        let Ok(traj) = found else {
            return Outcome::Blocked(Blocker::tally(blockers));
        };
        let directed = DirectedElement {
            element: job.element,
            from: traj.from,
            to: traj.to,
        };
        let mut x = Extrusion {
            directed,
            trajectory: None,
            transit: None,
            final_transit: None,
        };
        if let Some(q) = job.robot_at {
            let after = job.printed_before.with(job.element);
            let q0 = self.initial;
            let (transit, last) = match job.direction {
                // Alg. 2 l. 12, 16: q → τ_e(0) among P; τ_e(1) → q0 among E.
                Direction::Progression => (
                    self.transit(&q.0, traj.first(), &job.printed_before, job.attempt, seed),
                    job.reaches_goal()
                        .then(|| self.transit(traj.last(), &q0, &after, job.attempt, seed ^ 1)),
                ),
                // Alg. 4 l. 10, 14: τ_e(1) → q among P; q0 → τ_e(0) among ∅.
                Direction::Regression => (
                    self.transit(traj.last(), &q.0, &after, job.attempt, seed),
                    job.reaches_goal().then(|| {
                        self.transit(
                            &q0,
                            traj.first(),
                            &job.printed_before,
                            job.attempt,
                            seed ^ 1,
                        )
                    }),
                ),
            };
            let Some(transit) = transit else {
                return Outcome::Failed(Failure::NoTransit);
            };
            x.transit = Some(transit);
            match last {
                Some(None) => return Outcome::Failed(Failure::NoTransit),
                Some(Some(p)) => x.final_transit = Some(p),
                None => {}
            }
        }
        x.trajectory = Some(Arc::new(traj));
        Outcome::Extruded(x)
    }

    fn plan_transit(&mut self, job: &TransitJob) -> Option<Arc<Vec<Configuration>>> {
        crate::geometry::forget_separating_axes();
        let seed = job.seed(self.run_seed);
        self.transit(&job.start.0, &job.goal.0, &job.printed, job.attempt, seed)
    }
}
