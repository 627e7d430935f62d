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

/// Times STIFF three ways: the complete structure; a sweep over prefixes of
/// a stiff sequence, each on a fresh active-node system ("cold") and on a
/// cached one ("warm"); and the calls two real stiffness-only searches
/// make, replayed in their order through one checker, as a search uses it.
pub fn stiffness(a: BenchStiffnessArgs) -> anyhow::Result<ExitCode> {
    let loaded = load_problem(Some(&a.problem))?;
    let p = &loaded.problem;
    let m = p.elements.len();
    let t = Instant::now();
    let model = Arc::new(StiffnessModel::new(p));
    let setup = t.elapsed().as_secs_f64();
    let mut checker = StiffnessChecker::new(model.clone());
    println!(
        "{}: {} nodes, {} elements, {} free DOF, factor nnz {} (setup {:.2} ms: element matrices, AMD, symbolic)",
        p.name,
        p.nodes.len(),
        m,
        model.free_dofs(),
        model.factor_nnz(),
        ms(setup)
    );
    let all: Vec<usize> = (0..m).collect();
    for _ in 0..5 {
        checker.check(&all);
    }
    let mut times: Vec<f64> = (0..a.repeat.max(1))
        .map(|_| time_check(&mut checker, &all))
        .collect();
    let full = checker.check(&all);
    println!(
        "full structure: median {:.3} ms over {} calls (min {:.3} ms); max translation {:.4} mm, stiff = {}",
        ms(median(&mut times)),
        times.len(),
        ms(times[0]),
        full.max_translation_m.unwrap_or(f64::NAN) * 1e3,
        full.stiff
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
    let mut cold_checker = StiffnessChecker::new(model.clone()).with_system_cache(0);
    let mut whole_checker = StiffnessChecker::new(model.clone()).with_whole_pattern(true);
    let (mut cold, mut warm, mut whole) = (vec![], vec![], vec![]);
    for i in 1..=k {
        let subset = &order[..i * order.len() / k];
        cold_checker.check(subset);
        let mut reps: Vec<f64> = (0..5)
            .map(|_| time_check(&mut cold_checker, subset))
            .collect();
        cold.push(median(&mut reps));
        checker.check(subset);
        let mut reps: Vec<f64> = (0..5).map(|_| time_check(&mut checker, subset)).collect();
        warm.push(median(&mut reps));
        let mut reps: Vec<f64> = (0..5)
            .map(|_| time_check(&mut whole_checker, subset))
            .collect();
        whole.push(median(&mut reps));
    }
    let max = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max);
    println!(
        "sweep of {k} prefixes (sizes {}..{}): median {:.3} ms per call cold (new active-node system each call, max {:.3} ms), {:.3} ms warm (cached system, max {:.3} ms)",
        order.len() / k,
        order.len(),
        ms(median(&mut cold.clone())),
        ms(max(&cold)),
        ms(median(&mut warm.clone())),
        ms(max(&warm)),
    );
    println!(
        "  baseline, every subset on the whole pattern with untouched DOFs pinned: median {:.3} ms (cold {:.2}×, warm {:.2}× faster than it)",
        ms(median(&mut whole.clone())),
        median(&mut whole.clone()) / median(&mut cold.clone()),
        median(&mut whole.clone()) / median(&mut warm.clone()),
    );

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
        let mut replay = StiffnessChecker::new(model.clone());
        let mut per_call: Vec<f64> = trace.iter().map(|s| time_check(&mut replay, s)).collect();
        let total: f64 = per_call.iter().sum();
        let mut baseline = StiffnessChecker::new(model.clone()).with_whole_pattern(true);
        let base_total: f64 = trace.iter().map(|s| time_check(&mut baseline, s)).sum();
        println!(
            "{direction:?} search ({termination:?}, euclidean): {} STIFF calls replayed in order: median {:.3} ms, mean {:.3} ms, p90 {:.3} ms; {} active-node systems built ({:.0} % of calls); whole-pattern baseline mean {:.3} ms ({:.2}×)",
            trace.len(),
            ms(median(&mut per_call)),
            ms(total / trace.len().max(1) as f64),
            ms(per_call.get(per_call.len() * 9 / 10).copied().unwrap_or(f64::NAN)),
            replay.stats().systems_built,
            100.0 * replay.stats().systems_built as f64 / trace.len().max(1) as f64,
            ms(base_total / trace.len().max(1) as f64),
            base_total / total,
        );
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
