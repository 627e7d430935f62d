//! The reader: every kind of bad input gives an error naming the file,
//! the field and the reason (never a panic); good input round-trips.

use std::path::Path;

use filament::problem::generate::{dome, lattice_tower};
use filament::problem::{problem_to_json, read_problem_file, read_problem_str, ProblemError};
use serde_json::{json, Value};

fn small() -> Value {
    problem_to_json(&lattice_tower(2, 60.0, 40.0))
}

fn read(v: &Value) -> Result<filament::Problem, ProblemError> {
    read_problem_str(&v.to_string(), Path::new("bad.json"))
}

fn err(v: &Value) -> String {
    let e = read(v).expect_err("must be rejected");
    let s = e.to_string();
    assert!(s.starts_with("bad.json"), "names the file: {s}");
    s
}

#[test]
fn malformed_json_names_line_and_column() {
    let e = read_problem_str("{\"node_list\": [1, 2,,]}", Path::new("bad.json")).unwrap_err();
    let s = e.to_string();
    assert!(
        s.contains("bad.json") && s.contains("malformed JSON at line 1"),
        "{s}"
    );
}

#[test]
fn missing_and_wrong_typed_fields_name_the_field() {
    let mut v = small();
    v.as_object_mut().unwrap().remove("element_list");
    assert!(err(&v).contains("`element_list`: missing"));

    let mut v = small();
    v["node_list"][3]["point"]["X"] = json!("12");
    let s = err(&v);
    assert!(
        s.contains("`node_list[3].point.X`") && s.contains("expected a number, found a string"),
        "{s}"
    );

    let mut v = small();
    v["node_list"][1]
        .as_object_mut()
        .unwrap()
        .remove("is_grounded");
    assert!(err(&v).contains("`node_list[1].is_grounded`: missing"));

    let mut v = small();
    v["element_list"][2]["end_node_ids"] = json!([1]);
    assert!(err(&v).contains("`element_list[2].end_node_ids`: expected 2 node ids"));

    let mut v = small();
    v["material_properties"] = json!([]);
    assert!(err(&v).contains("`material_properties`: expected an object"));
}

#[test]
fn element_referencing_a_missing_node() {
    let mut v = small();
    v["element_list"][5]["end_node_ids"] = json!([0, 99]);
    let s = err(&v);
    assert!(
        s.contains("`element_list[5].end_node_ids[1]`") && s.contains("node 99 does not exist"),
        "{s}"
    );
}

#[test]
fn duplicate_and_zero_length_elements() {
    let mut v = small();
    let first = v["element_list"][0]["end_node_ids"].clone();
    v["element_list"][7]["end_node_ids"] = json!([first[1], first[0]]);
    let s = err(&v);
    assert!(
        s.contains("`element_list[7].end_node_ids`") && s.contains("duplicate element: element 0"),
        "{s}"
    );

    let mut v = small();
    v["element_list"][3]["end_node_ids"] = json!([4, 4]);
    assert!(err(&v).contains("zero-length element"));

    // Two distinct nodes at the same point.
    let mut v = small();
    v["node_list"][5]["point"] = v["node_list"][4]["point"].clone();
    let s = err(&v);
    assert!(
        s.contains("zero-length element") && s.contains("coincide"),
        "{s}"
    );
}

#[test]
fn no_ground_node_and_floating_elements() {
    let mut v = small();
    for n in v["node_list"].as_array_mut().unwrap() {
        n["is_grounded"] = json!(0);
    }
    assert!(err(&v).contains("no ground node"));

    // A bar between two new nodes that touches nothing else.
    let mut v = small();
    let nodes = v["node_list"].as_array_mut().unwrap();
    let k = nodes.len();
    nodes.push(json!({"point": {"X": 500.0, "Y": 0.0, "Z": 10.0}, "node_id": k, "is_grounded": 0}));
    nodes.push(
        json!({"point": {"X": 520.0, "Y": 0.0, "Z": 10.0}, "node_id": k + 1, "is_grounded": 0}),
    );
    let m = v["element_list"].as_array().unwrap().len();
    v["element_list"]
        .as_array_mut()
        .unwrap()
        .push(json!({"end_node_ids": [k, k + 1]}));
    let s = err(&v);
    assert!(
        s.contains("not connected to any ground node") && s.contains(&m.to_string()),
        "{s}"
    );
}

