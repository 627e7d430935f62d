//! The messages between a coordinator and its workers: types and codec
//! only, no IO (the iceoryx2 transport lives in the worker and coordinator
//! crates). Bodies are encoded with bincode 2; every decoded message is
//! untrusted and checked against the problem before use, so a malformed
//! payload is an error value, never a panic.

use std::path::PathBuf;
use std::sync::Arc;

use nalgebra::Vector3;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::motion::{ExtrusionTrajectory, RobotSpec, TransitSettings};
use crate::problem::Problem;
use crate::problem::{DirectedElement, ProblemRef};
use crate::robot::{Configuration, Robot};
use crate::search::{
    Blocker, Direction, Job, Outcome, RobotEvaluatorStats, Task, TaskOutcome, TransitJob,
};
use crate::search::{EvaluatorStats, Joints, PlanRequest};

/// Bumped whenever a message changes shape; peers with another version refuse each other.
pub const PROTOCOL_VERSION: u16 = 7;

/// Largest encoded message accepted, in bytes (a long transit path is
/// ~100 KB; anything near this is corrupt).
pub const MAX_MESSAGE_BYTES: usize = 16 << 20;

/// Where the worker finds the problem, and the hash it must have.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProblemSource {
    /// `None`: the embedded default structure.
    pub path: Option<PathBuf>,
    /// SHA-256 (hex) of the file's bytes, or of the embedded structure's JSON.
    pub sha256: String,
}

/// Everything a worker needs to evaluate tasks exactly as the coordinator's
/// own executors would: announced once per worker.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Setup {
    pub run: String,
    /// This start of the coordinator: random, carried in every message of
    /// the run, so that a worker serves one coordinator and a coordinator
    /// hears only its own workers.
    pub session: u64,
    pub problem: ProblemSource,
    pub robot: RobotSpec,
    /// SHA-256 (hex) of the URDF file, when the robot is not the embedded one.
    pub robot_sha256: Option<String>,
    pub tolerance_m: f64,
    pub seed: u64,
    pub transit_settings: TransitSettings,
    /// The coordinator's process id: a worker whose coordinator is gone exits.
    pub coordinator_pid: u32,
    /// The files behind the problem and the robot, content-addressed, for
    /// workers on other hosts (which do not share the coordinator's file
    /// system): they fetch each by its SHA-256 and refuse a mismatch.
    pub files: SetupFiles,
}

/// One file a worker on another host needs: how the run names it, its
/// SHA-256 (hex) and its size.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct FileRef {
    /// For messages and, for meshes, the reference the URDF makes to it.
    pub name: String,
    pub sha256: String,
    pub bytes: u64,
}

/// The files of a run, for remote workers.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SetupFiles {
    /// `None`: the embedded default structure.
    pub problem: Option<FileRef>,
    /// `None`: the embedded robot.
    pub urdf: Option<FileRef>,
    pub srdf: Option<FileRef>,
    /// The collision meshes, named by the URDF's references to them.
    pub meshes: Vec<FileRef>,
}

impl SetupFiles {
    /// Every file, problem first.
    pub fn all(&self) -> impl Iterator<Item = &FileRef> {
        self.problem
            .iter()
            .chain(&self.urdf)
            .chain(&self.srdf)
            .chain(&self.meshes)
    }
}

impl Setup {
    /// The setup a coordinator announces for `req` on `problem` with `robot`
    /// (hashing the URDF file, so that workers refuse a different one).
    pub fn new(
        run: &str,
        session: u64,
        problem: &ProblemRef,
        robot: RobotSpec,
        req: &PlanRequest,
    ) -> anyhow::Result<Setup> {
        Ok(Setup {
            run: run.into(),
            session,
            problem: ProblemSource {
                path: problem.path.as_ref().map(PathBuf::from),
                sha256: problem.sha256.clone(),
            },
            robot_sha256: robot.urdf_sha256()?,
            robot,
            tolerance_m: req.tolerance_m,
            seed: req.seed,
            transit_settings: req.transit_settings,
            coordinator_pid: std::process::id(),
            files: SetupFiles::default(),
        })
    }
}

/// Coordinator → worker.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ToWorker {
    Setup(Box<Setup>),
    /// Evaluate `task`; answer with [`ToCoordinator::Done`] carrying `id`.
    Job {
        id: u64,
        task: Task,
    },
    /// The run is over: exit.
    Shutdown,
}

