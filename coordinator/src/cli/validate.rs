//! `filament validate` and `filament export`: read a plan file, re-check it
//! independently, or write its joint trajectory as CSV.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

use anyhow::Context;
use clap::Args;
use serde_json::json;

use filament::plan::{validate_plan, PlanFile, ValidationSettings, PLAN_FORMAT};
use filament::problem::generate::default_problem;
use filament::robot::Robot;
use filament::Named;

use super::{load_problem, write_file, LoadedProblem, EXIT_NO_RESULT};

/// Reads and parses a plan file, naming the file and the field on error.
pub fn read_plan(path: &Path) -> anyhow::Result<PlanFile> {
    let file = path.display();
    let text = std::fs::read_to_string(path).with_context(|| format!("{file}: cannot read"))?;
    let value: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{file}: malformed JSON"))?;
    match value.get("format").and_then(|f| f.as_str()) {
        Some(PLAN_FORMAT) => {}
        Some(other) => anyhow::bail!("{file}: field `format`: `{other}` is not {PLAN_FORMAT}"),
        None => anyhow::bail!("{file}: field `format`: missing (expected \"{PLAN_FORMAT}\")"),
    }
    serde_json::from_value(value).map_err(|e| anyhow::anyhow!("{file}: {e}"))
}

#[derive(Args, Debug)]
pub struct ValidateArgs {
    plan: PathBuf,
    /// The problem file (default: the path recorded in the plan, or the
    /// embedded default). Its SHA-256 must match the plan's.
    #[arg(long)]
    problem: Option<PathBuf>,
    /// Validate with this robot URDF (default: the one recorded in the plan,
    /// or the embedded robot), e.g. the mesh model of a plan made with primitives.
    #[arg(long)]
    robot: Option<PathBuf>,
    #[arg(long, requires = "robot")]
    srdf: Option<PathBuf>,
    /// Collision re-check step: no robot point moves more than this per
    /// joint between two checked configurations (millimetres).
    #[arg(long, default_value_t = ValidationSettings::default().max_step_m * 1e3, value_parser = super::positive)]
    step_mm: f64,
    #[arg(long)]
    json: bool,
}

fn plan_problem(
    plan: &PlanFile,
    file: &str,
    explicit: Option<&Path>,
) -> anyhow::Result<LoadedProblem> {
    let loaded = match (explicit, &plan.problem.path) {
        (Some(p), _) => load_problem(Some(p))?,
        (None, Some(p)) if Path::new(p).exists() => load_problem(Some(Path::new(p)))?,
        (None, Some(p)) => anyhow::bail!(
            "{file}: field `problem.path`: {p} does not exist; pass the problem with --problem"
        ),
        (None, None) if plan.problem.name == default_problem().name => load_problem(None)?,
        (None, None) => anyhow::bail!(
            "{file}: names problem `{}` without a path; pass it with --problem",
            plan.problem.name
        ),
    };
    if loaded.reference.sha256 != plan.problem.sha256 {
        anyhow::bail!(
            "{file}: field `problem.sha256`: the plan is for a problem with SHA-256 {}, but {} has {}",
            plan.problem.sha256,
            loaded.reference.path.as_deref().unwrap_or("the embedded default"),
            loaded.reference.sha256
        );
    }
    Ok(loaded)
}

fn plan_robot(plan: &PlanFile, a: &ValidateArgs) -> anyhow::Result<Robot> {
    Ok(match (&a.robot, &plan.robot.urdf) {
        (Some(p), _) => Robot::from_urdf_file(p, a.srdf.as_deref())?,
        (None, Some(p)) => Robot::from_urdf_file(Path::new(p), None)?,
        (None, None) => Robot::default_robot()?,
    })
}

pub fn validate(a: ValidateArgs) -> anyhow::Result<ExitCode> {
    let file = a.plan.display().to_string();
    let plan = read_plan(&a.plan)?;
    let loaded = plan_problem(&plan, &file, a.problem.as_deref())?;
    let robot = Arc::new(plan_robot(&plan, &a)?);
    let settings = ValidationSettings {
        max_step_m: a.step_mm * 1e-3,
        ..ValidationSettings::default()
    };
    let (violations, summary) = validate_plan(&plan, &loaded.problem, robot.clone(), &settings);
    let valid = violations.is_empty() && plan.complete;
    if a.json {
        println!(
            "{}",
            json!({
                "valid": valid,
                "complete": plan.complete,
                "problem": loaded.problem.name,
                "robot": robot.name,
                "checked": summary,
                "settings": settings,
                "violations": violations,
            })
        );
    } else if valid {
        println!(
            "valid: {} elements, {} motions, {} waypoints, {} collision checks at {} mm steps ({} with {})",
            summary.elements,
            summary.motions,
            summary.waypoints,
            summary.collision_checks,
            settings.max_step_m * 1e3,
            loaded.problem.name,
            robot.name
        );
    } else {
        if !plan.complete {
            println!("the plan is a partial result of a failed run (complete: false)");
        }
        for v in violations.iter().take(200) {
            println!("{v}");
        }
        if violations.len() > 200 {
            println!("… and {} more", violations.len() - 200);
        }
        println!("INVALID: {} violation(s)", violations.len());
    }
    Ok(if valid {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(EXIT_NO_RESULT)
    })
}

#[derive(Args, Debug)]
pub struct ExportArgs {
    plan: PathBuf,
    /// Write the whole joint trajectory as CSV (one row per waypoint).
    #[arg(long, required = true)]
    csv: bool,
    /// Output file (default: standard output).
    #[arg(long, short)]
    output: Option<PathBuf>,
}

pub fn export(a: ExportArgs) -> anyhow::Result<ExitCode> {
    let plan = read_plan(&a.plan)?;
    let mut text = String::from("motion,kind,element,waypoint");
    for j in &plan.robot.joints {
        text.push(',');
        text.push_str(j);
    }
    text.push('\n');
    for (i, m) in plan.motions.iter().enumerate() {
        for (w, q) in m.path.iter().enumerate() {
            let element = m.element.map(|e| e.to_string()).unwrap_or_default();
            text.push_str(&format!("{i},{},{element},{w}", m.kind.name()));
            for v in q {
                text.push_str(&format!(",{v}"));
            }
            text.push('\n');
        }
    }
    match &a.output {
        Some(p) => write_file(p, &text)?,
        None => print!("{text}"),
    }
    Ok(ExitCode::SUCCESS)
}
