use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, ValueEnum};

use filament::problem::generate::{cantilever, dome, lattice_tower};
use filament::problem::write_problem_file;

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Shape {
    Tower,
    Dome,
    Cantilever,
}

#[derive(Args, Debug)]
pub struct GenerateArgs {
    #[arg(value_enum)]
    shape: Shape,
    /// Storeys (tower), rings (dome) or segments (cantilever).
    #[arg(long, default_value_t = 6)]
    levels: usize,
    /// Dome: nodes per ring.
    #[arg(long, default_value_t = 10)]
    segments: usize,
    /// Tower width, dome radius or cantilever length, mm.
    #[arg(long, default_value_t = 60.0)]
    size_mm: f64,
    /// Tower storey height, mm.
    #[arg(long, default_value_t = 40.0)]
    storey_mm: f64,
    #[arg(long, short)]
    output: PathBuf,
}

pub fn run(a: GenerateArgs) -> anyhow::Result<ExitCode> {
    if !(a.size_mm > 0.0 && a.storey_mm > 0.0) {
        anyhow::bail!("--size-mm and --storey-mm must be positive");
    }
    let p = match a.shape {
        Shape::Tower => lattice_tower(a.levels, a.size_mm, a.storey_mm),
        Shape::Dome => dome(a.levels, a.segments, a.size_mm),
        Shape::Cantilever => cantilever(a.levels, a.size_mm),
    };
    write_problem_file(&p, &a.output)?;
    println!(
        "{}: {} nodes, {} elements → {}",
        p.name,
        p.nodes.len(),
        p.elements.len(),
        a.output.display()
    );
    Ok(ExitCode::SUCCESS)
}
