//! Writer for the assembly_instances JSON format. Writes the points in
//! millimetres as read, so read → write → read is the identity.

use std::path::Path;

use serde_json::{json, Value};

use super::{Problem, ProblemError};

/// The problem as assembly_instances JSON.
pub fn problem_to_json(p: &Problem) -> Value {
    let m = &p.material;
    let mut material = json!({
        "material_name": m.name,
        "youngs_modulus": m.youngs_modulus_kn_m2 * 1e-4,
        "youngs_modulus_unit": "kN/cm2",
        "shear_modulus": m.shear_modulus_kn_m2 * 1e-4,
        "shear_modulus_unit": "kN/cm2",
        "density": m.density_kn_m3,
        "density_unit": "kN/m3",
        "cross_sec_area": m.area_m2 * 1e4,
        "cross_sec_area_unit": "centimeter^2",
        "Jx": m.jx_m4 * 1e8,
        "Jx_unit": "centimeter^4",
        "Iy": m.iy_m4 * 1e8,
        "Iy_unit": "centimeter^4",
        "Iz": m.iz_m4 * 1e8,
        "Iz_unit": "centimeter^4",
    });
    if let Some(nu) = m.poisson_ratio {
        material["poisson_ratio"] = json!(nu);
    }
    if let Some(s) = m.tensile_yield_stress_kn_cm2 {
        material["tensile_yeild_stress"] = json!(s);
        material["tensile_yeild_stress_unit"] = json!("kN/cm2");
    }
    let nodes: Vec<Value> = p
        .nodes
        .iter()
        .enumerate()
        .map(|(i, n)| {
            json!({
                "point": {"X": n.point_mm[0], "Y": n.point_mm[1], "Z": n.point_mm[2]},
                "node_id": i,
                "is_grounded": n.is_grounded as u8,
                "fixities": n.fixities.iter().map(|&f| f as u8).collect::<Vec<_>>(),
            })
        })
        .collect();
    let elements: Vec<Value> = p
        .elements
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let mut v = json!({"end_node_ids": e.nodes, "element_id": i});
            if let Some(l) = e.layer_id {
                v["layer_id"] = json!(l);
            }
            v
        })
        .collect();
    let o = p.base_origin_mm;
    json!({
        "assembly_type": "extrusion",
        "model_type": "3D_frame",
        "model_name": p.name,
        "unit": "millimeter",
        "dimension": 3,
        "base_frame_in_rob_base": {
            "Origin": {"X": o[0], "Y": o[1], "Z": o[2]},
            "XAxis": {"X": 1.0, "Y": 0.0, "Z": 0.0},
            "YAxis": {"X": 0.0, "Y": 1.0, "Z": 0.0},
            "ZAxis": {"X": 0.0, "Y": 0.0, "Z": 1.0},
            "Normal": {"X": 0.0, "Y": 0.0, "Z": 1.0},
            "IsValid": true
        },
        "uniform_cross_section": true,
        "uniform_material_properties": true,
        "material_properties": material,
        "node_num": p.nodes.len(),
        "element_num": p.elements.len(),
        "node_list": nodes,
        "element_list": elements,
    })
}

/// Writes the problem to `path` as pretty JSON.
pub fn write_problem_file(p: &Problem, path: &Path) -> Result<(), ProblemError> {
    let text = serde_json::to_string_pretty(&problem_to_json(p)).expect("JSON values serialise");
    std::fs::write(path, text).map_err(|source| ProblemError::Io {
        file: path.to_path_buf(),
        source,
    })
}
