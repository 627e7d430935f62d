//! `filament bench …`: the benchmarks, off the product path. They use only
//! the library's public API and time release builds; nothing here is
//! asserted in a test.

mod plan;
mod robot;
mod sequence;
mod stiffness;
mod workers;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Subcommand};

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// STIFF on one problem: the complete structure, a sweep of subsets, a search's calls replayed.
    Stiffness(stiffness::BenchStiffnessArgs),
    /// FK, IK, collision checks, SAMPLEEXTRUSION and PLANMOTION on one structure.
    Robot(robot::BenchRobotArgs),
    /// Stiffness-only sequencing over a directory of problems (the paper's Fig. 7, left).
    Sequence(sequence::BenchSequenceArgs),
    /// The full planners with the robot over a directory of problems (Fig. 7 centre and right).
    Plan(plan::BenchPlanArgs),
    /// `plan --workers N` for several worker counts, in one run (ratios, hit rate, round trip).
    Workers(workers::BenchWorkersArgs),
}

pub fn run(command: BenchCommand) -> anyhow::Result<ExitCode> {
    match command {
        BenchCommand::Stiffness(a) => stiffness::run(a),
        BenchCommand::Robot(a) => robot::run(a),
        BenchCommand::Sequence(a) => sequence::run(a),
        BenchCommand::Plan(a) => plan::run(a),
        BenchCommand::Workers(a) => workers::run(a),
    }
}

pub(crate) fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[v.len() / 2]
}

/// The problems × trials of a benchmark suite.
#[derive(Args, Debug)]
pub struct SuiteArgs {
    /// Directory of problem files.
    #[arg(long, default_value = "../shared/problems/extrusion")]
    pub problems: PathBuf,
    /// Per-run timeout, seconds.
    #[arg(long, default_value_t = 60.0, value_parser = crate::cli::positive)]
    pub timeout: f64,
    /// Trials per cell (seeds 0..trials).
    #[arg(long, default_value_t = 1)]
    pub trials: u64,
    /// Skip problems whose file stem contains this (repeatable).
    #[arg(long)]
    pub skip: Vec<String>,
    /// Only problems whose file stem contains this (repeatable).
    #[arg(long)]
    pub only: Vec<String>,
}

impl SuiteArgs {
    /// The selected problem files, sorted.
    pub fn files(&self) -> anyhow::Result<Vec<PathBuf>> {
        let mut files: Vec<PathBuf> = std::fs::read_dir(&self.problems)
            .map_err(|e| anyhow::anyhow!("{}: cannot list problems: {e}", self.problems.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "json"))
            .filter(|p| {
                let stem = p.file_stem().unwrap().to_string_lossy().to_string();
                !self.skip.iter().any(|s| stem.contains(s.as_str()))
                    && (self.only.is_empty() || self.only.iter().any(|s| stem.contains(s.as_str())))
            })
            .collect();
        files.sort();
        Ok(files)
    }
}

/// One run of a benchmark cell, for the plots.
pub(crate) struct RunPoint {
    /// "regression / euclidean" (and the thread count when several).
    pub cell: String,
    pub elements: usize,
    pub solved: bool,
    pub seconds: f64,
}

/// Makes sure the results file `csv` can be written before a benchmark
/// runs for minutes: its folder is created, and one that cannot be is
/// reported now, naming it, rather than after the runs.
pub(crate) fn prepare_output(csv: &std::path::Path) -> anyhow::Result<()> {
    if let Some(dir) = csv.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| {
            anyhow::anyhow!("{}: cannot create the folder for --csv: {e}", dir.display())
        })?;
    }
    Ok(())
}

/// `CSV`'s path with its extension replaced by `_SUFFIX.svg`.
pub(crate) fn plot_path(csv: &std::path::Path, suffix: &str) -> PathBuf {
    let stem = csv.file_stem().unwrap_or_default().to_string_lossy();
    csv.with_file_name(format!("{stem}_{suffix}.svg"))
}

/// Writes the paper's two plots beside `csv`: success rate against time
/// per cell (Fig. 7) and the runtime of solved runs against structure size
/// (Fig. 8). Returns the files written, for a "plots: …" line.
pub(crate) fn write_run_plots(
    csv: &std::path::Path,
    what: &str,
    timeout_s: f64,
    runs: &[RunPoint],
) -> anyhow::Result<String> {
    use filament::render::plot::{success_curve, Plot, Series, Style};
    let mut cells: Vec<&str> = Vec::new();
    for r in runs {
        if !cells.contains(&r.cell.as_str()) {
            cells.push(&r.cell);
        }
    }
    fn of<'a>(runs: &'a [RunPoint], c: &'a str) -> impl Iterator<Item = &'a RunPoint> {
        runs.iter().filter(move |r| r.cell == c)
    }
    let success = Plot {
        title: format!("{what}: share of runs solved within a time (timeout {timeout_s} s)"),
        x_label: "time (s, log scale)".into(),
        y_label: "success rate".into(),
        log_x: true,
        log_y: false,
        y_range: Some((0.0, 1.0)),
        style: Style::Steps,
        x_ticks: None,
        series: cells
            .iter()
            .map(|c| Series {
                label: c.to_string(),
                points: success_curve(
                    of(runs, c)
                        .filter(|r| r.solved)
                        .map(|r| r.seconds)
                        .collect(),
                    of(runs, c).count(),
                    timeout_s,
                ),
            })
            .collect(),
        width_px: 900,
        height_px: 520,
    };
    let runtime = Plot {
        title: format!("{what}: runtime of solved runs against structure size"),
        x_label: "elements (log scale)".into(),
        y_label: "runtime (s, log scale)".into(),
        log_x: true,
        log_y: true,
        y_range: None,
        style: Style::Points,
        x_ticks: None,
        series: cells
            .iter()
            .map(|c| Series {
                label: c.to_string(),
                points: of(runs, c)
                    .filter(|r| r.solved)
                    .map(|r| (r.elements as f64, r.seconds.max(1e-3)))
                    .collect(),
            })
            .collect(),
        width_px: 900,
        height_px: 520,
    };
    let mut written = Vec::new();
    for (plot, suffix) in [(success, "success"), (runtime, "runtime")] {
        let path = plot_path(csv, suffix);
        super::write_file(&path, &plot.to_svg())?;
        written.push(path.display().to_string());
    }
    Ok(written.join(", "))
}
