//! FORWARDCHECK's draws, computed once whatever is printed: for each tool
//! orientation drawn for an element, the IK branches the robot can follow
//! (reach, continuity, floor, itself: nothing that depends on the printed
//! set), each with the set of elements it would run into. Whether the
//! element can still be extruded under a printed set P is then a question
//! of set intersection, "some branch among the first draws meets nothing
//! in P", answered without a collision check, so a look-ahead over every
//! element on the boundary costs a few bit tests per element.

use nalgebra::UnitQuaternion;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::extrusion::ExtrusionPlanner;
use super::max_joint_gap_rad;
use crate::geometry::{Obstacle, StepCache};
use crate::problem::PrintedSet;
use crate::robot::Configuration;

/// One drawn tool orientation and the branches of it that the robot can
/// follow, each with its hit set (sorted, without duplicates).
#[derive(Clone, Debug)]
pub struct ObstructedDraw {
    pub from: usize,
    pub to: usize,
    pub orientation: UnitQuaternion<f64>,
    /// Empty when no branch can be followed even with nothing printed.
    pub branches: Vec<(Configuration, Vec<u32>)>,
}

impl ObstructedDraw {
    /// The first branch that meets no element of `printed`.
    pub fn free_branch(&self, printed: &PrintedSet) -> Option<&Configuration> {
        self.branches
            .iter()
            .find(|(_, hits)| hits.iter().all(|&x| !printed.contains(x as usize)))
            .map(|(q0, _)| q0)
    }
}

/// Which draws a question looks at: the first `budget` feasible draws
/// among the first `max_draws` draws (SAMPLEEXTRUSION's budget).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DrawWindow {
    pub budget: usize,
    pub max_draws: usize,
}

/// The draws of one element from a fixed set of start nodes, extended on
/// demand: a pure function of the element, the start nodes and the seed.
#[derive(Clone, Debug)]
pub struct ObstructionStream {
    element: usize,
    starts: Vec<usize>,
    rng: ChaCha8Rng,
    /// Draws the robot can follow, with the index of the draw among all
    /// draws (those with no IK or no feasible branch included).
    draws: Vec<(usize, ObstructedDraw)>,
    /// Draws made so far, feasible or not.
    drawn: usize,
    /// The element cannot be drawn for (zero length).
    exhausted: bool,
}

impl ObstructionStream {
    /// The draws of `element` from `starts` (its printed or grounded ends).
    pub fn new(element: usize, starts: Vec<usize>, seed: u64) -> Self {
        ObstructionStream {
            element,
            starts,
            rng: ChaCha8Rng::seed_from_u64(seed),
            draws: Vec::new(),
            drawn: 0,
            exhausted: false,
        }
    }

    /// The first of the window's feasible draws from the `first`-th on
    /// with a branch that meets no element of `printed`: its index among
    /// the feasible draws, and the draw; and how many draws this call had
    /// to compute. Draws are computed as they are needed, so the answer
    /// does not depend on what was asked before.
    pub fn free_draw(
        &mut self,
        planner: &ExtrusionPlanner,
        printed: &PrintedSet,
        window: DrawWindow,
        first: usize,
    ) -> (Option<(usize, &ObstructedDraw)>, usize) {
        let DrawWindow { budget, max_draws } = window;
        let mut computed = 0;
        let mut k = first;
        while k < budget {
            if k == self.draws.len() {
                if self.exhausted || self.drawn >= max_draws {
                    break;
                }
                self.drawn += 1;
                computed += 1;
                match planner.obstructed_draw(self.element, &self.starts, &mut self.rng) {
                    None => self.exhausted = true,
                    Some(d) if d.branches.is_empty() => {}
                    Some(d) => self.draws.push((self.drawn - 1, d)),
                }
                continue;
            }
            let (index, draw) = &self.draws[k];
            if *index >= max_draws {
                break;
            }
            if draw.free_branch(printed).is_some() {
                return (Some((k, &self.draws[k].1)), computed);
            }
            k += 1;
        }
        (None, computed)
    }

