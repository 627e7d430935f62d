//! `filament plan`'s engine: PROGRESSION, FORWARDCHECK or REGRESSION with
//! the robot (paper Alg. 2–4), any heuristic, lazy or eager transits, on the
//! inline or the thread-pool executor.

use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::Serialize;

use super::driver::Driver;
use super::plan_stiffness::SequenceError;
use crate::motion::Motion;
use crate::motion::{CoreProof, ExtrusionPlanner, TransitSettings};
use crate::problem::DirectedElement;
use crate::problem::PrintedSet;
use crate::problem::Problem;
use crate::search::core::job::{Direction, Failure, Joints};
use crate::search::core::job::{Task, TaskOutcome};
use crate::search::core::portfolio::{Allowance, Member, PortfolioSearch, PortfolioStats};
use crate::search::core::sequence::{SearchConfig, SequenceSearch};
use crate::search::core::stats::SearchStats;
use crate::search::core::transits::{PlanSearch, TransitMode, TransitPhaseStats};
use crate::search::core::{SearchCore, SearchStatus};
use crate::search::evaluators::{EvaluatorStats, StiffnessEvaluator};
use crate::search::evaluators::{ForwardCheckDraws, RobotEvaluator, RobotEvaluatorStats};
use crate::search::executors::run_pool;
use crate::search::executors::Journal;
use crate::search::executors::{replay, run_speculative, Backend, PoolStats, ReplayError};
use crate::search::executors::{run_inline, Termination};
use crate::search::heuristic::{build_heuristic, HeuristicKind};
use crate::stiffness::{StiffnessChecker, StiffnessModel};
use crate::Named;

/// The paper's three planners.
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    Hash,
    Serialize,
    strum::Display,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
)]
#[serde(rename_all = "snake_case")]
#[strum(ascii_case_insensitive)]
pub enum Algorithm {
    #[strum(serialize = "progression")]
    Progression,
    /// PROGRESSION with FORWARDCHECK (Alg. 3).
    #[strum(
        to_string = "forwardcheck",
        serialize = "forward-check",
        serialize = "forward_check"
    )]
    ForwardCheck,
    #[strum(serialize = "regression")]
    Regression,
    /// A portfolio taking turns (deterministic restarts): REGRESSION with
    /// the heuristic, REGRESSION with StiffPlan, FORWARDCHECK, PROGRESSION.
    /// A member that goes a plateau of evaluations without a deeper state
    /// hands over to the next.
    #[strum(serialize = "auto")]
    Auto,
}

impl Algorithm {
    /// The direction of a single planner (`Auto` starts with REGRESSION).
    pub fn direction(self) -> Direction {
        match self {
            Algorithm::Regression | Algorithm::Auto => Direction::Regression,
            _ => Direction::Progression,
        }
    }

    /// The planners `Auto` runs in turns, in order, with heuristic `h`
    /// (a second REGRESSION with StiffPlan unless `h` is StiffPlan).
    pub fn portfolio(h: HeuristicKind) -> Vec<(Algorithm, HeuristicKind)> {
        let mut out = vec![(Algorithm::Regression, h)];
        if h != HeuristicKind::StiffPlan {
            out.push((Algorithm::Regression, HeuristicKind::StiffPlan));
        }
        out.push((Algorithm::ForwardCheck, h));
        out.push((Algorithm::Progression, h));
        out
    }
}

/// The plateau one member of `Auto` may go through per turn in its first
/// round (doubled every round), in evaluations: REGRESSION and PROGRESSION
/// 8 per element; FORWARDCHECK, whose expansions each look at every
/// reachable unprinted bar, one per two elements. A handover throws the
/// member's progress away until its next turn: with 4 per element, the
/// duck (default robot), whose REGRESSION plateaus 6 bars short of the goal
/// while it draws for the one bar of a floor node that can come last
/// (0.45 % of SAMPLEEXTRUSION's tries succeed), handed over in 2 of 16
/// runs (seeds 0–7, two builds) and took 47 and 144 s instead of 16–23 s;
/// with 8 those two took 22 and 33 s. The members that plan only after a
/// handover (tre_foil_knot_S1.5, compas_fea_beam_tree(_simp), both robots)
/// keep their plans and spend 580–1 140 more evaluations (≤ 0.5 s).
fn allowance(algorithm: Algorithm, elements: usize) -> Allowance {
    let m = elements.max(16) as u64;
    Allowance {
        plateau: if algorithm == Algorithm::ForwardCheck {
            m / 2
        } else {
            8 * m
        },
    }
}

