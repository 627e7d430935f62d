//! `filament bench-plan`: the full planners over a directory of problems
//! (the paper's Fig. 7 centre and right), each plan re-checked by the
//! validator, and wall-time ratios between thread counts.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

use clap::Args;

use filament::motion::{CoreProof, TransitSettings};
use filament::plan::{validate_plan, PlanFile, PlanSettings, ValidationSettings};
use filament::search::{
    plan_extrusion, plan_stiffness, Algorithm, Direction, HeuristicKind, PlanError, PlanRequest,
    SequenceError, SequenceRequest, Termination, TransitMode,
};
use filament::stiffness::DEFAULT_TOLERANCE_M;
use filament::Named;

use super::SuiteArgs;
use crate::cli::robot_args::RobotArgs;
use crate::cli::{load_problem, write_file, EXIT_NO_RESULT};

#[derive(Args, Debug)]
pub struct BenchPlanArgs {
    #[command(flatten)]
    suite: SuiteArgs,
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "progression,forwardcheck,regression"
    )]
    algorithms: Vec<Algorithm>,
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "random,euclidean,graph,stiffplan"
    )]
    heuristics: Vec<HeuristicKind>,
    /// Thread counts to run every cell with (e.g. 1,2 for the wall-time ratio).
    #[arg(long, value_delimiter = ',', default_value = "2")]
    threads: Vec<usize>,
    #[arg(long, default_value = "lazy")]
    transit: TransitMode,
    #[command(flatten)]
    robot: RobotArgs,
    #[arg(long, default_value_t = DEFAULT_TOLERANCE_M)]
    tolerance: f64,
    /// Skip re-checking each plan with `validate`'s checks.
    #[arg(long)]
    no_validate: bool,
    /// Also write every plan file into this directory.
    #[arg(long)]
    plans: Option<PathBuf>,
    /// CSV output.
    #[arg(long, default_value = "bench-out/plan.csv")]
    csv: PathBuf,
}

/// Results that prove no plan exists, with how the tables say so.
const NO_PLAN_EXISTS: [(&str, &str); 3] = [
    ("not_stiff_complete", "Not stiff even when complete"),
    (
        "no_valid_sequence",
        "No valid sequence even without the robot (stiffness-only PROGRESSION exhausted)",
    ),
    (
        "no_plan_proven",
        "No plan for this robot: a blocking core that blocks every tool orientation (proven once the search stalled or failed)",
    ),
];

struct Row {
    problem: String,
    elements: usize,
    algorithm: Algorithm,
    heuristic: HeuristicKind,
    seed: u64,
    threads: usize,
    result: &'static str,
    seconds: f64,
    evaluated: u64,
    backtracks: u64,
    stiffness_failures: u64,
    extrusion_failures: u64,
    transit_failures: u64,
    transit_seconds: f64,
    /// `None` when not solved or not validated; else the violation count.
    violations: Option<usize>,
}

impl Row {
    fn solved(&self) -> bool {
        self.result == "solved"
    }
}

