//! Reader for the assembly_instances JSON format (`assembly_type: extrusion`,
//! `model_type: 3D_frame`). Walks the JSON by hand so that every error names
//! the exact field (`node_list[3].point.X`) and never panics.

use std::path::Path;

use serde_json::{Map, Value};

use super::{validate_structure, Element, Material, Problem, ProblemError};

/// A node as read: point in millimetres, grounded, fixed DOFs.
type NodePoint = ([f64; 3], bool, [bool; 6]);

/// Reads and validates a problem file.
pub fn read_problem_file(path: &Path) -> Result<Problem, ProblemError> {
    let text = std::fs::read_to_string(path).map_err(|source| ProblemError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    read_problem_str(&text, path)
}

/// Parses and validates problem JSON; `file` is used in messages and for the default name.
pub fn read_problem_str(text: &str, file: &Path) -> Result<Problem, ProblemError> {
    let root: Value = serde_json::from_str(text).map_err(|e| ProblemError::Json {
        file: file.to_path_buf(),
        line: e.line(),
        column: e.column(),
        reason: e.to_string(),
    })?;
    let r = Walker { file };
    let obj = r.object(&root, "(top level)")?;

    let (unit_scale_mm, base_origin_mm) = read_frame(&r, obj)?;
    let material = read_material(&r, r.required(obj, "material_properties", "")?)?;
    let node_list = r.array(r.required(obj, "node_list", "")?, "node_list")?;
    let mut points = Vec::with_capacity(node_list.len());
    let mut ids = Vec::with_capacity(node_list.len());
    for (i, n) in node_list.iter().enumerate() {
        let (id, point) = read_node(&r, n, i, unit_scale_mm)?;
        ids.push(id);
        points.push(point);
    }
    let elements = read_elements(&r, obj, &ids)?;
    let name = obj
        .get("model_name")
        .and_then(|v| v.as_str())
        .map(str::to_owned)
        .unwrap_or_else(|| {
            file.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "problem".into())
        });
    let problem = Problem::from_parts(name, points, elements, material, base_origin_mm);
    validate_structure(&problem, file)?;
    Ok(problem)
}

/// The model's kind and the frame its points are in: the length unit (as
/// millimetres per unit) and the base frame's origin, millimetres.
fn read_frame(r: &Walker, obj: &Map<String, Value>) -> Result<(f64, [f64; 3]), ProblemError> {
    if let Some(t) = obj.get("model_type") {
        let t = r.string(t, "model_type")?;
        if t != "3D_frame" && t != "spatial_frame" {
            return Err(r.err(
                "model_type",
                format!("`{t}` is not supported (only `3D_frame` or `spatial_frame`)"),
            ));
        }
    }
    if let Some(d) = obj.get("dimension") {
        let d = r.number(d, "dimension")?;
        if d != 3.0 {
            return Err(r.err("dimension", format!("{d} is not supported (only 3)")));
        }
    }
    let unit_scale_mm = match obj.get("unit") {
        None => 1.0,
        Some(u) => match r.string(u, "unit")? {
            "millimeter" | "millimeters" | "mm" => 1.0,
            "centimeter" | "centimeters" | "cm" => 10.0,
            "meter" | "meters" | "m" => 1000.0,
            other => {
                return Err(r.err(
                    "unit",
                    format!("unknown length unit `{other}` (millimeter, centimeter or meter)"),
                ))
            }
        },
    };
    let base_origin_mm = match obj.get("base_frame_in_rob_base") {
        None => [0.0; 3],
        Some(b) => {
            let b = r.object(b, "base_frame_in_rob_base")?;
            let o = r.required(b, "Origin", "base_frame_in_rob_base")?;
            r.xyz(o, "base_frame_in_rob_base.Origin")?
                .map(|v| v * unit_scale_mm)
        }
    };
    if let Some(u) = obj.get("uniform_material_properties") {
        if !r.boolean(u, "uniform_material_properties")? {
            return Err(r.err(
                "uniform_material_properties",
                "per-element materials are not supported (must be true)",
            ));
        }
    }
    Ok((unit_scale_mm, base_origin_mm))
}

