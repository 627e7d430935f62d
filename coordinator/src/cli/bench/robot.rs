//! `filament bench-robot`: timings of the robot primitives on one structure
//! with every element printed (release builds).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::Args;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;

use filament::geometry::Obstacle;
use filament::motion::{plan_motion, TransitSettings};
use filament::problem::PrintedSet;
use filament::robot::{Configuration, Robot, DOF};

use super::median;
use crate::cli::load_problem;
use crate::cli::robot_args::RobotArgs;

#[derive(Args, Debug)]
pub struct BenchRobotArgs {
    /// Problem file (default: the embedded structure).
    problem: Option<PathBuf>,
    #[command(flatten)]
    robot: RobotArgs,
    /// Random configurations for the FK, IK and collision timings.
    #[arg(long, default_value_t = 2000)]
    samples: usize,
    /// Elements for the SAMPLEEXTRUSION timings, spread over the structure (0: all).
    #[arg(long, default_value_t = 0)]
    extrusions: usize,
    /// Transit problems for the PLANMOTION timing.
    #[arg(long, default_value_t = 20)]
    transits: usize,
    /// Also replay PLANMOTION over this plan's own transits (start, goal and
    /// printed set as in the plan): the lazy transit phase of a real run,
    /// timed per path kind (direct, fixed detour, RRT-Connect).
    #[arg(long)]
    plan: Option<PathBuf>,
    /// Replay every Nth transit of `--plan` only.
    #[arg(long, default_value_t = 1)]
    plan_every: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long)]
    json: bool,
}

fn random_q(robot: &Robot, rng: &mut ChaCha8Rng) -> Configuration {
    let mut q = [0.0; DOF];
    for (v, l) in q.iter_mut().zip(&robot.limits) {
        *v = rng.random_range(l.lower_rad..l.upper_rad);
    }
    q
}

fn micros(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e6
}