pub fn run(a: BenchPlanArgs) -> anyhow::Result<ExitCode> {
    if a.threads.is_empty() {
        anyhow::bail!("--threads: give at least one thread count");
    }
    let files = a.suite.files()?;
    super::prepare_output(&a.csv)?;
    if let Some(dir) = &a.plans {
        // Found out before the first run, not after it.
        std::fs::create_dir_all(dir).map_err(|e| {
            anyhow::anyhow!(
                "{}: cannot create the folder for --plans: {e}",
                dir.display()
            )
        })?;
    }
    let robot = Arc::new(a.robot.load_robot()?);
    let mut rows = Vec::new();
    for f in &files {
        let stem = f.file_stem().unwrap().to_string_lossy().to_string();
        let loaded = match load_problem(Some(f)) {
            Ok(l) => l,
            Err(e) => {
                eprintln!("skip {stem}: {e:#}");
                continue;
            }
        };
        let problem = &loaded.problem;
        let planner = a.robot.extrusion_planner(problem)?;
        // Without the robot, an exhausted PROGRESSION proves that no valid
        // sequence exists (stiffness and connectivity alone): no robot run
        // can succeed, and the cells say so instead of timing out.
        let infeasible = matches!(
            plan_stiffness(
                problem,
                &SequenceRequest {
                    direction: Direction::Progression,
                    heuristic: HeuristicKind::EuclideanDist,
                    seed: 0,
                    timeout: Some(Duration::from_secs_f64(a.suite.timeout)),
                    tolerance_m: a.tolerance,
                    max_evaluations: None,
                },
            ),
            Ok(ref r) if r.termination == Termination::Exhausted
        );
        for &algorithm in &a.algorithms {
            for &heuristic in &a.heuristics {
                for seed in 0..a.suite.trials {
                    for &threads in &a.threads {
                        let req = PlanRequest {
                            algorithm,
                            heuristic,
                            seed,
                            timeout: Some(Duration::from_secs_f64(a.suite.timeout)),
                            tolerance_m: a.tolerance,
                            transit: a.transit,
                            threads,
                            max_evaluations: None,
                            transit_settings: TransitSettings::default(),
                            // To the end: the table counts proven cores as no plan.
                            blocking_check: true,
                            blocking_check_timeout: None,
                        };
                        let mut row = Row {
                            problem: stem.clone(),
                            elements: problem.elements.len(),
                            algorithm,
                            heuristic,
                            seed,
                            threads,
                            result: "",
                            seconds: 0.0,
                            evaluated: 0,
                            backtracks: 0,
                            stiffness_failures: 0,
                            extrusion_failures: 0,
                            transit_failures: 0,
                            transit_seconds: 0.0,
                            violations: None,
                        };
                        if infeasible {
                            row.result = "no_valid_sequence";
                            eprintln!(
                                "{:<42} {:>5} {:<12} {:<9} seed {} threads {} no valid sequence exists (stiffness-only PROGRESSION exhausted)",
                                row.problem, row.elements, algorithm.name(), heuristic.name(), seed, threads
                            );
                            rows.push(row);
                            continue;
                        }
                        match plan_extrusion(problem, &planner, &req, &mut |_| {}) {
                            Err(PlanError::Sequence(SequenceError::CompleteStructureNotStiff(
                                _,
                            ))) => {
                                row.result = "not_stiff_complete";
                            }
                            Err(PlanError::Sequence(SequenceError::StiffPlanUnavailable(_))) => {
                                row.result = "no_stiff_plan";
                            }
                            Err(PlanError::Unreachable(_))
                            | Err(PlanError::InitialConfiguration { .. }) => {
                                row.result = "unreachable";
                            }
                            Err(PlanError::Resume(_)) => {
                                row.result = "error";
                            }
                            Ok(r) => {
                                row.result = match r.termination {
                                    _ if r.complete => "solved",
                                    // A proven core: no plan exists (not
                                    // counted); else counted as a failure, a
                                    // core is what the sampled orientations tell.
                                    _ if matches!(
                                        r.blocking_core_proof,
                                        Some(CoreProof::Proven { .. })
                                    ) =>
                                    {
                                        "no_plan_proven"
                                    }
                                    _ if !r.blocking_core.is_empty() => "blocking_core",
                                    Termination::Exhausted => "exhausted",
                                    Termination::Solved => "no_transit",
                                    _ => "timeout",
                                };
                                row.seconds = r.seconds;
                                row.evaluated = r.search.evaluated;
                                row.backtracks = r.search.backtracks;
                                row.stiffness_failures = r.search.stiffness_failures;
                                row.extrusion_failures = r.search.extrusion_failures;
                                row.transit_failures =
                                    r.search.transit_failures + r.transit_phase.transit_failures;
                                row.transit_seconds = r.evaluator.transit_seconds;
                                let settings =
                                    PlanSettings::new(&req, &a.robot.spec(), Some(a.suite.timeout));
                                let file = PlanFile::new(
                                    &loaded.reference,
                                    &robot,
                                    a.robot.robot.as_deref(),
                                    settings,
                                    &r,
                                    None,
                                );
                                if r.complete && !a.no_validate {
                                    let (v, _) = validate_plan(
                                        &file,
                                        problem,
                                        robot.clone(),
                                        &ValidationSettings::default(),
                                    );
                                    row.violations = Some(v.len());
                                }
                                if let Some(dir) = &a.plans {
                                    let name = format!(
                                        "{stem}.{}.{}.s{seed}.t{threads}.plan.json",
                                        algorithm.name(),
                                        heuristic.name()
                                    );
                                    write_file(&dir.join(name), &serde_json::to_string(&file)?)?;
                                }
                            }
                        }
                        eprintln!(
                            "{:<42} {:>5} {:<12} {:<9} seed {} threads {} {:<18} {:>8.2} s {:>7} evals {:>6} backtracks{}",
                            row.problem, row.elements, algorithm.name(), heuristic.name(), seed, threads,
                            row.result, row.seconds, row.evaluated, row.backtracks,
                            match row.violations { Some(0) => "  valid".to_string(), Some(n) => format!("  INVALID ({n} violations)"), None => String::new() }
                        );
                        rows.push(row);
                    }
                }
            }
        }
    }
    write_csv(&a.csv, &rows)?;
    let several = a.threads.len() > 1;
    let points: Vec<super::RunPoint> = rows
        .iter()
        .filter(|r| !NO_PLAN_EXISTS.iter().any(|(x, _)| *x == r.result))
        .map(|r| super::RunPoint {
            cell: format!(
                "{} / {}{}",
                r.algorithm.name(),
                r.heuristic.name(),
                if several {
                    format!(" ×{}", r.threads)
                } else {
                    String::new()
                }
            ),
            elements: r.elements,
            solved: r.solved() && r.violations.unwrap_or(0) == 0,
            seconds: r.seconds,
        })
        .collect();
    let plots =
        super::write_run_plots(&a.csv, "Planning with the robot", a.suite.timeout, &points)?;
    let mut out = std::io::stdout().lock();
    print_tables(&mut out, &a, files.len(), &rows)?;
    let all_valid = rows.iter().all(|r| r.violations.unwrap_or(0) == 0);
    writeln!(
        out,
        "every solved plan passes the validator: {}; CSV: {}",
        if a.no_validate {
            "not checked".to_string()
        } else {
            all_valid.to_string()
        },
        a.csv.display()
    )?;
    writeln!(out, "plots: {plots}")?;
    Ok(if all_valid {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(EXIT_NO_RESULT)
    })
}

