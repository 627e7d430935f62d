//! SAMPLEEXTRUSION(e, P; i): a start node, a tool orientation in the
//! hemisphere opposite the print direction, IK along the approach, the
//! element and the retreat with the orientation held constant and the IK
//! branch continuous, every configuration checked against P. When every
//! draw fails, a short random walk over orientations from the draw that
//! got furthest (the refinement) looks for the narrow free regions that
//! bars crowded at a node leave, which uniform draws almost never hit.
//! Where the extruder itself stopped most draws, a descent over tool
//! orientations follows its measured overlap with the floor and the bars
//! down to a free one (the tool descent), and only there places the arm.

use std::f64::consts::PI;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::max_joint_gap_rad;
use crate::geometry::{CheckMethod, CollisionChecker, Contact, Obstacle, StepCache};
use crate::problem::PrintedSet;
use crate::problem::Problem;
use crate::robot::Configuration;

/// Parameters of extrusion sampling (DESIGN.md, "Robot and geometry").
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ExtrusionSettings {
    /// Spacing of the TCP waypoints along the element and the retractions, in metres.
    pub waypoint_step_m: f64,
    /// Retraction distance ρ along the tool axis before and after extruding, in metres.
    pub retraction_m: f64,
    /// Tool orientations tried against the printed elements at attempt 0;
    /// attempt i tries (i + 1) times as many. Orientations the robot cannot
    /// realise whatever is printed (no IK, joint limits, a flip, the floor,
    /// itself) do not count: they are redrawn, up to `max_draws_factor` ×
    /// the budget, so bars on the floor with a narrow cone of feasible
    /// orientations are not starved.
    pub orientations_per_attempt: usize,
    pub max_draws_factor: usize,
    /// Largest joint change between consecutive waypoints (rad); a larger one
    /// means the IK branch flipped or the wrist passed a singularity.
    pub max_joint_step_rad: f64,
    /// Local refinement after the random draws fail: this many perturbed
    /// orientations at attempt 0 (attempt i tries (i + 1) times as many),
    /// walking from the draw that came closest. 0 turns it off.
    pub refine_steps_per_attempt: usize,
    /// Tool descent after the draws and the refinement fail, when a start
    /// node is grounded and most draws ended on the extruder itself (it
    /// met the floor or a bar before any other link did): this many measurements of the tool's
    /// violation at attempt 0 (attempt i: (i + 1) times as many). 0 turns
    /// it off.
    pub descent_steps_per_attempt: usize,
}

impl Default for ExtrusionSettings {
    fn default() -> Self {
        ExtrusionSettings {
            waypoint_step_m: 0.001,
            retraction_m: 0.01,
            orientations_per_attempt: 20,
            max_draws_factor: 10,
            max_joint_step_rad: 0.25,
            // On the duck with the default robot, seeds 0–4, one thread:
            // 10 steps solve all five in 58–89 s; without refinement two of
            // three time out at 150 s (the last of six bars meeting at a
            // floor node has 0 free orientations in 20 000 draws).
            refine_steps_per_attempt: 10,
            // The duck's floor node where six bars meet, the last bar
            // (243) with the other five printed: draws and refinement
            // extrude it in 1 call of 400 (3.0 ms a call), with 150
            // descent steps 27 of 400 (6.7 ms). Whole duck runs (default
            // robot, seeds 0–3, 2 threads): without descent 16–32 s
            // (4400–11 300 evaluations); 60 and 80 steps 15–18 s (2100–2900);
            // 100 steps 17–19 s, 150 steps 19–20 s, 40 steps 20 s (seed 0).
            descent_steps_per_attempt: 80,
        }
    }
}

/// A planned extrusion of one element: approach, extrusion, retreat, each a
/// joint path sampled at the TCP waypoints; the orientation is constant.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct ExtrusionTrajectory {
    pub element: usize,
    /// The node extrusion starts at.
    pub from: usize,
    pub to: usize,
    /// TCP orientation while extruding (world frame).
    pub tool_orientation: UnitQuaternion<f64>,
    /// From the retraction point above `from` down to `from` (first = τ_e(0)).
    pub approach: Vec<Configuration>,
    /// From `from` to `to`.
    pub extrusion: Vec<Configuration>,
    /// From `to` back along the tool axis (last = τ_e(1)).
    pub retreat: Vec<Configuration>,
}

impl ExtrusionTrajectory {
    /// τ_e(0): where the transit before this extrusion must end.
    pub fn first(&self) -> &Configuration {
        &self.approach[0]
    }

    /// τ_e(1): where the transit after this extrusion starts.
    pub fn last(&self) -> &Configuration {
        self.retreat.last().expect("retreat is never empty")
    }

    /// Every configuration in execution order (shared ends appear once).
    pub fn configurations(&self) -> impl Iterator<Item = &Configuration> {
        self.approach
            .iter()
            .chain(self.extrusion.iter().skip(1))
            .chain(self.retreat.iter().skip(1))
    }
}

/// What the samples of one call ran into.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct ExtrusionStats {
    /// Tool orientations tried.
    pub orientations: usize,
    /// Orientations with no IK solution at the first retraction point.
    pub no_ik: usize,
    /// IK branches followed from the first retraction point.
    pub branches: usize,
    /// Branches that left the workspace or the joint limits.
    pub unreachable: usize,
    /// Branches with a joint jump between waypoints.
    pub discontinuous: usize,
    /// Branches that collided.
    pub collisions: usize,
}

/// What a sweep of tool orientations for one element ran into.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExtrusionDiagnosis {
    pub orientations: usize,
    /// Orientations with at least one collision-free, continuous branch.
    pub free_orientations: usize,
    pub no_ik: usize,
    pub branches: usize,
    pub unreachable: usize,
    pub discontinuous: usize,
    /// The first contact of each colliding branch (link and obstacle), with
    /// how many branches hit it first; most frequent first.
    pub first_contacts: Vec<(Contact, usize)>,
}

