//! `filament render` (a structure, sequence or plan → SVG or PNG) and
//! `filament view` (a plan → one self-contained HTML viewer).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use serde_json::Value;

use filament::plan::{PlanFile, PLAN_FORMAT};
use filament::render::structure::format_mm;
use filament::render::{Colouring, Deformation, Drawing, View};
use filament::sequence_file::{SequenceEntry, SEQUENCE_FORMAT};
use filament::stiffness::{checker_for, DEFAULT_TOLERANCE_M};

use super::validate::{plan_problem, read_plan};
use super::{load_problem, LoadedProblem};

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// A problem (assembly_instances JSON), a sequence file or a plan file.
    input: PathBuf,
    /// The problem of a sequence or plan file (default: the plan's recorded
    /// path; required for a sequence file). Its SHA-256 must match.
    #[arg(long)]
    problem: Option<PathBuf>,
    /// Picture to write: `.svg` or `.png` (default: the input's stem + .svg).
    #[arg(long, short)]
    output: Option<PathBuf>,
    /// iso, front, side or top.
    #[arg(long, default_value = "iso", value_parser = parse_view)]
    view: View,
    /// Draw the partial structure after the first K bars of the order.
    #[arg(long)]
    step: Option<usize>,
    /// Colour bars by the displacement of the printed set under self-weight
    /// and mark the node that moves most.
    #[arg(long)]
    deformation: bool,
    /// With --deformation: draw the deformed shape, translations × F.
    #[arg(long, requires = "deformation", value_parser = super::non_negative)]
    exaggerate: Option<f64>,
    /// Stiffness tolerance (metres) shown with the deformation (default: the plan's, else 0.0015).
    #[arg(long, value_parser = super::positive)]
    tolerance: Option<f64>,
    #[arg(long, default_value_t = 1200)]
    width: u32,
    #[arg(long, default_value_t = 900)]
    height: u32,
    /// Bar stroke width in pixels (default: from the bar count).
    #[arg(long, value_parser = super::positive)]
    line_width: Option<f64>,
}

fn parse_view(text: &str) -> Result<View, String> {
    text.parse()
        .map_err(|_| format!("`{text}` is not a view (iso, front, side, top)"))
}

/// What the input file turned out to be.
struct Input {
    loaded: LoadedProblem,
    order: Option<Vec<SequenceEntry>>,
    /// "regression / euclidean, 12.3 s" for plans and sequences.
    how: Option<String>,
    tolerance_m: Option<f64>,
}

fn read_input(path: &Path, problem: Option<&Path>) -> anyhow::Result<Input> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).with_context(|| format!("{file}: cannot read"))?;
    let value: Value =
        serde_json::from_str(&text).with_context(|| format!("{file}: malformed JSON"))?;
    match value.get("format").and_then(Value::as_str) {
        Some(PLAN_FORMAT) => {
            let plan = read_plan(path)?;
            let loaded = plan_problem(&plan, &file, problem)?;
            Ok(Input {
                how: Some(plan_how(&plan)),
                tolerance_m: Some(plan.settings.tolerance_m),
                order: Some(plan.sequence),
                loaded,
            })
        }
        Some(SEQUENCE_FORMAT) => {
            let loaded = match (problem, value.pointer("/problem/path").and_then(Value::as_str)) {
                (Some(p), _) => load_problem(Some(p))?,
                (None, Some(p)) if Path::new(p).exists() => load_problem(Some(Path::new(p)))?,
                _ => anyhow::bail!("{file}: a sequence file does not say where its problem is; pass it with --problem"),
            };
            if let Some(h) = value.pointer("/problem/sha256").and_then(Value::as_str) {
                if h != loaded.reference.sha256 {
                    anyhow::bail!(
                        "{file}: field `problem.sha256`: the sequence is for a problem with SHA-256 {h}, not {}",
                        loaded.reference.sha256
                    );
                }
            }
            let seq = value
                .get("sequence")
                .ok_or_else(|| anyhow::anyhow!("{file}: field `sequence`: missing"))?;
            let order: Vec<SequenceEntry> =
                serde_json::from_value(seq.clone()).with_context(|| {
                    format!(
                        "{file}: field `sequence`: expected [{{\"element\", \"from\", \"to\"}}, …]"
                    )
                })?;
            let how = value.get("settings").map(|s| {
                format!(
                    "{} / {} (stiffness only)",
                    s.get("algorithm").and_then(Value::as_str).unwrap_or("?"),
                    s.get("heuristic").and_then(Value::as_str).unwrap_or("?")
                )
            });
            let tolerance_m = value
                .pointer("/settings/tolerance_m")
                .and_then(Value::as_f64);
            Ok(Input {
                loaded,
                order: Some(order),
                how,
                tolerance_m,
            })
        }
        Some(other) => anyhow::bail!(
            "{file}: field `format`: `{other}` is neither {PLAN_FORMAT} nor {SEQUENCE_FORMAT}"
        ),
        None => {
            if problem.is_some() {
                anyhow::bail!(
                    "{file}: is a problem file; --problem is for sequence and plan files"
                );
            }
            Ok(Input {
                loaded: load_problem(Some(path))?,
                order: None,
                how: None,
                tolerance_m: None,
            })
        }
    }
}

