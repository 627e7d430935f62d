//! `filament validate`: read a plan file and re-check it independently.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

use anyhow::Context;
use clap::Args;
use serde_json::json;

use filament::geometry::CheckMethod;
use filament::plan::{validate_plan, ClearanceAt, PlanFile, ValidationSettings, PLAN_FORMAT};
use filament::problem::generate::default_problem;
use filament::robot::Robot;

use super::{load_problem, LoadedProblem, EXIT_NO_RESULT};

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
    /// How motions are checked: `conservative-advancement` proves every
    /// configuration between waypoints clear; `sampled` checks joint steps
    /// of --step-mm only (what older versions did; kept to compare).
    #[arg(long, default_value = "conservative-advancement", value_parser = parse_method)]
    method: CheckMethod,
    /// The sampled check's step: no robot point moves more than this per
    /// joint between two checked configurations (millimetres).
    #[arg(long, default_value_t = ValidationSettings::default().max_step_m * 1e3, value_parser = super::positive)]
    step_mm: f64,
    /// Required clearance (millimetres; default: the one the plan records).
    #[arg(long, value_parser = super::non_negative, allow_hyphen_values = true)]
    clearance_mm: Option<f64>,
    #[arg(long)]
    json: bool,
}

pub(crate) fn plan_problem(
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

fn parse_method(text: &str) -> Result<CheckMethod, String> {
    text.parse()
        .map_err(|_| format!("`{text}` is not a check method (conservative-advancement, sampled)"))
}

/// The robot to validate with, and a note when it is not the model the
/// planner checked the plan against.
fn plan_robot(plan: &PlanFile, a: &ValidateArgs) -> anyhow::Result<(Robot, Option<String>)> {
    let (robot, urdf) = match (&a.robot, &plan.robot.urdf) {
        (Some(p), _) => (
            Robot::from_urdf_file(p, a.srdf.as_deref())?,
            Some(p.clone()),
        ),
        (None, Some(p)) => (
            Robot::from_urdf_file(Path::new(p), None)?,
            Some(PathBuf::from(p)),
        ),
        (None, None) => (Robot::default_robot()?, None),
    };
    let sha = filament::robot::urdf_sha256(urdf.as_deref()).ok();
    let planned_with = plan
        .robot
        .urdf
        .as_deref()
        .unwrap_or("the embedded default robot");
    let note = match (&plan.robot.urdf_sha256, &sha) {
        (Some(planned), Some(now)) if planned != now => Some(format!(
            "note: checking against {} (SHA-256 {}), another model than the planner used ({planned_with}, SHA-256 {})",
            robot.source.display(),
            &now[..16],
            &planned[..planned.len().min(16)]
        )),
        (None, _) if a.robot.is_some() => Some(format!(
            "note: checking against {}; the plan does not record which model the planner used ({planned_with})",
            robot.source.display()
        )),
        _ => None,
    };
    Ok((robot, note))
}

fn describe(c: &Option<ClearanceAt>) -> String {
    match c {
        Some(c) => format!(
            "{:.3} mm ({} to {}, motion {} waypoint {})",
            c.distance_mm, c.link, c.obstacle, c.motion, c.waypoint
        ),
        None => "—".into(),
    }
}

pub fn validate(a: ValidateArgs) -> anyhow::Result<ExitCode> {
    let file = a.plan.display().to_string();
    let plan = read_plan(&a.plan)?;
    let loaded = plan_problem(&plan, &file, a.problem.as_deref())?;
    let (robot, note) = plan_robot(&plan, &a)?;
    let robot = Arc::new(robot);
    if let Some(n) = &note {
        eprintln!("{n}");
    }
    let settings = ValidationSettings {
        method: a.method,
        max_step_m: a.step_mm * 1e-3,
        clearance_m: a.clearance_mm.map(|c| c * 1e-3),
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
                "robot_urdf": robot.source.display().to_string(),
                "model_note": note,
                "checked": summary,
                "settings": settings,
                "violations": violations,
            })
        );
    } else if valid {
        let how = match a.method {
            CheckMethod::ConservativeAdvancement => {
                "proven clear between waypoints (conservative advancement)".to_string()
            }
            CheckMethod::Sampled => format!("sampled at {} mm steps", settings.max_step_m * 1e3),
        };
        println!(
            "valid: {} elements, {} motions, {} waypoints, {} collision checks, {how} ({} with {})",
            summary.elements,
            summary.motions,
            summary.waypoints,
            summary.collision_checks,
            loaded.problem.name,
            robot.name
        );
        if a.method == CheckMethod::ConservativeAdvancement {
            println!(
                "clearance (required {} mm): minimum {}",
                summary.required_clearance_mm,
                describe(&summary.min_clearance)
            );
            for (kind, c) in &summary.min_clearance_by_kind {
                println!("  {kind:<10} {}", describe(&Some(c.clone())));
            }
            println!("  nozzle tip {}", describe(&summary.min_tip_clearance));
        }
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
