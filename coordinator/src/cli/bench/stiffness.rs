//! Benchmarks (run them on release builds).

use std::collections::HashSet;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::{Duration, Instant};

use clap::Args;

use filament::problem::PrintedSet;
use filament::search::{
    plan_stiffness, run_inline, Direction, Evaluator, Heuristic, HeuristicKind, Job, Limits,
    Outcome, SearchConfig, SequenceRequest, SequenceSearch, StiffnessEvaluator,
};
use filament::stiffness::{StiffnessChecker, StiffnessModel, DEFAULT_TOLERANCE_M};

use super::median;
use crate::cli::load_problem;

#[derive(Args, Debug)]
pub struct BenchStiffnessArgs {
    problem: PathBuf,
    /// Timed repetitions of the full-structure check.
    #[arg(long, default_value_t = 200)]
    repeat: usize,
    /// Number of subsets (prefixes of a stiff sequence) in the sweep.
    #[arg(long, default_value_t = 100)]
    sweep: usize,
    /// Seconds each recorded search may run (the replay part).
    #[arg(long, default_value_t = 60.0, value_parser = crate::cli::positive)]
    search_timeout: f64,
}

/// A stiffness-only evaluator that records the printed set of every STIFF
/// call the evaluator makes (the first time each set is asked: later ones
/// are its cache's), in order, for the replay.
struct Recording {
    inner: StiffnessEvaluator,
    seen: HashSet<PrintedSet>,
    trace: Vec<Vec<usize>>,
}

impl Evaluator for Recording {
    fn evaluate(&mut self, job: &Job) -> Outcome {
        if self
            .inner
            .choose_direction(&job.printed_before, job.element)
            .is_some()
        {
            let set = job.checked_set();
            if self.seen.insert(set.clone()) {
                self.trace.push(set.iter().collect());
            }
        }
        self.inner.evaluate(job)
    }
}

/// Seconds of one call.
fn time_check(checker: &mut StiffnessChecker, set: &[usize]) -> f64 {
    let t = Instant::now();
    std::hint::black_box(checker.check(set));
    t.elapsed().as_secs_f64()
}

/// Seconds of one verdict-only call (`check_verdict`).
fn time_verdict(checker: &mut StiffnessChecker, set: &[usize]) -> f64 {
    let t = Instant::now();
    let _ = std::hint::black_box(checker.check_verdict(set));
    t.elapsed().as_secs_f64()
}

fn ms(s: f64) -> f64 {
    s * 1e3
}