/// A worker's cumulative counters (per-kind time included).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WorkerStats {
    pub jobs: u64,
    pub busy_seconds: f64,
    /// Peak resident memory of the worker process, KiB.
    pub peak_rss_kib: u64,
    pub robot: RobotEvaluatorStats,
    pub stiffness: EvaluatorStats,
}

/// Worker → coordinator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ToCoordinator {
    /// A worker joined the run and waits for its [`Setup`].
    Hello { pid: u32 },
    /// The setup is loaded (problem and robot match their hashes): send jobs.
    Ready,
    /// The setup cannot be used (a file is missing or its hash differs).
    Refused { reason: String },
    Done {
        id: u64,
        outcome: TaskOutcome,
        stats: WorkerStats,
    },
    /// Sent periodically from a separate thread while the worker lives,
    /// with the jobs it holds: the one it evaluates, then those queued. A
    /// coordinator that waits for a job the worker does not hold learns
    /// that the job never arrived.
    Heartbeat { jobs: Vec<u64> },
    /// The worker leaves (Ctrl-C, or shutdown).
    Bye,
}

/// Why a payload was rejected.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DecodeError {
    #[error("payload of {0} bytes exceeds the {MAX_MESSAGE_BYTES}-byte limit")]
    TooLarge(usize),
    #[error("malformed payload: {0}")]
    Malformed(String),
    #[error("{0} trailing bytes after the message")]
    Trailing(usize),
    #[error("message does not fit the problem: {0}")]
    Invalid(String),
}

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<MAX_MESSAGE_BYTES>()
}

/// Encodes `message` into `buf` (cleared first; reuse it across messages).
pub fn encode<T: Serialize>(message: &T, buf: &mut Vec<u8>) {
    buf.clear();
    bincode::serde::encode_into_std_write(message, buf, config())
        .expect("encoding into a Vec cannot fail");
}

/// Decodes one whole message from untrusted `bytes`.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, DecodeError> {
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Err(DecodeError::TooLarge(bytes.len()));
    }
    let (value, used) = bincode::serde::decode_from_slice(bytes, config())
        .map_err(|e| DecodeError::Malformed(e.to_string()))?;
    if used != bytes.len() {
        return Err(DecodeError::Trailing(bytes.len() - used));
    }
    Ok(value)
}

/// The sizes a decoded task or outcome is checked against.
#[derive(Clone, Copy, Debug)]
pub struct Bounds {
    pub elements: usize,
    pub nodes: usize,
}

fn invalid(why: impl Into<String>) -> DecodeError {
    DecodeError::Invalid(why.into())
}

fn check_configuration(q: &Configuration, what: &str) -> Result<(), DecodeError> {
    if q.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(invalid(format!("{what}: a joint value is not finite")))
    }
}

fn check_path(path: &[Configuration], what: &str) -> Result<(), DecodeError> {
    if path.is_empty() {
        return Err(invalid(format!("{what}: empty path")));
    }
    path.iter().try_for_each(|q| check_configuration(q, what))
}

/// Checks a decoded task against the problem's sizes.
pub fn validate_task(task: &Task, b: Bounds) -> Result<(), DecodeError> {
    match task {
        Task::Expand(Job {
            element,
            attempt,
            printed_before,
            robot_at,
            ..
        }) => {
            if *element >= b.elements {
                return Err(invalid(format!(
                    "element {element} of {} elements",
                    b.elements
                )));
            }
            if *attempt > 1 << 20 {
                return Err(invalid(format!("attempt {attempt}")));
            }
            if !printed_before.is_well_formed(b.elements) {
                return Err(invalid("printed set does not match the element count"));
            }
            if let Some(Joints(q)) = robot_at {
                check_configuration(q, "robot configuration")?;
            }
        }
        Task::Transit(TransitJob {
            start,
            goal,
            printed,
            attempt,
        }) => {
            if *attempt > 1 << 20 {
                return Err(invalid(format!("attempt {attempt}")));
            }
            if !printed.is_well_formed(b.elements) {
                return Err(invalid("printed set does not match the element count"));
            }
            check_configuration(&start.0, "transit start")?;
            check_configuration(&goal.0, "transit goal")?;
        }
    }
    Ok(())
}

fn check_directed(d: &DirectedElement, element: usize, b: Bounds) -> Result<(), DecodeError> {
    if d.element != element || d.from >= b.nodes || d.to >= b.nodes || d.from == d.to {
        return Err(invalid(format!(
            "extrusion {d:?} does not belong to element {element}"
        )));
    }
    Ok(())
}

