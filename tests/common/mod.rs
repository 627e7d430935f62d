//! Helpers shared by the command-line tests.

#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

/// Runs the `filament` binary built for the tests.
pub fn filament(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_filament"))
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