/// Why SAMPLEEXTRUSION found nothing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExtrusionFailure {
    /// Neither end of the element is printed or grounded (it would float).
    NoStartNode,
    /// Every sample failed; the stats say how, `last_contact` what it hit last.
    Exhausted {
        stats: ExtrusionStats,
        last_contact: Option<Contact>,
    },
}

impl std::fmt::Display for ExtrusionFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ExtrusionFailure::NoStartNode => write!(f, "neither end is printed or grounded"),
            ExtrusionFailure::Exhausted { stats, .. } => write!(
                f,
                "no extrusion in {} orientations ({} without IK; {} IK branches: {} left the workspace, {} discontinuous, {} in collision)",
                stats.orientations, stats.no_ik, stats.branches, stats.unreachable, stats.discontinuous, stats.collisions
            ),
        }
    }
}

/// The result of one SAMPLEEXTRUSION call, with what its samples ran into.
pub type ExtrusionSample = (
    Result<ExtrusionTrajectory, ExtrusionFailure>,
    ExtrusionStats,
);

/// SAMPLEEXTRUSION for one structure and robot, with what does not change
/// between calls (node–element incidence) computed once.
#[derive(Clone)]
pub struct ExtrusionPlanner {
    pub(super) checker: CollisionChecker,
    pub(super) positions: Vec<Vector3<f64>>,
    pub(super) grounded: Vec<bool>,
    pub(super) node_elements: Vec<Vec<usize>>,
    pub(super) element_nodes: Vec<[usize; 2]>,
    pub settings: ExtrusionSettings,
    /// A branch whose screened waypoints (every [`SCREEN_STRIDE`]-th) pass
    /// the contact test is taken as found, unproven between them: only for the reach check (see
    /// [`Self::unreachable_elements`]), never for a trajectory that is used.
    screen_only: bool,
}

enum Branch {
    Found(Vec<Configuration>),
    Unreachable,
    Discontinuous,
    /// The first contact, and how many waypoints came before it.
    Collision(Contact, usize),
}

impl ExtrusionPlanner {
    pub fn new(problem: &Problem, checker: CollisionChecker, settings: ExtrusionSettings) -> Self {
        let mut node_elements = vec![Vec::new(); problem.nodes.len()];
        for (e, el) in problem.elements.iter().enumerate() {
            for &n in &el.nodes {
                node_elements[n].push(e);
            }
        }
        ExtrusionPlanner {
            checker,
            positions: problem
                .nodes
                .iter()
                .map(|n| Vector3::from(n.position_m))
                .collect(),
            grounded: problem.nodes.iter().map(|n| n.is_grounded).collect(),
            node_elements,
            element_nodes: problem.elements.iter().map(|e| e.nodes).collect(),
            settings,
            screen_only: false,
        }
    }

    pub fn checker(&self) -> &CollisionChecker {
        &self.checker
    }

    /// The end nodes of every element.
    pub fn element_nodes(&self) -> &[[usize; 2]] {
        &self.element_nodes
    }

    /// Whether node `n` is in N_P: grounded, or an end of a printed element.
    pub fn node_is_printed(&self, n: usize, printed: &PrintedSet) -> bool {
        self.grounded[n] || self.node_elements[n].iter().any(|&e| printed.contains(e))
    }

    /// SAMPLEEXTRUSION(e, P; i): the start node is sampled among e's ends in N_P.
    pub fn sample_extrusion(
        &self,
        element: usize,
        printed: &PrintedSet,
        attempt: u32,
        seed: u64,
    ) -> ExtrusionSample {
        let [a, b] = self.element_nodes[element];
        let starts: Vec<usize> = [a, b]
            .into_iter()
            .filter(|&n| self.node_is_printed(n, printed))
            .collect();
        self.sample_extrusion_from(element, &starts, printed, attempt, seed)
    }

    /// The elements SAMPLEEXTRUSION cannot extrude in either direction even
    /// with nothing printed (only the floor and the robot itself in the
    /// way), with why, in element order. More printed elements only add
    /// obstacles, so no sequence can print them: a structure placed out of
    /// reach is refused up front. Runs on the rayon pool; deterministic.
    ///
    /// A branch is taken as found once every [`SCREEN_STRIDE`]-th of its
    /// waypoints passes the contact test, unproven between them: the check
    /// only needs the failures, and each branch it fails still truly fails
    /// (no IK, a flip, a waypoint in contact). The trajectories it finds
    /// are dropped.
    pub fn unreachable_elements(&self, attempt: u32, seed: u64) -> Vec<(usize, ExtrusionFailure)> {
        use rayon::prelude::*;
        let empty = PrintedSet::empty(self.element_nodes.len());
        let screening = ExtrusionPlanner {
            screen_only: true,
            ..self.clone()
        };
        (0..self.element_nodes.len())
            .into_par_iter()
            .filter_map(|e| {
                let seed = element_seed(seed, e);
                let (r, _) = screening.sample_extrusion_from(
                    e,
                    &self.element_nodes[e],
                    &empty,
                    attempt,
                    seed,
                );
                r.err().map(|f| (e, f))
            })
            .collect()
    }

    /// SAMPLEEXTRUSION with the allowed start nodes given (both ends, or one
    /// when the direction is fixed).
    pub fn sample_extrusion_from(
        &self,
        element: usize,
        starts: &[usize],
        printed: &PrintedSet,
        attempt: u32,
        seed: u64,
    ) -> ExtrusionSample {
        self.sample_extrusion_recording(element, starts, printed, attempt, seed, &mut |_| {})
    }

