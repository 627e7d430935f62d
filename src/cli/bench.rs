//! Benchmarks (run them on release builds).

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::{Duration, Instant};

use clap::Args;

use crate::problem::read_problem_file;
use crate::search::{
    plan_stiffness, run_inline, Direction, Heuristic, HeuristicKind, Limits, SearchConfig,
    SequenceError, SequenceRequest, SequenceSearch, StiffnessEvaluator, Termination,
};
use crate::sequence_file::{check_sequence, SequenceEntry};
use crate::stiffness::{StiffnessChecker, StiffnessModel, DEFAULT_TOLERANCE_M};

use super::{load_problem, write_file};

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
    #[arg(long, default_value_t = 60.0)]
    search_timeout: f64,
}

pub(crate) fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[v.len() / 2]
}

/// Seconds of one call.
fn time_check(checker: &mut StiffnessChecker, set: &[usize]) -> f64 {
    let t = Instant::now();
    std::hint::black_box(checker.check(set));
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
pub fn stiffness(a: BenchStiffnessArgs) -> anyhow::Result<ExitCode> {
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
    let timed = |c: &mut StiffnessChecker| -> f64 {
        // Warm caches and clocks first: the first calls of a process are slow.
        for _ in 0..repeat.min(50) {
            c.check(&all);
        }
        let mut t: Vec<f64> = (0..repeat).map(|_| time_check(c, &all)).collect();
        median(&mut t)
    };
    let full_fresh = timed(&mut fresh());
    let full_base = timed(&mut baseline());
    let report = checker().check(&all);
    println!(
        "complete structure, one call: {:.3} ms (faer's numeric factorisation: {:.3} ms, {:.2}×); max translation {:.4} mm, stiff = {}",
        ms(full_fresh),
        ms(full_base),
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
        let mut evaluator = StiffnessEvaluator::new(
            p,
            StiffnessChecker::new(model.clone()).with_tolerance(DEFAULT_TOLERANCE_M),
        );
        evaluator.checker_mut().start_trace();
        let h = Heuristic::euclidean(p);
        let mut search = SequenceSearch::new(p, &h.values, SearchConfig::stiffness_only(direction));
        let limits = Limits::with_timeout(Some(Duration::from_secs_f64(a.search_timeout)));
        let termination = run_inline(&mut search, &mut evaluator, &limits, &mut |_| {}, None);
        let trace = evaluator.checker_mut().take_trace();
        let calls = trace.len().max(1) as f64;
        println!(
            "{direction:?} search (euclidean, {termination:?}): {} STIFF calls replayed in order, per call:",
            trace.len()
        );
        let mut base_mean = f64::NAN;
        for (what, mut c) in [
            ("baseline: whole pattern, pinned DOFs, faer", baseline()),
            ("active-node systems, full numeric factorisation", fresh()),
            (
                "active-node systems, partial refactorisation (default)",
                checker(),
            ),
        ] {
            let mut per_call: Vec<f64> = trace.iter().map(|s| time_check(&mut c, s)).collect();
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
            let p90 = per_call.len() * 9 / 10;
            println!(
                "  {what}: mean {:.3} ms, median {:.3} ms, p90 {:.3} ms ({:.2}× faster than the baseline's mean; {} systems built{redone})",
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

/// The problems × trials of a benchmark suite.
#[derive(Args, Debug)]
pub struct SuiteArgs {
    /// Directory of problem files.
    #[arg(long, default_value = "../shared/problems/extrusion")]
    pub problems: PathBuf,
    /// Per-run timeout, seconds.
    #[arg(long, default_value_t = 60.0)]
    pub timeout: f64,
    /// Trials per cell (seeds 0..trials).
    #[arg(long, default_value_t = 1)]
    pub trials: u64,
    /// Skip problems whose file stem contains this (repeatable).
    #[arg(long)]
    pub skip: Vec<String>,
    /// Only problems whose file stem contains this (repeatable).
    #[arg(long)]
    pub only: Vec<String>,
}

impl SuiteArgs {
    /// The selected problem files, sorted.
    pub fn files(&self) -> anyhow::Result<Vec<PathBuf>> {
        let mut files: Vec<PathBuf> = std::fs::read_dir(&self.problems)
            .map_err(|e| anyhow::anyhow!("{}: cannot list problems: {e}", self.problems.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "json"))
            .filter(|p| {
                let stem = p.file_stem().unwrap().to_string_lossy().to_string();
                !self.skip.iter().any(|s| stem.contains(s.as_str()))
                    && (self.only.is_empty() || self.only.iter().any(|s| stem.contains(s.as_str())))
            })
            .collect();
        files.sort();
        Ok(files)
    }
}

#[derive(Args, Debug)]
pub struct BenchSequenceArgs {
    #[command(flatten)]
    suite: SuiteArgs,
    #[arg(long, value_delimiter = ',', default_value = "progression,regression")]
    algorithms: Vec<Direction>,
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "random,euclidean,graph,stiffplan"
    )]
    heuristics: Vec<HeuristicKind>,
    #[arg(long, default_value_t = DEFAULT_TOLERANCE_M)]
    tolerance: f64,
    /// CSV output.
    #[arg(long, default_value = "bench-out/sequence.csv")]
    csv: PathBuf,
}

struct Row {
    problem: String,
    elements: usize,
    algorithm: Direction,
    heuristic: HeuristicKind,
    seed: u64,
    result: &'static str,
    seconds: f64,
    evaluated: u64,
    backtracks: u64,
    checks: u64,
    valid: Option<bool>,
}

pub fn sequence(a: BenchSequenceArgs) -> anyhow::Result<ExitCode> {
    let files = a.suite.files()?;
    let mut rows = Vec::new();
    for f in &files {
        let stem = f.file_stem().unwrap().to_string_lossy().to_string();
        let p = match read_problem_file(f) {
            Ok(p) => p,
            Err(e) => {
                eprintln!("skip {stem}: {e}");
                continue;
            }
        };
        for &alg in &a.algorithms {
            for &h in &a.heuristics {
                for seed in 0..a.suite.trials {
                    let req = SequenceRequest {
                        direction: alg,
                        heuristic: h,
                        seed,
                        timeout: Some(Duration::from_secs_f64(a.suite.timeout)),
                        tolerance_m: a.tolerance,
                        max_evaluations: None,
                    };
                    let t = Instant::now();
                    let row = match plan_stiffness(&p, &req) {
                        Err(SequenceError::CompleteStructureNotStiff(_)) => Row {
                            problem: stem.clone(),
                            elements: p.elements.len(),
                            algorithm: alg,
                            heuristic: h,
                            seed,
                            result: "not_stiff_complete",
                            seconds: t.elapsed().as_secs_f64(),
                            evaluated: 0,
                            backtracks: 0,
                            checks: 1,
                            valid: None,
                        },
                        Err(SequenceError::StiffPlanUnavailable(inner)) => Row {
                            problem: stem.clone(),
                            elements: p.elements.len(),
                            algorithm: alg,
                            heuristic: h,
                            seed,
                            // The stiff plan's own PROGRESSION search ended without a plan.
                            result: if inner == Termination::Exhausted {
                                "exhausted"
                            } else {
                                "timeout"
                            },
                            seconds: t.elapsed().as_secs_f64(),
                            evaluated: 0,
                            backtracks: 0,
                            checks: 0,
                            valid: None,
                        },
                        Ok(r) => {
                            let valid = r.complete.then(|| {
                                let seq: Vec<SequenceEntry> =
                                    r.sequence.iter().map(|&d| d.into()).collect();
                                let mut checker = crate::stiffness::checker_for(&p, a.tolerance);
                                check_sequence(&p, &mut checker, &seq).is_empty()
                            });
                            Row {
                                problem: stem.clone(),
                                elements: p.elements.len(),
                                algorithm: alg,
                                heuristic: h,
                                seed,
                                result: match r.termination {
                                    Termination::Solved => "solved",
                                    Termination::Exhausted => "exhausted",
                                    _ => "timeout",
                                },
                                seconds: r.seconds,
                                evaluated: r.stats.evaluated,
                                backtracks: r.stats.backtracks,
                                checks: r.evaluator.stiffness_checks,
                                valid,
                            }
                        }
                    };
                    eprintln!(
                        "{:<45} {:>5} {:<11} {:<9} seed {} {:<18} {:>8.3} s {:>8} evals {:>7} backtracks{}",
                        row.problem, row.elements, alg.name(), h.name(), seed, row.result, row.seconds, row.evaluated, row.backtracks,
                        match row.valid { Some(false) => "  INVALID", _ => "" }
                    );
                    rows.push(row);
                }
            }
        }
    }
    if let Some(dir) = a.csv.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir)?;
        }
    }
    let mut csv = String::from("problem,elements,algorithm,heuristic,seed,result,seconds,evaluated,backtracks,stiffness_checks,valid\n");
    for r in &rows {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{:.6},{},{},{},{}\n",
            r.problem,
            r.elements,
            r.algorithm.name(),
            r.heuristic.name(),
            r.seed,
            r.result,
            r.seconds,
            r.evaluated,
            r.backtracks,
            r.checks,
            r.valid.map(|v| v.to_string()).unwrap_or_default()
        ));
    }
    write_file(&a.csv, &csv)?;

    let not_stiff: std::collections::BTreeSet<&str> = rows
        .iter()
        .filter(|r| r.result == "not_stiff_complete")
        .map(|r| r.problem.as_str())
        .collect();
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "\nStiffness-only sequencing, timeout {} s, {} trial(s); {} problems",
        a.suite.timeout,
        a.suite.trials,
        files.len()
    )?;
    writeln!(
        out,
        "Not stiff even when complete (no valid sequence, reported up front): {}",
        not_stiff.iter().cloned().collect::<Vec<_>>().join(", ")
    )?;
    writeln!(
        out,
        "{:<12} {:<10} {:>9} {:>9} {:>11} {:>10}",
        "algorithm", "heuristic", "solved", "rate", "mean s", "duck s"
    )?;
    let mut all_valid = true;
    for &alg in &a.algorithms {
        for &h in &a.heuristics {
            let cell: Vec<&Row> = rows
                .iter()
                .filter(|r| {
                    r.algorithm == alg && r.heuristic == h && r.result != "not_stiff_complete"
                })
                .collect();
            let solved = cell.iter().filter(|r| r.result == "solved").count();
            all_valid &= cell.iter().all(|r| r.valid != Some(false));
            let mean = cell
                .iter()
                .map(|r| {
                    if r.result == "solved" {
                        r.seconds
                    } else {
                        a.suite.timeout
                    }
                })
                .sum::<f64>()
                / cell.len().max(1) as f64;
            let duck: Vec<String> = cell
                .iter()
                .filter(|r| r.problem == "duck")
                .map(|r| {
                    if r.result == "solved" {
                        format!("{:.2}", r.seconds)
                    } else {
                        r.result.to_string()
                    }
                })
                .collect();
            writeln!(
                out,
                "{:<12} {:<10} {:>5}/{:<3} {:>8.1}% {:>11.3} {:>10}",
                alg.name(),
                h.name(),
                solved,
                cell.len(),
                100.0 * solved as f64 / cell.len().max(1) as f64,
                mean,
                if duck.is_empty() {
                    "-".into()
                } else {
                    duck.join("/")
                }
            )?;
        }
    }
    writeln!(
        out,
        "every solved sequence passes check-sequence: {all_valid}; CSV: {}",
        a.csv.display()
    )?;
    Ok(if all_valid {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(super::EXIT_NO_RESULT)
    })
}