#[test]
fn non_positive_material_constants_and_wrong_units() {
    for key in [
        "youngs_modulus",
        "shear_modulus",
        "density",
        "cross_sec_area",
        "Jx",
        "Iy",
        "Iz",
    ] {
        for bad in [json!(0.0), json!(-3.0)] {
            let mut v = small();
            v["material_properties"][key] = bad;
            let s = err(&v);
            assert!(
                s.contains(&format!("`material_properties.{key}`"))
                    && s.contains("must be a positive number"),
                "{s}"
            );
        }
    }
    let mut v = small();
    v["material_properties"]["youngs_modulus_unit"] = json!("MPa");
    assert!(err(&v).contains("unit `MPa` is not supported"));
}

#[test]
fn fixities_absent_mean_all_fixed_and_bad_fixities_are_rejected() {
    let mut v = small();
    v["node_list"][0]
        .as_object_mut()
        .unwrap()
        .remove("fixities");
    let p = read(&v).unwrap();
    assert_eq!(p.nodes[0].fixities, [true; 6]);
    v["node_list"][0]["fixities"] = json!([1, 1, 1]);
    assert!(err(&v).contains("`node_list[0].fixities`: expected 6 entries"));
}

#[test]
fn units_and_placement() {
    let p = read(&small()).unwrap();
    // mm × 1e-3 + base origin, lifted so the lowest node is at z = 0.
    let n = &p.nodes[0];
    assert!((n.position_m[0] - (n.point_mm[0] + 600.0) * 1e-3).abs() < 1e-12);
    let min_z = p
        .nodes
        .iter()
        .map(|n| n.position_m[2])
        .fold(f64::INFINITY, f64::min);
    assert_eq!(min_z, 0.0);
    // kN/cm² → kN/m², cm² → m², cm⁴ → m⁴.
    assert!((p.material.youngs_modulus_kn_m2 - 3.5e6).abs() < 1e-6);
    assert!((p.material.area_m2 - 0.07068583470577035e-4).abs() < 1e-18);
    assert!((p.material.iz_m4 - 0.00039760782021995816e-8).abs() < 1e-22);
}

#[test]
fn write_then_read_round_trips() {
    for original in [lattice_tower(3, 50.0, 30.0), dome(2, 8, 70.0)] {
        let text = problem_to_json(&original).to_string();
        let back = read_problem_str(&text, Path::new("x.json")).unwrap();
        assert_eq!(back.nodes, original.nodes);
        assert_eq!(back.elements, original.elements);
        assert_eq!(back.name, original.name);
        let (a, b) = (&back.material, &original.material);
        for (x, y) in [
            (a.youngs_modulus_kn_m2, b.youngs_modulus_kn_m2),
            (a.area_m2, b.area_m2),
            (a.iy_m4, b.iy_m4),
            (a.jx_m4, b.jx_m4),
        ] {
            assert!((x - y).abs() <= 1e-12 * y.abs());
        }
        // A second trip is exact.
        let again =
            read_problem_str(&problem_to_json(&back).to_string(), Path::new("x.json")).unwrap();
        assert_eq!(again, back);
    }
}

#[test]
fn catalogue_files_read_and_round_trip() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/problems/extrusion");
    for name in [
        "four-frame.json",
        "simple_frame.json",
        "topopt-100_S1_03-14-2019_w_layer.json",
        "duck.json",
    ] {
        let path = dir.join(name);
        if !path.exists() {
            eprintln!("skipping {name}: ../shared not present");
            continue;
        }
        let p = read_problem_file(&path).unwrap();
        let back = read_problem_str(&problem_to_json(&p).to_string(), Path::new(name)).unwrap();
        assert_eq!(back.nodes, p.nodes, "{name}");
        assert_eq!(back.elements, p.elements, "{name}");
    }
}

#[test]
fn missing_file_is_an_io_error_naming_it() {
    let e = read_problem_file(Path::new("/nonexistent/problem.json")).unwrap_err();
    assert!(e.to_string().contains("/nonexistent/problem.json"));
}