/// Node `i` of `node_list`: its node_id and (point in millimetres, grounded, fixities).
fn read_node(
    r: &Walker,
    n: &Value,
    i: usize,
    unit_scale_mm: f64,
) -> Result<(i64, NodePoint), ProblemError> {
    let path = format!("node_list[{i}]");
    let n = r.object(n, &path)?;
    let p = r.xyz(r.required(n, "point", &path)?, &format!("{path}.point"))?;
    let grounded = match r.required(n, "is_grounded", &path)? {
        Value::Bool(b) => *b,
        v => {
            let g = r.number(v, &format!("{path}.is_grounded"))?;
            if g != 0.0 && g != 1.0 {
                return Err(r.err(
                    format!("{path}.is_grounded"),
                    format!("must be 0 or 1, found {g}"),
                ));
            }
            g == 1.0
        }
    };
    let mut fix = [grounded; 6];
    if let Some(f) = n.get("fixities") {
        if !f.is_null() {
            let fpath = format!("{path}.fixities");
            let f = r.array(f, &fpath)?;
            if !f.is_empty() {
                if f.len() != 6 {
                    return Err(r.err(
                        &fpath,
                        format!(
                            "expected 6 entries (u_x u_y u_z θ_x θ_y θ_z), found {}",
                            f.len()
                        ),
                    ));
                }
                for (k, v) in f.iter().enumerate() {
                    let x = r.number(v, &format!("{fpath}[{k}]"))?;
                    if x != 0.0 && x != 1.0 {
                        return Err(r.err(
                            format!("{fpath}[{k}]"),
                            format!("must be 0 or 1, found {x}"),
                        ));
                    }
                    fix[k] = grounded && x == 1.0;
                }
            }
        }
    }
    if grounded && !fix.iter().any(|&b| b) {
        return Err(r.err(
            format!("{path}.fixities"),
            "a grounded node must fix at least one degree of freedom",
        ));
    }
    let id = match n.get("node_id") {
        None | Some(Value::Null) => i as i64,
        Some(v) => r.integer(v, &format!("{path}.node_id"))?,
    };
    Ok((id, (p.map(|v| v * unit_scale_mm), grounded, fix)))
}

/// `element_list`, with end nodes as positions in `node_list` (whose
/// node_ids are `ids`).
fn read_elements(
    r: &Walker,
    obj: &Map<String, Value>,
    ids: &[i64],
) -> Result<Vec<Element>, ProblemError> {
    // end_node_ids name node_id values; in the catalogue node_id == position.
    let mut id_to_index = std::collections::HashMap::with_capacity(ids.len());
    for (i, id) in ids.iter().enumerate() {
        if id_to_index.insert(*id, i).is_some() {
            return Err(r.err(
                format!("node_list[{i}].node_id"),
                format!("node_id {id} is used twice"),
            ));
        }
    }

    let element_list = r.array(r.required(obj, "element_list", "")?, "element_list")?;
    let mut elements = Vec::with_capacity(element_list.len());
    for (i, e) in element_list.iter().enumerate() {
        let path = format!("element_list[{i}]");
        let e = r.object(e, &path)?;
        let ends_path = format!("{path}.end_node_ids");
        let ends = r.array(r.required(e, "end_node_ids", &path)?, &ends_path)?;
        if ends.len() != 2 {
            return Err(r.err(
                &ends_path,
                format!("expected 2 node ids, found {}", ends.len()),
            ));
        }
        let mut nodes = [0usize; 2];
        for k in 0..2 {
            let id = r.integer(&ends[k], &format!("{ends_path}[{k}]"))?;
            nodes[k] = *id_to_index.get(&id).ok_or_else(|| {
                r.err(
                    format!("{ends_path}[{k}]"),
                    format!(
                        "node {id} does not exist ({} nodes in node_list)",
                        ids.len()
                    ),
                )
            })?;
        }
        let layer_id = match e.get("layer_id") {
            None | Some(Value::Null) => None,
            Some(v) => Some(r.integer(v, &format!("{path}.layer_id"))?),
        };
        elements.push(Element { nodes, layer_id });
    }

    Ok(elements)
}