    /// After [`Self::free_draw`] found none in `window` for `printed`: the
    /// branch among the window's draws that meets the fewest printed
    /// elements (the first among equals), where a refinement against
    /// `printed` may start.
    pub fn nearest_branch(
        &self,
        printed: &PrintedSet,
        window: DrawWindow,
    ) -> Option<(&ObstructedDraw, &Configuration)> {
        let DrawWindow { budget, max_draws } = window;
        self.draws
            .iter()
            .take(budget)
            .take_while(|(index, _)| *index < max_draws)
            .flat_map(|(_, d)| d.branches.iter().map(move |(q0, hits)| (d, q0, hits)))
            .min_by_key(|(_, _, hits)| {
                hits.iter()
                    .filter(|&&x| printed.contains(x as usize))
                    .count()
            })
            .map(|(d, q0, _)| (d, q0))
    }

    /// After [`Self::free_draw`] found none in `window` for `printed`: a small set of
    /// printed elements that meets every branch of the same draws, in
    /// increasing order. With all of them printed (and the element's
    /// printed ends the same, so the same stream), the element cannot be
    /// extruded at this budget or any lower one, whatever else is printed:
    /// the draws are the same and each branch still meets one of them.
    /// Chosen greedily, the element meeting the most branches first.
    pub fn conflict(&self, printed: &PrintedSet, window: DrawWindow) -> Vec<u32> {
        let DrawWindow { budget, max_draws } = window;
        let mut open: Vec<Vec<u32>> = self
            .draws
            .iter()
            .take(budget)
            .take_while(|(index, _)| *index < max_draws)
            .flat_map(|(_, d)| d.branches.iter())
            .map(|(_, hits)| {
                hits.iter()
                    .copied()
                    .filter(|&x| printed.contains(x as usize))
                    .collect()
            })
            .collect();
        let mut chosen = Vec::new();
        let mut count: std::collections::BTreeMap<u32, usize> = Default::default();
        while !open.is_empty() {
            count.clear();
            for hits in &open {
                for &x in hits {
                    *count.entry(x).or_default() += 1;
                }
            }
            // Most branches met; the lowest index among equals.
            let Some((&best, _)) = count.iter().max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0)))
            else {
                break;
            };
            chosen.push(best);
            open.retain(|hits| !hits.contains(&best));
        }
        chosen.sort_unstable();
        chosen
    }
}

impl ExtrusionPlanner {
    /// One draw of SAMPLEEXTRUSION's candidates for `element` (a start node
    /// among `starts`, a tool orientation, every IK branch), with what each
    /// branch would run into among all the other elements. `None` for a
    /// zero-length element.
    pub fn obstructed_draw(
        &self,
        element: usize,
        starts: &[usize],
        rng: &mut ChaCha8Rng,
    ) -> Option<ObstructedDraw> {
        let mut solutions = Vec::new();
        let (from, to, orientation, poses) =
            self.draw_candidate(element, starts, rng, &mut solutions)?;
        let retreat_start = poses.retreat_start();
        // The extruder in the floor: every branch fails its first check.
        let branches = if self.checker().tool_in_floor(&poses.all[0]) {
            Vec::new()
        } else {
            solutions
                .iter()
                .filter_map(|q0| {
                    self.branch_hits(element, q0, &poses.all, retreat_start)
                        .map(|hits| (*q0, hits))
                })
                .collect()
        };
        Some(ObstructedDraw {
            from,
            to,
            orientation,
            branches,
        })
    }

