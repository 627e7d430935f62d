//! `filament export`: a plan's trajectory with time (CSV, a ROS
//! JointTrajectory as JSON), a KUKA KRL program, and its print time;
//! `filament shorten`: the plan with shorter transits, still valid.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use serde_json::json;

use filament::geometry::{CollisionChecker, CollisionSettings, ElementBodies, ElementBodySettings};
use filament::plan::{MotionEntry, PlanFile};
use filament::robot::{Configuration, Robot};
use filament::trajectory::krl::{krl_name, DEFAULT_MODULE_LINES};
use filament::trajectory::timing::{
    DEFAULT_ACCEL_TIME_S, DEFAULT_APPROACH_SPEED_MM_S, DEFAULT_PRINT_SPEED_MM_S,
    DEFAULT_SPEED_SCALE, DEFAULT_TCP_ACCEL_MM_S2, TRANSIT_SAMPLE_S,
};
use filament::trajectory::{
    check_krl_syntax, motion_paths, shorten_transits, time_plan, write_krl, JointLimits, KrlMotion,
    KrlSettings, PlanMotion, PrintTime, TimedPlan, TimingSettings,
};

use filament::Named;

use super::validate::{plan_problem, read_plan};
use super::write_file;

/// How fast the plan runs (shared by export and shorten).
#[derive(Args, Debug, Clone)]
pub struct SpeedArgs {
    /// TCP speed while extruding (mm/s). Free-standing PLA bars must cool as
    /// they are drawn; spatial extrusion setups report 2–10 mm/s.
    #[arg(long, default_value_t = DEFAULT_PRINT_SPEED_MM_S, allow_hyphen_values = true)]
    pub print_speed_mm_s: f64,
    /// TCP speed on approach and retreat (mm/s).
    #[arg(long, default_value_t = DEFAULT_APPROACH_SPEED_MM_S, allow_hyphen_values = true)]
    pub approach_speed_mm_s: f64,
    /// TCP acceleration on lines (mm/s²).
    #[arg(long, default_value_t = DEFAULT_TCP_ACCEL_MM_S2, allow_hyphen_values = true)]
    pub tcp_accel_mm_s2: f64,
    /// Share of each joint's velocity and acceleration limit used, (0, 1];
    /// also the KRL's $VEL_AXIS/$ACC_AXIS percentage.
    #[arg(long, default_value_t = DEFAULT_SPEED_SCALE, allow_hyphen_values = true)]
    pub speed_scale: f64,
    /// The URDF has no acceleration limits: each joint's is its velocity
    /// limit reached in this many seconds.
    #[arg(long, default_value_t = DEFAULT_ACCEL_TIME_S, allow_hyphen_values = true)]
    pub accel_time_s: f64,
}

impl SpeedArgs {
    /// Checks the numbers and builds the timing settings for `robot`.
    pub fn timing(&self, robot: &Robot) -> anyhow::Result<TimingSettings> {
        let in_range = |what: &str, v: f64, max: f64| -> anyhow::Result<f64> {
            if v > 0.0 && v <= max {
                Ok(v)
            } else {
                anyhow::bail!("{what} {v}: must be in (0, {max}]")
            }
        };
        // $VEL.CP cannot exceed 2 m/s on a KR C4.
        in_range("--print-speed-mm-s", self.print_speed_mm_s, 2000.0)?;
        in_range("--approach-speed-mm-s", self.approach_speed_mm_s, 2000.0)?;
        in_range("--tcp-accel-mm-s2", self.tcp_accel_mm_s2, 20_000.0)?;
        in_range("--speed-scale", self.speed_scale, 1.0)?;
        in_range("--accel-time-s", self.accel_time_s, 60.0)?;
        let limits = JointLimits::from_robot(robot, self.accel_time_s).ok_or_else(|| {
            anyhow::anyhow!(
                "{}: every joint needs a positive velocity limit (<limit velocity=…>) to time the plan",
                robot.source.display()
            )
        })?;
        Ok(TimingSettings {
            limits: limits.scaled(self.speed_scale),
            print_speed_m_s: self.print_speed_mm_s * 1e-3,
            approach_speed_m_s: self.approach_speed_mm_s * 1e-3,
            tcp_accel_m_s2: self.tcp_accel_mm_s2 * 1e-3,
            transit_sample_s: TRANSIT_SAMPLE_S,
        })
    }
}