fn read_material(r: &Walker, v: &Value) -> Result<Material, ProblemError> {
    let m = r.object(v, "material_properties")?;
    // (key, unit the file must state if it states one, factor to SI)
    let get = |key: &str, unit: &str, factor: f64| -> Result<f64, ProblemError> {
        let path = format!("material_properties.{key}");
        let x = r.number(r.required(m, key, "material_properties")?, &path)?;
        if !(x > 0.0) || !x.is_finite() {
            return Err(r.err(&path, format!("must be a positive number, found {x}")));
        }
        let unit_key = format!("{key}_unit");
        if let Some(u) = m.get(&unit_key) {
            let u = r.string(u, &format!("material_properties.{unit_key}"))?;
            let norm = |s: &str| {
                s.replace(' ', "")
                    .to_lowercase()
                    .replace("centimeter", "cm")
                    .replace("^", "")
            };
            if norm(u) != norm(unit) {
                return Err(r.err(
                    format!("material_properties.{unit_key}"),
                    format!("unit `{u}` is not supported (expected `{unit}`)"),
                ));
            }
        }
        Ok(x * factor)
    };
    Ok(Material {
        name: m
            .get("material_name")
            .and_then(|v| v.as_str())
            .unwrap_or("unnamed")
            .to_owned(),
        youngs_modulus_kn_m2: get("youngs_modulus", "kN/cm2", 1e4)?,
        shear_modulus_kn_m2: get("shear_modulus", "kN/cm2", 1e4)?,
        density_kn_m3: get("density", "kN/m3", 1.0)?,
        area_m2: get("cross_sec_area", "cm2", 1e-4)?,
        jx_m4: get("Jx", "cm4", 1e-8)?,
        iy_m4: get("Iy", "cm4", 1e-8)?,
        iz_m4: get("Iz", "cm4", 1e-8)?,
        poisson_ratio: m.get("poisson_ratio").and_then(Value::as_f64),
        tensile_yield_stress_kn_cm2: m.get("tensile_yeild_stress").and_then(Value::as_f64),
    })
}

/// Typed access to JSON values with field paths in every error.
struct Walker<'a> {
    file: &'a Path,
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

impl<'a> Walker<'a> {
    fn err(&self, field: impl AsRef<str>, reason: impl Into<String>) -> ProblemError {
        ProblemError::field(self.file, field.as_ref(), reason)
    }
    fn object<'v>(&self, v: &'v Value, path: &str) -> Result<&'v Map<String, Value>, ProblemError> {
        v.as_object()
            .ok_or_else(|| self.err(path, format!("expected an object, found {}", kind(v))))
    }
    fn array<'v>(&self, v: &'v Value, path: &str) -> Result<&'v Vec<Value>, ProblemError> {
        v.as_array()
            .ok_or_else(|| self.err(path, format!("expected an array, found {}", kind(v))))
    }
    fn string<'v>(&self, v: &'v Value, path: &str) -> Result<&'v str, ProblemError> {
        v.as_str()
            .ok_or_else(|| self.err(path, format!("expected a string, found {}", kind(v))))
    }
    fn boolean(&self, v: &Value, path: &str) -> Result<bool, ProblemError> {
        v.as_bool()
            .ok_or_else(|| self.err(path, format!("expected true or false, found {}", kind(v))))
    }
    fn number(&self, v: &Value, path: &str) -> Result<f64, ProblemError> {
        let x = v
            .as_f64()
            .ok_or_else(|| self.err(path, format!("expected a number, found {}", kind(v))))?;
        if !x.is_finite() {
            return Err(self.err(path, "not a finite number"));
        }
        Ok(x)
    }
    fn integer(&self, v: &Value, path: &str) -> Result<i64, ProblemError> {
        match v.as_i64() {
            Some(i) => Ok(i),
            None => {
                let x = self.number(v, path)?;
                if x.fract() == 0.0 && x.abs() < 9.0e15 {
                    Ok(x as i64)
                } else {
                    Err(self.err(path, format!("expected an integer, found {x}")))
                }
            }
        }
    }
    fn required<'v>(
        &self,
        obj: &'v Map<String, Value>,
        key: &str,
        parent: &str,
    ) -> Result<&'v Value, ProblemError> {
        let path = if parent.is_empty() {
            key.to_owned()
        } else {
            format!("{parent}.{key}")
        };
        obj.get(key).ok_or_else(|| self.err(path, "missing"))
    }
    fn xyz(&self, v: &Value, path: &str) -> Result<[f64; 3], ProblemError> {
        let o = self.object(v, path)?;
        let mut p = [0.0; 3];
        for (k, key) in ["X", "Y", "Z"].iter().enumerate() {
            p[k] = self.number(self.required(o, key, path)?, &format!("{path}.{key}"))?;
        }
        Ok(p)
    }
}
