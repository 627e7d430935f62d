//! `filament robot …`: fit a primitive envelope around a mesh robot, and
//! check that one description encloses another.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Subcommand};

use filament::geometry::{check_enclosure, envelope_robot, EnclosureReport, EnvelopeSettings};
use filament::robot::Robot;

use super::{write_file, EXIT_NO_RESULT};

#[derive(Subcommand, Debug)]
pub enum RobotCommand {
    /// Write a URDF (and its K-DOP bodies as STL files) whose shapes enclose every collision mesh of REFERENCE.
    Envelope(EnvelopeArgs),
    /// Check that MODEL (default: the embedded robot) encloses every collision vertex of REFERENCE.
    Encloses(EnclosesArgs),
}

#[derive(Args, Debug)]
pub struct EnvelopeArgs {
    /// The mesh robot URDF to enclose.
    reference: PathBuf,
    #[arg(long)]
    srdf: Option<PathBuf>,
    /// Every body is grown by this beyond the mesh hull (millimetres, ≥ 0).
    #[arg(long, default_value_t = EnvelopeSettings::default().margin_m * 1e3, allow_hyphen_values = true)]
    margin_mm: f64,
    /// At most this many bodies per mesh (≥ 1).
    #[arg(long, default_value_t = EnvelopeSettings::default().max_bodies_per_mesh)]
    max_bodies: usize,
    /// Output URDF; the K-DOP bodies go beside it under `meshes/` (standard
    /// output only for an envelope without them).
    #[arg(long, short)]
    out: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct EnclosesArgs {
    /// The reference robot URDF (e.g. the mesh model of the real robot).
    reference: PathBuf,
    /// The model that must enclose it (default: the embedded robot).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Vertices of the nozzle link within this distance of the TCP need not be enclosed (millimetres, ≥ 0).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    exempt_tip_mm: f64,
    #[arg(long)]
    json: bool,
}

pub fn run(command: RobotCommand) -> anyhow::Result<ExitCode> {
    match command {
        RobotCommand::Envelope(a) => envelope(a),
        RobotCommand::Encloses(a) => encloses(a),
    }
}

fn envelope(a: EnvelopeArgs) -> anyhow::Result<ExitCode> {
    if !(a.margin_mm >= 0.0 && a.margin_mm.is_finite()) {
        anyhow::bail!("--margin-mm: must be a number ≥ 0, got {}", a.margin_mm);
    }
    if a.max_bodies == 0 {
        anyhow::bail!("--max-bodies: must be at least 1");
    }
    let reference = Robot::from_urdf_file(&a.reference, a.srdf.as_deref())?;
    let settings = EnvelopeSettings {
        margin_m: a.margin_mm * 1e-3,
        max_bodies_per_mesh: a.max_bodies,
        ..EnvelopeSettings::default()
    };
    let model = envelope_robot(&reference, &settings)?;
    let report = check_enclosure(&model, &reference, 0.0);
    let header = format!(
        "  Written by `filament robot envelope` from {} : every collision mesh's\n  convex hull, cut into slabs, each slab enclosed by a K-DOP (meshes/*.stl: planes\n  of fixed directions and of the slab's own largest faces, pushed out to the\n  hull) or a box or cylinder, grown\n  by {} mm. Kinematics as in the reference. All lengths in metres, angles in\n  radians. Smallest margin of a reference vertex inside it: {:.3} mm.",
        a.reference.display(),
        a.margin_mm,
        report.min_margin_m() * 1e3
    );
    let text = model.to_urdf_string(&header);
    let files = model
        .hull_stl_files()
        .ok_or_else(|| anyhow::anyhow!("an envelope body spans no volume"))?;
    match &a.out {
        Some(p) => {
            write_file(p, &text)?;
            let dir = p.parent().unwrap_or(std::path::Path::new("."));
            for (name, bytes) in &files {
                let path = dir.join(name);
                if let Some(parent) = path.parent() {
                    std::fs::create_dir_all(parent)
                        .with_context(|| format!("{}: cannot create", parent.display()))?;
                }
                std::fs::write(&path, bytes)
                    .with_context(|| format!("{}: cannot write", path.display()))?;
            }
        }
        None if files.is_empty() => print!("{text}"),
        None => anyhow::bail!(
            "--out: the envelope has {} K-DOP bodies, written as STL files beside the URDF; give the URDF's path",
            files.len()
        ),
    }
    let bodies: usize = model.links.iter().map(|l| l.collision.len()).sum();
    eprintln!(
        "{bodies} bodies; smallest margin {:.3} mm",
        report.min_margin_m() * 1e3
    );
    Ok(ExitCode::SUCCESS)
}

fn encloses(a: EnclosesArgs) -> anyhow::Result<ExitCode> {
    if !(a.exempt_tip_mm >= 0.0 && a.exempt_tip_mm.is_finite()) {
        anyhow::bail!(
            "--exempt-tip-mm: must be a number ≥ 0, got {}",
            a.exempt_tip_mm
        );
    }
    let reference = Robot::from_urdf_file(&a.reference, None)?;
    let model = match &a.model {
        Some(p) => Robot::from_urdf_file(p, None)?,
        None => Robot::default_robot()?,
    };
    let report = check_enclosure(&model, &reference, a.exempt_tip_mm * 1e-3);
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_report(&report, &model, &reference);
    }
    Ok(if report.holds() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(EXIT_NO_RESULT)
    })
}

fn print_report(r: &EnclosureReport, model: &Robot, reference: &Robot) {
    println!(
        "{:<34} {:>8} {:>7} {:>12}  worst vertex (link frame, mm)",
        "link", "vertices", "exempt", "margin mm"
    );
    for l in &r.links {
        let v = l.worst_vertex_m.map(|c| c * 1e3);
        println!(
            "{:<34} {:>8} {:>7} {:>12.3}  ({:.2}, {:.2}, {:.2}) of {}",
            l.link,
            l.vertices,
            l.exempt,
            l.min_margin_m * 1e3,
            v[0],
            v[1],
            v[2],
            l.worst_shape
        );
    }
    for m in &r.missing_links {
        println!("{m:<34} has collision shapes in the reference but none in the model");
    }
    if r.holds() {
        println!(
            "{} encloses {}: smallest margin {:.3} mm",
            model.source.display(),
            reference.source.display(),
            r.min_margin_m() * 1e3
        );
    } else {
        println!(
            "NOT ENCLOSED: {} leaves reference vertices of {} outside (margin < 0 above)",
            model.source.display(),
            reference.source.display()
        );
    }
}