#[derive(Args, Debug)]
pub struct ExportArgs {
    plan: PathBuf,
    /// The trajectory as CSV, one row per plan waypoint with the time it is
    /// reached (to -o FILE, else standard output).
    #[arg(long)]
    csv: bool,
    /// Output file of --csv (default: standard output).
    #[arg(long, short)]
    output: Option<PathBuf>,
    /// The timed trajectory as ROS trajectory_msgs/JointTrajectory JSON.
    #[arg(long, value_name = "FILE")]
    trajectory_json: Option<PathBuf>,
    /// A KUKA KRL program (NAME.src/.dat and modules) into this directory.
    #[arg(long, value_name = "DIR")]
    krl: Option<PathBuf>,
    /// Only print the print-time estimate.
    #[arg(long)]
    print_time: bool,
    /// The print-time estimate as JSON on standard output.
    #[arg(long)]
    json: bool,
    /// The KRL program's name (default: from the structure's name).
    #[arg(long)]
    krl_name: Option<String>,
    /// TOOL_DATA number of the extruder TCP (1–16).
    #[arg(long, default_value_t = 1)]
    tool: u32,
    /// BASE_DATA number of the robot base (1–32; 0: $NULLFRAME, the robot root).
    #[arg(long, default_value_t = 0)]
    base: u32,
    /// The digital output that switches the extruder (1–4096).
    #[arg(long, default_value_t = 1)]
    extruder_output: u32,
    /// Most lines per KRL module.
    #[arg(long, default_value_t = DEFAULT_MODULE_LINES)]
    module_lines: usize,
    #[command(flatten)]
    speed: SpeedArgs,
    /// The robot (default: the one the plan records).
    #[arg(long)]
    robot: Option<PathBuf>,
    #[arg(long, requires = "robot")]
    srdf: Option<PathBuf>,
}

/// The robot a plan was made with (or `explicit`), failing when it is
/// missing; the second value says whether its SHA-256 is the one the plan
/// records.
pub(crate) fn plan_robot(
    plan: &PlanFile,
    file: &str,
    explicit: Option<&Path>,
    srdf: Option<&Path>,
) -> anyhow::Result<(Robot, bool)> {
    let (robot, urdf) = match (explicit, &plan.robot.urdf) {
        (Some(p), _) => (Robot::from_urdf_file(p, srdf)?, Some(p.to_path_buf())),
        (None, Some(p)) if Path::new(p).exists() => (
            Robot::from_urdf_file(Path::new(p), None)?,
            Some(PathBuf::from(p)),
        ),
        (None, Some(p)) => anyhow::bail!(
            "{file}: field `robot.urdf`: {p} does not exist; pass the robot with --robot"
        ),
        (None, None) => (Robot::default_robot()?, None),
    };
    let now = filament::robot::urdf_sha256(urdf.as_deref()).ok();
    let same = match (&plan.robot.urdf_sha256, &now) {
        (Some(planned), Some(now)) => planned == now,
        _ => true,
    };
    Ok((robot, same))
}

/// The plan's motions as configurations, naming the first bad waypoint.
fn configurations(plan: &PlanFile, file: &str) -> anyhow::Result<Vec<Vec<Configuration>>> {
    plan.motions
        .iter()
        .enumerate()
        .map(|(i, m)| {
            m.configurations().ok_or_else(|| {
                anyhow::anyhow!(
                    "{file}: field `motions[{i}].path`: every waypoint needs 6 joint values"
                )
            })
        })
        .collect()
}

fn timed(
    plan: &PlanFile,
    paths: &[Vec<Configuration>],
    robot: &Robot,
    settings: &TimingSettings,
    file: &str,
) -> anyhow::Result<TimedPlan> {
    time_plan(&motion_paths(plan, paths), robot, settings)
        .map_err(|e| anyhow::anyhow!("{file}: {e}"))
}

fn clock(s: f64) -> String {
    let s = s.max(0.0);
    format!(
        "{}:{:02}:{:04.1}",
        (s / 3600.0) as u64,
        ((s / 60.0) as u64) % 60,
        s % 60.0
    )
}

pub(crate) fn describe_print_time(p: &PrintTime) -> String {
    format!(
        "print time {} (h:mm:ss): extruding {}, transit {}, approach/retreat {}{}",
        clock(p.total_s),
        clock(p.extruding_s),
        clock(p.transit_s),
        clock(p.approach_retreat_s),
        p.longest_transit
            .map(|(m, d)| format!(", longest transit {d:.2} s (motion {m})"))
            .unwrap_or_default()
    )
}

