//! What the search hands out and takes back. A task's outcome is a pure
//! function of the problem, the task and the run seed, so any executor may
//! evaluate it anywhere, speculatively, and memoise the result.

use std::hash::{Hash, Hasher};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::motion::ExtrusionTrajectory;
use crate::problem::{DirectedElement, PrintedSet};
use crate::robot::Configuration;

/// Search direction (paper §VI, §VII).
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    Hash,
    Serialize,
    Deserialize,
    strum::Display,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
)]
#[strum(serialize_all = "snake_case", ascii_case_insensitive)]
pub enum Direction {
    /// PROGRESSION: forward from nothing printed, adding elements.
    Progression,
    /// REGRESSION: backward from everything printed, removing elements.
    Regression,
}

/// A robot configuration that can key a memo: equal when bit-for-bit equal.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Joints(pub Configuration);

impl Eq for Joints {}

impl Hash for Joints {
    fn hash<H: Hasher>(&self, state: &mut H) {
        for q in self.0 {
            q.to_bits().hash(state);
        }
    }
}

impl Joints {
    fn digest(&self) -> u64 {
        self.0
            .iter()
            .fold(0x2545_f491_4f6c_dd1d, |h, q| mix(h, q.to_bits()))
    }
}

fn mix(h: u64, x: u64) -> u64 {
    let mut h = (h ^ x).wrapping_mul(0xff51_afd7_ed55_8ccd);
    h ^= h >> 33;
    h
}

/// Evaluate search node ⟨state, element⟩ at attempt `attempt` (deferred
/// evaluation: nodes are evaluated when popped, not when pushed). The job
/// names the state by its content, not by an id, so that a job predicted
/// before its state exists is the same job the search later asks for.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Job {
    pub element: usize,
    pub attempt: u32,
    pub direction: Direction,
    /// The elements printed *before* `element` in print order: P for
    /// PROGRESSION, P \ {e} for REGRESSION. The start node must be in it (or ground).
    pub printed_before: PrintedSet,
    /// With eager transits, the robot's configuration in the state: where it
    /// stands before this extrusion (PROGRESSION) or where the already
    /// planned rest of the plan starts (REGRESSION). `None`: transits are lazy.
    pub robot_at: Option<Joints>,
    /// FORWARDCHECK (paper Alg. 3) after STIFF: PROGRESSION only. Carried
    /// by the job, not the evaluator, so one run can mix planners.
    pub forward_check: bool,
}

impl Job {
    /// The set whose stiffness decides the node: P ∪ {e} going forward, P \ {e} going backward.
    pub fn checked_set(&self) -> PrintedSet {
        match self.direction {
            Direction::Progression => self.printed_before.with(self.element),
            Direction::Regression => self.printed_before.clone(),
        }
    }

    /// Whether the successor state is the goal (everything printed / removed).
    pub fn reaches_goal(&self) -> bool {
        match self.direction {
            Direction::Progression => {
                self.printed_before.len() + 1 == self.printed_before.capacity()
            }
            Direction::Regression => self.printed_before.is_empty(),
        }
    }

    /// The seed for any sampling this job does: a function of the run seed
    /// and the job only, never of who evaluates it or when.
    pub fn seed(&self, run_seed: u64) -> u64 {
        let mut h = run_seed ^ 0x9e37_79b9_7f4a_7c15;
        for x in [
            self.printed_before.digest(),
            self.element as u64,
            self.attempt as u64,
            self.robot_at.map_or(0, |q| q.digest()),
        ] {
            h = mix(h, x);
        }
        h
    }
}

/// Why a node could not be expanded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Failure {
    /// Neither end of the element is printed or grounded.
    NotConnected,
    /// The resulting structure deflects more than the tolerance.
    NotStiff,
    /// A printed part is not connected to ground (regression removed a bridge).
    Disconnected,
    /// SAMPLEEXTRUSION found no collision-free, reachable extrusion.
    NoExtrusion,
    /// PLANMOTION found no transit to or from the extrusion.
    NoTransit,
    /// FORWARDCHECK: after this element, `element` could no longer be extruded.
    ForwardCheck { element: usize },
}

