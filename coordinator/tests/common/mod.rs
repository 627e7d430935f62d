//! What the engine tests share: the `filament` binary and reading plans.
#![allow(dead_code)]

use std::path::Path;
use std::process::{Child, Command, ExitStatus, Output};
use std::time::{Duration, Instant};

use serde_json::Value;

/// `filament` itself: the coordinator and the workers are subcommands of it.
pub fn filament() -> Command {
    Command::new(env!("CARGO_BIN_EXE_filament"))
}

pub fn read(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("plan written")).expect("JSON")
}

/// The part of a plan that must not depend on the executor.
pub fn essence(v: &Value) -> (Value, Value, Value) {
    (
        v["sequence"].clone(),
        v["motions"].clone(),
        v["complete"].clone(),
    )
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The `--threads 1` plan of `problem` (written to `dir/threads1.json`).
pub fn threads1_plan(dir: &Path, problem: &str, extra: &[&str]) -> Value {
    let out = dir.join("threads1.json");
    let o = filament()
        .args(["plan", problem, "--quiet", "--threads", "1", "-o"])
        .arg(&out)
        .args(extra)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", stderr(&o));
    read(&out)
}

/// Waits up to `limit` for `c` to exit.
pub fn wait_exit(c: &mut Child, limit: Duration) -> Option<ExitStatus> {
    let t = Instant::now();
    while t.elapsed() < limit {
        if let Some(s) = c.try_wait().unwrap() {
            return Some(s);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    None
}
