//! The statistics a plan file records (`stats`): typed, so that every
//! writer fills the same fields and every reader finds them. Plain numbers
//! and names only, so the plan file's readers (the validator) need no
//! search type.

use serde::{Deserialize, Serialize};

use crate::search::core::PortfolioStats;
use crate::search::PlanReport;

/// `stats` of a plan file.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PlanStats {
    pub seconds: f64,
    /// solved, exhausted, timeout, evaluation_limit or interrupted.
    pub termination: String,
    pub evaluated_nodes: u64,
    pub backtracks: u64,
    /// Nodes tried after the rest of their state by a nogood (the element
    /// had failed with its blockers still printed, up to a few of its branches).
    pub deferred_nodes: u64,
    /// REGRESSION states blocked everywhere that were tried again at the
    /// next attempt before the search backtracked from them.
    #[serde(default)]
    pub stay_rounds: u64,
    /// Nodes passed over unevaluated: a FORWARDCHECK dead end recorded
    /// earlier (its conflict printed) says they fail.
    pub dead_end_nodes: u64,
    pub states: u64,
    pub best_depth: usize,
    pub stiffness_failures: u64,
    pub extrusion_failures: u64,
    pub transit_failures: u64,
    pub forward_check_failures: u64,
    pub rejected_sequences: u64,
    pub lazy_transit_tasks: u64,
    pub stiffness_checks: u64,
    pub stiffness_cache_hits: u64,
    /// Of the STIFF checks, those answered from a modified factor.
    #[serde(default)]
    pub stiffness_fast_verdicts: u64,
    pub extrusion_samples: u64,
    pub transits_planned: u64,
    /// How the transits were found (see `RobotEvaluatorStats`).
    pub transits_direct: u64,
    pub transits_via: u64,
    pub transits_proven_after: u64,
    pub transits_fallback: u64,
    pub transits_failed: u64,
    pub forward_check_cache_hits: u64,
    /// Tool orientations FORWARDCHECK drew, each with what its branches run into.
    pub forward_check_draws: u64,
    /// Refinements FORWARDCHECK ran where its draws found no free
    /// orientation, and those that found one.
    pub forward_check_refinements: u64,
    pub forward_check_refined: u64,
    /// Summed over evaluator threads: with speculation these include work
    /// the search never consumed.
    pub phase_seconds: PhaseSeconds,
    /// Speculation, with threads or workers.
    pub pool: Option<PoolSummary>,
    /// The coordinator's transport, with worker processes.
    pub engine: Option<EngineStats>,
    /// `--algorithm auto`: turns, rounds and the longest plateau.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub portfolio: Option<PortfolioStats>,
    /// A failed run: the bars found blocking one another (see `filament reach`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub blocking_core: Vec<usize>,
    /// With a blocking core: whether it was proven to block for every tool
    /// orientation (then no plan exists).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub blocking_core_proven: Option<bool>,
    /// A failed run whose blocking check ran out of time (nothing reported).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub blocking_check_stopped: bool,
}

/// Seconds per phase (summed over evaluators).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PhaseSeconds {
    pub reach_check: f64,
    /// Looking for a blocking core after a failed run.
    pub blocking_check: f64,
    pub heuristic: f64,
    pub stiffness: f64,
    pub extrusion: f64,
    pub transit: f64,
    pub forward_check: f64,
}

/// What speculation did.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PoolSummary {
    pub threads: usize,
    pub tasks_evaluated: u64,
    pub outcomes_consumed: u64,
    pub speculation_hit_rate: f64,
    pub tasks_reissued: u64,
    pub wait_seconds: f64,
}

