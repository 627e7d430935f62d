//! PLANMOTION(q, q', P; i): the straight joint-space motion or one of a
//! few fixed detours when one is clear, else RRT-Connect in joint space,
//! then shortcut smoothing. Every edge is checked by the collision model's
//! motion check (proven clear by conservative advancement by default)
//! against P, the floor and the robot itself.

use nalgebra::{Translation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::max_joint_gap_rad;
use crate::geometry::{CheckMethod, CollisionChecker, Contact};
use crate::problem::PrintedSet;
use crate::robot::{Configuration, DOF};

/// Parameters of transit planning.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct TransitSettings {
    /// RRT-Connect iterations at attempt 0; attempt i gets (i + 1) times as many.
    pub iterations_per_attempt: usize,
    /// Largest joint change of one tree extension (rad, per joint).
    pub extend_step_rad: f64,
    /// Shortcut attempts on the found path.
    pub smoothing_iterations: usize,
}

impl Default for TransitSettings {
    fn default() -> Self {
        TransitSettings {
            iterations_per_attempt: 500,
            extend_step_rad: 0.3,
            smoothing_iterations: 60,
        }
    }
}

/// Work done by one call.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct TransitStats {
    pub iterations: usize,
    pub tree_nodes: usize,
    pub shortcuts: usize,
    /// The straight joint-space motion was proven clear: no search.
    pub direct: bool,
    /// One of the fixed detours of [`via_paths`] was proven clear: no search.
    pub via: bool,
    /// RRT-Connect searched with quick edge checks and the path was proven
    /// after (else each edge was proven as it was added).
    pub proven_after: bool,
}

/// Why PLANMOTION found nothing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TransitFailure {
    StartInvalid(Option<Contact>),
    GoalInvalid(Option<Contact>),
    /// The iteration budget ran out.
    Exhausted,
}

impl std::fmt::Display for TransitFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TransitFailure::StartInvalid(c) => write!(f, "start configuration invalid ({c:?})"),
            TransitFailure::GoalInvalid(c) => write!(f, "goal configuration invalid ({c:?})"),
            TransitFailure::Exhausted => {
                write!(f, "no collision-free transit within the iteration budget")
            }
        }
    }
}

struct Tree {
    nodes: Vec<Configuration>,
    parent: Vec<usize>,
}

impl Tree {
    fn new(root: Configuration) -> Self {
        Tree {
            nodes: vec![root],
            parent: vec![usize::MAX],
        }
    }

    fn nearest(&self, q: &Configuration) -> usize {
        let mut best = (f64::INFINITY, 0);
        for (i, n) in self.nodes.iter().enumerate() {
            let d = crate::robot::distance_sq(n, q);
            if d < best.0 {
                best = (d, i);
            }
        }
        best.1
    }

    fn path_to_root(&self, mut i: usize) -> Vec<Configuration> {
        let mut out = Vec::new();
        while i != usize::MAX {
            out.push(self.nodes[i]);
            i = self.parent[i];
        }
        out
    }
}

enum Extend {
    Reached(usize),
    Advanced(usize),
    Trapped,
}

/// How RRT-Connect checks its edges: `Quick` at a coarse sampled
/// resolution (the path found is proven after), `Proven` each edge as it
/// is added.
#[derive(Clone, Copy, PartialEq, Eq)]
enum EdgeCheck {
    Quick,
    Proven,
}

fn edge_blocked(
    check: EdgeCheck,
    checker: &CollisionChecker,
    a: &Configuration,
    b: &Configuration,
    printed: &PrintedSet,
) -> bool {
    match check {
        EdgeCheck::Quick => checker.quick_segment_collision(a, b, printed).is_some(),
        EdgeCheck::Proven => checker.segment_collision(a, b, printed).is_some(),
    }
}

/// One RRT extension of `tree` toward `target`, at most `step` per joint.
fn extend(
    tree: &mut Tree,
    target: &Configuration,
    step: f64,
    checker: &CollisionChecker,
    printed: &PrintedSet,
    check: EdgeCheck,
) -> Extend {
    let near = tree.nearest(target);
    let from = tree.nodes[near];
    let gap = max_joint_gap_rad(&from, target);
    let (q, reached) = if gap <= step {
        (*target, true)
    } else {
        let t = step / gap;
        let mut q = [0.0; DOF];
        for k in 0..DOF {
            q[k] = from[k] + (target[k] - from[k]) * t;
        }
        (q, false)
    };
    if edge_blocked(check, checker, &from, &q, printed) {
        return Extend::Trapped;
    }
    tree.nodes.push(q);
    tree.parent.push(near);
    let i = tree.nodes.len() - 1;
    if reached {
        Extend::Reached(i)
    } else {
        Extend::Advanced(i)
    }
}