fn check_trajectory(t: &ExtrusionTrajectory, d: &DirectedElement) -> Result<(), DecodeError> {
    if t.element != d.element || t.from != d.from || t.to != d.to {
        return Err(invalid("trajectory of another extrusion"));
    }
    let q = t.tool_orientation.quaternion();
    if !(q.coords.iter().all(|x| x.is_finite()) && (q.norm() - 1.0).abs() < 1e-6) {
        return Err(invalid("tool orientation is not a unit quaternion"));
    }
    check_path(&t.approach, "approach")?;
    check_path(&t.extrusion, "extrusion")?;
    check_path(&t.retreat, "retreat")
}

/// Checks a decoded outcome: it must answer `task` and fit the problem.
pub fn validate_outcome(task: &Task, outcome: &TaskOutcome, b: Bounds) -> Result<(), DecodeError> {
    match (task, outcome) {
        (Task::Expand(job), TaskOutcome::Expand(o)) => match o {
            Outcome::Extruded(x) => {
                check_directed(&x.directed, job.element, b)?;
                if let Some(t) = &x.trajectory {
                    check_trajectory(t, &x.directed)?;
                }
                for p in [&x.transit, &x.final_transit].into_iter().flatten() {
                    check_path(p, "transit")?;
                }
                Ok(())
            }
            Outcome::Failed(_) | Outcome::Pruned(_) => Ok(()),
            // Only elements that were obstacles of this job: printed before
            // it, or the element itself (its retreat moves past it).
            Outcome::Blocked(blockers) => {
                let obstacle = |x: &Blocker| {
                    let e = x.element as usize;
                    e < b.elements
                        && (e == job.element || job.printed_before.contains(e))
                        && x.branches > 0
                };
                if blockers.iter().all(obstacle)
                    && blockers.windows(2).all(|w| w[0].element < w[1].element)
                {
                    Ok(())
                } else {
                    Err(invalid("blockers that were not obstacles of the job"))
                }
            }
            // Only FORWARDCHECK's jobs fail it; the element blocked is not
            // printed after the job, its conflict is (in order, once each).
            Outcome::DeadEnd { element, conflict } => {
                let after = job.checked_set();
                let printed = |x: &u32| (*x as usize) < b.elements && after.contains(*x as usize);
                if job.forward_check
                    && job.direction == Direction::Progression
                    && (*element as usize) < b.elements
                    && !after.contains(*element as usize)
                    && conflict.iter().all(printed)
                    && conflict.windows(2).all(|w| w[0] < w[1])
                {
                    Ok(())
                } else {
                    Err(invalid(
                        "a forward-check conflict that does not fit the job",
                    ))
                }
            }
        },
        (Task::Transit(_), TaskOutcome::Transit(path)) => match path {
            Some(p) => check_path(p, "transit"),
            None => Ok(()),
        },
        _ => Err(invalid("outcome of another kind of task")),
    }
}

/// How far an extrusion's end waypoint may put the TCP from its node, in
/// metres (the planner's waypoints are on the node to IK precision).
const ENDPOINT_TOLERANCE_M: f64 = 1e-3;

/// How far a path's end may be from the configuration it must join, rad.
const JOIN_TOLERANCE_RAD: f64 = 1e-6;

/// Checks an outcome against the task it answers beyond its shape, with
/// the problem and the robot: a message from another process is trusted
/// only as the answer to what was asked. Cheap (a few FK calls per
/// outcome), so every outcome a coordinator receives goes through it.
pub struct OutcomeVerifier {
    robot: Arc<Robot>,
    element_nodes: Vec<[usize; 2]>,
    nodes_m: Vec<Vector3<f64>>,
    bounds: Bounds,
}

fn joins(a: &Configuration, b: &Configuration) -> bool {
    a.iter()
        .zip(b)
        .all(|(x, y)| (x - y).abs() <= JOIN_TOLERANCE_RAD)
}

impl OutcomeVerifier {
    pub fn new(problem: &Problem, robot: Arc<Robot>) -> Self {
        OutcomeVerifier {
            robot,
            element_nodes: problem.elements.iter().map(|e| e.nodes).collect(),
            nodes_m: problem
                .nodes
                .iter()
                .map(|n| Vector3::from(n.position_m))
                .collect(),
            bounds: Bounds {
                elements: problem.elements.len(),
                nodes: problem.nodes.len(),
            },
        }
    }

