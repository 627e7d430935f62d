//! The frame model: nodes, ground supports, elements and material, in SI
//! units (metres, kN, radians), plus the assembly_instances JSON reader and
//! writer, input validation and generators of parametric structures.

mod error;
pub mod generate;
mod printed_nodes;
mod printed_set;
mod reader;
mod source;
pub mod validate;
mod writer;

pub use error::ProblemError;
pub use printed_nodes::PrintedNodes;
pub use printed_set::PrintedSet;
pub use reader::{read_problem_file, read_problem_str};
pub use source::{load_problem, sha256_hex, LoadedProblem, ProblemRef};
pub use validate::validate_structure;
pub use writer::{problem_to_json, write_problem_file};

/// One node of the frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    /// The point exactly as the file gives it, in the file's unit converted
    /// to millimetres (kept so that writing reproduces the file).
    pub point_mm: [f64; 3],
    /// World position in metres: `point_mm` × 1e-3 offset by the base frame
    /// origin, lifted so that the lowest node is at z = 0.
    pub position_m: [f64; 3],
    /// `is_grounded == 1` in the file: a support.
    pub is_grounded: bool,
    /// Which of (u_x, u_y, u_z, θ_x, θ_y, θ_z) are fixed. All six for a
    /// grounded node whose file has no (or an empty) `fixities` array.
    pub fixities: [bool; 6],
}

/// One element (bar) between two nodes; local x runs from `nodes[0]` to `nodes[1]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Element {
    pub nodes: [usize; 2],
    pub layer_id: Option<i64>,
}

/// Material and cross-section, converted to SI (kN, m).
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    /// Young's modulus E in kN/m² (file: kN/cm²).
    pub youngs_modulus_kn_m2: f64,
    /// Shear modulus G in kN/m² (file: kN/cm²).
    pub shear_modulus_kn_m2: f64,
    /// Weight density in kN/m³ (already a weight: not multiplied by g).
    pub density_kn_m3: f64,
    /// Cross-section area in m² (file: cm²).
    pub area_m2: f64,
    /// Torsion constant J in m⁴ (file: cm⁴).
    pub jx_m4: f64,
    /// Second moments of area in m⁴ (file: cm⁴).
    pub iy_m4: f64,
    pub iz_m4: f64,
    /// Kept for writing back; not used by the stiffness model (G is given).
    pub poisson_ratio: Option<f64>,
    pub tensile_yield_stress_kn_cm2: Option<f64>,
}

impl Material {
    /// PLA rod of radius 1.5 mm, the catalogue's material (makeitfrom.com figures).
    pub fn pla_rod() -> Self {
        let r_cm: f64 = 0.15;
        let pi = std::f64::consts::PI;
        Material {
            name: "PLA".into(),
            youngs_modulus_kn_m2: 350.0 * 1e4,
            shear_modulus_kn_m2: 240.0 * 1e4,
            density_kn_m3: 12.2582,
            area_m2: pi * r_cm * r_cm * 1e-4,
            jx_m4: 0.5 * pi * r_cm.powi(4) * 1e-8,
            iy_m4: 0.25 * pi * r_cm.powi(4) * 1e-8,
            iz_m4: 0.25 * pi * r_cm.powi(4) * 1e-8,
            poisson_ratio: Some(-0.27083),
            tensile_yield_stress_kn_cm2: Some(3.6),
        }
    }
}

/// A frame structure to be extruded.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    /// Model name (file's `model_name`, else the file stem).
    pub name: String,
    pub nodes: Vec<Node>,
    pub elements: Vec<Element>,
    pub material: Material,
    /// `base_frame_in_rob_base.Origin` in millimetres.
    pub base_origin_mm: [f64; 3],
}

impl Problem {
    /// Builds a problem from file-unit points (mm), computing world positions.
    pub fn from_parts(
        name: String,
        points_mm: Vec<([f64; 3], bool, [bool; 6])>,
        elements: Vec<Element>,
        material: Material,
        base_origin_mm: [f64; 3],
    ) -> Self {
        let nodes = place_nodes(&points_mm, base_origin_mm);
        Problem {
            name,
            nodes,
            elements,
            material,
            base_origin_mm,
        }
    }

    pub fn element_count(&self) -> usize {
        self.elements.len()
    }

    /// Ends of element `e` in metres.
    pub fn element_points(&self, e: usize) -> ([f64; 3], [f64; 3]) {
        let [a, b] = self.elements[e].nodes;
        (self.nodes[a].position_m, self.nodes[b].position_m)
    }

    /// Length of element `e` in metres.
    pub fn element_length_m(&self, e: usize) -> f64 {
        let (p, q) = self.element_points(e);
        dist(p, q)
    }

    /// Ground nodes (supports).
    pub fn ground_nodes(&self) -> impl Iterator<Item = usize> + '_ {
        self.nodes
            .iter()
            .enumerate()
            .filter(|(_, n)| n.is_grounded)
            .map(|(i, _)| i)
    }
}

/// Euclidean distance between two points.
pub fn dist(p: [f64; 3], q: [f64; 3]) -> f64 {
    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
}

/// DESIGN.md placement: mm × 1e-3, offset by the base origin, lift min z to 0.
fn place_nodes(points_mm: &[([f64; 3], bool, [bool; 6])], base_origin_mm: [f64; 3]) -> Vec<Node> {
    let mut nodes: Vec<Node> = points_mm
        .iter()
        .map(|(p, g, f)| Node {
            point_mm: *p,
            position_m: [
                (p[0] + base_origin_mm[0]) * 1e-3,
                (p[1] + base_origin_mm[1]) * 1e-3,
                (p[2] + base_origin_mm[2]) * 1e-3,
            ],
            is_grounded: *g,
            fixities: *f,
        })
        .collect();
    let min_z = nodes
        .iter()
        .map(|n| n.position_m[2])
        .fold(f64::INFINITY, f64::min);
    if min_z.is_finite() {
        for n in &mut nodes {
            n.position_m[2] -= min_z;
        }
    }
    nodes
}

/// An element and the direction it is extruded in: from `from` to `to`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct DirectedElement {
    pub element: usize,
    pub from: usize,
    pub to: usize,
}
