//! Benchmarks (run them on release builds).

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Args;

use filament::problem::read_problem_file;
use filament::search::{
    plan_stiffness, Direction, HeuristicKind, SequenceError, SequenceRequest, Termination,
};
use filament::sequence_file::{check_sequence, SequenceEntry};
use filament::stiffness::DEFAULT_TOLERANCE_M;
use filament::Named;

use super::SuiteArgs;
use crate::cli::{write_file, EXIT_NO_RESULT};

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

pub fn run(a: BenchSequenceArgs) -> anyhow::Result<ExitCode> {
    let files = a.suite.files()?;
    super::prepare_output(&a.csv)?;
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
                                let mut checker = filament::stiffness::checker_for(&p, a.tolerance);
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
    let points: Vec<super::RunPoint> = rows
        .iter()
        .filter(|r| r.result != "not_stiff_complete")
        .map(|r| super::RunPoint {
            cell: format!("{} / {}", r.algorithm.name(), r.heuristic.name()),
            elements: r.elements,
            solved: r.result == "solved" && r.valid != Some(false),
            seconds: r.seconds,
        })
        .collect();
    let plots = super::write_run_plots(
        &a.csv,
        "Stiffness-only sequencing",
        a.suite.timeout,
        &points,
    )?;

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
    writeln!(out, "plots: {plots}")?;
    Ok(if all_valid {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(EXIT_NO_RESULT)
    })
}
