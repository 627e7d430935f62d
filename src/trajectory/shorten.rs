//! SHORTER TRANSITS: a pass over a finished plan that shortcuts each
//! transit against exactly the elements printed at that moment, keeping
//! only straight joint segments the collision checker proves clear
//! (conservative advancement), so the plan stays valid.
//!
//! Per transit: the direct move if it is clear; else the farthest clear
//! jump from each waypoint (greedy); then random shortcuts between points
//! on the path (not only waypoints), kept when clear and shorter in time.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::timing::{segment_duration_s, JointLimits};
use crate::geometry::{CheckMethod, CollisionChecker};
use crate::motion::MotionKind;
use crate::problem::PrintedSet;
use crate::robot::Configuration;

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
    let mut printed = PrintedSet::empty(element_count);
    for (i, m) in motions.iter_mut().enumerate() {
        if m.kind == MotionKind::Extrusion {
            if let Some(e) = m.element {
                printed.insert(e);
            }
            continue;
        }
        if m.kind != MotionKind::Transit || m.path.len() < 2 {
            continue;
        }
        report.transits += 1;
        report.waypoints_before += m.path.len();
        let before = path_time(&m.path, limits);
        report.joint_time_before_s += before;
        let mut checks = 0usize;
        let mut clear = |a: &Configuration, b: &Configuration| {
            checks += 1;
            checker.segment_collision(a, b, &printed).is_none()
        };
        let path = &m.path;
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
        let mut rng =
            ChaCha8Rng::seed_from_u64(seed ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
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
        report.segments_checked += checks;
        let after = path_time(&best, limits);
        if after + 1e-12 < before || best.len() < m.path.len() {
            report.shortened += 1;
            m.path = best;
        }
        report.waypoints_after += m.path.len();
        report.joint_time_after_s += path_time(&m.path, limits);
    }
    Some(report)
}