/// What to plan and how.
#[derive(Clone, Debug)]
pub struct PlanRequest {
    pub algorithm: Algorithm,
    pub heuristic: HeuristicKind,
    pub seed: u64,
    pub timeout: Option<Duration>,
    pub tolerance_m: f64,
    pub transit: TransitMode,
    /// 0: the inline executor; N ≥ 1: a pool of N threads.
    pub threads: usize,
    pub max_evaluations: Option<u64>,
    pub transit_settings: TransitSettings,
    /// After a failed search, look for bars that block one another in every
    /// order (see [`blocking_core`]): among those REGRESSION left standing,
    /// or among all after a forward search.
    pub blocking_check: bool,
    /// How long that check may run; `None`: to the end. Past it the check
    /// reports nothing (so what it reports never depends on the machine).
    pub blocking_check_timeout: Option<Duration>,
}

/// Where a running plan stands, for a progress display.
#[derive(Clone, Copy, Debug)]
pub struct PlanProgress {
    pub elements: usize,
    /// Elements placed in the deepest state.
    pub best_depth: usize,
    pub evaluated: u64,
    pub backtracks: u64,
    /// Lazy transit phase: transits found / needed.
    pub transits: Option<(usize, usize)>,
    pub seconds: f64,
}

/// The result of a planning run, complete or not.
#[derive(Clone, Debug)]
pub struct PlanReport {
    pub termination: Termination,
    pub complete: bool,
    /// All elements in print order when complete; else the deepest partial
    /// result (a prefix for PROGRESSION, a suffix for REGRESSION).
    pub sequence: Vec<DirectedElement>,
    /// Every motion in execution order when complete; else the extrusions found.
    pub motions: Vec<Motion>,
    pub search: SearchStats,
    pub transit_phase: TransitPhaseStats,
    /// Summed over the evaluators (threads).
    pub evaluator: RobotEvaluatorStats,
    pub stiffness: EvaluatorStats,
    pub pool: Option<PoolStats>,
    /// The planner that produced the result (`Auto`: the member that
    /// solved, or the one that got deepest), as `algorithm/heuristic`.
    pub planner: String,
    /// `Auto`'s turns and rounds.
    pub portfolio: Option<PortfolioStats>,
    pub seconds: f64,
    pub heuristic_seconds: f64,
    /// Part of `seconds` spent on the up-front reachability check.
    pub reach_seconds: f64,
    /// For a failed run: the elements left at the deepest state with the
    /// last reason each failed there (at most 10).
    pub blocking: Vec<(usize, Failure)>,
    /// For a failed run: bars that block one another in every order among
    /// the sampled tool orientations, so likely no plan exists (each with
    /// the bars it ran into); empty if none was found or the check did not run.
    pub blocking_core: Vec<(usize, Vec<usize>)>,
    /// With a blocking core: whether every orientation of each core bar was
    /// proven blocked (then no plan exists at all), or which bar was not.
    pub blocking_core_proof: Option<CoreProof>,
    /// Part of `seconds` spent on that check.
    pub blocking_check_seconds: f64,
    /// The check ran out of time (`PlanRequest::blocking_check_timeout`) and reports nothing.
    pub blocking_check_stopped: bool,
}

