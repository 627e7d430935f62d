//! Remote workers across a real network: two network namespaces joined by a
//! veth pair, the coordinator in one and the remote workers in the other.
//! Needs root (`ip netns`); without it each test says so on stderr and is
//! skipped. Every test removes its namespaces, also when it fails (a guard
//! that deletes them on drop, and a sweep of stale ones first).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

const TINY: &str = "../../shared/problems/extrusion/topopt-101_tiny.json";
const SECRET: &str = "netns-test-secret-0123456789abcdef";
const PORT: u16 = 7447;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_filament")
}

mod common;
use common::{essence, read, stderr, threads1_plan};

fn ip(args: &[&str]) -> bool {
    Command::new("ip")
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Two namespaces, `coord` (10.231.K.1) and `remote` (10.231.K.2), joined by
/// a veth pair; deleted on drop.
struct Net {
    coord: String,
    remote: String,
    remote_dev: String,
    coord_addr: String,
}

impl Net {
    /// `None` (and a line on stderr saying why) where namespaces cannot be made.
    fn new(k: u8) -> Option<Net> {
        let is_root = Command::new("id")
            .arg("-u")
            .output()
            .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
        if !is_root || !ip(&["netns", "list"]) {
            // CI runs as root with iproute2 installed (.ci/run): there a
            // missing network is a failure, not a skip.
            assert!(
                std::env::var_os("CI").is_none(),
                "network-namespace test needs root and iproute2 (`ip netns`)"
            );
            eprintln!("SKIPPED: network-namespace test needs root and iproute2 (`ip netns`)");
            return None;
        }
        let tag = format!("{}{k}", std::process::id() % 100_000);
        let net = Net {
            coord: format!("flc{tag}"),
            remote: format!("flr{tag}"),
            remote_dev: format!("vr{tag}"),
            coord_addr: format!("10.231.{k}.1"),
        };
        let coord_dev = format!("vc{tag}");
        // A namespace left by an earlier run that was killed goes first.
        ip(&["netns", "del", &net.coord]);
        ip(&["netns", "del", &net.remote]);
        let remote_addr = format!("10.231.{k}.2/24");
        let coord_cidr = format!("{}/24", net.coord_addr);
        let steps: Vec<Vec<&str>> = vec![
            vec!["netns", "add", &net.coord],
            vec!["netns", "add", &net.remote],
            vec![
                "link",
                "add",
                &coord_dev,
                "type",
                "veth",
                "peer",
                "name",
                &net.remote_dev,
            ],
            vec!["link", "set", &coord_dev, "netns", &net.coord],
            vec!["link", "set", &net.remote_dev, "netns", &net.remote],
            vec![
                "-n",
                &net.coord,
                "addr",
                "add",
                &coord_cidr,
                "dev",
                &coord_dev,
            ],
            vec![
                "-n",
                &net.remote,
                "addr",
                "add",
                &remote_addr,
                "dev",
                &net.remote_dev,
            ],
            vec!["-n", &net.coord, "link", "set", &coord_dev, "up"],
            vec!["-n", &net.remote, "link", "set", &net.remote_dev, "up"],
            vec!["-n", &net.coord, "link", "set", "lo", "up"],
            vec!["-n", &net.remote, "link", "set", "lo", "up"],
        ];
        for s in &steps {
            // The guard exists from here on, so a failed step cleans up.
            assert!(ip(s), "ip {}", s.join(" "));
        }
        Some(net)
    }

    fn endpoint(&self) -> String {
        format!("tcp/{}:{PORT}", self.coord_addr)
    }

    fn in_ns(&self, ns: &str) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", ns, bin()]);
        c
    }

    /// Cuts the link (the remote side's end goes down) or heals it.
    fn set_link(&self, up: bool) {
        let state = if up { "up" } else { "down" };
        assert!(ip(&[
            "-n",
            &self.remote,
            "link",
            "set",
            &self.remote_dev,
            state
        ]));
    }
}

impl Drop for Net {
    fn drop(&mut self) {
        ip(&["netns", "del", &self.coord]);
        ip(&["netns", "del", &self.remote]);
    }
}

fn reference(dir: &Path, problem: &str) -> Value {
    threads1_plan(dir, problem, &[])
}

fn secret_file(dir: &Path) -> PathBuf {
    let p = dir.join("secret");
    std::fs::write(&p, SECRET).unwrap();
    p
}