/// What the coordinator's transport did during a run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct EngineStats {
    pub run: String,
    /// Workers that became ready (restarted ones included).
    pub workers_joined: u64,
    /// Workers lost: exited, killed, or silent past the heartbeat timeout.
    pub workers_lost: u64,
    pub workers_respawned: u64,
    /// Workers given up and then taken back when they were heard again (a
    /// network partition that healed).
    #[serde(default)]
    pub workers_rejoined: u64,
    /// Workers that joined from another host (over Zenoh).
    #[serde(default)]
    pub remote_workers_joined: u64,
    /// Outcomes of re-issued jobs that came after all (from a worker cut
    /// off and heard again): dropped, not counted as malformed.
    #[serde(default)]
    pub late_outcomes: u64,
    /// Workers alive at the end.
    pub workers_alive: usize,
    pub jobs_sent: u64,
    /// Jobs sent again because their worker was lost.
    pub jobs_reissued: u64,
    /// Jobs sent again to the same worker because its heartbeats said it
    /// never received them.
    pub jobs_resent: u64,
    /// Messages dropped because they failed to decode or validate, or did
    /// not answer what this coordinator asked.
    pub malformed_messages: u64,
    /// Outcomes that decoded but did not fit their task (e.g. an extrusion
    /// whose end points are not the bar's nodes): dropped, job re-issued.
    pub rejected_outcomes: u64,
    /// Mean time from sending a job to receiving its outcome, minus the
    /// worker's evaluation time (transport + queueing), in microseconds.
    pub mean_overhead_us: f64,
    /// Mean job round trip (send to outcome), in microseconds.
    pub mean_round_trip_us: f64,
    /// Peak resident memory of the coordinator process, KiB.
    pub coordinator_peak_rss_kib: u64,
    /// iceoryx2's files in /dev/shm at the end of the run (allocated bytes,
    /// every run on the machine).
    pub shm_bytes: u64,
    /// Summed over the workers (`peak_rss_kib`: the largest).
    pub workers: WorkerTotals,
}

/// The workers' counters, summed.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct WorkerTotals {
    pub jobs: u64,
    pub busy_seconds: f64,
    pub peak_rss_kib: u64,
    pub stiffness_seconds: f64,
    pub extrusion_seconds: f64,
    pub transit_seconds: f64,
    pub forward_check_seconds: f64,
}

impl PlanStats {
    /// The statistics of `r`, and of the transport that ran it (`engine`).
    pub fn new(r: &PlanReport, engine: Option<EngineStats>) -> Self {
        PlanStats {
            seconds: r.seconds,
            termination: r.termination.to_string(),
            evaluated_nodes: r.search.evaluated,
            backtracks: r.search.backtracks,
            deferred_nodes: r.search.deferred,
            stay_rounds: r.search.stays,
            dead_end_nodes: r.search.dead_end_skips,
            states: r.search.states,
            best_depth: r.search.best_depth,
            stiffness_failures: r.search.stiffness_failures,
            extrusion_failures: r.search.extrusion_failures,
            transit_failures: r.search.transit_failures + r.transit_phase.transit_failures,
            forward_check_failures: r.search.forward_check_failures,
            rejected_sequences: r.transit_phase.rejections,
            lazy_transit_tasks: r.transit_phase.transit_tasks,
            stiffness_checks: r.stiffness.stiffness_checks,
            stiffness_cache_hits: r.stiffness.stiffness_cache_hits,
            stiffness_fast_verdicts: r.stiffness.stiffness_fast_verdicts,
            extrusion_samples: r.evaluator.extrusion_samples,
            transits_planned: r.evaluator.transits,
            transits_direct: r.evaluator.transits_direct,
            transits_via: r.evaluator.transits_via,
            transits_proven_after: r.evaluator.transits_proven_after,
            transits_fallback: r.evaluator.transits_fallback,
            transits_failed: r.evaluator.transits_failed,
            forward_check_cache_hits: r.evaluator.forward_check_cache_hits,
            forward_check_draws: r.evaluator.forward_check_draws,
            forward_check_refinements: r.evaluator.forward_check_refinements,
            forward_check_refined: r.evaluator.forward_check_refined,
            phase_seconds: PhaseSeconds {
                reach_check: r.reach_seconds,
                blocking_check: r.blocking_check_seconds,
                heuristic: r.heuristic_seconds,
                stiffness: r.stiffness.stiffness_seconds,
                extrusion: r.evaluator.extrusion_seconds,
                transit: r.evaluator.transit_seconds,
                forward_check: r.evaluator.forward_check_seconds,
            },
            pool: r.pool.as_ref().map(|p| PoolSummary {
                threads: p.threads,
                tasks_evaluated: p.evaluated,
                outcomes_consumed: p.consumed,
                speculation_hit_rate: p.hit_rate(),
                tasks_reissued: p.reissued,
                wait_seconds: p.wait_seconds,
            }),
            engine,
            portfolio: r.portfolio.clone(),
            blocking_core: r.blocking_core.iter().map(|(e, _)| *e).collect(),
            blocking_core_proven: r
                .blocking_core_proof
                .as_ref()
                .map(|p| matches!(p, crate::motion::CoreProof::Proven { .. })),
            blocking_check_stopped: r.blocking_check_stopped,
        }
    }
}
