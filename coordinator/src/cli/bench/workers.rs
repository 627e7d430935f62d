//! `filament bench-workers`: wall time of `plan --workers N` for several
//! worker counts, measured in one run, as ratios against the first count;
//! with the speculation hit rate, the job round trip and the transport's
//! overhead per job, and a check that every count gives the same plan.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};

use clap::Args;
use serde_json::Value;

use filament::search::{Algorithm, HeuristicKind};
use filament::sequence_file::sha256_hex;
use filament::Named;

use super::SuiteArgs;
use crate::cli::EXIT_NO_RESULT;

#[derive(Args, Debug)]
pub struct BenchWorkersArgs {
    #[command(flatten)]
    suite: SuiteArgs,
    #[arg(long, value_delimiter = ',', default_value = "forwardcheck,regression")]
    algorithms: Vec<Algorithm>,
    #[arg(long, default_value = "euclidean")]
    heuristic: HeuristicKind,
    /// Worker counts; ratios are against the first.
    #[arg(long, value_delimiter = ',', default_value = "1,2,4")]
    workers: Vec<usize>,
    /// Robot URDF (default: the embedded robot).
    #[arg(long)]
    robot: Option<PathBuf>,
    /// CSV output.
    #[arg(long, default_value = "bench-out/workers.csv")]
    csv: PathBuf,
}

struct Row {
    problem: String,
    complete: bool,
    seconds: f64,
    hit_rate: f64,
    round_trip_us: f64,
    overhead_us: f64,
    jobs: u64,
    /// Search nodes evaluated: the progress of a run that timed out.
    evaluated: u64,
    plan_sha: String,
    coordinator_kib: u64,
    worker_kib: u64,
}

fn run_one(
    a: &BenchWorkersArgs,
    problem: &Path,
    algorithm: Algorithm,
    workers: usize,
    dir: &Path,
) -> anyhow::Result<Row> {
    // This program is the coordinator (`filament plan --workers N`).
    let coordinator = std::env::current_exe()?;
    let (out, stats) = (dir.join("plan.json"), dir.join("stats.json"));
    let _ = std::fs::remove_file(&out);
    let mut cmd = Command::new(&coordinator);
    cmd.arg("plan")
        .arg(problem)
        .args(["--quiet", "--algorithm", algorithm.name()])
        .args(["--heuristic", a.heuristic.name()])
        .args(["--workers", &workers.to_string()])
        .args(["--timeout", &a.suite.timeout.to_string()])
        .arg("-o")
        .arg(&out)
        .arg("--stats-json")
        .arg(&stats)
        .stderr(Stdio::null());
    if let Some(r) = &a.robot {
        cmd.arg("--robot").arg(r);
    }
    let status = cmd
        .status()
        .map_err(|e| anyhow::anyhow!("{}: cannot start: {e}", coordinator.display()))?;
    let plan: Value = serde_json::from_str(&std::fs::read_to_string(&out).map_err(|e| {
        anyhow::anyhow!(
            "{}: no plan written (exit {status}): {e}",
            problem.display()
        )
    })?)?;
    let s: Value = serde_json::from_str(&std::fs::read_to_string(&stats)?)?;
    let essence = serde_json::to_string(&(&plan["sequence"], &plan["motions"]))?;
    let f = |v: &Value| v.as_f64().unwrap_or(0.0);
    Ok(Row {
        problem: problem
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        complete: plan["complete"] == true,
        seconds: f(&s["seconds"]),
        hit_rate: f(&s["pool"]["speculation_hit_rate"]),
        round_trip_us: f(&s["engine"]["mean_round_trip_us"]),
        overhead_us: f(&s["engine"]["mean_overhead_us"]),
        jobs: s["engine"]["jobs_sent"].as_u64().unwrap_or(0),
        evaluated: s["evaluated_nodes"].as_u64().unwrap_or(0),
        plan_sha: sha256_hex(essence.as_bytes())[..12].to_string(),
        coordinator_kib: s["engine"]["coordinator_peak_rss_kib"]
            .as_u64()
            .unwrap_or(0),
        worker_kib: s["engine"]["workers"]["peak_rss_kib"].as_u64().unwrap_or(0),
    })
}