pub fn run(a: BenchRobotArgs) -> anyhow::Result<ExitCode> {
    let loaded = load_problem(a.problem.as_deref())?;
    let problem = &loaded.problem;
    let t = Instant::now();
    let planner = a.robot.extrusion_planner(problem)?;
    let setup_ms = t.elapsed().as_secs_f64() * 1e3;
    let checker = planner.checker();
    let robot = checker.robot().clone();
    let m = problem.elements.len();
    let full = PrintedSet::full(m);
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
    let qs: Vec<Configuration> = (0..a.samples).map(|_| random_q(&robot, &mut rng)).collect();

    let mut fk = Vec::new();
    let mut ik = Vec::new();
    let mut sols = Vec::new();
    for q in &qs {
        let t = Instant::now();
        let p = robot.tcp_pose(q);
        fk.push(micros(t));
        let t = Instant::now();
        robot.ik().solve(&p, &robot.limits, &mut sols);
        ik.push(micros(t));
    }
    // Collision checks at random configurations, and at configurations where
    // the tool is at the structure (extrusion waypoints), the planner's usual case.
    let mut check_random = Vec::new();
    let mut free = Vec::new();
    let (mut hit_floor, mut hit_self, mut hit_element) = (0usize, 0usize, 0usize);
    let mut pair_counts: std::collections::BTreeMap<(String, String), usize> = Default::default();
    for q in &qs {
        let t = Instant::now();
        let c = checker.collision(q, &full);
        check_random.push(micros(t));
        match c {
            None => free.push(*q),
            Some(c) => match c.obstacle {
                Obstacle::Floor => hit_floor += 1,
                Obstacle::Element(_) => hit_element += 1,
                Obstacle::Link(l) => {
                    hit_self += 1;
                    *pair_counts
                        .entry((
                            robot.links[c.link].name.clone(),
                            robot.links[l].name.clone(),
                        ))
                        .or_default() += 1;
                }
            },
        }
    }
    let empty = PrintedSet::empty(m);
    let n_pick = if a.extrusions == 0 {
        m
    } else {
        a.extrusions.min(m)
    };
    let picks: Vec<usize> = (0..n_pick).map(|i| i * m / n_pick).collect();
    let mut at_structure = Vec::new();
    for &e in &picks {
        let [n1, n2] = problem.elements[e].nodes;
        if let (Ok(tr), _) =
            planner.sample_extrusion_from(e, &[n1, n2], &empty, 2, a.seed ^ e as u64)
        {
            at_structure.extend(tr.configurations().step_by(5).copied());
        }
    }
    let mut check_structure = Vec::new();
    for q in &at_structure {
        let t = Instant::now();
        std::hint::black_box(checker.collision(q, &full));
        check_structure.push(micros(t));
    }
    // SAMPLEEXTRUSION(e, E \ {e}; 0) for elements spread over the structure.
    let mut ext_ok = Vec::new();
    let mut ext_fail = Vec::new();
    for &e in &picks {
        let t = Instant::now();
        let (r, _) = planner.sample_extrusion(e, &full.without(e), 0, a.seed ^ (e as u64) << 8);
        let ms = t.elapsed().as_secs_f64() * 1e3;
        if r.is_ok() {
            ext_ok.push(ms)
        } else {
            ext_fail.push(ms)
        }
    }
    // PLANMOTION between random collision-free configurations.
    let mut transit = Vec::new();
    let mut transit_ok = 0;
    let settings = TransitSettings::default();
    for k in 0..a.transits.min(free.len() / 2) {
        let (s, g) = (free[2 * k], free[2 * k + 1]);
        let t = Instant::now();
        let (r, _) = plan_motion(checker, &s, &g, &full, 0, a.seed + k as u64, &settings);
        transit.push(t.elapsed().as_secs_f64() * 1e3);
        transit_ok += r.is_ok() as usize;
    }
    let n_transit = transit.len();
    let replay = match &a.plan {
        Some(path) => Some(replay_transits(
            &crate::cli::validate::read_plan(path)?,
            checker,
            m,
            a.plan_every.max(1),
            &settings,
        )?),
        None => None,
    };
    let result = json!({
        "problem": problem.name,
        "elements": m,
        "robot": robot.source.display().to_string(),
        "setup_ms": setup_ms,
        "fk_us": median(&mut fk),
        "ik_all_solutions_us": median(&mut ik),
        "collision_check_random_us": median(&mut check_random),
        "collision_free_fraction_random": free.len() as f64 / qs.len().max(1) as f64,
        "random_q_first_contact": {"floor": hit_floor, "self": hit_self, "element": hit_element},
        "collision_check_at_structure_us": median(&mut check_structure),
        "collision_checks_at_structure": at_structure.len(),
        "sample_extrusion_success_ms": median(&mut ext_ok),
        "sample_extrusion_successes": ext_ok.len(),
        "sample_extrusion_failure_ms": median(&mut ext_fail),
        "sample_extrusion_failures": ext_fail.len(),
        "plan_motion_ms": median(&mut transit),
        "plan_motion_solved": transit_ok,
        "plan_motion_problems": n_transit,
        "swept_check_resolution_rad": checker.resolution_rad(),
        "plan_transits": replay,
    });
    if a.json {
        println!("{result}");
    } else {
        if let Some(r) = &replay {
            println!(
                "plan transits replayed: {}",
                serde_json::to_string_pretty(r)?
            );
        }
        println!(
            "random q, first contact: floor {hit_floor}, self {hit_self}, elements {hit_element}"
        );
        for ((x, y), n) in &pair_counts {
            println!("  self: {x} – {y}: {n}");
        }
        println!(
            "{} ({m} elements, all printed) with {}",
            problem.name,
            robot.source.display()
        );
        println!("setup (robot, BVH)             {setup_ms:9.2} ms");
        println!(
            "swept checks every {:?} rad per joint",
            checker.resolution_rad().map(|r| (r * 1e4).round() / 1e4)
        );
        for (k, label, unit) in [
            ("fk_us", "FK (all links)", "µs"),
            ("ik_all_solutions_us", "IK, all solutions", "µs"),
            (
                "collision_check_random_us",
                "collision check, random q",
                "µs",
            ),
            (
                "collision_check_at_structure_us",
                "collision check, tool at structure",
                "µs",
            ),
            (
                "sample_extrusion_success_ms",
                "SAMPLEEXTRUSION success",
                "ms",
            ),
            (
                "sample_extrusion_failure_ms",
                "SAMPLEEXTRUSION failure",
                "ms",
            ),
            ("plan_motion_ms", "PLANMOTION", "ms"),
        ] {
            println!(
                "{label:<35} {:9.3} {unit} (median)",
                result[k].as_f64().unwrap_or(f64::NAN)
            );
        }
        println!(
            "extrusions: {} succeeded, {} failed; transits: {transit_ok}/{n_transit} solved; {:.0}% of random q collision-free",
            ext_ok.len(),
            ext_fail.len(),
            100.0 * free.len() as f64 / qs.len().max(1) as f64
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// PLANMOTION over the transits of `plan` (its start, goal and printed set),
/// with the time and count of each kind of path found.
fn replay_transits(
    plan: &filament::plan::PlanFile,
    checker: &filament::geometry::CollisionChecker,
    m: usize,
    every: usize,
    settings: &TransitSettings,
) -> anyhow::Result<serde_json::Value> {
    use filament::motion::MotionKind;
    let mut printed = PrintedSet::empty(m);
    // kind -> (count, total ms, all ms)
    let mut by_kind: std::collections::BTreeMap<&str, (usize, f64, Vec<f64>)> = Default::default();
    let mut total_ms = 0.0;
    let mut k = 0usize;
    for (i, motion) in plan.motions.iter().enumerate() {
        match motion.kind {
            MotionKind::Extrusion => {
                let e = motion.element.filter(|&e| e < m).ok_or_else(|| {
                    anyhow::anyhow!("motion {i}: extrusion without a valid element")
                })?;
                printed.insert(e);
            }
            MotionKind::Transit => {
                k += 1;
                if (k - 1) % every != 0 {
                    continue;
                }
                let path = motion
                    .configurations()
                    .ok_or_else(|| anyhow::anyhow!("motion {i}: waypoints of the wrong length"))?;
                let (Some(s), Some(g)) = (path.first(), path.last()) else {
                    continue;
                };
                let t = Instant::now();
                let (r, stats) = plan_motion(checker, s, g, &printed, 0, i as u64, settings);
                let ms = t.elapsed().as_secs_f64() * 1e3;
                total_ms += ms;
                let kind = match (&r, stats.direct, stats.via, stats.proven_after) {
                    (Err(_), ..) => "failed",
                    (Ok(_), true, ..) => "direct",
                    (Ok(_), _, true, _) => "via",
                    (Ok(_), _, _, true) => "rrt_proven_after",
                    (Ok(_), ..) => "rrt_proven_edges",
                };
                let slot = by_kind.entry(kind).or_default();
                slot.0 += 1;
                slot.1 += ms;
                slot.2.push(ms);
            }
            _ => {}
        }
    }
    let kinds: serde_json::Map<String, serde_json::Value> = by_kind
        .into_iter()
        .map(|(kind, (n, ms, mut all))| {
            (
                kind.to_string(),
                json!({"count": n, "total_ms": ms, "median_ms": median(&mut all)}),
            )
        })
        .collect();
    Ok(json!({"replayed": k.div_ceil(every), "total_ms": total_ms, "by_kind": kinds}))
}