/// Times STIFF on the complete structure, on a sweep over prefixes of a
/// stiff sequence, and on the calls two real stiffness-only searches make,
/// replayed in their order through one checker as a search uses it. Each
/// against the baseline: every subset on the whole pattern, with faer's
/// full numeric factorisation every call.
pub fn run(a: BenchStiffnessArgs) -> anyhow::Result<ExitCode> {
    let loaded = load_problem(Some(&a.problem))?;
    let p = &loaded.problem;
    let m = p.elements.len();
    let t = Instant::now();
    let model = Arc::new(StiffnessModel::new(p));
    let setup = t.elapsed().as_secs_f64();
    println!(
        "{}: {} nodes, {} elements, {} free DOF, factor nnz {} (setup {:.2} ms: element matrices, AMD, symbolic); one system {:.1} MB + factor {:.1} MB",
        p.name,
        p.nodes.len(),
        m,
        model.free_dofs(),
        model.factor_nnz(),
        ms(setup),
        model.system_bytes() as f64 / 1e6,
        model.factor_nnz() as f64 * 8.0 / 1e6,
    );
    let checker = || StiffnessChecker::new(model.clone());
    let baseline = || StiffnessChecker::new(model.clone()).with_whole_pattern(true);
    let fresh = || StiffnessChecker::new(model.clone()).with_partial_refactor(false);

    // The complete structure, a call on its own (nothing to reuse).
    let all: Vec<usize> = (0..m).collect();
    let repeat = a.repeat.max(1);
    // (median, fastest): on a shared machine the fastest of many calls is
    // the stabler figure of what the code costs.
    let timed = |c: &mut StiffnessChecker| -> (f64, f64) {
        // Warm caches and clocks first: the first calls of a process are slow.
        for _ in 0..repeat.min(50) {
            c.check(&all);
        }
        let mut t: Vec<f64> = (0..repeat).map(|_| time_check(c, &all)).collect();
        let fastest = t.iter().copied().fold(f64::INFINITY, f64::min);
        (median(&mut t), fastest)
    };
    let (full_fresh, fresh_fastest) = timed(&mut fresh());
    let (full_base, base_fastest) = timed(&mut baseline());
    let report = checker().check(&all);
    println!(
        "complete structure, one call: median {:.3} ms, fastest {:.3} ms of {repeat} (faer's numeric factorisation: median {:.3} ms, fastest {:.3} ms; {:.2}×); max translation {:.4} mm, stiff = {}",
        ms(full_fresh),
        ms(fresh_fastest),
        ms(full_base),
        ms(base_fastest),
        full_base / full_fresh,
        report.max_translation_m.unwrap_or(f64::NAN) * 1e3,
        report.stiff
    );
    // The complete structure right after the structure less one element:
    // REGRESSION's first steps. Partial refactorisation applies.
    let mut neighbour_times = Vec::new();
    let mut c = checker();
    for e in (0..m).step_by((m / 50).max(1)) {
        let less: Vec<usize> = (0..m).filter(|&x| x != e).collect();
        c.check(&less);
        neighbour_times.push(time_check(&mut c, &all));
    }
    println!(
        "complete structure after the structure less one element: median {:.3} ms over {} elements ({:.2}× faster than the one-off call)",
        ms(median(&mut neighbour_times.clone())),
        neighbour_times.len(),
        full_fresh / median(&mut neighbour_times),
    );

    // Sweep: prefixes of a stiff progression plan, the sets a search really asks about.
    let req = SequenceRequest {
        direction: Direction::Progression,
        heuristic: HeuristicKind::EuclideanDist,
        seed: 0,
        timeout: Some(Duration::from_secs(120)),
        tolerance_m: 1.0, // any connected order: the sweep measures cost, not verdicts
        max_evaluations: None,
    };
    let plan = plan_stiffness(p, &req)?;
    let order: Vec<usize> = plan.sequence.iter().map(|d| d.element).collect();
    let k = a.sweep.clamp(1, order.len());
    let mut cold = StiffnessChecker::new(model.clone()).with_system_cache(0);
    let (mut warm, mut next, mut base) = (fresh(), checker(), baseline());
    let (mut t_cold, mut t_warm, mut t_next, mut t_base) = (vec![], vec![], vec![], vec![]);
    for i in 1..=k {
        let len = (i * order.len() / k).max(1);
        let subset = &order[..len];
        let before = &order[..len - 1];
        // Median of 5 calls on `subset`, each right after a call on `prime`.
        let one = |c: &mut StiffnessChecker, prime: &[usize]| {
            let mut t: Vec<f64> = (0..5)
                .map(|_| {
                    c.check(prime);
                    time_check(c, subset)
                })
                .collect();
            median(&mut t)
        };
        t_cold.push(one(&mut cold, subset));
        t_warm.push(one(&mut warm, subset));
        t_next.push(one(&mut next, before));
        t_base.push(one(&mut base, subset));
    }
    let med = |v: &[f64]| median(&mut v.to_vec());
    let max = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max);
    println!(
        "sweep of {k} prefixes (sizes {}..{}), median per call (max):",
        order.len() / k,
        order.len()
    );
    for (what, v) in [
        ("a new active-node system each call", &t_cold),
        ("cached system, full numeric factorisation", &t_warm),
        (
            "cached system, right after the prefix one shorter (partial refactorisation)",
            &t_next,
        ),
        ("baseline: whole pattern, pinned DOFs, faer", &t_base),
    ] {
        println!(
            "  {what}: {:.3} ms ({:.3} ms), {:.2}× faster than the baseline",
            ms(med(v)),
            ms(max(v)),
            med(&t_base) / med(v)
        );
    }

    // Replay: what a search asks, in its order.
    for direction in [Direction::Regression, Direction::Progression] {
        let evaluator = StiffnessEvaluator::new(
            p,
            StiffnessChecker::new(model.clone()).with_tolerance(DEFAULT_TOLERANCE_M),
        );
        let mut evaluator = Recording {
            inner: evaluator,
            seen: HashSet::new(),
            trace: Vec::new(),
        };
        let h = Heuristic::euclidean(p);
        let mut search = SequenceSearch::new(p, &h.values, SearchConfig::stiffness_only(direction));
        let limits = Limits::with_timeout(Some(Duration::from_secs_f64(a.search_timeout)));
        let termination = run_inline(&mut search, &mut evaluator, &limits, &mut |_| {}, None);
        let trace = evaluator.trace;
        let calls = trace.len().max(1) as f64;
        println!(
            "{direction:?} search (euclidean, {termination:?}): {} STIFF calls replayed in order, per call:",
            trace.len()
        );
        let mut base_mean = f64::NAN;
        for (what, mut c, verdicts) in [
            (
                "baseline: whole pattern, pinned DOFs, faer",
                baseline(),
                false,
            ),
            (
                "active-node systems, full numeric factorisation",
                fresh(),
                false,
            ),
            (
                "active-node systems, partial refactorisation (`check`'s default)",
                checker(),
                false,
            ),
            (
                "verdicts only, from the modified factor where safe (the searches' default)",
                checker(),
                true,
            ),
        ] {
            let mut per_call: Vec<f64> = trace
                .iter()
                .map(|s| {
                    if verdicts {
                        time_verdict(&mut c, s)
                    } else {
                        time_check(&mut c, s)
                    }
                })
                .collect();
            let mean = per_call.iter().sum::<f64>() / calls;
            if base_mean.is_nan() {
                base_mean = mean;
            }
            let st = c.stats();
            let redone = if st.supernodes_total > 0 {
                format!(
                    ", {:.0} % of supernodes computed",
                    100.0 * st.supernodes_computed as f64 / st.supernodes_total as f64
                )
            } else {
                String::new()
            };
            let fast = if verdicts {
                format!(
                    ", {} of the calls from the modified factor",
                    st.fast_verdicts
                )
            } else {
                String::new()
            };
            let p90 = per_call.len() * 9 / 10;
            println!(
                "  {what}: mean {:.3} ms, median {:.3} ms, p90 {:.3} ms ({:.2}× faster than the baseline's mean; {} systems built{redone}{fast})",
                ms(mean),
                ms(median(&mut per_call)),
                ms(per_call.get(p90).copied().unwrap_or(f64::NAN)),
                base_mean / mean,
                st.systems_built,
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