    /// `Ok` when `outcome` fits the problem and answers `task`: an
    /// extrusion of the task's bar between its nodes (by FK), approach,
    /// extrusion and retreat joined, transits from and to the
    /// configurations the task names.
    pub fn verify(&self, task: &Task, outcome: &TaskOutcome) -> Result<(), DecodeError> {
        validate_outcome(task, outcome, self.bounds)?;
        match (task, outcome) {
            (Task::Expand(job), TaskOutcome::Expand(Outcome::Extruded(x))) => {
                let [a, b] = self.element_nodes[job.element];
                let d = x.directed;
                if !((d.from, d.to) == (a, b) || (d.from, d.to) == (b, a)) {
                    return Err(invalid(format!(
                        "extrusion of element {} from node {} to {}, which are not its ends",
                        d.element, d.from, d.to
                    )));
                }
                // Planning with the robot: every extrusion comes with its motion.
                let Some(t) = &x.trajectory else {
                    return Err(invalid("an extrusion without its trajectory"));
                };
                {
                    self.verify_trajectory(t)?;
                    if let (Some(path), Some(Joints(at))) = (&x.transit, &job.robot_at) {
                        let (a, b) = match job.direction {
                            Direction::Progression => (at, t.first()),
                            Direction::Regression => (t.last(), at),
                        };
                        self.verify_ends(path, a, b, "eager transit")?;
                    }
                }
                Ok(())
            }
            (Task::Transit(job), TaskOutcome::Transit(Some(path))) => {
                self.verify_ends(path, &job.start.0, &job.goal.0, "transit")
            }
            _ => Ok(()),
        }
    }

    fn verify_ends(
        &self,
        path: &[Configuration],
        start: &Configuration,
        goal: &Configuration,
        what: &str,
    ) -> Result<(), DecodeError> {
        let (Some(first), Some(last)) = (path.first(), path.last()) else {
            return Err(invalid(format!("{what}: empty path")));
        };
        if !joins(first, start) || !joins(last, goal) {
            return Err(invalid(format!(
                "{what}: does not run between the configurations the task names"
            )));
        }
        Ok(())
    }