/// Plans a collision-free joint path from `start` to `goal` (both included)
/// avoiding the elements of `printed`, or says why it could not.
pub fn plan_motion(
    checker: &CollisionChecker,
    start: &Configuration,
    goal: &Configuration,
    printed: &PrintedSet,
    attempt: u32,
    seed: u64,
    settings: &TransitSettings,
) -> (Result<Vec<Configuration>, TransitFailure>, TransitStats) {
    let mut stats = TransitStats::default();
    let robot = checker.robot();
    if !robot.within_limits(start) {
        return (Err(TransitFailure::StartInvalid(None)), stats);
    }
    if let Some(c) = checker.collision(start, printed) {
        return (Err(TransitFailure::StartInvalid(Some(c))), stats);
    }
    if !robot.within_limits(goal) {
        return (Err(TransitFailure::GoalInvalid(None)), stats);
    }
    if let Some(c) = checker.collision(goal, printed) {
        return (Err(TransitFailure::GoalInvalid(Some(c))), stats);
    }
    // The straight motion, then a few fixed detours, before any search.
    // Each is screened with a coarse sampled check (a fraction of a
    // proof's cost) and proven only when it passes.
    let screened = |path: &[Configuration]| {
        path.iter().all(|q| robot.within_limits(q))
            && path.windows(2).all(|w| {
                checker
                    .coarse_segment_collision(&w[0], &w[1], printed, SCREEN_STEP_FACTOR)
                    .is_none()
            })
            && checker.path_collision(path, printed).is_none()
    };
    let direct = [*start, *goal];
    if screened(&direct) {
        stats.direct = true;
        return (Ok(direct.to_vec()), stats);
    }
    for path in via_paths(checker, start, goal) {
        if screened(&path) {
            stats.via = true;
            return (Ok(path), stats);
        }
    }
    let budget = settings.iterations_per_attempt * (attempt as usize + 1);
    // Searching with quick edge checks and proving the one path found costs
    // a fraction of proving every edge tried; if the proof fails (something
    // lies between samples), search again with quick checks from another
    // seed (a new path, seldom through the same gap), and only then proving
    // each edge. The seed of search `round` is derived from `seed`.
    let search = |check: EdgeCheck, stats: &mut TransitStats, round: u64| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ round.wrapping_mul(0x9e37_79b9_7f4a_7c15));
        rrt_connect(
            checker, start, goal, printed, budget, settings, &mut rng, check, stats,
        )
    };
    if checker.settings().method == CheckMethod::ConservativeAdvancement {
        for round in 0..QUICK_SEARCHES {
            let mut quick_stats = TransitStats::default();
            let found = search(EdgeCheck::Quick, &mut quick_stats, round);
            stats.iterations += quick_stats.iterations;
            match found {
                Some(path) if checker.path_collision(&path, printed).is_none() => {
                    quick_stats.proven_after = true;
                    quick_stats.iterations = stats.iterations;
                    return (Ok(path), quick_stats);
                }
                Some(_) => {}
                // The quick checks let more through than proofs: a search with
                // them that finds nothing would find nothing proving either.
                None if round == 0 => return (Err(TransitFailure::Exhausted), quick_stats),
                None => break,
            }
        }
    }
    match search(EdgeCheck::Proven, &mut stats, 0) {
        Some(path) => (Ok(path), stats),
        None => (Err(TransitFailure::Exhausted), stats),
    }
}

/// How much coarser than the sampled resolution the straight motion and
/// the fixed detours are screened before their proof: 32 mm per joint
/// lever. A blocked detour mostly sweeps the extruder through bars over a
/// long stretch, which few samples find; a free one pays for every sample
/// and then for its proof anyway. Which detour is taken does not depend on
/// it (the first one proven; a proof passes only what every screen does).
/// Duck transits replayed by `bench robot` under callgrind, total
/// instructions: factor 4 (the quick check's) 6.30 G, 8: 5.73, 16: 5.45,
/// 32: 5.31, 64: 5.64, 128: 6.36, no interior samples 11.8.
const SCREEN_STEP_FACTOR: usize = 16;

/// RRT-Connect searches with quick edge checks before one that proves
/// every edge. Duck transits replayed by `bench robot` (default robot, a
/// REGRESSION plan, 910 transits): 2 of the 97 that needed a search had
/// their quick path refused by the proof; proving every edge then cost
/// 183–193 ms of the replay's 1.20–1.42 s, and one more quick search from
/// another seed found a path the proof passed for both (1.00–1.03 s in all).
const QUICK_SEARCHES: u64 = 2;

/// Heights (m) of the lifts that [`via_paths`] tries, lowest first.
const LIFT_M: [f64; 3] = [0.05, 0.10, 0.15];

/// How far (m) [`via_paths`] backs the tool off along its axis.
const BACK_OFF_M: f64 = 0.10;

