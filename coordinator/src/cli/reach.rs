//! `filament reach`: can the robot extrude each element at all, with
//! nothing else printed and with everything else printed?

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use serde_json::json;

use filament::geometry::Obstacle;
use filament::motion::{CoreProof, ExtrusionFailure, ToolBlockProof};

use super::load_problem;
use super::robot_args::RobotArgs;

#[derive(Args, Debug)]
pub struct ReachArgs {
    /// Problem file (default: the embedded structure).
    problem: Option<PathBuf>,
    #[command(flatten)]
    robot: RobotArgs,
    /// Sampling attempt number i given to SAMPLEEXTRUSION (its budget is
    /// (i + 1) × 20 tool orientations). Generous by default: bars lying on
    /// the floor leave only a narrow cone of tool orientations.
    #[arg(long, default_value_t = 9)]
    attempt: u32,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

pub fn run(a: ReachArgs) -> anyhow::Result<ExitCode> {
    let loaded = load_problem(a.problem.as_deref())?;
    let problem = &loaded.problem;
    let planner = a.robot.extrusion_planner(problem)?;
    let m = problem.elements.len();
    let robot = planner.checker().robot();
    // Why each element fails with nothing printed (the check `plan` runs up front).
    let mut why: Vec<Option<String>> = vec![None; m];
    for (e, f) in planner.unreachable_elements(a.attempt, a.seed) {
        why[e] = Some(match &f {
            ExtrusionFailure::Exhausted {
                last_contact: Some(c),
                ..
            } => {
                let what = match c.obstacle {
                    Obstacle::Element(x) => format!("element {x}"),
                    Obstacle::Floor => "the floor".to_string(),
                    Obstacle::Link(l) => format!("link {}", robot.links[l].name),
                };
                format!(
                    "{f}; last collision: {} with {what}",
                    robot.links[c.link].name
                )
            }
            _ => f.to_string(),
        });
    }
    // Peeling's first round is the test "with everything else printed".
    let (peeling, proof) = planner.settle_core(planner.peel(a.attempt, a.seed), a.attempt, a.seed);
    let mut full_ok = vec![false; m];
    for &e in peeling.rounds.first().into_iter().flatten() {
        full_ok[e] = true;
    }
    let results: Vec<(bool, bool, Option<String>)> = (0..m)
        .map(|e| (why[e].is_none(), full_ok[e], why[e].take()))
        .collect();
    let reachable_empty = results.iter().filter(|r| r.0).count();
    let reachable_full = results.iter().filter(|r| r.1).count();
    let unreachable: Vec<usize> = (0..m).filter(|&e| !results[e].0).collect();
    let proven = proof
        .as_ref()
        .map(|p| matches!(p, CoreProof::Proven { .. }));
    if a.json {
        println!(
            "{}",
            json!({
                "elements": m,
                "reachable_empty": reachable_empty,
                "reachable_full": reachable_full,
                "unreachable": unreachable,
                "peel_rounds": peeling.rounds.len(),
                "blocking_core": peeling.core,
                "blocking_core_proven": proven,
            })
        );
    } else {
        let robot = planner.checker().robot();
        println!(
            "{} with {} ({})",
            problem.name,
            robot.name,
            robot.source.display()
        );
        println!("{m} elements");
        println!("reachable with nothing else printed:    {reachable_empty}");
        println!("reachable with everything else printed: {reachable_full}");
        for &e in unreachable.iter().take(20) {
            println!("  element {e}: {}", results[e].2.as_deref().unwrap_or(""));
        }
        if unreachable.len() > 20 {
            println!("  … and {} more", unreachable.len() - 20);
        }
        if peeling.core.is_empty() {
            println!(
                "peeling (print last what the rest does not block): every element peels, in {} rounds",
                peeling.rounds.len()
            );
        } else {
            println!(
                "blocking core: {} elements, each blocked by the others standing after {} rounds of peeling; no print order exists for these tool orientations: {:?}",
                peeling.core.len(),
                peeling.rounds.len(),
                peeling.core
            );
            match &proof {
                Some(CoreProof::Proven { cells }) => println!(
                    "proven: no plan exists: for each core element, every tool orientation puts the tool into the floor or another core element at some pose of its extrusion (along its axis or backed off at either end) ({cells} cells of orientations, each closed by one contact)"
                ),
                Some(CoreProof::Unproven { element, outcome }) => println!(
                    "not proven: {}",
                    describe_unproven(*element, outcome)
                ),
                None => {}
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Why a blocking core's proof stopped at `element`.
pub fn describe_unproven(element: usize, outcome: &ToolBlockProof) -> String {
    format!("element {element}: {}", outcome.describe())
}
