//! SHORTER TRANSITS: a pass over a finished plan that shortcuts each
//! transit against exactly the elements printed at that moment, keeping
//! only straight joint segments the collision checker proves clear
//! (conservative advancement), so the plan stays valid.
//!
//! First, wrist flips: a spherical wrist reaches every flange pose two
//! ways, (q4, q5, q6) and (q4 ± π, −q5, q6 ± π). Each bar's approach,
//! extrusion and retreat can run in either (the TCP path is the same), and
//! consecutive bars chosen independently often differ by such a flip (on
//! the duck the median transit turns a wrist joint by 3.2 rad). A dynamic
//! programme over the bars picks the variants that minimise the transits,
//! using a flipped block only where the checker proves it clear and a new
//! transit only as a proven-clear direct move.
//!
//! Then per transit: the direct move if it is clear; else the farthest
//! clear jump from each waypoint (greedy); then random shortcuts between
//! points on the path (not only waypoints), kept when clear and shorter in
//! time.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::timing::{segment_duration_s, JointLimits};
use crate::geometry::{CheckMethod, CollisionChecker};
use crate::motion::max_joint_gap_rad;
use crate::motion::MotionKind;
use crate::problem::PrintedSet;
use crate::robot::{distance_sq, Configuration};

/// What the pass did.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct ShortenReport {
    pub transits: usize,
    /// Transits whose path changed.
    pub shortened: usize,
    pub waypoints_before: usize,
    pub waypoints_after: usize,
    /// Sum of the transits' durations (rest-to-rest segments), seconds.
    pub joint_time_before_s: f64,
    pub joint_time_after_s: f64,
    pub segments_checked: usize,
    /// Bars whose approach, extrusion and retreat now run wrist-flipped.
    pub bars_flipped: usize,
}

/// A plan's motions as the pass changes them.
pub struct PlanMotion {
    pub kind: MotionKind,
    pub element: Option<usize>,
    pub path: Vec<Configuration>,
}

/// A transit's duration: rest-to-rest moves between its waypoints (as the
/// timing gives them), so a shortcut that adds stops must earn them.
fn path_time(path: &[Configuration], limits: &JointLimits) -> f64 {
    path.windows(2)
        .map(|w| segment_duration_s(&w[0], &w[1], limits))
        .sum()
}

fn lerp(a: &Configuration, b: &Configuration, t: f64) -> Configuration {
    std::array::from_fn(|k| a[k] + (b[k] - a[k]) * t)
}

