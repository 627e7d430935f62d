//! Helpers shared by the command-line tests.

#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

/// The `filament` binary beside the test executables. It belongs to the
/// `filament-coordinator` package (it needs the coordinator and the worker,
/// which depend on this library), so Cargo builds it for these tests only
/// with `--workspace`, as the README's test command does.
pub fn filament_exe() -> std::path::PathBuf {
    let me = std::env::current_exe().expect("test executable");
    let profile_dir = me
        .parent()
        .and_then(|d| d.parent())
        .expect("target/<profile>");
    let exe = profile_dir.join(format!("filament{}", std::env::consts::EXE_SUFFIX));
    assert!(
        exe.exists(),
        "{} not found: run the tests with `cargo test --workspace`",
        exe.display()
    );
    exe
}

/// Runs the `filament` binary built for the tests.
pub fn filament(args: &[&str]) -> Output {
    Command::new(filament_exe())
        .args(args)
        .output()
        .expect("run filament")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Generates a lattice tower of `levels` storeys into `dir/tower.json`.
pub fn write_tower(dir: &Path, levels: usize) -> String {
    let f = dir.join("tower.json");
    let levels = levels.to_string();
    let o = filament(&[
        "generate",
        "tower",
        "--levels",
        &levels,
        "-o",
        f.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    f.to_str().unwrap().to_owned()
}

/// A generated 3-storey tower (36 bars) and its plan (2 threads), made once
/// per test binary in Cargo's scratch directory under `name`: (problem, plan).
pub fn planned_tower(name: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let problem = dir.join("tower3.json");
    let o = filament(&[
        "generate",
        "tower",
        "--levels",
        "3",
        "-o",
        problem.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let plan = dir.join("tower3.plan.json");
    let o = filament(&[
        "plan",
        problem.to_str().unwrap(),
        "-q",
        "--threads",
        "2",
        "-o",
        plan.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    (problem, plan)
}
