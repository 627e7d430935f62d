//! The command line: JSON contracts, exit codes, and clear errors on bad input.

mod common;

use std::path::Path;
use std::process::Output;

use common::{filament, stderr, write_tower};

fn no_panic(o: &Output) {
    assert!(!stderr(o).contains("panicked"), "{}", stderr(o));
}

#[test]
fn stiffness_json_has_the_documented_fields() {
    let dir = tempfile::tempdir().unwrap();
    let tower = write_tower(dir.path(), 3);
    let o = filament(&["stiffness", &tower, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["stiff"], true);
    assert_eq!(v["elements"], 36);
    assert!(v["max_translation_m"].as_f64().unwrap() > 0.0);
    assert!(v["max_translation_node"].as_u64().is_some());
    assert!(v["max_rotation_rad"].as_f64().is_some());

    let list = dir.path().join("elements.txt");
    std::fs::write(&list, "0, 1\n2 3\n").unwrap();
    let o = filament(&[
        "stiffness",
        &tower,
        "--elements-file",
        list.to_str().unwrap(),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["elements"], 4);
    let o2 = filament(&["stiffness", &tower, "--elements", "0,1,2,3", "--json"]);
    assert_eq!(o.stdout, o2.stdout);

    // A floating subset: not stiff, with a reason, no NaN.
    let o = filament(&["stiffness", &tower, "--elements", "8", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["stiff"], false);
    assert!(v["max_translation_m"].is_null());
    assert!(v["reason"]
        .as_str()
        .unwrap()
        .contains("not connected to ground"));
}

#[test]
fn bad_element_lists_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let tower = write_tower(dir.path(), 3);
    for (arg, msg) in [
        ("0,99", "element 99 does not exist"),
        ("1,x", "`x` is not an element index"),
        ("2,2", "listed twice"),
    ] {
        let o = filament(&["stiffness", &tower, "--elements", arg]);
        assert_eq!(o.status.code(), Some(1));
        assert!(stderr(&o).contains(msg), "{}", stderr(&o));
        no_panic(&o);
    }
}

#[test]
fn bad_problem_files_exit_non_zero_naming_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("broken.json");
    std::fs::write(&f, "{\"node_list\": [").unwrap();
    for cmd in ["stiffness", "sequence"] {
        let o = filament(&[cmd, f.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(1));
        assert!(
            stderr(&o).contains("broken.json") && stderr(&o).contains("malformed JSON"),
            "{}",
            stderr(&o)
        );
        no_panic(&o);
    }
    std::fs::write(
        &f,
        "{\"material_properties\": {}, \"node_list\": [], \"element_list\": []}",
    )
    .unwrap();
    let o = filament(&["sequence", f.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("material_properties.youngs_modulus"),
        "{}",
        stderr(&o)
    );
    let o = filament(&["stiffness", "/nonexistent.json"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("/nonexistent.json"));
}

#[test]
fn sequence_on_the_embedded_default_then_check_sequence() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("seq.json");
    let o = filament(&[
        "sequence",
        "--algorithm",
        "regression",
        "--heuristic",
        "stiffplan",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(v["format"], "filament-sequence/1");
    assert_eq!(v["complete"], true);
    let seq = v["sequence"].as_array().unwrap();
    assert_eq!(seq.len(), 72);
    assert!(seq[0]["element"].is_u64() && seq[0]["from"].is_u64() && seq[0]["to"].is_u64());
    for key in [
        "evaluated_nodes",
        "backtracks",
        "stiffness_checks",
        "seconds",
    ] {
        assert!(v["stats"][key].is_number(), "stats.{key}");
    }
    // check-sequence needs the problem as a file: write the default tower.
    let tower = dir.path().join("default.json");
    let o = filament(&[
        "generate",
        "tower",
        "--levels",
        "6",
        "-o",
        tower.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let o = filament(&[
        "check-sequence",
        tower.to_str().unwrap(),
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));

    // Corrupt it: the checker fails with exit code 3 and names the step.
    let mut v2 = v.clone();
    v2["sequence"][3] = v2["sequence"][1].clone();
    std::fs::write(&out, v2.to_string()).unwrap();
    let o = filament(&[
        "check-sequence",
        tower.to_str().unwrap(),
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(3));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["valid"], false);
    assert!(r["violations"]
        .as_array()
        .unwrap()
        .iter()
        .any(|x| x["kind"] == "repeated" && x["index"] == 3));
}

#[test]
fn a_structure_not_stiff_when_complete_is_refused_up_front() {
    let dir = tempfile::tempdir().unwrap();
    let tower = write_tower(dir.path(), 3);
    let o = filament(&["sequence", &tower, "--tolerance", "1e-9"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("complete structure is not stiff") && stderr(&o).contains("tower.json"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_timed_out_search_exits_3_and_still_writes_its_partial_result() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("partial.json");
    let o = filament(&[
        "sequence",
        "--timeout",
        "0.000001",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(3));
    assert!(stderr(&o).contains("timed out"), "{}", stderr(&o));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(v["complete"], false);
    assert_eq!(v["termination"], "timeout");
    assert_eq!(v["partial"], "prefix");
}

#[test]
fn reach_json_counts_every_element() {
    let shared =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/problems/extrusion/four-frame.json");
    let o = filament(&["reach", shared.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["elements"], 4);
    assert_eq!(
        v["reachable_empty"], 4,
        "the reference printed four-frame with this robot"
    );
    assert!(v["reachable_full"].as_u64().unwrap() <= 4);
    assert_eq!(v["unreachable"], serde_json::json!([]));
    // The embedded default needs no arguments.
    let o = filament(&["reach", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn reach_with_a_bad_robot_file_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("arm.urdf");
    std::fs::write(&bad, "<robot name=\"arm\"><link name=\"a\"/><joint").unwrap();
    let o = filament(&["reach", "--robot", bad.to_str().unwrap()]);
    no_panic(&o);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("arm.urdf") && stderr(&o).contains("URDF"),
        "{}",
        stderr(&o)
    );
    let o = filament(&[
        "reach",
        "--robot",
        dir.path().join("missing.urdf").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("missing.urdf"), "{}", stderr(&o));
}

/// Time limits that are not positive numbers are refused with the option
/// named, before anything runs, and never panic.
#[test]
fn a_negative_or_zero_time_limit_is_a_clear_error() {
    for (command, flag, value) in [
        (["plan"].as_slice(), "--timeout", "-1"),
        (&["plan"], "--blocking-check-timeout", "-1"),
        (&["plan"], "--blocking-check-timeout", "0"),
        (&["plan"], "--blocking-check-timeout", "soon"),
        (&["bench", "plan"], "--timeout", "-1"),
        (&["bench", "sequence"], "--timeout", "0"),
        (
            &["bench", "stiffness", "tower.json"],
            "--search-timeout",
            "-1",
        ),
    ] {
        let arg = format!("{flag}={value}");
        let args: Vec<&str> = command.iter().copied().chain([arg.as_str()]).collect();
        let o = filament(&args);
        no_panic(&o);
        assert_eq!(o.status.code(), Some(2), "{flag}={value}: {}", stderr(&o));
        assert!(stderr(&o).contains(flag), "{flag}={value}: {}", stderr(&o));
    }
}

/// Output into a pipe that is already closed (`filament reach … | head`)
/// ends the command as a Unix tool ends, by SIGPIPE, without a panic.
#[cfg(unix)]
#[test]
fn a_closed_output_pipe_ends_quietly() {
    use std::os::unix::process::ExitStatusExt;
    use std::process::{Command, Stdio};
    let shared =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/problems/extrusion/four-frame.json");
    let mut child = Command::new(common::filament_exe())
        .args(["reach", shared.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run filament");
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    no_panic(&o);
    const SIGPIPE: i32 = 13; // POSIX's number on Linux and the BSDs
    assert_eq!(o.status.signal(), Some(SIGPIPE), "{}", stderr(&o));
}