    /// [`sample_extrusion_from`](Self::sample_extrusion_from), telling
    /// `on_blocker` every printed element a branch ran into first. When it
    /// fails, it fails the same way with any printed set that still holds
    /// every element reported and nothing new (fewer obstacles elsewhere
    /// change nothing: each branch stops at the same first contact).
    pub fn sample_extrusion_recording(
        &self,
        element: usize,
        starts: &[usize],
        printed: &PrintedSet,
        attempt: u32,
        seed: u64,
        on_blocker: &mut dyn FnMut(usize),
    ) -> ExtrusionSample {
        let refine_steps = self.settings.refine_steps_per_attempt * (attempt as usize + 1);
        self.sample(
            element,
            starts,
            printed,
            attempt,
            seed,
            refine_steps,
            on_blocker,
        )
    }

    #[allow(clippy::too_many_arguments)]
    fn sample(
        &self,
        element: usize,
        starts: &[usize],
        printed: &PrintedSet,
        attempt: u32,
        seed: u64,
        refine_steps: usize,
        on_blocker: &mut dyn FnMut(usize),
    ) -> ExtrusionSample {
        let mut stats = ExtrusionStats::default();
        if starts.is_empty() {
            return (Err(ExtrusionFailure::NoStartNode), stats);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let budget = self.settings.orientations_per_attempt * (attempt as usize + 1);
        let mut last_contact = None;
        let mut solutions = Vec::new();
        // The retreat moves away from the element just extruded: it is an obstacle then.
        let after = printed.with(element);
        let mut counted = 0;
        let max_draws = budget * self.settings.max_draws_factor.max(1);
        // The colliding branch that got furthest along its waypoints: where
        // refinement starts.
        let mut near_miss: Option<NearMiss> = None;
        // Draws with IK, and those of them whose every branch the extruder
        // stopped (it met the floor or a bar on the approach).
        let (mut reached, mut tool_stopped) = (0usize, 0usize);
        while counted < budget && stats.orientations < max_draws {
            stats.orientations += 1;
            let Some((from, to, orientation, poses)) =
                self.draw_candidate(element, starts, &mut rng, &mut solutions)
            else {
                break;
            };
            if solutions.is_empty() {
                stats.no_ik += 1;
                continue;
            }
            // Try the branches in a random order so that persistence explores all of them.
            let offset = rng.random_range(0..solutions.len());
            let mut hit_element = false;
            let retreat_start = poses.retreat_start();
            // Where the extruder meets the floor or a bar on the approach,
            // every branch stops, there or before: one test of the tool's
            // poses, and no branch is followed past it. On the duck with
            // the default robot, 45 % of the branches ended on the tool,
            // almost all on the approach (past it, sweeping the tool costs
            // the branches that pass more than it saves).
            let stop =
                self.checker
                    .tool_contact_along(poses.approach(), printed, &after, retreat_start);
            reached += 1;
            tool_stopped += stop.is_some() as usize;
            for k in 0..solutions.len() {
                let q0 = solutions[(k + offset) % solutions.len()];
                stats.branches += 1;
                let mut cache = StepCache::default();
                match self.follow(
                    &q0,
                    &poses.all,
                    retreat_start,
                    printed,
                    &after,
                    &mut cache,
                    stop,
                ) {
                    Branch::Found(path) => {
                        let t = trajectory_of(element, from, to, orientation, &poses, &path);
                        return (Ok(t), stats);
                    }
                    Branch::Unreachable => stats.unreachable += 1,
                    Branch::Discontinuous => stats.discontinuous += 1,
                    Branch::Collision(c, reached) => {
                        stats.collisions += 1;
                        if let Obstacle::Element(x) = c.obstacle {
                            hit_element = true;
                            on_blocker(x);
                        }
                        last_contact = Some(c);
                        if near_miss.as_ref().is_none_or(|n| reached > n.reached) {
                            near_miss = Some(NearMiss::new(from, to, orientation, q0, reached));
                        }
                    }
                }
            }
            if hit_element {
                counted += 1;
            }
        }
        if let (Some(start), true) = (near_miss, refine_steps > 0) {
            if let Some(t) = self.refine(
                element,
                start,
                refine_steps,
                printed,
                &after,
                &mut rng,
                on_blocker,
            ) {
                return (Ok(t), stats);
            }
        }
        let descent_steps = self.settings.descent_steps_per_attempt * (attempt as usize + 1);
        // Where the extruder itself is what stops most draws at a floor
        // node, the free orientations are a narrow region (the floor takes
        // half, the bars along it most of the rest) that its measured
        // overlap with the floor and the bars leads to. Mid-air, the walk
        // found little and cost the search more than it saved
        // (topopt-100: 1.46 → 2.69 s; with this gate 1.70 s).
        let at_floor_node = starts.iter().any(|&n| self.grounded[n]);
        if descent_steps > 0 && at_floor_node && reached > 0 && 2 * tool_stopped >= reached {
            if let Some(t) = self.descend_tool(
                element,
                starts,
                printed,
                &after,
                descent_steps,
                &mut rng,
                on_blocker,
            ) {
                return (Ok(t), stats);
            }
        }
        (
            Err(ExtrusionFailure::Exhausted {
                stats,
                last_contact,
            }),
            stats,
        )
    }

    /// Why `element` cannot be extruded with `printed` standing: every one
    /// of `orientations` sampled tool orientations and each IK branch, what
    /// it ran into first. A diagnosis for users (`filament explain`), not a
    /// search step: it neither stops at the first success nor counts
    /// budgets the way SAMPLEEXTRUSION does.
    pub fn diagnose_extrusion(
        &self,
        element: usize,
        starts: &[usize],
        printed: &PrintedSet,
        orientations: usize,
        seed: u64,
    ) -> ExtrusionDiagnosis {
        let mut d = ExtrusionDiagnosis::default();
        let after = printed.with(element);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut solutions = Vec::new();
        for _ in 0..if starts.is_empty() { 0 } else { orientations } {
            let Some((_, _, _, poses)) =
                self.draw_candidate(element, starts, &mut rng, &mut solutions)
            else {
                break;
            };
            d.orientations += 1;
            if solutions.is_empty() {
                d.no_ik += 1;
            }
            let mut free_here = false;
            for q0 in &solutions {
                d.branches += 1;
                match self.follow_alone(q0, &poses, printed, &after) {
                    Branch::Found(_) => free_here = true,
                    Branch::Unreachable => d.unreachable += 1,
                    Branch::Discontinuous => d.discontinuous += 1,
                    Branch::Collision(c, _) => {
                        match d.first_contacts.iter_mut().find(|(k, _)| *k == c) {
                            Some((_, n)) => *n += 1,
                            None => d.first_contacts.push((c, 1)),
                        }
                    }
                }
            }
            d.free_orientations += free_here as usize;
        }
        d.first_contacts.sort_by(|x, y| y.1.cmp(&x.1));
        d
    }

    /// The node of `element` that is not `from`.
    fn other_end(&self, element: usize, from: usize) -> usize {
        let [a, b] = self.element_nodes[element];
        if from == a {
            b
        } else {
            a
        }
    }

    /// One candidate of SAMPLEEXTRUSION: a start node among `starts`, a
    /// random tool orientation, the waypoint poses, and every IK branch of
    /// the first pose into `solutions`. `None` for a zero-length element.
    #[inline]
    pub(super) fn draw_candidate(
        &self,
        element: usize,
        starts: &[usize],
        rng: &mut ChaCha8Rng,
        solutions: &mut Vec<Configuration>,
    ) -> Option<(usize, usize, UnitQuaternion<f64>, Waypoints)> {
        let Drawn {
            from,
            to,
            orientation,
            poses,
            ..
        } = self.draw_orientation(element, starts, rng)?;
        let robot = self.checker.robot();
        robot.ik().solve(&poses.all[0], &robot.limits, solutions);
        Some((from, to, orientation, poses))
    }

    /// A start node among `starts`, the other end, the print direction, a
    /// random tool orientation (SAMPLEORIENTATION) and its waypoint poses.
    /// `None` for a zero-length element.
    fn draw_orientation(
        &self,
        element: usize,
        starts: &[usize],
        rng: &mut ChaCha8Rng,
    ) -> Option<Drawn> {
        let from = starts[rng.random_range(0..starts.len())];
        let to = self.other_end(element, from);
        let (p1, p2) = (self.positions[from], self.positions[to]);
        let dir = (p2 - p1).try_normalize(1e-12)?;
        let orientation = sample_orientation(&dir, rng);
        let poses = self.waypoints(p1, p2, &orientation);
        Some(Drawn {
            from,
            to,
            dir,
            orientation,
            poses,
        })
    }

    /// SAMPLEEXTRUSION's check of one given candidate: the extrusion of
    /// `element` from `from` with `orientation`, on the IK branch through
    /// `q0` at the first retraction point, checked among `printed` exactly
    /// as a draw is (between waypoints too). `None` when it collides or
    /// cannot be followed.
    pub fn extrusion_along(
        &self,
        element: usize,
        from: usize,
        orientation: &UnitQuaternion<f64>,
        q0: &Configuration,
        printed: &PrintedSet,
    ) -> Option<ExtrusionTrajectory> {
        let to = self.other_end(element, from);
        let poses = self.waypoints(self.positions[from], self.positions[to], orientation);
        let after = printed.with(element);
        match self.follow_alone(q0, &poses, printed, &after) {
            Branch::Found(path) => Some(trajectory_of(
                element,
                from,
                to,
                *orientation,
                &poses,
                &path,
            )),
            _ => None,
        }
    }

    /// SAMPLEEXTRUSION's refinement on its own: `steps` steps of the walk
    /// from the given candidate (`element` from `from` with `orientation`,
    /// the IK branch through `q0`) among `printed`, each checked exactly
    /// (between waypoints too), with its own sequence from `seed`. For
    /// FORWARDCHECK, whose fixed draws miss the narrow free cones that
    /// bars crowded at a node leave: the walk looks for one near the draw
    /// that meets the fewest printed bars.
    pub fn refine_from(
        &self,
        element: usize,
        from: usize,
        orientation: &UnitQuaternion<f64>,
        q0: &Configuration,
        steps: usize,
        printed: &PrintedSet,
        seed: u64,
    ) -> Option<ExtrusionTrajectory> {
        let to = self.other_end(element, from);
        let start = NearMiss {
            from,
            to,
            orientation: *orientation,
            q0: *q0,
            reached: 0,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let after = printed.with(element);
        self.refine(
            element,
            start,
            steps,
            printed,
            &after,
            &mut rng,
            &mut |_| {},
        )
    }

    /// The first collision of an extrusion trajectory: approach and
    /// extrusion among `printed`, the retreat among `printed` and the element.
    pub fn trajectory_collision(
        &self,
        t: &ExtrusionTrajectory,
        printed: &PrintedSet,
    ) -> Option<Contact> {
        let before = t.approach.iter().chain(t.extrusion.iter().skip(1));
        let path: Vec<Configuration> = before.copied().collect();
        if let Some((_, c)) = self.checker.path_collision(&path, printed) {
            return Some(c);
        }
        let after = printed.with(t.element);
        self.checker
            .path_collision(&t.retreat, &after)
            .map(|(_, c)| c)
    }

    /// [`Self::follow`] through every waypoint of `poses`, on its own (no
    /// cache shared with other branches, nothing known of the tool).
    fn follow_alone(
        &self,
        q0: &Configuration,
        poses: &Waypoints,
        printed: &PrintedSet,
        after: &PrintedSet,
    ) -> Branch {
        let retreat_start = poses.retreat_start();
        let mut cache = StepCache::default();
        self.follow(
            q0,
            &poses.all,
            retreat_start,
            printed,
            after,
            &mut cache,
            None,
        )
    }

    /// Follows one IK branch through every waypoint pose; waypoints after
    /// `retreat_start` are checked among `after` instead of `printed`.
    /// With `stop`, the branch is known to meet that contact at that
    /// waypoint (the tool's, from [`CollisionChecker::tool_contact_along`]):
    /// a branch that gets there stops there with it, as it would after
    /// checking that waypoint (at the first one, only the floor and the
    /// robot itself are checked: they come first in a configuration's
    /// check).
    #[allow(clippy::too_many_arguments)]
    fn follow(
        &self,
        q0: &Configuration,
        poses: &[Isometry3<f64>],
        retreat_start: usize,
        printed: &PrintedSet,
        after: &PrintedSet,
        cache: &mut StepCache,
        stop: Option<(usize, Contact)>,
    ) -> Branch {
        match stop {
            // The tool in the floor at once: so is every branch.
            Some((0, c)) if c.obstacle == Obstacle::Floor => return Branch::Collision(c, 0),
            // The tool on a bar at once: the floor or the robot itself
            // first, as the branch's own check would find them.
            Some((0, c)) => {
                let nothing = PrintedSet::empty(printed.capacity());
                let own = self.checker.collision(q0, &nothing);
                return Branch::Collision(own.unwrap_or(c), 0);
            }
            _ => {}
        }
        let stops_at = |j: usize| {
            stop.filter(|&(s, _)| s == j)
                .map(|(_, c)| Branch::Collision(c, j))
        };
        let robot = self.checker.robot();
        let certify = !self.screen_only
            && self.checker.settings().method == CheckMethod::ConservativeAdvancement;
        // The waypoints first, with the cheap contact test: most branches
        // fail there. Only a branch that passes is then proven clear along
        // its whole path (or, sampled, checked at the joint steps between
        // waypoints). Where the proof follows, it covers the waypoints
        // too, so the test screens only every [`SCREEN_STRIDE`]-th: a
        // contact found later than the first waypoint that has one, or by
        // the proof, is still a contact. Waypoints are 1 mm apart: each
        // check reuses the last one's BVH queries (the same answers).
        // Sampled checking alone tests every waypoint and the steps between.
        let sampled = !certify && !self.screen_only;
        let stride = if sampled { 1 } else { SCREEN_STRIDE };
        if let Some(c) = self.checker.collision_stepped(q0, printed, cache) {
            return Branch::Collision(c, 0);
        }
        let mut path = Vec::with_capacity(poses.len());
        path.push(*q0);
        for (j, pose) in poses.iter().enumerate().skip(1) {
            if let Some(b) = stops_at(j) {
                return b;
            }
            // From the end node on the element is complete: among `after`.
            let obstacles = if j >= retreat_start { after } else { printed };
            let prev = *path.last().expect("non-empty");
            let Some(q) = robot.ik().closest(pose, &robot.limits, &prev) else {
                return Branch::Unreachable;
            };
            if max_joint_gap_rad(&q, &prev) > self.settings.max_joint_step_rad {
                return Branch::Discontinuous;
            }
            if j % stride == 0 {
                if let Some(c) = self.checker.collision_stepped(&q, obstacles, cache) {
                    return Branch::Collision(c, j);
                }
            }
            if sampled {
                let between = if j > retreat_start { after } else { printed };
                if let Some(c) = self.checker.segment_collision(&prev, &q, between) {
                    return Branch::Collision(c, j);
                }
            }
            path.push(q);
        }
        if certify {
            let (to_end, retreat) = (&path[..=retreat_start], &path[retreat_start..]);
            for (part, obstacles, first) in [(to_end, printed, 0), (retreat, after, retreat_start)]
            {
                // `w`: the end waypoint of the segment where the proof
                // broke; the branch passed the waypoints before it.
                if let Err((w, _, n)) = self.checker.certified_path(part, obstacles) {
                    return Branch::Collision(n.contact, first + w.saturating_sub(1));
                }
            }
        }
        Branch::Found(path)
    }

    /// Local refinement of a near miss: a random walk over tool
    /// orientations (tilt and roll together) from the draw whose branch got
    /// furthest along its waypoints before colliding, keeping every step
    /// that gets at least as far, for `steps` steps. The free orientations
    /// of bars in crowded places (several bars meeting at a node on the
    /// floor) can be a few parts in 10⁵ of all orientations, out of reach
    /// of uniform draws but next to the draws that nearly pass. Each step
    /// is checked exactly like a draw (`follow`, between waypoints too),
    /// and costs about as much.
    fn refine(
        &self,
        element: usize,
        start: NearMiss,
        steps: usize,
        printed: &PrintedSet,
        after: &PrintedSet,
        rng: &mut ChaCha8Rng,
        on_blocker: &mut dyn FnMut(usize),
    ) -> Option<ExtrusionTrajectory> {
        let NearMiss { from, to, .. } = start;
        let mut current = start;
        // Each step starts near the last one's branch: the BVH queries and
        // self-pair distances kept for one serve the next (any answer kept
        // holds for any configuration it is used at).
        let mut cache = StepCache::default();
        for k in 0..steps {
            // Steps of up to 12°, then up to 5° for the second half.
            let max_angle = if 2 * k < steps { 0.2 } else { 0.08 };
            let Some((orientation, poses, q0)) = self.perturbed_candidate(
                from,
                to,
                &current.orientation,
                &current.q0,
                max_angle,
                rng,
            ) else {
                continue;
            };
            // Where the branch stops at the latest: the tool meeting the
            // floor or a bar, found without placing the robot.
            let retreat_start = poses.retreat_start();
            let stop =
                self.checker
                    .tool_contact_along(poses.approach(), printed, after, retreat_start);
            match self.follow(
                &q0,
                &poses.all,
                retreat_start,
                printed,
                after,
                &mut cache,
                stop,
            ) {
                Branch::Found(path) => {
                    return Some(trajectory_of(element, from, to, orientation, &poses, &path))
                }
                Branch::Collision(c, reached) => {
                    if let Obstacle::Element(x) = c.obstacle {
                        on_blocker(x);
                    }
                    if reached >= current.reached {
                        current = NearMiss::new(from, to, orientation, q0, reached);
                    }
                }
                _ => {}
            }
        }
        None
    }

    /// Tool descent: minimises the extruder's violation
    /// ([`CollisionChecker::tool_violation_along`]) over tool orientations
    /// by a (1+1) evolution strategy, from the best of a few draws and
    /// again from a new draw whenever its step has shrunk away. The poses
    /// measured start at the start node (where bars crowd) and grow by
    /// each pose where the exact tool test still finds a contact once the
    /// measured ones are clear. An orientation whose tool is clear along
    /// the whole path has its IK branches followed and checked like a
    /// draw's (between waypoints too). `steps` measurements and tries in
    /// all. Every bar that added to a measurement, met the exact tool test
    /// or stopped a branch is told to `on_blocker`: with fewer printed
    /// bars but those, every measurement and branch comes out the same,
    /// and so does the descent.
    #[allow(clippy::too_many_arguments)]
    fn descend_tool(
        &self,
        element: usize,
        starts: &[usize],
        printed: &PrintedSet,
        after: &PrintedSet,
        steps: usize,
        rng: &mut ChaCha8Rng,
        on_blocker: &mut dyn FnMut(usize),
    ) -> Option<ExtrusionTrajectory> {
        let mut measured: Vec<usize> = Vec::new();
        let mut current: Option<Descent> = None;
        let mut solutions = Vec::new();
        let mut spent = 0;
        // Every TCP of either direction lies within the retraction of the
        // element's axis.
        let [a, b] = self.element_nodes[element];
        let near = self.checker.bars_within_tool_reach(
            self.positions[a],
            self.positions[b],
            self.settings.retraction_m,
            after,
        );
        let violation = |poses: &Waypoints,
                         measured: &[usize],
                         spent: &mut usize,
                         on_bar: &mut dyn FnMut(usize)| {
            *spent += 1;
            let retreat_start = poses.retreat_start();
            self.checker.tool_violation_along(
                &poses.all,
                printed,
                after,
                retreat_start,
                measured,
                &near,
                on_bar,
            )
        };
        while spent < steps {
            let Some(d) = current
                .as_mut()
                .filter(|d| d.step_rad >= DESCENT_MIN_STEP_RAD)
            else {
                // A new start: the best of a few draws.
                let mut best: Option<Descent> = None;
                for _ in 0..DESCENT_STARTS {
                    let Drawn {
                        from,
                        to,
                        dir,
                        orientation,
                        poses,
                    } = self.draw_orientation(element, starts, rng)?;
                    if measured.is_empty() {
                        measured.push(poses.approach_len - 1);
                    }
                    let v = violation(&poses, &measured, &mut spent, on_blocker)?;
                    if best.as_ref().is_none_or(|b| v < b.violation) {
                        best = Some(Descent {
                            from,
                            to,
                            dir,
                            orientation,
                            poses,
                            violation: v,
                            step_rad: DESCENT_FIRST_STEP_RAD,
                        });
                    }
                }
                current = best;
                continue;
            };
            if d.violation == 0.0 {
                let retreat_start = d.poses.retreat_start();
                match self
                    .checker
                    .tool_contact_along(&d.poses.all, printed, after, retreat_start)
                {
                    Some((j, c)) => {
                        if let Obstacle::Element(x) = c.obstacle {
                            on_blocker(x);
                        }
                        if !measured.contains(&j) {
                            measured.push(j);
                            d.violation = violation(&d.poses, &measured, &mut spent, on_blocker)?;
                            continue;
                        }
                    }
                    None => {
                        spent += 1;
                        let robot = self.checker.robot();
                        robot
                            .ik()
                            .solve(&d.poses.all[0], &robot.limits, &mut solutions);
                        for q0 in &solutions {
                            let mut cache = StepCache::default();
                            match self.follow(
                                q0,
                                &d.poses.all,
                                retreat_start,
                                printed,
                                after,
                                &mut cache,
                                None,
                            ) {
                                Branch::Found(path) => {
                                    return Some(trajectory_of(
                                        element,
                                        d.from,
                                        d.to,
                                        d.orientation,
                                        &d.poses,
                                        &path,
                                    ))
                                }
                                Branch::Collision(c, _) => {
                                    if let Obstacle::Element(x) = c.obstacle {
                                        on_blocker(x);
                                    }
                                }
                                Branch::Unreachable | Branch::Discontinuous => {}
                            }
                        }
                    }
                }
            }
            let axis = random_axis(rng);
            let angle = d.step_rad * rng.random_range(0.0..1.5);
            let turned = UnitQuaternion::from_axis_angle(&axis, angle) * d.orientation;
            if (turned * Vector3::z()).dot(&d.dir) > 0.0 {
                d.step_rad *= DESCENT_SHRINK;
                continue;
            }
            let poses = self.waypoints(self.positions[d.from], self.positions[d.to], &turned);
            let v = violation(&poses, &measured, &mut spent, on_blocker)?;
            if v < d.violation {
                d.step_rad = (d.step_rad * DESCENT_GROW).min(DESCENT_MAX_STEP_RAD);
            } else if v > d.violation {
                d.step_rad *= DESCENT_SHRINK;
                continue;
            }
            // Better, or as good (a walk on a plateau, the free region's
            // included, where the arm may pass elsewhere).
            d.orientation = turned;
            d.poses = poses;
            d.violation = v;
        }
        None
    }

    /// One step of a random walk over tool orientations (refinement):
    /// `orientation` turned about a random axis by up to `max_angle_rad`,
    /// its waypoints from `from` to `to`, and the IK branch at the first
    /// one nearest `near`. `None` when the step leaves SAMPLEORIENTATION's
    /// hemisphere (the nozzle trails the print direction) or has no IK.
    pub(super) fn perturbed_candidate(
        &self,
        from: usize,
        to: usize,
        orientation: &UnitQuaternion<f64>,
        near: &Configuration,
        max_angle_rad: f64,
        rng: &mut ChaCha8Rng,
    ) -> Option<(UnitQuaternion<f64>, Waypoints, Configuration)> {
        let (p1, p2) = (self.positions[from], self.positions[to]);
        let dir = (p2 - p1).try_normalize(1e-12)?;
        let axis = random_axis(rng);
        let angle = rng.random_range(0.0..max_angle_rad);
        let turned = UnitQuaternion::from_axis_angle(&axis, angle) * orientation;
        if (turned * Vector3::z()).dot(&dir) > 0.0 {
            return None;
        }
        let poses = self.waypoints(p1, p2, &turned);
        let robot = self.checker.robot();
        let q0 = robot.ik().closest(&poses.all[0], &robot.limits, near)?;
        Some((turned, poses, q0))
    }

    /// TCP poses: retraction point → p1 (approach), p1 → p2, p2 → retraction point.
    pub(super) fn waypoints(
        &self,
        p1: Vector3<f64>,
        p2: Vector3<f64>,
        orientation: &UnitQuaternion<f64>,
    ) -> Waypoints {
        let step = self.settings.waypoint_step_m;
        let back = orientation * Vector3::new(0.0, 0.0, -self.settings.retraction_m);
        let line = |from: Vector3<f64>, to: Vector3<f64>| -> Vec<Vector3<f64>> {
            let n = (((to - from).norm() / step).ceil() as usize).max(1);
            (0..=n)
                .map(|i| from + (to - from) * (i as f64 / n as f64))
                .collect()
        };
        let approach = line(p1 + back, p1);
        let extrusion = line(p1, p2);
        let retreat = line(p2, p2 + back);
        let (approach_len, extrusion_len) = (approach.len(), extrusion.len());
        let all = approach
            .into_iter()
            .chain(extrusion.into_iter().skip(1))
            .chain(retreat.into_iter().skip(1))
            .map(|p| Isometry3::from_parts(Translation3::from(p), *orientation))
            .collect();
        Waypoints {
            all,
            approach_len,
            extrusion_len,
        }
    }
}

/// A uniformly random rotation axis.
fn random_axis(rng: &mut ChaCha8Rng) -> nalgebra::Unit<Vector3<f64>> {
    loop {
        let v = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if let Some(a) = nalgebra::Unit::try_new(v, 1e-3) {
            break a;
        }
    }
}

/// Where a branch's path is proven after its waypoints (conservative
/// advancement), the contact test screens every this many waypoints (mm
/// of tool travel): the proof covers the rest. On the duck with the
/// default robot, REGRESSION, 58 % of the waypoint tests were of
/// branches that passed them all and were then proven anyway. Duck,
/// `bench robot` (150 elements, all printed) under callgrind, `follow`'s
/// instructions: every waypoint 2.10 G, 4th 1.73 G, 8th 1.68 G; past 8,
/// refinement walks elsewhere (its near misses get less exact) for
/// little more.
const SCREEN_STRIDE: usize = 4;

/// Draws the tool descent starts from, keeping the least violating.
const DESCENT_STARTS: usize = 16;
/// The descent's first step (rad, up to 1.5× that about a random axis),
/// its largest, and the one at which it starts again from a new draw.
const DESCENT_FIRST_STEP_RAD: f64 = 0.3;
const DESCENT_MAX_STEP_RAD: f64 = 0.6;
const DESCENT_MIN_STEP_RAD: f64 = 0.03;
/// The step grows after a better orientation and shrinks after a worse
/// one (on the duck's six-bar floor node, 1.3 / 0.9 found about twice as
/// many free orientations as 1.5 / 0.8 or 2 / 0.7).
const DESCENT_GROW: f64 = 1.3;
const DESCENT_SHRINK: f64 = 0.9;

/// One draw of SAMPLEORIENTATION for an element, before IK.
struct Drawn {
    from: usize,
    to: usize,
    /// The print direction, from `from` to `to`.
    dir: Vector3<f64>,
    orientation: UnitQuaternion<f64>,
    poses: Waypoints,
}

/// Where the tool descent stands.
struct Descent {
    from: usize,
    to: usize,
    /// The print direction: the tool axis stays in the hemisphere against it.
    dir: Vector3<f64>,
    orientation: UnitQuaternion<f64>,
    poses: Waypoints,
    violation: f32,
    step_rad: f64,
}

/// A draw whose branch collided: where refinement may start.
#[derive(Clone, Copy)]
struct NearMiss {
    from: usize,
    to: usize,
    orientation: UnitQuaternion<f64>,
    q0: Configuration,
    /// Waypoints its branch passed before colliding.
    reached: usize,
}

impl NearMiss {
    fn new(
        from: usize,
        to: usize,
        orientation: UnitQuaternion<f64>,
        q0: Configuration,
        reached: usize,
    ) -> Self {
        Self {
            from,
            to,
            orientation,
            q0,
            reached,
        }
    }
}

/// The trajectory of a branch that passed, cut into its three parts.
fn trajectory_of(
    element: usize,
    from: usize,
    to: usize,
    tool_orientation: UnitQuaternion<f64>,
    poses: &Waypoints,
    path: &[Configuration],
) -> ExtrusionTrajectory {
    let (n_a, n_e) = (poses.approach_len, poses.extrusion_len);
    ExtrusionTrajectory {
        element,
        from,
        to,
        tool_orientation,
        approach: path[..n_a].to_vec(),
        extrusion: path[n_a - 1..n_a - 1 + n_e].to_vec(),
        retreat: path[n_a + n_e - 2..].to_vec(),
    }
}

pub(super) struct Waypoints {
    pub(super) all: Vec<Isometry3<f64>>,
    pub(super) approach_len: usize,
    pub(super) extrusion_len: usize,
}

impl Waypoints {
    /// The approach's poses: from the retraction point down to the start node.
    fn approach(&self) -> &[Isometry3<f64>] {
        &self.all[..self.approach_len]
    }

    /// The index of the end node's pose, where the retreat starts: from
    /// there on the element just extruded is an obstacle too.
    pub(super) fn retreat_start(&self) -> usize {
        self.approach_len + self.extrusion_len - 2
    }
}

/// The seed of a per-element check that is not a search job (the
/// reachability check, peeling, `explain`): one sequence of tool
/// orientations per element, whatever is printed around it.
pub fn element_seed(seed: u64, element: usize) -> u64 {
    seed ^ (element as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
}

/// SAMPLEORIENTATION: a uniformly random tool z axis in the hemisphere
/// X_o = { z : (p2 − p1)ᵀ z ≤ 0 } and a uniformly random roll about it.
pub fn sample_orientation(
    print_direction: &Vector3<f64>,
    rng: &mut impl Rng,
) -> UnitQuaternion<f64> {
    let z = loop {
        let v: Vector3<f64> = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let n2 = v.norm_squared();
        if n2 > 1e-6 && n2 <= 1.0 {
            let v = v / n2.sqrt();
            break if v.dot(print_direction) > 0.0 { -v } else { v };
        }
    };
    let align = UnitQuaternion::rotation_between(&Vector3::z(), &z)
        .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI));
    let roll = rng.random_range(-PI..PI);
    align * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::generate::default_problem;

    /// Stopping a branch where the tool alone meets the floor or a bar on
    /// the approach ([`CollisionChecker::tool_contact_along`]) is one more
    /// screened waypoint, where the branch's own check would find a
    /// contact: among random printed sets, for both test robots, every IK
    /// branch of random draws that following in full ends before the stop
    /// ends there the same way with it, every other one ends at the stop
    /// with the tool's contact, and no branch the tool meets passes.
    #[test]
    fn stopping_where_the_tool_meets_something_only_ends_branches_there() {
        let problem = default_problem();
        let m = problem.elements.len();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for checker in crate::geometry::test_checkers(&problem) {
            let planner = ExtrusionPlanner::new(&problem, checker, ExtrusionSettings::default());
            let (mut stopped, mut later, mut compared, mut found) = (0, 0, 0, 0);
            let mut solutions = Vec::new();
            for _ in 0..300 {
                let e = rng.random_range(0..m);
                let printed = PrintedSet::random_except(m, e, 0.7, &mut rng);
                let after = printed.with(e);
                let nodes = problem.elements[e].nodes;
                let Some((_, _, _, poses)) =
                    planner.draw_candidate(e, &nodes, &mut rng, &mut solutions)
                else {
                    continue;
                };
                let retreat_start = poses.retreat_start();
                let stop = planner.checker.tool_contact_along(
                    poses.approach(),
                    &printed,
                    &after,
                    retreat_start,
                );
                stopped += stop.is_some() as usize;
                later += stop.is_some_and(|(j, _)| j > 0) as usize;
                for q0 in &solutions {
                    let follow = |stop| {
                        let mut cache = StepCache::default();
                        planner.follow(
                            q0,
                            &poses.all,
                            retreat_start,
                            &printed,
                            &after,
                            &mut cache,
                            stop,
                        )
                    };
                    compared += 1;
                    // At the stop: its contact (at the first waypoint the
                    // floor or the robot itself may come first).
                    let at_stop = |b: &Branch| match (b, stop) {
                        (Branch::Collision(c, j), Some((s, tool))) => {
                            *j == s && (s == 0 || *c == tool)
                        }
                        _ => false,
                    };
                    match (follow(None), follow(stop)) {
                        (Branch::Collision(a, i), b) if stop.is_none_or(|(s, _)| i < s) => {
                            let Branch::Collision(b, j) = b else {
                                panic!("element {e}: the branch ended differently");
                            };
                            assert_eq!((i, a), (j, b), "element {e}: stopped elsewhere");
                        }
                        (Branch::Found(x), Branch::Found(y)) => {
                            assert!(stop.is_none(), "element {e}: a free branch was stopped");
                            assert_eq!(x, y);
                            found += 1;
                        }
                        (Branch::Found(_), _) => {
                            panic!("element {e}: a branch the tool meets passed in full")
                        }
                        // Before the stop, or with none: the same checks.
                        (Branch::Unreachable, Branch::Unreachable)
                        | (Branch::Discontinuous, Branch::Discontinuous) => {}
                        (_, b) => assert!(at_stop(&b), "element {e}: not ended at the stop"),
                    }
                }
            }
            assert!(
                stopped > 100 && later > 5 && compared > 200 && found > 5,
                "{stopped} draws stopped ({later} after the first waypoint), \
                 {compared} branches compared, {found} free"
            );
        }
    }
}