fn plan_how(plan: &PlanFile) -> String {
    format!(
        "{}, {:.1} s{}",
        plan.settings.planner_label(),
        plan.stats.seconds,
        if plan.complete { "" } else { ", partial plan" }
    )
}

pub fn render(a: RenderArgs) -> anyhow::Result<ExitCode> {
    let started = Instant::now();
    let input = read_input(&a.input, a.problem.as_deref())?;
    let problem = &input.loaded.problem;
    let m = problem.elements.len();
    if let Some(order) = &input.order {
        for (i, s) in order.iter().enumerate() {
            if s.element >= m {
                anyhow::bail!(
                    "{}: field `sequence[{i}]`: element {} is not in the problem ({m} elements)",
                    a.input.display(),
                    s.element
                );
            }
        }
    }
    let order: Option<Vec<usize>> = input
        .order
        .as_ref()
        .map(|o| o.iter().map(|s| s.element).collect());
    let steps = order.as_ref().map_or(m, Vec::len);
    if let Some(k) = a.step {
        if order.is_none() {
            anyhow::bail!("--step needs a print order: give a sequence or plan file");
        }
        if k > steps {
            anyhow::bail!("--step {k}: the order has only {steps} bars");
        }
    }
    let printed: Vec<usize> = match (&order, a.step) {
        (Some(o), Some(k)) => o[..k].to_vec(),
        (Some(o), None) => o.clone(),
        (None, _) => (0..m).collect(),
    };
    let k = printed.len();
    let at = match a.step {
        Some(_) => format!("after {k} of {m} bars"),
        None if k < m => format!("the {k} of {m} bars the order prints"),
        None => format!("all {m} bars"),
    };
    let view_name: &str = a.view.into();
    let (colouring, subtitle) = if a.deformation {
        let tolerance_m = a
            .tolerance
            .or(input.tolerance_m)
            .unwrap_or(DEFAULT_TOLERANCE_M);
        let mut checker = checker_for(problem, tolerance_m);
        let report = checker.check(&printed);
        let (Some(worst_m), Some(worst_node)) =
            (report.max_translation_m, report.max_translation_node)
        else {
            anyhow::bail!(
                "{}: no deformation to draw {at}: {}",
                a.input.display(),
                report.reason()
            );
        };
        let node_translation_m: Vec<[f64; 3]> = checker
            .displacements()
            .iter()
            .map(|u| [u[0], u[1], u[2]])
            .collect();
        let exaggeration = a.exaggerate.unwrap_or(0.0);
        let subtitle = format!(
            "{view_name} view · deflection under self-weight, {at} · max {} at node {worst_node}, tolerance {}{}{}",
            format_mm(worst_m),
            format_mm(tolerance_m),
            if report.stiff { "" } else { " · NOT STIFF" },
            if exaggeration > 0.0 { format!(" · shape ×{exaggeration}") } else { String::new() }
        );
        (
            Colouring::Deformation(Deformation {
                printed,
                node_translation_m,
                worst_node,
                worst_m,
                tolerance_m,
                exaggeration,
            }),
            subtitle,
        )
    } else {
        match order {
            Some(order) => (
                Colouring::PrintOrder { order, printed: k },
                format!("{view_name} view · bars by print order, {at}"),
            ),
            None => (
                Colouring::Plain,
                format!(
                    "{view_name} view · {}",
                    if problem.elements.iter().all(|e| e.layer_id.is_some())
                        && problem.elements.iter().map(|e| e.layer_id).min()
                            < problem.elements.iter().map(|e| e.layer_id).max()
                    {
                        "bars by layer (no print order given)"
                    } else {
                        "no print order given"
                    }
                ),
            ),
        }
    };
    let title = format!(
        "{} — {m} bars{}",
        problem.name,
        input.how.map(|h| format!(" · {h}")).unwrap_or_default()
    );
    // Thinner strokes for denser structures: about 2.5 px at 100 bars, 1.2 at 5000.
    let bar_width_px = a
        .line_width
        .unwrap_or_else(|| (6.0 / (m.max(1) as f64).powf(0.2)).clamp(0.8, 3.0));
    let drawing = Drawing {
        view: a.view,
        width_px: a.width,
        height_px: a.height,
        title,
        subtitle,
        colouring,
        bar_width_px,
    };
    let svg = drawing.to_svg(problem).ok_or_else(|| {
        anyhow::anyhow!(
            "--width {} --height {}: too small for a picture",
            a.width,
            a.height
        )
    })?;
    let output = a.output.clone().unwrap_or_else(|| {
        let stem = a
            .input
            .file_stem()
            .unwrap_or_default()
            .to_string_lossy()
            .to_string();
        PathBuf::from(format!("{}.svg", stem.trim_end_matches(".plan")))
    });
    let ext = output
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "svg" => super::write_file(&output, &svg)?,
        "png" => {
            let png = rasterise(&svg)?;
            std::fs::write(&output, png)
                .with_context(|| format!("{}: cannot write", output.display()))?;
        }
        _ => anyhow::bail!(
            "--output {}: the picture's name must end in .svg or .png",
            output.display()
        ),
    }
    eprintln!(
        "{}: {} → {} ({:.0} ms)",
        problem.name,
        drawing.subtitle,
        output.display(),
        started.elapsed().as_secs_f64() * 1e3
    );
    Ok(ExitCode::SUCCESS)
}