/// Fixed detours from `start` to `goal`, shortest first, for the common
/// transit that the straight joint motion cannot make: the wrist turns
/// first, then the arm moves (or the other way round); the tool is lifted
/// straight up (world z) at both ends, crosses over and comes down; it
/// backs off along its own axis; or it lifts and turns the wrist up there.
/// A transit starts and ends 10 mm from the structure with the wrist often
/// half a turn apart: turning it there sweeps the extruder through the
/// bars. On the duck (REGRESSION, default robot) the straight motion
/// makes 246 of 910 transits and these 567 more (RRT-Connect the last 97).
fn via_paths(
    checker: &CollisionChecker,
    start: &Configuration,
    goal: &Configuration,
) -> Vec<Vec<Configuration>> {
    let robot = checker.robot();
    let ik = robot.ik();
    // The configuration closest to `q` with the TCP moved by `d` (m), its
    // orientation kept.
    let moved = |q: &Configuration, d: Vector3<f64>| {
        let tcp = ik.tcp_pose(q);
        ik.closest(&(Translation3::from(d) * tcp), &robot.limits, q)
    };
    let back = |q: &Configuration| {
        let axis = ik.tcp_pose(q).rotation * Vector3::z();
        moved(q, -axis * BACK_OFF_M)
    };
    // `a` with the wrist joints (or the arm joints) already at `b`'s.
    let split = |a: &Configuration, b: &Configuration, arm_first: bool| {
        let mut w = *a;
        let (from, to) = if arm_first { (0, 3) } else { (3, DOF) };
        w[from..to].copy_from_slice(&b[from..to]);
        w
    };
    let mut out = vec![
        vec![*start, split(start, goal, false), *goal],
        vec![*start, split(start, goal, true), *goal],
    ];
    let lifts: Vec<_> = LIFT_M
        .iter()
        .map(|&h| moved(start, Vector3::z() * h).zip(moved(goal, Vector3::z() * h)))
        .collect();
    for (a, b) in lifts.iter().flatten() {
        out.push(vec![*start, *a, *b, *goal]);
    }
    if let Some((a, b)) = back(start).zip(back(goal)) {
        out.push(vec![*start, a, b, *goal]);
    }
    if let Some((a, b)) = lifts[1] {
        out.push(vec![*start, a, split(&a, &b, false), b, *goal]);
    }
    out
}

/// RRT-Connect from `start` to `goal` with `budget` iterations, then
/// shortcuts; edges checked as `check` says.
#[allow(clippy::too_many_arguments)]
fn rrt_connect(
    checker: &CollisionChecker,
    start: &Configuration,
    goal: &Configuration,
    printed: &PrintedSet,
    budget: usize,
    settings: &TransitSettings,
    rng: &mut ChaCha8Rng,
    check: EdgeCheck,
    stats: &mut TransitStats,
) -> Option<Vec<Configuration>> {
    let robot = checker.robot();
    let mut a = Tree::new(*start);
    let mut b = Tree::new(*goal);
    let mut a_is_start = true;
    let step = settings.extend_step_rad;
    for _ in 0..budget {
        stats.iterations += 1;
        let mut sample = [0.0; DOF];
        for (v, l) in sample.iter_mut().zip(&robot.limits) {
            *v = rng.random_range(l.lower_rad..=l.upper_rad);
        }
        let new = match extend(&mut a, &sample, step, checker, printed, check) {
            Extend::Trapped => None,
            Extend::Reached(i) | Extend::Advanced(i) => Some(i),
        };
        if let Some(i) = new {
            let target = a.nodes[i];
            // CONNECT: extend b toward the new node until reached or trapped.
            loop {
                match extend(&mut b, &target, step, checker, printed, check) {
                    Extend::Advanced(_) => continue,
                    Extend::Trapped => break,
                    Extend::Reached(j) => {
                        let mut from_a = a.path_to_root(i);
                        from_a.reverse();
                        let from_b = b.path_to_root(j);
                        from_a.extend(from_b.into_iter().skip(1));
                        if !a_is_start {
                            from_a.reverse();
                        }
                        stats.tree_nodes = a.nodes.len() + b.nodes.len();
                        return Some(smooth(
                            from_a,
                            checker,
                            printed,
                            settings.smoothing_iterations,
                            rng,
                            stats,
                            check,
                        ));
                    }
                }
            }
        }
        std::mem::swap(&mut a, &mut b);
        a_is_start = !a_is_start;
    }
    stats.tree_nodes = a.nodes.len() + b.nodes.len();
    None
}

/// Random shortcuts: replace the stretch between two waypoints by a
/// straight joint-space motion when that motion is collision-free.
fn smooth(
    mut path: Vec<Configuration>,
    checker: &CollisionChecker,
    printed: &PrintedSet,
    iterations: usize,
    rng: &mut ChaCha8Rng,
    stats: &mut TransitStats,
    check: EdgeCheck,
) -> Vec<Configuration> {
    // Shortcuts already found blocked on the current path are not checked
    // again (a 3-waypoint path has just one candidate).
    let mut blocked = std::collections::HashSet::new();
    for _ in 0..iterations {
        let n = path.len();
        if n <= 2 || blocked.len() >= (n - 1) * (n - 2) / 2 {
            break;
        }
        let i = rng.random_range(0..n - 2);
        let j = rng.random_range(i + 2..n);
        if blocked.contains(&(i, j)) {
            continue;
        }
        if !edge_blocked(check, checker, &path[i], &path[j], printed) {
            path.drain(i + 1..j);
            stats.shortcuts += 1;
            blocked.clear();
        } else {
            blocked.insert((i, j));
        }
    }
    path
}