pub fn export(a: ExportArgs) -> anyhow::Result<ExitCode> {
    let started = Instant::now();
    if !(a.csv || a.trajectory_json.is_some() || a.krl.is_some() || a.print_time) {
        anyhow::bail!(
            "say what to export: --csv, --trajectory-json FILE, --krl DIR or --print-time"
        );
    }
    let file = a.plan.display().to_string();
    let plan = read_plan(&a.plan)?;
    if !plan.complete {
        anyhow::bail!(
            "{file}: field `complete`: the plan is partial (its run failed); a robot must not run part of a plan, so nothing is exported"
        );
    }
    let (robot, same) = plan_robot(&plan, &file, a.robot.as_deref(), a.srdf.as_deref())?;
    if !same {
        eprintln!(
            "note: {} is another robot model than the plan was made with (its SHA-256 differs from `robot.urdf_sha256`); axis values are the plan's, tool and timing from this model",
            robot.source.display()
        );
    }
    if robot.joint_names != plan.robot.joints {
        anyhow::bail!(
            "{file}: field `robot.joints`: {:?}, but {} has {:?}",
            plan.robot.joints,
            robot.source.display(),
            robot.joint_names
        );
    }
    let settings = a.speed.timing(&robot)?;
    // KRL settings are checked before anything is written.
    let krl_settings = KrlSettings {
        name: a
            .krl_name
            .clone()
            .unwrap_or_else(|| krl_name(&plan.problem.name)),
        tool: a.tool,
        base: a.base,
        extruder_output: a.extruder_output,
        speed_scale: a.speed.speed_scale,
        print_speed_m_s: settings.print_speed_m_s,
        approach_speed_m_s: settings.approach_speed_m_s,
        tcp_accel_m_s2: settings.tcp_accel_m_s2,
        max_module_lines: a.module_lines,
    };
    if a.krl.is_some() {
        krl_settings.validate()?;
    }
    let paths = configurations(&plan, &file)?;
    let timed = timed(&plan, &paths, &robot, &settings, &file)?;
    let print_time = timed.print_time();
    if a.csv {
        let text = waypoint_csv(&plan, &timed);
        match &a.output {
            Some(p) => write_file(p, &text)?,
            None => print!("{text}"),
        }
    }
    if let Some(p) = &a.trajectory_json {
        write_file(p, &serde_json::to_string(&joint_trajectory(&plan, &timed))?)?;
    }
    if let Some(dir) = &a.krl {
        let motions: Vec<KrlMotion> = plan
            .motions
            .iter()
            .zip(&paths)
            .map(|(m, p)| KrlMotion {
                kind: m.kind,
                element: m.element,
                path: p,
            })
            .collect();
        let summary = vec![
            format!("filament plan of {} ({} bars, {} motions), problem SHA-256 {}", plan.problem.name, plan.sequence.len(), plan.motions.len(), plan.problem.sha256),
            format!("robot {} (URDF SHA-256 {})", plan.robot.name, plan.robot.urdf_sha256.as_deref().unwrap_or("?")),
            format!("extruder: $OUT[{}]; extrusion at {} mm/s, approach/retreat {} mm/s, axes at {:.0} %", a.extruder_output, a.speed.print_speed_mm_s, a.speed.approach_speed_mm_s, a.speed.speed_scale * 100.0),
            describe_print_time(&print_time),
        ];
        let files = write_krl(&motions, &robot, &krl_settings, &summary)?;
        let problems = check_krl_syntax(&files, a.module_lines);
        if !problems.is_empty() {
            anyhow::bail!(
                "internal error: the KRL written fails its own syntax check: {}",
                problems.join("; ")
            );
        }
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
        let mut bytes = 0;
        for f in &files {
            write_file(&dir.join(&f.name), &f.text)?;
            bytes += f.text.len();
        }
        eprintln!(
            "KRL: {} files ({} modules, {:.0} KB) in {}; main program {}.src",
            files.len(),
            files.len() / 2 - 1,
            bytes as f64 / 1e3,
            dir.display(),
            krl_settings.name
        );
    }
    if a.json {
        println!(
            "{}",
            json!({"print_time": print_time, "slowed_motions": timed.motions.iter().filter(|m| m.slowed_by > 1.001).count()})
        );
    } else {
        eprintln!(
            "{}: {} ({:.0} ms)",
            plan.problem.name,
            describe_print_time(&print_time),
            started.elapsed().as_secs_f64() * 1e3
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// One row per plan waypoint: motion, kind, element, waypoint, the time it
/// is reached (s), joint values (rad).
fn waypoint_csv(plan: &PlanFile, timed: &TimedPlan) -> String {
    let mut text = String::from("motion,kind,element,waypoint,time_s");
    for j in &plan.robot.joints {
        text.push(',');
        text.push_str(j);
    }
    text.push('\n');
    for (i, m) in plan.motions.iter().enumerate() {
        let times = timed.waypoint_times(i, m.path.len());
        for (w, (q, at)) in m.path.iter().zip(times).enumerate() {
            let element = m.element.map(|e| e.to_string()).unwrap_or_default();
            text.push_str(&format!("{i},{},{element},{w},{at:.6}", m.kind.name()));
            for v in q {
                text.push_str(&format!(",{v}"));
            }
            text.push('\n');
        }
    }
    text
}

/// The timed trajectory in the shape of ROS `trajectory_msgs/JointTrajectory`.
fn joint_trajectory(plan: &PlanFile, timed: &TimedPlan) -> serde_json::Value {
    let v = timed.velocities();
    let mut points = Vec::with_capacity(timed.samples.len());
    let mut last_t = f64::NEG_INFINITY;
    for (s, vel) in timed.samples.iter().zip(&v) {
        // A motion's first sample is the previous one's last: once only.
        if s.time_s <= last_t {
            continue;
        }
        last_t = s.time_s;
        let sec = s.time_s.floor();
        // 1e-7 rad (and rad/s) is far below any controller's resolution.
        let round = |v: &[f64; 6]| v.map(|x| (x * 1e7).round() / 1e7);
        points.push(json!({
            "positions": round(&s.q),
            "velocities": round(vel),
            "time_from_start": {"sec": sec as i64, "nanosec": ((s.time_s - sec) * 1e9).round().min(999_999_999.0) as u64},
        }));
    }
    json!({
        "header": {"frame_id": "", "stamp": {"sec": 0, "nanosec": 0}},
        "joint_names": plan.robot.joints,
        "points": points,
    })
}

#[derive(Args, Debug)]
pub struct ShortenArgs {
    plan: PathBuf,
    /// The shortened plan (a plan file like any other).
    #[arg(long, short)]
    output: PathBuf,
    /// Random shortcuts tried per transit after the greedy pass.
    #[arg(long, default_value_t = 60)]
    shortcuts: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long)]
    problem: Option<PathBuf>,
    #[command(flatten)]
    speed: SpeedArgs,
}

pub fn shorten(a: ShortenArgs) -> anyhow::Result<ExitCode> {
    let started = Instant::now();
    let file = a.plan.display().to_string();
    let mut plan = read_plan(&a.plan)?;
    if !plan.complete {
        anyhow::bail!(
            "{file}: field `complete`: the plan is partial; only a complete plan is shortened"
        );
    }
    let loaded = plan_problem(&plan, &file, a.problem.as_deref())?;
    let (robot, same) = plan_robot(&plan, &file, None, None)?;
    if !same {
        anyhow::bail!(
            "{file}: field `robot.urdf_sha256`: the plan was made with another robot model than {} is now; shortening proves motions against the model the plan records",
            robot.source.display()
        );
    }
    let robot = Arc::new(robot);
    let settings = a.speed.timing(&robot)?;
    let paths = configurations(&plan, &file)?;
    let before = timed(&plan, &paths, &robot, &settings, &file)?.print_time();
    // The collision model exactly as the plan records it.
    let bodies = ElementBodies::new(
        &loaded.problem,
        ElementBodySettings {
            diameter_m: plan.settings.element_diameter_m,
            shrink_m: plan.settings.element_shrink_m,
        },
    );
    let checker = CollisionChecker::new(
        robot.clone(),
        Arc::new(bodies),
        CollisionSettings {
            floor_z_m: plan.settings.floor_z_m,
            clearance_m: plan.settings.clearance_m,
            tip_zone_m: plan.settings.tip_zone_m,
            ..CollisionSettings::default()
        },
    )?;
    let mut motions: Vec<PlanMotion> = plan
        .motions
        .iter()
        .zip(paths)
        .map(|(m, p)| PlanMotion {
            kind: m.kind,
            element: m.element,
            path: p,
        })
        .collect();
    let report = shorten_transits(
        &mut motions,
        &checker,
        loaded.problem.elements.len(),
        &settings.limits,
        a.shortcuts,
        a.seed,
    )
    .ok_or_else(|| {
        anyhow::anyhow!("the collision check must prove segments (conservative advancement)")
    })?;
    for (entry, m) in plan.motions.iter_mut().zip(&motions) {
        *entry = MotionEntry {
            path: m.path.iter().map(|q| q.to_vec()).collect(),
            ..entry.clone()
        };
    }
    let paths = configurations(&plan, &file)?;
    let after = timed(&plan, &paths, &robot, &settings, &file)?.print_time();
    write_file(&a.output, &serde_json::to_string(&plan)?)?;
    eprintln!(
        "{}: {} bars wrist-flipped, {} of {} transits changed ({} → {} waypoints, {} segments proven), transit time {:.1} s → {:.1} s, {} → {} ({:.1} s) → {}",
        loaded.problem.name,
        report.bars_flipped,
        report.shortened,
        report.transits,
        report.waypoints_before,
        report.waypoints_after,
        report.segments_checked,
        before.transit_s,
        after.transit_s,
        describe_print_time(&before),
        describe_print_time(&after),
        started.elapsed().as_secs_f64(),
        a.output.display()
    );
    Ok(ExitCode::SUCCESS)
}