fn write_csv(path: &PathBuf, rows: &[Row]) -> anyhow::Result<()> {
    let mut csv = String::from(
        "problem,elements,algorithm,heuristic,seed,threads,result,seconds,evaluated,backtracks,\
         stiffness_failures,extrusion_failures,transit_failures,transit_seconds,violations\n",
    );
    for r in rows {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{:.4},{},{},{},{},{},{:.4},{}\n",
            r.problem,
            r.elements,
            r.algorithm.name(),
            r.heuristic.name(),
            r.seed,
            r.threads,
            r.result,
            r.seconds,
            r.evaluated,
            r.backtracks,
            r.stiffness_failures,
            r.extrusion_failures,
            r.transit_failures,
            r.transit_seconds,
            r.violations.map(|v| v.to_string()).unwrap_or_default()
        ));
    }
    write_file(path, &csv)
}

fn print_tables(
    out: &mut impl Write,
    a: &BenchPlanArgs,
    problems: usize,
    rows: &[Row],
) -> anyhow::Result<()> {
    writeln!(
        out,
        "\nFull planning with the robot ({} transits), timeout {} s, {} trial(s), {problems} problems",
        a.transit.name(),
        a.suite.timeout,
        a.suite.trials
    )?;
    // The problems with runs of `result`, once each, in name order.
    let problems_with = |result: &str| -> String {
        let problems: std::collections::BTreeSet<&str> = rows
            .iter()
            .filter(|r| r.result == result)
            .map(|r| r.problem.as_str())
            .collect();
        problems.into_iter().collect::<Vec<_>>().join(", ")
    };
    for (result, label) in NO_PLAN_EXISTS {
        let problems = problems_with(result);
        if !problems.is_empty() {
            writeln!(
                out,
                "{label} (no valid plan exists; not counted): {problems}"
            )?;
        }
    }
    let cored = problems_with("blocking_core");
    if !cored.is_empty() {
        writeln!(
            out,
            "Failed with a blocking core (likely no plan: bars that block one another in every sampled tool orientation; counted as failures): {cored}"
        )?;
    }
    writeln!(
        out,
        "Success rate and mean runtime (a failed run counts as the timeout, as in the paper's Fig. 7)"
    )?;
    writeln!(
        out,
        "{:<13} {:<10} {:>7} {:>9} {:>9} {:>11} {:>12}",
        "algorithm", "heuristic", "threads", "solved", "rate", "mean s", "mean solved s"
    )?;
    for &alg in &a.algorithms {
        for &h in &a.heuristics {
            for &t in &a.threads {
                let cell: Vec<&Row> = rows
                    .iter()
                    .filter(|r| {
                        r.algorithm == alg
                            && r.heuristic == h
                            && r.threads == t
                            && !NO_PLAN_EXISTS.iter().any(|(x, _)| *x == r.result)
                    })
                    .collect();
                let solved: Vec<&&Row> = cell.iter().filter(|r| r.solved()).collect();
                let mean = cell
                    .iter()
                    .map(|r| {
                        if r.solved() {
                            r.seconds
                        } else {
                            a.suite.timeout
                        }
                    })
                    .sum::<f64>()
                    / cell.len().max(1) as f64;
                let mean_solved =
                    solved.iter().map(|r| r.seconds).sum::<f64>() / solved.len().max(1) as f64;
                let num = |present: bool, v: f64, digits: usize| {
                    if present {
                        format!("{v:.digits$}")
                    } else {
                        "-".to_string()
                    }
                };
                writeln!(
                    out,
                    "{:<13} {:<10} {:>7} {:>5}/{:<3} {:>8}% {:>11} {:>12}",
                    alg.name(),
                    h.name(),
                    t,
                    solved.len(),
                    cell.len(),
                    num(
                        !cell.is_empty(),
                        100.0 * solved.len() as f64 / cell.len().max(1) as f64,
                        1
                    ),
                    num(!cell.is_empty(), mean, 2),
                    num(!solved.is_empty(), mean_solved, 2)
                )?;
            }
        }
    }
    if a.threads.len() > 1 {
        print_thread_ratios(out, a, rows)?;
    }
    Ok(())
}

