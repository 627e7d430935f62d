use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;
use serde_json::json;

use filament::stiffness::{checker_for, DEFAULT_TOLERANCE_M};

use super::{load_problem, parse_indices};

#[derive(Args, Debug)]
pub struct StiffnessArgs {
    /// Problem file (assembly_instances JSON).
    problem: PathBuf,
    /// Printed elements: indices into element_list, e.g. 3,5,8 (default: all).
    #[arg(long, conflicts_with = "elements_file")]
    elements: Option<String>,
    /// File with element indices separated by commas, spaces or newlines.
    #[arg(long)]
    elements_file: Option<PathBuf>,
    /// Max nodal translation in metres.
    #[arg(long, default_value_t = DEFAULT_TOLERANCE_M, value_parser = super::positive)]
    tolerance: f64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

pub fn run(a: StiffnessArgs) -> anyhow::Result<ExitCode> {
    let loaded = load_problem(Some(&a.problem))?;
    let p = &loaded.problem;
    let m = p.elements.len();
    let elements = match (&a.elements, &a.elements_file) {
        (Some(list), _) => parse_indices(list, "--elements", m)?,
        (None, Some(f)) => {
            let text = std::fs::read_to_string(f)
                .with_context(|| format!("{}: cannot read", f.display()))?;
            parse_indices(&text, &f.display().to_string(), m)?
        }
        (None, None) => (0..m).collect(),
    };
    let mut checker = checker_for(p, a.tolerance);
    let r = checker.check(&elements);
    if a.json {
        let v = json!({
            "stiff": r.stiff,
            "max_translation_m": r.max_translation_m,
            "max_translation_node": r.max_translation_node,
            "max_rotation_rad": r.max_rotation_rad,
            "elements": r.elements,
            "tolerance_m": r.tolerance_m,
            "reason": r.reason(),
        });
        println!("{v}");
    } else {
        println!("{}: {} of {} elements", p.name, r.elements, m);
        match (r.max_translation_m, r.max_translation_node) {
            (Some(t), Some(n)) => println!("max translation {:.6} mm at node {n}", t * 1e3),
            _ => {}
        }
        if let Some(rot) = r.max_rotation_rad {
            println!("max rotation {rot:.6e} rad");
        }
        println!(
            "{} ({})",
            if r.stiff { "STIFF" } else { "NOT STIFF" },
            r.reason()
        );
    }
    Ok(ExitCode::SUCCESS)
}
