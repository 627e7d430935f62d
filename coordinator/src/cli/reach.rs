//! `filament reach`: can the robot extrude each element at all, with
//! nothing else printed and with everything else printed?

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use serde_json::json;

use filament::geometry::Obstacle;
use filament::motion::{CoreProof, ExtrusionFailure, ToolBlockProof};
use filament::problem::PrintedSet;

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
    /// A robot that this one encloses (same kinematics and TCP, joint
    /// limits at least as wide, every self pair this one leaves out left
    /// out, each collision shape inside this robot's shapes of its link;
    /// all checked): where a blocking core is not proven with this robot,
    /// it is peeled and proven with the stand-in, and no plan for the
    /// stand-in means none for this robot. E.g. the reference mesh robot
    /// for the embedded default, which `filament robot envelope` made
    /// around it.
    #[arg(long)]
    proof_robot: Option<PathBuf>,
    /// The stand-in's SRDF (default: found beside its URDF).
    #[arg(long, requires = "proof_robot")]
    proof_srdf: Option<PathBuf>,
}

pub fn run(a: ReachArgs) -> anyhow::Result<ExitCode> {
    let loaded = load_problem(a.problem.as_deref())?;
    let problem = &loaded.problem;
    let planner = a.robot.extrusion_planner(problem)?;
    // A stand-in that cannot stand in is an error before any work.
    let stand_in_planner = match &a.proof_robot {
        Some(urdf) => Some(a.robot.spec().stand_in_planner(
            problem,
            planner.checker().robot(),
            urdf,
            a.proof_srdf.as_deref(),
        )?),
        None => None,
    };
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
    let proven_here = matches!(proof, Some(CoreProof::Proven { .. }));
    // The stand-in's peeling of this robot's core and its proof.
    let stand_in = match &stand_in_planner {
        Some(inner) if !peeling.core.is_empty() && !proven_here => {
            let mut core = PrintedSet::empty(m);
            for &e in &peeling.core {
                core.insert(e);
            }
            let p = inner.peel_within(&core, a.attempt, a.seed);
            let (p, proof) = inner.settle_core(p, a.attempt, a.seed);
            Some((inner.checker().robot().name.clone(), p, proof))
        }
        _ => None,
    };
    let proven_by_stand_in = stand_in
        .as_ref()
        .is_some_and(|(_, _, p)| matches!(p, Some(CoreProof::Proven { .. })));
    let proven = proof.as_ref().map(|_| proven_here || proven_by_stand_in);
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
                "stand_in": stand_in.as_ref().map(|(name, p, proof)| json!({
                    "robot": name,
                    "blocking_core": p.core,
                    "proven": matches!(proof, Some(CoreProof::Proven { .. })),
                })),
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
            match &stand_in {
                Some((name, p, _)) if p.core.is_empty() => println!(
                    "stand-in {name}: the core peels with it, so it proves nothing for this robot"
                ),
                Some((name, p, Some(CoreProof::Proven { cells }))) => println!(
                    "proven through the stand-in {name}, which this robot encloses: no plan exists for it, so none for this robot: its core of {} elements {:?} is blocked for every tool orientation ({cells} cells)",
                    p.core.len(),
                    p.core
                ),
                Some((name, _, Some(CoreProof::Unproven { element, outcome }))) => println!(
                    "stand-in {name}: not proven either: {}",
                    describe_unproven(*element, outcome)
                ),
                _ => {}
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Why a blocking core's proof stopped at `element`.
pub fn describe_unproven(element: usize, outcome: &ToolBlockProof) -> String {
    format!("element {element}: {}", outcome.describe())
}