/// Wall time of every solved cell with each thread count, as a ratio to
/// the first count (all measured in this run).
fn print_thread_ratios(
    out: &mut impl Write,
    a: &BenchPlanArgs,
    rows: &[Row],
) -> anyhow::Result<()> {
    let base = a.threads[0];
    writeln!(
        out,
        "\nWall time per cell against --threads {base} (solved in all thread counts; same plan)"
    )?;
    let mut cells: BTreeMap<(String, &str, &str, u64), BTreeMap<usize, f64>> = BTreeMap::new();
    for r in rows.iter().filter(|r| r.solved()) {
        cells
            .entry((
                r.problem.clone(),
                r.algorithm.name(),
                r.heuristic.name(),
                r.seed,
            ))
            .or_default()
            .insert(r.threads, r.seconds);
    }
    for ((problem, alg, h, seed), times) in &cells {
        if times.len() != a.threads.len() {
            continue;
        }
        let t0 = times[&base];
        let ratios: Vec<String> = a.threads[1..]
            .iter()
            .map(|t| format!("{t} threads {:.2} s = {:.2}x", times[t], t0 / times[t]))
            .collect();
        writeln!(
            out,
            "{problem:<42} {alg:<12} {h:<9} seed {seed}: {base} thread(s) {t0:.2} s; {}",
            ratios.join("; ")
        )?;
    }
    Ok(())
}
