//! `filament explain`: why a planning run got stuck. For the deepest state
//! of a partial plan, each element the search could not add next is
//! checked on its own: is the structure stiff and connected with it, and
//! what does every sampled tool orientation run into (no IK, the workspace,
//! the floor, the robot itself, which printed bars)?

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use serde_json::json;

use filament::geometry::Obstacle;
use filament::motion::{element_seed, ExtrusionDiagnosis, RobotSpec};
use filament::problem::PrintedSet;
use filament::render::{Colouring, Drawing, Group, View};
use filament::stiffness::checker_for;

use super::validate::{plan_problem, read_plan};

/// Stuck bars examined, and tool orientations sampled for each.
const DEFAULT_ELEMENTS: usize = 12;
const DEFAULT_ORIENTATIONS: usize = 200;

#[derive(Args, Debug)]
pub struct ExplainArgs {
    /// A partial plan (`"complete": false`) written by a failed `plan`.
    plan: PathBuf,
    #[arg(long)]
    problem: Option<PathBuf>,
    /// How many stuck elements to examine (those nearest the printed part first).
    #[arg(long, default_value_t = DEFAULT_ELEMENTS)]
    elements: usize,
    /// Tool orientations sampled per element (SAMPLEEXTRUSION's first try samples 20).
    #[arg(long, default_value_t = DEFAULT_ORIENTATIONS)]
    orientations: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Also draw the state: printed bars, the stuck ones and what blocks them (.svg or .png).
    #[arg(long)]
    render: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

impl ExplainArgs {
    /// The defaults, for `plan --explain`.
    pub fn for_plan(plan: PathBuf, problem: Option<PathBuf>) -> ExplainArgs {
        ExplainArgs {
            plan,
            problem,
            elements: DEFAULT_ELEMENTS,
            orientations: DEFAULT_ORIENTATIONS,
            seed: 0,
            render: None,
            json: false,
        }
    }
}

/// One stuck element's examination.
struct Stuck {
    element: usize,
    /// Stiffness / connectivity verdict of the state it would make.
    stiff: Result<f64, String>,
    extrusion: ExtrusionDiagnosis,
}

pub fn explain(a: ExplainArgs) -> anyhow::Result<ExitCode> {
    let file = a.plan.display().to_string();
    let plan = read_plan(&a.plan)?;
    if plan.complete {
        println!("{file}: the plan is complete; nothing blocked it");
        return Ok(ExitCode::SUCCESS);
    }
    let loaded = plan_problem(&plan, &file, a.problem.as_deref())?;
    let problem = &loaded.problem;
    let m = problem.elements.len();
    let spec = RobotSpec {
        urdf: plan.robot.urdf.as_ref().map(PathBuf::from),
        srdf: None,
        element_diameter_mm: plan.settings.element_diameter_m * 1e3,
        floor_z_mm: plan.settings.floor_z_m * 1e3,
        clearance_mm: plan.settings.clearance_m * 1e3,
    };
    let planner = spec.extrusion_planner(problem)?;
    let robot = planner.checker().robot().clone();
    let regression = plan.settings.search_algorithm() == "regression";
    // The deepest state: PROGRESSION printed the sequence (a prefix);
    // REGRESSION decided the sequence as the last bars printed (a suffix),
    // and everything else still stands.
    let decided: Vec<usize> = plan.sequence.iter().map(|s| s.element).collect();
    let mut in_decided = vec![false; m];
    decided.iter().for_each(|&e| in_decided[e] = true);
    let standing: Vec<usize> = (0..m).filter(|&e| !in_decided[e]).collect();
    let (printed_before, candidates): (Vec<usize>, Vec<usize>) = if regression {
        (standing.clone(), standing.clone())
    } else {
        (decided.clone(), standing.clone())
    };
    let mut printed = PrintedSet::empty(m);
    printed_before.iter().for_each(|&e| {
        printed.insert(e);
    });
    // Elements next to the printed part first (they are what the search tried).
    let node_printed = |n: usize, set: &PrintedSet| {
        problem.nodes[n].is_grounded || planner.node_is_printed(n, set)
    };
    let mut order: Vec<(usize, usize)> = candidates
        .iter()
        .map(|&e| {
            let set = if regression {
                printed.without(e)
            } else {
                printed.clone()
            };
            let touching = problem.elements[e]
                .nodes
                .iter()
                .filter(|&&n| node_printed(n, &set))
                .count();
            (2 - touching, e)
        })
        .collect();
    order.sort_unstable();
    let mut checker = checker_for(problem, plan.settings.tolerance_m);
    let mut stuck = Vec::new();
    for &(_, e) in order.iter().take(a.elements) {
        let before = if regression {
            printed.without(e)
        } else {
            printed.clone()
        };
        // The state that must be stiff: REGRESSION's before (e is printed last
        // among what stands), PROGRESSION's after.
        let state: Vec<usize> = if regression {
            before.iter().collect()
        } else {
            before.with(e).iter().collect()
        };
        let report = checker.check(&state);
        let stiff = match (report.stiff, report.max_translation_m) {
            (true, Some(u)) => Ok(u),
            _ => Err(report.reason()),
        };
        let starts: Vec<usize> = problem.elements[e]
            .nodes
            .iter()
            .copied()
            .filter(|&n| node_printed(n, &before))
            .collect();
        let seed = element_seed(a.seed, e);
        let extrusion = planner.diagnose_extrusion(e, &starts, &before, a.orientations, seed);
        stuck.push(Stuck {
            element: e,
            stiff,
            extrusion,
        });
    }
    // Which printed bars block most, over all stuck elements.
    let mut blockers: Vec<(usize, usize)> = Vec::new();
    for s in &stuck {
        for (c, n) in &s.extrusion.first_contacts {
            if let Obstacle::Element(x) = c.obstacle {
                match blockers.iter_mut().find(|(b, _)| *b == x) {
                    Some((_, k)) => *k += n,
                    None => blockers.push((x, *n)),
                }
            }
        }
    }
    blockers.sort_by(|x, y| y.1.cmp(&x.1).then(x.0.cmp(&y.0)));
    let what = |o: &Obstacle| match o {
        Obstacle::Element(x) => format!("element {x}"),
        Obstacle::Floor => "the floor".to_string(),
        Obstacle::Link(l) => format!("link {}", robot.links[*l].name),
    };
    if a.json {
        let items: Vec<_> = stuck
            .iter()
            .map(|s| {
                json!({
                    "element": s.element,
                    "stiff": s.stiff.is_ok(),
                    "stiffness": match &s.stiff { Ok(u) => json!({"max_translation_m": u}), Err(r) => json!({"reason": r}) },
                    "orientations": s.extrusion.orientations,
                    "free_orientations": s.extrusion.free_orientations,
                    "no_ik": s.extrusion.no_ik,
                    "branches": s.extrusion.branches,
                    "left_workspace": s.extrusion.unreachable,
                    "discontinuous": s.extrusion.discontinuous,
                    "first_contacts": s.extrusion.first_contacts.iter().take(8).map(|(c, n)| json!({"link": robot.links[c.link].name, "obstacle": what(&c.obstacle), "branches": n})).collect::<Vec<_>>(),
                })
            })
            .collect();
        println!(
            "{}",
            json!({
                "problem": problem.name, "algorithm": plan.settings.algorithm, "planner": plan.settings.planner, "decided": decided.len(), "elements": m,
                "stuck": items,
                "blocking_elements": blockers.iter().take(20).map(|(e, n)| json!({"element": e, "branches": n})).collect::<Vec<_>>(),
            })
        );
    } else {
        println!(
            "{}: {} stopped with {} of {m} bars decided ({}); examining {} of the {} it could not add next, {} tool orientations each:",
            problem.name,
            plan.settings.planner_label(),
            decided.len(),
            if regression { "the last ones printed" } else { "the first ones printed" },
            stuck.len(),
            candidates.len(),
            a.orientations
        );
        for s in &stuck {
            let [n0, n1] = problem.elements[s.element].nodes;
            let d = &s.extrusion;
            let stiffness = match &s.stiff {
                Ok(u) => format!("stiff ({:.3} mm)", u * 1e3),
                Err(r) => format!("NOT STIFF: {r}"),
            };
            let contacts: Vec<String> = d
                .first_contacts
                .iter()
                .take(4)
                .map(|(c, n)| format!("{} × {} ({n})", robot.links[c.link].name, what(&c.obstacle)))
                .collect();
            println!(
                "  element {} (nodes {n0}–{n1}): {stiffness}; {} of {} orientations free; {} without IK, {} branches: {} leave the workspace, {} jump, {} collide{}",
                s.element,
                d.free_orientations,
                d.orientations,
                d.no_ik,
                d.branches,
                d.unreachable,
                d.discontinuous,
                d.first_contacts.iter().map(|x| x.1).sum::<usize>(),
                if contacts.is_empty() { String::new() } else { format!(": {}", contacts.join(", ")) }
            );
        }
        let not_stiff = stuck.iter().filter(|s| s.stiff.is_err()).count();
        let free = stuck
            .iter()
            .filter(|s| s.stiff.is_ok() && s.extrusion.free_orientations > 0)
            .count();
        let no_reach = stuck
            .iter()
            .filter(|s| s.extrusion.branches == 0 && s.extrusion.orientations > 0)
            .count();
        // What the colliding branches hit first, by kind.
        let (mut floor, mut bars, mut own) = (0usize, 0usize, 0usize);
        for s in &stuck {
            for (c, n) in &s.extrusion.first_contacts {
                match c.obstacle {
                    Obstacle::Floor => floor += n,
                    Obstacle::Element(_) => bars += n,
                    Obstacle::Link(_) => own += n,
                }
            }
        }
        let hits = (floor + bars + own).max(1) as f64;
        println!("verdict:");
        println!(
            "  colliding branches hit first: the floor {:.0} %, printed bars {:.0} %, the robot itself {:.0} %",
            100.0 * floor as f64 / hits,
            100.0 * bars as f64 / hits,
            100.0 * own as f64 / hits
        );
        if not_stiff > 0 {
            println!("  {not_stiff} blocked by stiffness or connectivity: another order of the bars before them is needed");
        }
        if no_reach > 0 {
            println!("  {no_reach} out of the robot's reach at every sampled orientation (no IK)");
        }
        if !blockers.is_empty() {
            let top: Vec<String> = blockers
                .iter()
                .take(8)
                .map(|(e, n)| format!("{e} ({n})"))
                .collect();
            println!(
                "  printed bars the robot hits most (branches): {}",
                top.join(", ")
            );
        }
        if free > 0 {
            println!(
                "  {free} can be extruded with some of these orientations: the search ran out of budget or time there, not out of options (a longer --timeout lets persistence sample more)"
            );
        }
    }
    if let Some(out) = &a.render {
        let stuck_el: Vec<usize> = stuck.iter().map(|s| s.element).collect();
        let top: Vec<usize> = blockers.iter().take(8).map(|b| b.0).collect();
        let drawing = Drawing {
            view: View::Iso,
            width_px: 1200,
            height_px: 900,
            title: format!("{} — why {} got stuck", problem.name, plan.settings.planner_label()),
            subtitle: format!("{} of {m} bars decided; stuck bars in red, the printed bars they hit most in orange", decided.len()),
            colouring: Colouring::Groups(vec![
                Group { label: if regression { "standing".into() } else { "printed".into() }, colour: [0x55, 0x55, 0x55], elements: printed_before.clone() },
                Group { label: "hit most".into(), colour: [0xff, 0x8c, 0x00], elements: top },
                Group { label: "stuck".into(), colour: [0xd6, 0x27, 0x28], elements: stuck_el },
            ]),
            bar_width_px: (6.0 / (m.max(1) as f64).powf(0.2)).clamp(0.8, 3.0),
        };
        let svg = drawing
            .to_svg(problem)
            .ok_or_else(|| anyhow::anyhow!("nothing to draw"))?;
        match out.extension().and_then(|e| e.to_str()) {
            Some("png") => std::fs::write(out, super::render::rasterise(&svg)?)?,
            _ => super::write_file(out, &svg)?,
        }
        eprintln!("picture → {}", out.display());
    }
    Ok(ExitCode::SUCCESS)
}