pub fn run(a: BenchWorkersArgs) -> anyhow::Result<ExitCode> {
    if a.workers.is_empty() || a.workers.contains(&0) {
        anyhow::bail!("--workers: give positive worker counts, e.g. 1,2,4");
    }
    let files = a.suite.files()?;
    let tmp = std::env::temp_dir().join(format!("filament-bench-workers-{}", std::process::id()));
    std::fs::create_dir_all(&tmp)?;
    super::prepare_output(&a.csv)?;
    let mut csv = std::fs::File::create(&a.csv)
        .map_err(|e| anyhow::anyhow!("{}: cannot write: {e}", a.csv.display()))?;
    writeln!(csv, "problem,algorithm,workers,complete,seconds,speedup,hit_rate,round_trip_us,overhead_us,jobs,evaluated,plan_sha,coordinator_peak_kib,worker_peak_kib")?;
    println!(
        "{:<36} {:<12} {:>3} {:>8} {:>7} {:>6} {:>9} {:>9} {:>6} {:>6} {:<12}",
        "problem",
        "algorithm",
        "N",
        "seconds",
        "speedup",
        "hit",
        "rt µs",
        "ovh µs",
        "jobs",
        "nodes",
        "plan"
    );
    let mut all_equal = true;
    let mut curves: Vec<filament::render::plot::Series> = Vec::new();
    // A timed-out run's speed shows in its nodes evaluated, not its time.
    for file in &files {
        for &algorithm in &a.algorithms {
            let mut base: Option<f64> = None;
            let mut first_plan: Option<String> = None;
            let mut curve = filament::render::plot::Series {
                label: format!(
                    "{} {}",
                    file.file_stem().unwrap_or_default().to_string_lossy(),
                    algorithm.name()
                ),
                points: Vec::new(),
            };
            for &n in &a.workers {
                let r = run_one(&a, file, algorithm, n, &tmp)?;
                let speedup = base.map_or(1.0, |b| b / r.seconds.max(1e-9));
                base.get_or_insert(r.seconds);
                if r.complete {
                    curve.points.push((n as f64, speedup));
                }
                // Only complete plans must agree: a run that timed out stops
                // wherever its speed took it.
                let same =
                    !r.complete || first_plan.get_or_insert(r.plan_sha.clone()) == &r.plan_sha;
                all_equal &= same;
                println!(
                    "{:<36} {:<12} {:>3} {:>8.2} {:>6.2}× {:>6.2} {:>9.0} {:>9.0} {:>6} {:>6} {:<12}{}{}",
                    r.problem,
                    algorithm.name(),
                    n,
                    r.seconds,
                    speedup,
                    r.hit_rate,
                    r.round_trip_us,
                    r.overhead_us,
                    r.jobs,
                    r.evaluated,
                    r.plan_sha,
                    if r.complete { "" } else { " (incomplete)" },
                    if same { "" } else { " PLAN DIFFERS" }
                );
                writeln!(
                    csv,
                    "{},{},{},{},{:.4},{:.3},{:.3},{:.1},{:.1},{},{},{},{},{}",
                    r.problem,
                    algorithm.name(),
                    n,
                    r.complete,
                    r.seconds,
                    speedup,
                    r.hit_rate,
                    r.round_trip_us,
                    r.overhead_us,
                    r.jobs,
                    r.evaluated,
                    r.plan_sha,
                    r.coordinator_kib,
                    r.worker_kib
                )?;
            }
            curves.push(curve);
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
    eprintln!("wrote {}", a.csv.display());
    write_scaling_plot(&a, curves)?;
    if all_equal {
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!("error: some worker counts gave different plans");
        Ok(ExitCode::from(EXIT_NO_RESULT))
    }
}

/// Speed-up against worker count for every problem and algorithm (complete
/// runs only), with the ideal line, beside the CSV.
fn write_scaling_plot(
    a: &BenchWorkersArgs,
    mut curves: Vec<filament::render::plot::Series>,
) -> anyhow::Result<()> {
    use filament::render::plot::{Plot, Series, Style};
    let (lo, hi) = (
        *a.workers.iter().min().unwrap_or(&1),
        *a.workers.iter().max().unwrap_or(&1),
    );
    curves.push(Series {
        label: "ideal".into(),
        points: vec![(lo as f64, 1.0), (hi as f64, hi as f64 / lo as f64)],
    });
    let plot = Plot {
        title: format!("Worker scaling: speed-up over {lo} worker(s)"),
        x_label: "workers".into(),
        y_label: "speed-up".into(),
        log_x: false,
        log_y: false,
        y_range: None,
        style: Style::Lines,
        x_ticks: Some(a.workers.iter().map(|&w| w as f64).collect()),
        series: curves,
        width_px: 900,
        height_px: 520,
    };
    let path = super::plot_path(&a.csv, "scaling");
    super::super::write_file(&path, &plot.to_svg())?;
    eprintln!("wrote {}", path.display());
    Ok(())
}