impl Failure {
    /// Short name for statistics and messages.
    pub fn describe(&self) -> String {
        match self {
            Failure::NotConnected => "neither end printed or grounded".into(),
            Failure::NotStiff => "structure not stiff".into(),
            Failure::Disconnected => "part of the structure not connected to ground".into(),
            Failure::NoExtrusion => "no collision-free extrusion".into(),
            Failure::NoTransit => "no transit motion".into(),
            Failure::ForwardCheck { element } => {
                format!("forward check: element {element} could no longer be extruded")
            }
        }
    }
}

/// A successful expansion: the direction and, with a robot, the extrusion
/// trajectory and (eager transits) the transit that connects it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Extrusion {
    pub directed: DirectedElement,
    pub trajectory: Option<Arc<ExtrusionTrajectory>>,
    /// Eager transits. PROGRESSION: from the state's configuration to τ_e(0);
    /// REGRESSION: from τ_e(1) to the state's configuration.
    pub transit: Option<Arc<Vec<Configuration>>>,
    /// Eager transits, when the successor is the goal: PROGRESSION τ_e(1) → q0,
    /// REGRESSION q0 → τ_e(0).
    pub final_transit: Option<Arc<Vec<Configuration>>>,
}

impl Extrusion {
    /// A stiffness-only success: no robot motion.
    pub fn direction_only(directed: DirectedElement) -> Self {
        Extrusion {
            directed,
            trajectory: None,
            transit: None,
            final_transit: None,
        }
    }
}

/// The result of evaluating a [`Job`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Outcome {
    /// The element can be printed next, in this direction.
    Extruded(Extrusion),
    /// Cannot succeed at any attempt: the node is dropped (no persistence).
    Pruned(Failure),
    /// Failed at this attempt; a later attempt with a larger budget may succeed.
    Failed(Failure),
    /// SAMPLEEXTRUSION found no extrusion at this attempt (a
    /// [`Failure::NoExtrusion`]): every printed element that a sampled
    /// branch ran into first, in increasing order, each with how many
    /// branches it stopped first. With them all still printed, the same
    /// samples fail the same way. The search learns from it (a nogood).
    Blocked(Vec<Blocker>),
    /// FORWARDCHECK failed at this attempt (a [`Failure::ForwardCheck`]):
    /// after the job's element, `element` could no longer be extruded,
    /// and none of its look-ahead draws can in any state that has every
    /// element of `conflict` (increasing, all printed after the job)
    /// printed and the same ends of `element` printed, at this attempt or
    /// a lower one (its refinement, seeded by the state, was tried here
    /// only). The search
    /// skips such nodes without evaluating them (a nogood).
    DeadEnd { element: u32, conflict: Vec<u32> },
}

/// A printed element that stopped sampled branches of a failed
/// SAMPLEEXTRUSION first, and how many.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Blocker {
    pub element: u32,
    /// Branches it stopped first (at least 1).
    pub branches: u32,
}

impl Blocker {
    /// The blockers of a failed call from the element each branch ran
    /// into first, one per branch, in any order.
    pub fn tally(mut first_contacts: Vec<u32>) -> Vec<Blocker> {
        first_contacts.sort_unstable();
        let mut out: Vec<Blocker> = Vec::new();
        for x in first_contacts {
            match out.last_mut() {
                Some(b) if b.element == x => b.branches += 1,
                _ => out.push(Blocker {
                    element: x,
                    branches: 1,
                }),
            }
        }
        out
    }
}

/// PLANMOTION between two fixed configurations with `printed` as obstacles
/// (lazy transits, planned once the sequence and extrusions are fixed).
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct TransitJob {
    pub start: Joints,
    pub goal: Joints,
    pub printed: PrintedSet,
    pub attempt: u32,
}

impl TransitJob {
    pub fn seed(&self, run_seed: u64) -> u64 {
        [
            self.printed.digest(),
            self.start.digest(),
            self.goal.digest(),
            self.attempt as u64,
        ]
        .into_iter()
        .fold(run_seed ^ 0x6a09_e667_f3bc_c908, mix)
    }
}

/// What the search hands out.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Task {
    Expand(Job),
    Transit(TransitJob),
}

/// What comes back for a [`Task`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum TaskOutcome {
    Expand(Outcome),
    /// The transit path (first = start, last = goal), or `None` if none was found.
    Transit(Option<Arc<Vec<Configuration>>>),
}