    /// The elements one IK branch runs into at its waypoints (the retreat
    /// among the element itself too); `None` when the branch cannot be
    /// followed whatever is printed (reach, a joint jump, the floor, the
    /// robot itself, the retreat through the element). Each element met is
    /// removed and the waypoint checked again, so the set is every element
    /// the branch touches there. The motion between waypoints is not
    /// checked: a look-ahead only prunes, and one that prunes less never
    /// loses a plan; what the search executes is proven by
    /// SAMPLEEXTRUSION itself.
    fn branch_hits(
        &self,
        element: usize,
        q0: &Configuration,
        poses: &[nalgebra::Isometry3<f64>],
        retreat_start: usize,
    ) -> Option<Vec<u32>> {
        let checker = self.checker();
        let robot = checker.robot();
        let nothing = PrintedSet::empty(self.element_nodes().len());
        // The first waypoint against the floor and the robot itself, before
        // any IK: most draws by a bar on the floor fail there, with the tool
        // in the floor (the same answer as after the IK, found sooner).
        if checker.collision(q0, &nothing).is_some() {
            return None;
        }
        // Then the whole branch: most that fail do so on reach or a jump,
        // with no collision check spent.
        let mut path = Vec::with_capacity(poses.len());
        path.push(*q0);
        for pose in &poses[1..] {
            let prev = path.last().expect("non-empty");
            let q = robot.ik().closest(pose, &robot.limits, prev)?;
            if max_joint_gap_rad(&q, prev) > self.settings.max_joint_step_rad {
                return None;
            }
            path.push(q);
        }
        // Then the floor and the robot itself, at every waypoint: a branch
        // that fails there needs no element checked. Coarse to fine (the
        // ends, the middle, the quarters, …): a branch that dips into the
        // floor does so over a run of waypoints, found in a few checks.
        if coarse_to_fine(path.len())
            .filter(|&j| j != 0)
            .any(|j| checker.collision(&path[j], &nothing).is_some())
        {
            return None;
        }
        let m = self.element_nodes().len();
        let mut hits = Vec::new();
        if checker.settings().clearance_m > 0.0 {
            // Nearer than the clearance counts: one element at a time.
            let mut before = PrintedSet::full(m).without(element);
            let mut after = PrintedSet::full(m);
            for (j, q) in path.iter().enumerate() {
                loop {
                    let obstacles = if j >= retreat_start { &after } else { &before };
                    let Some(c) = checker.collision(q, obstacles) else {
                        break;
                    };
                    match c.obstacle {
                        Obstacle::Element(x) if x != element => {
                            hits.push(x);
                            before.remove(x);
                            after.remove(x);
                        }
                        _ => return None,
                    }
                }
            }
        } else {
            // Approach and extrusion among every other element; the retreat
            // among them and the element itself, which it must not touch.
            // Each element found is not looked for again.
            let mut others = PrintedSet::full(m).without(element);
            let just = PrintedSet::empty(m).with(element);
            let mut touched = Vec::new();
            // Waypoints 1 mm apart: each reuses the last one's BVH queries.
            let mut cache = StepCache::default();
            for (j, q) in path.iter().enumerate() {
                touched.clear();
                if j >= retreat_start {
                    checker.touched_elements_stepped(q, &just, &mut touched, &mut cache);
                    if !touched.is_empty() {
                        return None;
                    }
                }
                checker.touched_elements_stepped(q, &others, &mut touched, &mut cache);
                for &x in &touched {
                    others.remove(x);
                    hits.push(x);
                }
            }
        }
        hits.sort_unstable();
        hits.dedup();
        Some(hits.into_iter().map(|x| x as u32).collect())
    }
}

/// Every index of `0..n` once: the last, then 0, then the odd multiples
/// of each power of two from the largest down (the middle, the quarters, …).
fn coarse_to_fine(n: usize) -> impl Iterator<Item = usize> {
    let top = n.next_power_of_two();
    let last = n.saturating_sub(1);
    let strides = std::iter::successors(Some(top), |s| (*s > 1).then_some(s / 2));
    (n > 0)
        .then_some(last)
        .into_iter()
        .chain(strides.flat_map(move |s| {
            (0..n)
                .step_by(s)
                .filter(move |&j| (s == top || j % (2 * s) != 0) && j != last)
        }))
}

#[cfg(test)]
mod tests {
    use super::coarse_to_fine;

    #[test]
    fn coarse_to_fine_visits_every_waypoint_once_ends_first() {
        for n in 0..70 {
            let order: Vec<usize> = coarse_to_fine(n).collect();
            let mut sorted = order.clone();
            sorted.sort_unstable();
            assert_eq!(sorted, (0..n).collect::<Vec<_>>(), "n = {n}");
            if n >= 3 {
                assert_eq!(order[..2], [n - 1, 0]);
            }
        }
    }
}