    fn verify_trajectory(&self, t: &ExtrusionTrajectory) -> Result<(), DecodeError> {
        let (Some(a_end), Some(x0), Some(x1), Some(r0)) = (
            t.approach.last(),
            t.extrusion.first(),
            t.extrusion.last(),
            t.retreat.first(),
        ) else {
            return Err(invalid("extrusion trajectory with an empty part"));
        };
        if !joins(a_end, x0) || !joins(x1, r0) {
            return Err(invalid(
                "approach, extrusion and retreat of the trajectory are not joined",
            ));
        }
        for (node, q) in [(t.from, x0), (t.to, x1)] {
            let d = (self.robot.tcp_pose(q).translation.vector - self.nodes_m[node]).norm();
            if d.is_nan() || d > ENDPOINT_TOLERANCE_M {
                return Err(invalid(format!(
                    "extrusion of element {} puts the tool {:.1} mm from node {node}",
                    t.element,
                    d * 1e3
                )));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::PrintedSet;
    use crate::search::{Direction, Extrusion, Failure};
    use std::sync::Arc;

    fn job(m: usize) -> Task {
        let mut printed = PrintedSet::empty(m);
        printed.insert(3);
        Task::Expand(Job {
            element: 5,
            attempt: 2,
            direction: Direction::Regression,
            printed_before: printed,
            robot_at: Some(Joints([0.1, -0.2, 0.3, 0.0, 1.0, -1.0])),
            forward_check: false,
        })
    }

    #[test]
    fn messages_round_trip() {
        let mut buf = Vec::new();
        let m = ToWorker::Job {
            id: 7,
            task: job(909),
        };
        encode(&m, &mut buf);
        assert_eq!(decode::<ToWorker>(&buf).unwrap(), m);
        // 909 elements travel as 15 words: the job stays small.
        assert!(buf.len() < 200, "{} bytes", buf.len());
        let d = ToCoordinator::Done {
            id: 7,
            outcome: TaskOutcome::Transit(Some(Arc::new(vec![[0.5; 6]; 100]))),
            stats: WorkerStats::default(),
        };
        encode(&d, &mut buf);
        assert_eq!(decode::<ToCoordinator>(&buf).unwrap(), d);
    }

    #[test]
    fn malformed_payloads_are_errors() {
        let mut buf = Vec::new();
        encode(
            &ToWorker::Job {
                id: 1,
                task: job(20),
            },
            &mut buf,
        );
        for cut in [0, 1, buf.len() / 2, buf.len() - 1] {
            assert!(decode::<ToWorker>(&buf[..cut]).is_err(), "cut at {cut}");
        }
        let mut long = buf.clone();
        long.push(0);
        assert_eq!(decode::<ToWorker>(&long), Err(DecodeError::Trailing(1)));
        // Garbage of every length up to 64 bytes never panics.
        let mut x = 0x1234_5678u32;
        for n in 0..64 {
            let bytes: Vec<u8> = (0..n)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 17;
                    x ^= x << 5;
                    x as u8
                })
                .collect();
            let _ = decode::<ToWorker>(&bytes);
            let _ = decode::<ToCoordinator>(&bytes);
        }
        // A huge declared length is refused without allocating it.
        let huge = [0xfc, 0xff, 0xff, 0xff, 0x7f, 0x00];
        assert!(decode::<ToCoordinator>(&huge).is_err());
    }

    #[test]
    fn validation_rejects_what_does_not_fit_the_problem() {
        let b = Bounds {
            elements: 20,
            nodes: 12,
        };
        assert!(validate_task(&job(20), b).is_ok());
        assert!(validate_task(&job(21), b).is_err(), "wrong capacity");
        let Task::Expand(mut j) = job(20) else {
            unreachable!()
        };
        j.element = 20;
        assert!(validate_task(&Task::Expand(j.clone()), b).is_err());
        j.element = 5;
        j.robot_at = Some(Joints([f64::NAN; 6]));
        assert!(validate_task(&Task::Expand(j.clone()), b).is_err());
        j.robot_at = None;
        let task = Task::Expand(j);
        let ok = TaskOutcome::Expand(Outcome::Extruded(Extrusion::direction_only(
            DirectedElement {
                element: 5,
                from: 1,
                to: 2,
            },
        )));
        assert!(validate_outcome(&task, &ok, b).is_ok());
        let other = TaskOutcome::Expand(Outcome::Extruded(Extrusion::direction_only(
            DirectedElement {
                element: 6,
                from: 1,
                to: 2,
            },
        )));
        assert!(validate_outcome(&task, &other, b).is_err());
        let node = TaskOutcome::Expand(Outcome::Extruded(Extrusion::direction_only(
            DirectedElement {
                element: 5,
                from: 1,
                to: 12,
            },
        )));
        assert!(validate_outcome(&task, &node, b).is_err());
        let failed = TaskOutcome::Expand(Outcome::Failed(Failure::NotStiff));
        assert!(validate_outcome(&task, &failed, b).is_ok());
        // Blockers must have been obstacles of the job (printed before it,
        // or the element itself), once each, in order: a forged nogood
        // would steer the search.
        let blocked = |x: Vec<(u32, u32)>| {
            let x = x
                .into_iter()
                .map(|(element, branches)| Blocker { element, branches })
                .collect();
            TaskOutcome::Expand(Outcome::Blocked(x))
        };
        assert!(validate_outcome(&task, &blocked(vec![]), b).is_ok());
        assert!(validate_outcome(&task, &blocked(vec![(3, 2), (5, 1)]), b).is_ok());
        for bad in [
            vec![(4, 1)],
            vec![(3, 1), (3, 1)],
            vec![(5, 1), (3, 1)],
            vec![(3, 1), (99, 1)],
            vec![(3, 0)],
        ] {
            assert!(
                validate_outcome(&task, &blocked(bad.clone()), b).is_err(),
                "{bad:?}"
            );
        }
        assert!(validate_outcome(&task, &TaskOutcome::Transit(None), b).is_err());
        // A forward-check dead end answers only a FORWARDCHECK job going
        // forward: the element blocked is not printed after the job, its
        // conflict is (here {3, 5}), once each, in order.
        let dead = |element: u32, conflict: Vec<u32>| {
            TaskOutcome::Expand(Outcome::DeadEnd { element, conflict })
        };
        assert!(
            validate_outcome(&task, &dead(7, vec![3]), b).is_err(),
            "not a FORWARDCHECK job"
        );
        let Task::Expand(mut fc) = task else {
            unreachable!()
        };
        fc.direction = Direction::Progression;
        fc.forward_check = true;
        let fc = Task::Expand(fc);
        assert!(validate_outcome(&fc, &dead(7, vec![3, 5]), b).is_ok());
        assert!(validate_outcome(&fc, &dead(7, vec![]), b).is_ok());
        for (element, conflict) in [
            (5, vec![3]),
            (3, vec![5]),
            (20, vec![3]),
            (7, vec![4]),
            (7, vec![5, 3]),
            (7, vec![3, 3]),
        ] {
            assert!(
                validate_outcome(&fc, &dead(element, conflict.clone()), b).is_err(),
                "{element} {conflict:?}"
            );
        }
    }
}
