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