/// Shortens every transit of `motions` in place. The checker must prove
/// segments (conservative advancement); `None` otherwise.
pub fn shorten_transits(
    motions: &mut [PlanMotion],
    checker: &CollisionChecker,
    element_count: usize,
    limits: &JointLimits,
    random_shortcuts: usize,
    seed: u64,
) -> Option<ShortenReport> {
    if checker.settings().method != CheckMethod::ConservativeAdvancement {
        return None;
    }
    let mut report = ShortenReport::default();
    for m in motions.iter().filter(|m| m.kind == MotionKind::Transit) {
        report.transits += 1;
        report.waypoints_before += m.path.len();
        report.joint_time_before_s += path_time(&m.path, limits);
    }
    let original: Vec<Vec<Configuration>> = motions.iter().map(|m| m.path.clone()).collect();
    report.bars_flipped = flip_wrists(motions, checker, element_count, limits);
    // The printed set at each transit, then every transit on its own
    // (independent, so in parallel; each has its own seed).
    let mut printed = PrintedSet::empty(element_count);
    let mut jobs: Vec<(usize, PrintedSet)> = Vec::new();
    for (i, m) in motions.iter().enumerate() {
        if m.kind == MotionKind::Extrusion {
            if let Some(e) = m.element {
                printed.insert(e);
            }
        } else if m.kind == MotionKind::Transit && m.path.len() >= 2 {
            jobs.push((i, printed.clone()));
        }
    }
    let results: Vec<(usize, Vec<Configuration>, usize)> = jobs
        .par_iter()
        .map(|(i, set)| {
            let (path, checks) = shorten_one(
                &motions[*i].path,
                checker,
                set,
                limits,
                random_shortcuts,
                seed ^ (*i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
            );
            (*i, path, checks)
        })
        .collect();
    for (i, path, checks) in results {
        report.segments_checked += checks;
        motions[i].path = path;
    }
    for (i, m) in motions.iter().enumerate() {
        if m.kind != MotionKind::Transit {
            continue;
        }
        if m.path != original[i] {
            report.shortened += 1;
        }
        report.waypoints_after += m.path.len();
        report.joint_time_after_s += path_time(&m.path, limits);
    }
    Some(report)
}

/// One transit shortened: the direct move, else greedy farthest jumps,
/// then random shortcuts; each segment proven clear among `printed`.
/// Returns the path (the original if nothing was faster) and the number of
/// segments checked.
fn shorten_one(
    path: &[Configuration],
    checker: &CollisionChecker,
    printed: &PrintedSet,
    limits: &JointLimits,
    random_shortcuts: usize,
    seed: u64,
) -> (Vec<Configuration>, usize) {
    let before = path_time(path, limits);
    let mut checks = 0usize;
    let mut clear = |a: &Configuration, b: &Configuration| {
        checks += 1;
        checker.segment_collision(a, b, printed).is_none()
    };
    let path = path;
    let (start, goal) = (path[0], *path.last().unwrap());
    let mut best: Vec<Configuration> = if path.len() > 2 && clear(&start, &goal) {
        vec![start, goal]
    } else {
        // Greedy: from each kept waypoint, the farthest one reachable.
        let mut out = vec![start];
        let mut at = 0;
        while at + 1 < path.len() {
            let mut next = at + 1;
            for j in (at + 2..path.len()).rev() {
                if clear(&path[at], &path[j]) {
                    next = j;
                    break;
                }
            }
            out.push(path[next]);
            at = next;
        }
        out
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..random_shortcuts {
        if best.len() < 3 {
            break;
        }
        // Two points on different segments, joined straight.
        let s1 = rng.random_range(0..best.len() - 2);
        let s2 = rng.random_range(s1 + 1..best.len() - 1);
        let (t1, t2): (f64, f64) = (rng.random(), rng.random());
        let p1 = lerp(&best[s1], &best[s1 + 1], t1);
        let p2 = lerp(&best[s2], &best[s2 + 1], t2);
        let mut candidate = best[..=s1].to_vec();
        candidate.push(p1);
        candidate.push(p2);
        candidate.extend_from_slice(&best[s2 + 1..]);
        candidate.dedup_by(|a, b| crate::motion::max_joint_gap_rad(a, b) == 0.0);
        if path_time(&candidate, limits) + 1e-9 < path_time(&best, limits) && clear(&p1, &p2) {
            best = candidate;
        }
    }
    let after = path_time(&best, limits);
    if after + 1e-12 < before || best.len() < path.len() {
        (best, checks)
    } else {
        (path.to_vec(), checks)
    }
}

/// The same flange pose with the wrist flipped, within the limits; `None`
/// if no flip of `q` keeps every joint in range.
fn flipped(q: &Configuration, robot: &crate::robot::Robot) -> Option<Configuration> {
    use std::f64::consts::PI;
    for s4 in [-PI, PI] {
        for s6 in [-PI, PI] {
            let f = [q[0], q[1], q[2], q[3] + s4, -q[4], q[5] + s6];
            if robot.within_limits(&f) {
                return Some(f);
            }
        }
    }
    None
}

/// The flipped block (approach, extrusion, retreat) if every waypoint has
/// a flip with the same TCP pose, the flips are continuous along it (no
/// joint jumps more than the block itself does), and the checker proves
/// each motion clear against what is printed then.
fn flipped_block(
    block: [&[Configuration]; 3],
    checker: &CollisionChecker,
    before: &PrintedSet,
    after: &PrintedSet,
) -> Option<[Vec<Configuration>; 3]> {
    let robot = checker.robot();
    let mut out: [Vec<Configuration>; 3] = Default::default();
    // (original, flipped) of the previous waypoint.
    let mut prev: Option<(Configuration, Configuration)> = None;
    for (i, path) in block.iter().enumerate() {
        for q in path.iter() {
            let first = flipped(q, robot)?;
            // Continue the branch of the previous flip: the ±π choices
            // differ by 2π, and the nearest one keeps the motion continuous.
            let f = match prev {
                None => first,
                Some((_, pf)) => {
                    let mut best = first;
                    for s4 in [-2.0, 0.0, 2.0] {
                        for s6 in [-2.0, 0.0, 2.0] {
                            let mut c = first;
                            c[3] += s4 * std::f64::consts::PI;
                            c[5] += s6 * std::f64::consts::PI;
                            if robot.within_limits(&c)
                                && distance_sq(&c, &pf) < distance_sq(&best, &pf)
                            {
                                best = c;
                            }
                        }
                    }
                    best
                }
            };
            let (a, b) = (robot.tcp_pose(q), robot.tcp_pose(&f));
            if (a.translation.vector - b.translation.vector).norm() > 1e-9
                || a.rotation.angle_to(&b.rotation) > 1e-9
            {
                return None;
            }
            // No joint may jump more than the original path does here.
            if let Some((pq, pf)) = prev {
                if max_joint_gap_rad(&pf, &f) > max_joint_gap_rad(&pq, q) + 1e-6 {
                    return None;
                }
            }
            out[i].push(f);
            prev = Some((*q, f));
        }
    }
    let printed = [before, before, after];
    for (path, set) in out.iter().zip(printed) {
        if checker.path_collision(path, set).is_some() {
            return None;
        }
    }
    Some(out)
}

/// Chooses, per bar, the wrist variant that minimises the transits (a
/// dynamic programme over the bars) and rewrites the blocks and transits
/// it changes. Returns the number of bars flipped.
fn flip_wrists(
    motions: &mut [PlanMotion],
    checker: &CollisionChecker,
    element_count: usize,
    limits: &JointLimits,
) -> usize {
    // The plan's shape: transit, then (approach, extrusion, retreat, transit) per bar.
    let n = motions.len();
    if n < 5 || (n - 1) % 4 != 0 {
        return 0;
    }
    let bars = (n - 1) / 4;
    let shape_ok = (0..bars).all(|j| {
        motions[4 * j].kind == MotionKind::Transit
            && motions[4 * j + 1].kind == MotionKind::Approach
            && motions[4 * j + 2].kind == MotionKind::Extrusion
            && motions[4 * j + 3].kind == MotionKind::Retreat
    }) && motions[n - 1].kind == MotionKind::Transit;
    if !shape_ok {
        return 0;
    }
    // Printed sets before each bar and after it.
    let mut sets = Vec::with_capacity(bars + 1);
    let mut printed = PrintedSet::empty(element_count);
    sets.push(printed.clone());
    for j in 0..bars {
        if let Some(e) = motions[4 * j + 2].element {
            printed.insert(e);
        }
        sets.push(printed.clone());
    }
    // Variants per bar: 0 the plan's, 1 the flip where proven clear.
    let flips: Vec<Option<[Vec<Configuration>; 3]>> = (0..bars)
        .into_par_iter()
        .map(|j| {
            flipped_block(
                [
                    &motions[4 * j + 1].path,
                    &motions[4 * j + 2].path,
                    &motions[4 * j + 3].path,
                ],
                checker,
                &sets[j],
                &sets[j + 1],
            )
        })
        .collect();
    let orig_ends: Vec<(Configuration, Configuration)> = (0..bars)
        .map(|j| {
            (
                motions[4 * j + 1].path[0],
                *motions[4 * j + 3].path.last().unwrap(),
            )
        })
        .collect();
    let orig_transits: Vec<Vec<Configuration>> =
        (0..=bars).map(|t| motions[4 * t].path.clone()).collect();
    let ends = |j: usize, v: usize| -> (Configuration, Configuration) {
        match (v, &flips[j]) {
            (1, Some(f)) => (f[0][0], *f[2].last().unwrap()),
            _ => orig_ends[j],
        }
    };
    let variants = |j: usize| if flips[j].is_some() { 2 } else { 1 };
    // Transit t joins bar t−1's end (or the start) to bar t's start (or the end).
    let transit_cost =
        |t: usize, from: Configuration, to: Configuration, original: bool| -> (f64, bool) {
            let orig = &orig_transits[t];
            let direct = segment_duration_s(&from, &to, limits);
            let orig_time = path_time(orig, limits);
            if original && orig_time <= direct + 1e-9 {
                return (orig_time, false);
            }
            if checker.segment_collision(&from, &to, &sets[t]).is_none() {
                (direct, true)
            } else if original {
                (orig_time, false)
            } else {
                (f64::INFINITY, false)
            }
        };
    let start = motions[0].path[0];
    let end = *motions[n - 1].path.last().unwrap();
    // Transit t joins bar t−1's end variant a (or the start) to bar t's
    // start variant b (or the end); every pair's cost, in parallel.
    let na = |t: usize| if t == 0 { 1 } else { variants(t - 1) };
    let nb = |t: usize| if t == bars { 1 } else { variants(t) };
    let table: Vec<Vec<(f64, bool)>> = (0..=bars)
        .into_par_iter()
        .map(|t| {
            let mut row = Vec::with_capacity(na(t) * nb(t));
            for a in 0..na(t) {
                for b in 0..nb(t) {
                    let from = if t == 0 { start } else { ends(t - 1, a).1 };
                    let to = if t == bars { end } else { ends(t, b).0 };
                    row.push(transit_cost(t, from, to, a == 0 && b == 0));
                }
            }
            row
        })
        .collect();
    let cost_of = |t: usize, a: usize, b: usize| table[t][a * nb(t) + b].0;
    // cost[v] of the best way to bar j in variant v, and its predecessor.
    let mut cost: Vec<f64> = (0..variants(0)).map(|v| cost_of(0, 0, v)).collect();
    let mut back: Vec<Vec<usize>> = vec![vec![0; variants(0)]];
    for j in 1..bars {
        let mut next = vec![f64::INFINITY; variants(j)];
        let mut from = vec![0; variants(j)];
        for (b, nbest) in next.iter_mut().enumerate() {
            for (a, ca) in cost.iter().enumerate() {
                let c = ca + cost_of(j, a, b);
                if c < *nbest {
                    *nbest = c;
                    from[b] = a;
                }
            }
        }
        cost = next;
        back.push(from);
    }
    let (mut v, _) = cost
        .iter()
        .enumerate()
        .map(|(a, c)| (a, c + cost_of(bars, a, 0)))
        .fold(
            (0, f64::INFINITY),
            |best, x| if x.1 < best.1 { x } else { best },
        );
    let mut choice = vec![0; bars];
    for j in (0..bars).rev() {
        choice[j] = v;
        v = back[j][v];
    }
    // Rewrite the flipped blocks, then every transit whose ends moved.
    let mut flipped_bars = 0;
    for j in 0..bars {
        if choice[j] == 1 {
            let f = flips[j].clone().expect("chosen only where it exists");
            let [a, e, r] = f;
            motions[4 * j + 1].path = a;
            motions[4 * j + 2].path = e;
            motions[4 * j + 3].path = r;
            flipped_bars += 1;
        }
    }
    for t in 0..=bars {
        let a = if t == 0 { 0 } else { choice[t - 1] };
        let b = if t == bars { 0 } else { choice[t] };
        if table[t][a * nb(t) + b].1 {
            let from = if t == 0 {
                start
            } else {
                *motions[4 * t - 1].path.last().unwrap()
            };
            let to = if t == bars {
                end
            } else {
                motions[4 * t + 1].path[0]
            };
            motions[4 * t].path = vec![from, to];
        }
    }
    flipped_bars
}
