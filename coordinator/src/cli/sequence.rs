use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use clap::Args;
use serde_json::{json, Value};

use filament::search::{
    plan_stiffness, Direction, HeuristicKind, SequenceError, SequenceReport, SequenceRequest,
    Termination,
};
use filament::sequence_file::{check_sequence, SequenceEntry, SEQUENCE_FORMAT};
use filament::stiffness::{checker_for, DEFAULT_TOLERANCE_M};
use filament::Named;

use super::{load_problem, write_file, LoadedProblem, EXIT_NO_RESULT};

#[derive(Args, Debug)]
pub struct SequenceArgs {
    /// Problem file (assembly_instances JSON); the embedded default tower when omitted.
    problem: Option<PathBuf>,
    /// progression | regression
    #[arg(long, default_value = "progression")]
    algorithm: Direction,
    /// random | euclidean | graph | stiffplan
    #[arg(long, default_value = "euclidean")]
    heuristic: HeuristicKind,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Give up after this many seconds (writes the partial result).
    #[arg(long, value_parser = super::positive)]
    timeout: Option<f64>,
    /// Max nodal translation in metres.
    #[arg(long, default_value_t = DEFAULT_TOLERANCE_M, value_parser = super::positive)]
    tolerance: f64,
    /// Write the sequence JSON here instead of standard output.
    #[arg(long, short)]
    output: Option<PathBuf>,
}

/// The sequence file for a report.
pub fn sequence_json(loaded: &LoadedProblem, a: &SequenceArgs, r: &SequenceReport) -> Value {
    let seq: Vec<SequenceEntry> = r.sequence.iter().map(|&d| d.into()).collect();
    json!({
        "format": SEQUENCE_FORMAT,
        "problem": loaded.reference,
        "settings": {
            "algorithm": a.algorithm.name(),
            "heuristic": a.heuristic.name(),
            "seed": a.seed,
            "tolerance_m": a.tolerance,
            "timeout_s": a.timeout,
        },
        "complete": r.complete,
        "termination": r.termination,
        "partial": if r.complete { Value::Null } else {
            json!(match a.algorithm { Direction::Progression => "prefix", Direction::Regression => "suffix" })
        },
        "sequence": seq,
        "stats": {
            "evaluated_nodes": r.stats.evaluated,
            "backtracks": r.stats.backtracks,
            "stiffness_checks": r.evaluator.stiffness_checks,
            "stiffness_cache_hits": r.evaluator.stiffness_cache_hits,
            "stiffness_fast_verdicts": r.evaluator.stiffness_fast_verdicts,
            "stiffness_seconds": r.evaluator.stiffness_seconds,
            "seconds": r.seconds,
            "heuristic_seconds": r.heuristic_seconds,
            "states": r.stats.states,
            "pruned": r.stats.pruned,
            "revisits": r.stats.revisits,
            "best_depth": r.stats.best_depth,
        },
    })
}

fn source_name(a: &SequenceArgs) -> String {
    a.problem
        .as_ref()
        .map(|p| p.display().to_string())
        .unwrap_or_else(|| "(embedded default)".into())
}

pub fn run(a: SequenceArgs) -> anyhow::Result<ExitCode> {
    let loaded = load_problem(a.problem.as_deref())?;
    let req = SequenceRequest {
        direction: a.algorithm,
        heuristic: a.heuristic,
        seed: a.seed,
        timeout: a.timeout.map(Duration::from_secs_f64),
        tolerance_m: a.tolerance,
        max_evaluations: None,
    };
    let report = match plan_stiffness(&loaded.problem, &req) {
        Ok(r) => r,
        Err(e @ SequenceError::CompleteStructureNotStiff(_)) => {
            anyhow::bail!("{}: {e}", source_name(&a))
        }
        Err(e @ SequenceError::StiffPlanUnavailable(_)) => {
            eprintln!("error: {}: {e}", source_name(&a));
            return Ok(ExitCode::from(EXIT_NO_RESULT));
        }
    };
    let text = serde_json::to_string_pretty(&sequence_json(&loaded, &a, &report))?;
    let m = loaded.problem.elements.len();
    match &a.output {
        Some(path) => write_file(path, &text)?,
        None => println!("{text}"),
    }
    let where_ = a
        .output
        .as_ref()
        .map(|p| format!(" → {}", p.display()))
        .unwrap_or_default();
    if report.complete {
        eprintln!(
            "{}: {} {} solved {m} elements in {:.3} s ({} evaluated, {} backtracks, {} stiffness checks){where_}",
            loaded.problem.name,
            a.algorithm.name(),
            a.heuristic.name(),
            report.seconds,
            report.stats.evaluated,
            report.stats.backtracks,
            report.evaluator.stiffness_checks
        );
        Ok(ExitCode::SUCCESS)
    } else {
        let why = match report.termination {
            Termination::Timeout => "timed out".to_string(),
            Termination::Exhausted => {
                "exhausted the search space: no valid sequence exists".to_string()
            }
            t => format!("stopped ({t:?})"),
        };
        eprintln!(
            "error: {}: {} {} {why} after {:.3} s; best partial sequence has {} of {m} elements{where_}",
            loaded.problem.name,
            a.algorithm.name(),
            a.heuristic.name(),
            report.seconds,
            report.sequence.len()
        );
        Ok(ExitCode::from(EXIT_NO_RESULT))
    }
}

#[derive(Args, Debug)]
pub struct CheckArgs {
    problem: PathBuf,
    sequence: PathBuf,
    #[arg(long, default_value_t = DEFAULT_TOLERANCE_M, value_parser = super::positive)]
    tolerance: f64,
    #[arg(long)]
    json: bool,
}

pub fn check(a: CheckArgs) -> anyhow::Result<ExitCode> {
    let loaded = load_problem(Some(&a.problem))?;
    let file = a.sequence.display().to_string();
    let text =
        std::fs::read_to_string(&a.sequence).with_context(|| format!("{file}: cannot read"))?;
    let v: Value =
        serde_json::from_str(&text).with_context(|| format!("{file}: malformed JSON"))?;
    let seq = v
        .get("sequence")
        .ok_or_else(|| anyhow::anyhow!("{file}: field `sequence`: missing"))?;
    let seq: Vec<SequenceEntry> = serde_json::from_value(seq.clone()).with_context(|| {
        format!("{file}: field `sequence`: expected [{{\"element\", \"from\", \"to\"}}, …]")
    })?;
    if let Some(h) = v.pointer("/problem/sha256").and_then(Value::as_str) {
        if h != loaded.reference.sha256 {
            eprintln!(
                "warning: {file} was planned for a problem with a different sha256 than {}",
                a.problem.display()
            );
        }
    }
    let mut checker = checker_for(&loaded.problem, a.tolerance);
    let violations = check_sequence(&loaded.problem, &mut checker, &seq);
    if a.json {
        println!(
            "{}",
            json!({"valid": violations.is_empty(), "steps": seq.len(), "violations": violations})
        );
    } else if violations.is_empty() {
        println!(
            "valid: {} steps, every prefix connected and stiff",
            seq.len()
        );
    } else {
        for v in &violations {
            println!("{v}");
        }
        println!("INVALID: {} violation(s)", violations.len());
    }
    Ok(if violations.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(EXIT_NO_RESULT)
    })
}