/// Why planning could not start.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error(transparent)]
    Sequence(#[from] SequenceError),
    /// A checkpoint that does not belong to this problem and these settings.
    #[error("the checkpoint does not continue this run: {0}")]
    Resume(#[from] ReplayError),
    /// Elements the robot cannot extrude even with nothing printed (element, why).
    #[error(
        "{} element(s) cannot be extruded by the robot even with nothing else printed (out of reach, or only with the floor or the robot itself in the way), so no plan exists: {}",
        .0.len(),
        .0.iter().take(10).map(|(e, why)| format!("element {e}: {why}")).collect::<Vec<_>>().join("; ")
    )]
    Unreachable(Vec<(usize, String)>),
    /// The robot's initial configuration (where every plan starts and
    /// ends) does not keep the required clearance: no plan can.
    #[error("the robot's initial configuration breaks the required clearance of {clearance_mm} mm ({what}), so no plan can keep it; lower --clearance-mm")]
    InitialConfiguration { clearance_mm: f64, what: String },
}

/// SAMPLEEXTRUSION attempt of the up-front reachability check: a generous
/// budget, as bars on the floor leave only a narrow cone of orientations.
const REACH_ATTEMPT: u32 = 9;

/// SAMPLEEXTRUSION attempts of the blocking check after a failed run
/// (peeling): a core found at the first is confirmed at the second (a core
/// shrinks as the budget grows, so only a core that survives 1000
/// orientations per element is reported).
const PEEL_ATTEMPT: u32 = 9;
const PEEL_CONFIRM_ATTEMPT: u32 = 49;

/// The blocking check looks at the deepest REGRESSION state's standing
/// bars (or all of a structure) only up to this many: its cost grows with
/// them (bunny_full_tri_dense, 732 bars: about 20 s, a 13-bar core).
const PEEL_MAX_ELEMENTS: usize = 1000;

/// The early blocking check (once, at the first of `auto`'s REGRESSION
/// plateaus with at most 1/this of the bars standing): its peeling costs in
/// proportion to them, and a REGRESSION that stalls with few bars left is
/// what bars blocking one another look like (bunny_full_tri: 31 of 384).
const EARLY_CHECK_SHARE: usize = 8;

/// What [`blocking_core`] finds: the core bars, each with the core bars it
/// ran into, and the proof's verdict.
pub type CoreCheck = (Vec<(usize, Vec<usize>)>, Option<CoreProof>);

/// Bars among `standing` that block one another in every order (each with
/// the core bars it ran into), as far as the sampled tool orientations
/// tell, and whether a proof over every orientation confirms that no plan
/// exists ([`ExtrusionPlanner::settle_core`]). Empty (and no proof) when
/// they all peel. `None` when `deadline` passed before the check ended:
/// nothing is reported then, so what is reported never depends on the
/// machine's speed.
pub fn blocking_core(
    planner: &ExtrusionPlanner,
    standing: &PrintedSet,
    seed: u64,
    deadline: Option<Instant>,
) -> Option<CoreCheck> {
    let first = planner.peel_until(standing, PEEL_ATTEMPT, seed, deadline)?;
    if first.core.is_empty() {
        return Some((Vec::new(), None));
    }
    let mut core = PrintedSet::empty(standing.capacity());
    first.core.iter().for_each(|&e| {
        core.insert(e);
    });
    let confirmed = planner.peel_until(&core, PEEL_CONFIRM_ATTEMPT, seed, deadline)?;
    let (settled, proof) =
        planner.settle_core_until(confirmed, PEEL_CONFIRM_ATTEMPT, seed, deadline)?;
    Some((settled.core_blockers(), proof))
}

/// Tool orientations per element behind a reported blocking core.
pub fn blocking_core_orientations(planner: &ExtrusionPlanner) -> usize {
    planner.settings.orientations_per_attempt * (PEEL_CONFIRM_ATTEMPT as usize + 1)
}

/// How a plan run is executed and recorded, beyond its request.
#[derive(Default)]
pub struct PlanHooks<'a> {
    /// Evaluators outside this process (a coordinator's workers); `None`:
    /// the inline executor or `req.threads` threads.
    pub backend: Option<&'a mut dyn Backend>,
    /// Receives every outcome the search consumes, in order (a checkpoint).
    pub journal: Option<&'a mut dyn Journal>,
    /// Outcomes recorded by an earlier run of the same request: replayed
    /// before anything is evaluated, so the run continues where it stopped.
    pub replay: Vec<(Task, TaskOutcome)>,
}