/// SVG → PNG with resvg, text set in the embedded DejaVu Sans (no system
/// fonts or libraries needed).
pub fn rasterise(svg: &str) -> anyhow::Result<Vec<u8>> {
    let mut options = resvg::usvg::Options::default();
    let fonts = options.fontdb_mut();
    fonts.load_font_data(dejavu::sans::regular().to_vec());
    fonts.load_font_data(dejavu::sans::bold().to_vec());
    fonts.set_sans_serif_family("DejaVu Sans");
    let tree = resvg::usvg::Tree::from_str(svg, &options).context("drawing an SVG we wrote")?;
    let size = tree.size().to_int_size();
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| anyhow::anyhow!("a picture of {}×{} pixels", size.width(), size.height()))?;
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::default(),
        &mut pixmap.as_mut(),
    );
    pixmap.encode_png().context("encoding the PNG")
}

#[derive(Args, Debug)]
pub struct ViewArgs {
    plan: PathBuf,
    /// The problem (default: the plan's recorded path). Its SHA-256 must match.
    #[arg(long)]
    problem: Option<PathBuf>,
    /// Draw this robot (default: the one the plan records, or the embedded robot).
    #[arg(long)]
    robot: Option<PathBuf>,
    #[arg(long, requires = "robot")]
    srdf: Option<PathBuf>,
    /// HTML file to write (default: the plan's stem + .html).
    #[arg(long, short)]
    output: Option<PathBuf>,
}

pub fn view(a: ViewArgs) -> anyhow::Result<ExitCode> {
    let started = Instant::now();
    let file = a.plan.display().to_string();
    let plan = read_plan(&a.plan)?;
    let loaded = plan_problem(&plan, &file, a.problem.as_deref())?;
    let (robot, same) =
        super::export::plan_robot(&plan, &file, a.robot.as_deref(), a.srdf.as_deref())?;
    if !same {
        eprintln!(
            "note: drawing {}, another model than the plan was made with (its SHA-256 differs from `robot.urdf_sha256`)",
            robot.source.display()
        );
    }
    let subtitle = format!(
        "{} · robot {} · {} motions",
        plan_how(&plan),
        robot.name,
        plan.motions.len()
    );
    let html = filament::view::viewer_html(&plan, &loaded.problem, &robot, &subtitle)
        .map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
    let output = a.output.clone().unwrap_or_else(|| {
        let stem = a
            .plan
            .file_stem()
            .unwrap_or_default()
            .to_string_lossy()
            .to_string();
        PathBuf::from(format!("{}.html", stem.trim_end_matches(".plan")))
    });
    super::write_file(&output, &html)?;
    eprintln!(
        "{}: viewer → {} ({:.0} KB, {:.0} ms); open it in a browser, or {}#step=K for the moment after bar K",
        loaded.problem.name,
        output.display(),
        html.len() as f64 / 1e3,
        started.elapsed().as_secs_f64() * 1e3,
        output.display()
    );
    Ok(ExitCode::SUCCESS)
}