/// The coordinator, in its namespace, listening on the veth address.
/// `all`: the search starts once that many workers (local and remote) are ready.
fn coordinator(net: &Net, dir: &Path, local_workers: usize, all: usize, extra: &[&str]) -> Child {
    net.in_ns(&net.coord)
        .args(["plan", TINY, "--quiet", "--run"])
        .arg(format!("netns-{}", net.coord))
        .args(["--workers", &local_workers.to_string()])
        .args(["--wait-for-workers", &all.to_string(), "--timeout", "120"])
        .args(["--listen", &net.endpoint(), "--secret-file"])
        .arg(secret_file(dir))
        .arg("-o")
        .arg(dir.join("plan.json"))
        .arg("--stats-json")
        .arg(dir.join("stats.json"))
        .arg("--checkpoint")
        .arg(dir.join("run.checkpoint"))
        .args(extra)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn remote_worker(net: &Net, dir: &Path, k: usize, env: &[(&str, &str)]) -> Child {
    let mut c = net.in_ns(&net.remote);
    c.args(["worker", "--quiet", "--connect", &net.endpoint(), "--run"])
        .arg(format!("netns-{}", net.coord))
        .arg("--secret-file")
        .arg(secret_file(dir))
        .arg("--cache-dir")
        .arg(dir.join(format!("cache{k}")))
        .stderr(Stdio::null());
    for (k, v) in env {
        c.env(k, v);
    }
    c.spawn().unwrap()
}

/// Waits until the coordinator's checkpoint has grown `n` times past its
/// header (about `n` consumed outcomes: the run is under way).
fn wait_for_records(ck: &Path, n: usize) {
    let t = Instant::now();
    let size = || std::fs::metadata(ck).map_or(0, |m| m.len());
    let mut last = 0;
    let mut grown = 0;
    while t.elapsed() < Duration::from_secs(60) {
        let s = size();
        if s != last {
            last = s;
            grown += 1;
            if grown > n {
                return;
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    panic!("the run's checkpoint grew fewer than {n} times in 60 s");
}

/// Starts remote workers until one joins: a worker started before the
/// coordinator listens fails at once ("nothing answers there").
fn join_remote(net: &Net, dir: &Path, k: usize, env: &[(&str, &str)]) -> Child {
    let t = Instant::now();
    loop {
        let mut w = remote_worker(net, dir, k, env);
        std::thread::sleep(Duration::from_millis(300));
        match w.try_wait().unwrap() {
            None => return w,
            Some(_) if t.elapsed() < Duration::from_secs(20) => continue,
            Some(s) => panic!("a remote worker could not join: {s}"),
        }
    }
}

/// Checks that the run succeeded with `want`'s plan; its engine statistics.
fn same_plan(dir: &Path, o: &Output, want: &Value) -> Value {
    assert!(o.status.success(), "{}", stderr(o));
    assert_eq!(essence(&read(&dir.join("plan.json"))), essence(want));
    let e = read(&dir.join("stats.json"))["engine"].clone();
    eprintln!("engine: {e}");
    e
}

fn finish(coord: Child, workers: &mut [Child]) -> Output {
    let o = coord.wait_with_output().unwrap();
    for w in workers {
        let _ = w.kill();
        let _ = w.wait();
    }
    o
}

#[test]
fn one_local_and_two_remote_workers_across_a_veth_pair_plan_like_one_thread() {
    let Some(net) = Net::new(11) else { return };
    let dir = tempfile::tempdir().unwrap();
    let want = reference(dir.path(), TINY);
    let coord = coordinator(&net, dir.path(), 1, 3, &[]);
    let mut workers: Vec<Child> = (0..2)
        .map(|k| join_remote(&net, dir.path(), k, &[]))
        .collect();
    let o = finish(coord, &mut workers);
    let e = &same_plan(dir.path(), &o, &want);
    assert_eq!(e["remote_workers_joined"], 2, "{e}");
    assert_eq!(e["malformed_messages"], 0, "{e}");
}

#[test]
fn a_remote_worker_killed_mid_run_has_its_job_reissued_and_nothing_is_lost() {
    let Some(net) = Net::new(12) else { return };
    let dir = tempfile::tempdir().unwrap();
    let want = reference(dir.path(), TINY);
    // No local worker: the run depends on the remote ones. One dies like
    // `kill -9` after its first job, holding it. (After 5 or 15 it
    // sometimes finished the run alive, workers_lost 0: the jobs it was
    // sent while busy can be dropped from its full queue, are re-sent only
    // after a grace second, and the run, about 2 s, ends first.)
    let coord = coordinator(&net, dir.path(), 0, 2, &["--heartbeat-timeout", "1"]);
    let dying = join_remote(
        &net,
        dir.path(),
        0,
        &[("FILAMENT_TEST_WORKER_DIE_AFTER", "1")],
    );
    let steady = join_remote(&net, dir.path(), 1, &[]);
    let o = finish(coord, &mut [dying, steady]);
    let e = &same_plan(dir.path(), &o, &want);
    assert!(e["workers_lost"].as_u64().unwrap() >= 1, "{e}");
    assert!(e["jobs_reissued"].as_u64().unwrap() >= 1, "{e}");
    assert_eq!(e["rejected_outcomes"], 0, "{e}");
}

#[test]
fn a_partition_that_heals_lets_the_remote_worker_rejoin_with_the_same_plan() {
    let Some(net) = Net::new(13) else { return };
    let dir = tempfile::tempdir().unwrap();
    let want = reference(dir.path(), TINY);
    let coord = coordinator(&net, dir.path(), 0, 1, &["--heartbeat-timeout", "1"]);
    let worker = join_remote(&net, dir.path(), 0, &[]);
    // Mid-run, the link goes down for 3 s: the coordinator gives the
    // worker up (its job re-issued) and takes it back when it is heard again.
    wait_for_records(&dir.path().join("run.checkpoint"), 20);
    net.set_link(false);
    std::thread::sleep(Duration::from_secs(3));
    net.set_link(true);
    let o = finish(coord, &mut [worker]);
    let e = &same_plan(dir.path(), &o, &want);
    assert!(e["workers_lost"].as_u64().unwrap() >= 1, "{e}");
    assert!(e["workers_rejoined"].as_u64().unwrap() >= 1, "{e}");
    assert_eq!(e["rejected_outcomes"], 0, "{e}");
}