/// The evaluator every executor uses for a plan: the same construction in a
/// thread, in a worker process and inline, so outcomes are identical.
pub fn plan_evaluator(
    problem: &Problem,
    model: Arc<StiffnessModel>,
    planner: &ExtrusionPlanner,
    tolerance_m: f64,
    transit_settings: TransitSettings,
    seed: u64,
) -> RobotEvaluator {
    RobotEvaluator::new(
        StiffnessEvaluator::new(
            problem,
            StiffnessChecker::new(model).with_tolerance(tolerance_m),
        ),
        planner.clone(),
        transit_settings,
        seed,
    )
}

/// Plans `problem` with the robot of `planner`.
pub fn plan_extrusion(
    problem: &Problem,
    planner: &ExtrusionPlanner,
    req: &PlanRequest,
    progress: &mut dyn FnMut(&PlanProgress),
) -> Result<PlanReport, PlanError> {
    plan_extrusion_with(problem, planner, req, progress, PlanHooks::default())
}

/// [`plan_extrusion`] on other evaluators, with a journal, or resumed.
pub fn plan_extrusion_with(
    problem: &Problem,
    planner: &ExtrusionPlanner,
    req: &PlanRequest,
    progress: &mut dyn FnMut(&PlanProgress),
    hooks: PlanHooks<'_>,
) -> Result<PlanReport, PlanError> {
    let mut d = Driver::start(problem, req.tolerance_m, req.timeout, req.max_evaluations)?;
    let checker = planner.checker();
    let q0 = checker.robot().initial_configuration;
    let empty = crate::problem::PrintedSet::empty(problem.elements.len());
    if checker.collision(&q0, &empty).is_some() {
        let n = checker.nearest(&q0, &empty).expect("the robot has bodies");
        let robot = checker.robot();
        let with = match n.contact.obstacle {
            crate::geometry::Obstacle::Floor => "the floor".to_string(),
            crate::geometry::Obstacle::Element(e) => format!("element {e}"),
            crate::geometry::Obstacle::Link(l) => format!("link {}", robot.links[l].name),
        };
        return Err(PlanError::InitialConfiguration {
            clearance_mm: checker.settings().clearance_m * 1e3,
            what: format!(
                "{} is {:.3} mm from {with}",
                robot.links[n.contact.link].name, n.distance_mm
            ),
        });
    }
    let t_reach = Instant::now();
    let unreachable = planner.unreachable_elements(REACH_ATTEMPT, req.seed);
    if !unreachable.is_empty() {
        return Err(PlanError::Unreachable(
            unreachable
                .into_iter()
                .map(|(e, f)| (e, f.to_string()))
                .collect(),
        ));
    }
    let reach_seconds = t_reach.elapsed().as_secs_f64();
    let heuristic = d.heuristic(problem, req.heuristic, req.seed, req.threads)?;
    let (t0, limits, model) = (d.t0, d.limits, d.model.clone());
    let initial = planner.checker().robot().initial_configuration;
    let member_search = |algorithm: Algorithm, kind: HeuristicKind, h: &[f64]| {
        let config = SearchConfig {
            direction: algorithm.direction(),
            persist_successes: true,
            root_robot_at: (req.transit == TransitMode::Eager).then_some(Joints(initial)),
            forward_check: algorithm == Algorithm::ForwardCheck,
            // Measured to help REGRESSION/EuclideanDist (the duck, the
            // bridge) and to hurt StiffPlan and FORWARDCHECK.
            nogood_order: algorithm == Algorithm::Regression && kind != HeuristicKind::StiffPlan,
        };
        PlanSearch::new(
            SequenceSearch::new(problem, h, config),
            req.transit,
            initial,
        )
    };
    let label = |a: Algorithm, h: HeuristicKind| format!("{}/{}", a.name(), h.name());
    let lazy_heuristic_seconds = std::cell::Cell::new(0.0);
    // The early blocking check's bars and result (`None` inside: it ran
    // out of time), and its seconds.
    let early: std::cell::RefCell<Option<(PrintedSet, Option<CoreCheck>)>> = Default::default();
    let early_seconds = std::cell::Cell::new(0.0);
    let mut members = Vec::new();
    if req.algorithm == Algorithm::Auto {
        let m = problem.elements.len();
        for (a, h) in Algorithm::portfolio(req.heuristic) {
            let l = label(a, h);
            if h == req.heuristic {
                let s = member_search(a, h, &heuristic.values);
                members.push(Member::ready(l, allowance(a, m), s));
            } else {
                // Built when its first turn comes: most runs never need it.
                let mut ev = StiffnessEvaluator::new(
                    problem,
                    StiffnessChecker::new(model.clone()).with_tolerance(req.tolerance_m),
                );
                let (seconds, member_search) = (&lazy_heuristic_seconds, &member_search);
                members.push(Member::new(l, allowance(a, m), move || {
                    let t = Instant::now();
                    let built =
                        build_heuristic(problem, h, req.seed, &mut ev, &limits, req.threads);
                    seconds.set(seconds.get() + t.elapsed().as_secs_f64());
                    built.ok().map(|built| member_search(a, h, &built.values))
                }));
            }
        }
    } else {
        let s = member_search(req.algorithm, req.heuristic, &heuristic.values);
        members.push(Member::ready(
            label(req.algorithm, req.heuristic),
            Allowance::UNLIMITED,
            s,
        ));
    }
    // The blocking check, once, at the first REGRESSION plateau with few
    // bars standing: a proven core there ends the run at once ("no plan
    // exists") instead of after the whole --timeout. Not with a backend:
    // the coordinator must keep answering its workers.
    let early_check = (req.algorithm == Algorithm::Auto
        && req.blocking_check
        && hooks.backend.is_none())
    .then(|| {
        Box::new(|s: &PlanSearch| {
            let standing = s.inner().printed(s.inner().best_state()).clone();
            if early.borrow().is_some()
                || standing.len() * EARLY_CHECK_SHARE > problem.elements.len()
                || standing.len() > PEEL_MAX_ELEMENTS
            {
                return false;
            }
            let t = Instant::now();
            let deadline = req.blocking_check_timeout.map(|limit| t + limit);
            let result = self::blocking_core(planner, &standing, req.seed, deadline);
            early_seconds.set(t.elapsed().as_secs_f64());
            let proven = matches!(result, Some((_, Some(CoreProof::Proven { .. }))));
            *early.borrow_mut() = Some((standing, result));
            proven
        }) as Box<dyn FnMut(&PlanSearch) -> bool + '_>
    });
    let mut search = PortfolioSearch::new(members);
    if let Some(check) = early_check {
        search = search.with_plateau_check(check);
    }
    let fc_draws = ForwardCheckDraws::default();
    let make = |_: usize| {
        plan_evaluator(
            problem,
            model.clone(),
            planner,
            req.tolerance_m,
            req.transit_settings,
            req.seed,
        )
        .with_forward_check_draws(fc_draws.clone())
    };
    replay(&mut search, hooks.replay)?;
    let m = problem.elements.len();
    let mut last = Instant::now();
    let mut on_step = |p: &PortfolioSearch| {
        if last.elapsed() < Duration::from_millis(100) {
            return;
        }
        last = Instant::now();
        let Some(s) = p.current().search() else {
            return;
        };
        progress(&PlanProgress {
            elements: m,
            best_depth: s.inner().stats().best_depth,
            evaluated: p.evaluated(),
            backtracks: s.inner().stats().backtracks,
            transits: s.transit_progress(),
            seconds: t0.elapsed().as_secs_f64(),
        });
    };
    let (termination, evaluators, pool) = match (hooks.backend, req.threads) {
        (Some(backend), _) => {
            let (t, stats) =
                run_speculative(&mut search, backend, &limits, &mut on_step, hooks.journal);
            (t, Vec::new(), Some(stats))
        }
        (None, 0) => {
            let mut ev = make(0);
            let t = run_inline(&mut search, &mut ev, &limits, &mut on_step, hooks.journal);
            (t, vec![ev], None)
        }
        (None, threads) => {
            let (t, evs, stats) = run_pool(
                &mut search,
                threads,
                make,
                &limits,
                &mut on_step,
                hooks.journal,
            );
            (t, evs, Some(stats))
        }
    };
    let mut evaluator = RobotEvaluatorStats::default();
    let mut stiffness = d.evaluator.stats().clone();
    for ev in &evaluators {
        evaluator.add(ev.stats());
        stiffness.add(ev.stiffness_stats());
    }
    let termination = if search.stopped_by_check() {
        Termination::NoPlan
    } else {
        termination
    };
    let solved = search.status() == SearchStatus::Solved;
    let reported = if solved {
        search.current()
    } else {
        search.deepest()
    };
    let planner_label = reported.label.clone();
    let portfolio_stats = (req.algorithm == Algorithm::Auto).then(|| search.stats().clone());
    // Expansions of every member (the reported one's lazy transits are counted apart).
    let expansions: u64 = search
        .members()
        .iter()
        .filter_map(|m| m.search())
        .map(|s| s.inner().stats().evaluated)
        .sum();
    // The fewest bars a REGRESSION member left standing. A bar of a core
    // proven blocked is never removed by REGRESSION (it would be printable
    // last among bars that include the rest of the core), so every proven
    // core lies within these: the blocking check may look at them alone,
    // whichever member got deepest.
    let regression_standing = search
        .members()
        .iter()
        .filter_map(|m| m.search())
        .filter(|s| s.inner().config().direction == Direction::Regression)
        .map(|s| s.inner().printed(s.inner().best_state()).clone())
        .min_by_key(|standing| standing.len());
    let plan_search = reported.search().expect("the reported member ran");
    let direction = plan_search.inner().config().direction;
    let search = plan_search;
    let inner = search.inner();
    let (complete, sequence, motions) = match (search.status(), search.motions()) {
        (SearchStatus::Solved, Some(motions)) => (true, inner.solution().expect("solved"), motions),
        _ => (false, inner.best_partial(), search.partial_motions()),
    };
    let blocking = if complete {
        Vec::new()
    } else {
        let best = inner.printed(inner.best_state());
        let remaining: Vec<usize> = match direction {
            Direction::Progression => (0..m).filter(|&e| !best.contains(e)).collect(),
            Direction::Regression => best.iter().collect(),
        };
        remaining
            .into_iter()
            .filter_map(|e| inner.last_failure(e).map(|f| (e, f)))
            .take(10)
            .collect()
    };
    let t_core = Instant::now();
    // The bars whose order is in question: the fewest any REGRESSION
    // member left standing; after a forward search alone, every bar. A core
    // proven among either says no order exists at all.
    let standing = (!complete && req.blocking_check)
        .then(|| regression_standing.unwrap_or_else(|| PrintedSet::full(m)));
    let check_deadline = req.blocking_check_timeout.map(|t| t_core + t);
    let (blocking_core, blocking_core_proof, blocking_check_stopped) = match standing {
        Some(standing) if standing.len() <= PEEL_MAX_ELEMENTS => {
            // The early check's answer where it looked at these very bars.
            let earlier = early
                .borrow_mut()
                .take()
                .filter(|(bars, _)| *bars == standing)
                .map(|(_, result)| result);
            let result = earlier.unwrap_or_else(|| {
                self::blocking_core(planner, &standing, req.seed, check_deadline)
            });
            match result {
                Some((core, proof)) => (core, proof, false),
                None => (Vec::new(), None, true),
            }
        }
        _ => (Vec::new(), None, false),
    };
    let blocking_check_seconds = t_core.elapsed().as_secs_f64() + early_seconds.get();
    Ok(PlanReport {
        termination,
        complete,
        sequence,
        motions,
        search: SearchStats {
            evaluated: expansions,
            ..inner.stats().clone()
        },
        transit_phase: search.transit_stats().clone(),
        evaluator,
        stiffness,
        pool,
        planner: planner_label,
        portfolio: portfolio_stats,
        seconds: t0.elapsed().as_secs_f64(),
        heuristic_seconds: d.heuristic_seconds + lazy_heuristic_seconds.get(),
        reach_seconds,
        blocking,
        blocking_core,
        blocking_core_proof,
        blocking_check_stopped,
        blocking_check_seconds,
    })
}
