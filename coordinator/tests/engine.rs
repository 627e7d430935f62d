//! The coordinator + worker processes: the same plan as one thread for any
//! worker count, through worker deaths, interruption and resumption,
//! concurrent runs and malformed messages.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

const TINY: &str = "../../shared/problems/extrusion/topopt-101_tiny.json";
const SIMPLE: &str = "../../shared/problems/extrusion/simple_frame.json";

mod common;
use common::{essence, filament, read, stderr};

fn coordinator() -> Command {
    filament()
}

fn plan(mut cmd: Command, problem: &str, out: &Path, extra: &[&str]) -> Output {
    cmd.args(["plan", problem, "--quiet", "-o"])
        .arg(out)
        .args(extra)
        .output()
        .expect("runs")
}

fn reference(dir: &Path, problem: &str) -> Value {
    reference_with(dir, problem, &[])
}

/// The `--threads 1` plan of `problem` with the options `extra`.
fn reference_with(dir: &Path, problem: &str, extra: &[&str]) -> Value {
    let out = dir.join("threads1.json");
    let mut args = vec!["--threads", "1"];
    args.extend_from_slice(extra);
    let o = plan(filament(), problem, &out, &args);
    assert!(o.status.success(), "{}", stderr(&o));
    read(&out)
}

#[test]
fn workers_1_2_4_give_the_plan_of_one_thread() {
    let dir = tempfile::tempdir().unwrap();
    let want = reference(dir.path(), TINY);
    assert_eq!(want["complete"], true);
    for n in ["1", "2", "4"] {
        let out = dir.path().join(format!("w{n}.json"));
        let stats = dir.path().join(format!("w{n}.stats.json"));
        // Through `filament plan`, which hands over to the coordinator binary.
        let o = plan(
            filament(),
            TINY,
            &out,
            &["--workers", n, "--stats-json", stats.to_str().unwrap()],
        );
        assert!(o.status.success(), "--workers {n}: {}", stderr(&o));
        assert_eq!(essence(&read(&out)), essence(&want), "--workers {n}");
        let s = read(&stats);
        assert_eq!(s["engine"]["workers_joined"], n.parse::<u64>().unwrap());
        assert_eq!(s["engine"]["malformed_messages"], 0);
        assert!(
            s["engine"]["jobs_sent"].as_u64().unwrap() >= s["evaluated_nodes"].as_u64().unwrap()
        );
        // The default checkpoint goes once the plan is complete.
        assert!(!dir.path().join(format!("w{n}.checkpoint")).exists());
    }
}

#[test]
fn a_worker_that_dies_mid_run_changes_nothing_but_time() {
    let dir = tempfile::tempdir().unwrap();
    let want = reference(dir.path(), TINY);
    let out = dir.path().join("dying.json");
    let stats = dir.path().join("dying.stats.json");
    let mut cmd = coordinator();
    // Every worker aborts (as under kill -9) after 30 jobs; the run needs
    // ~200, so workers die and are restarted several times.
    cmd.env("FILAMENT_TEST_WORKER_DIE_AFTER", "30");
    let o = plan(
        cmd,
        TINY,
        &out,
        &["--workers", "2", "--stats-json", stats.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(essence(&read(&out)), essence(&want));
    let s = read(&stats);
    assert!(s["engine"]["workers_lost"].as_u64().unwrap() >= 2, "{s}");
    assert!(
        s["engine"]["workers_respawned"].as_u64().unwrap() >= 2,
        "{s}"
    );
    assert!(stderr(&o).contains("re-issued"), "{}", stderr(&o));
}

/// Waits until a run's checkpoint holds outcome records after its header
/// (they appear with the first flush, one second in).
fn wait_for_records(ck: &Path) {
    let t0 = Instant::now();
    let size = || std::fs::metadata(ck).map_or(0, |m| m.len());
    while size() == 0 && t0.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(5));
    }
    let header = size();
    while size() == header && t0.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Live (not zombie) child processes of `pid`, from /proc.
fn children_of(pid: u32) -> Vec<u32> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(child) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else {
            continue;
        };
        // pid (comm) state ppid …
        let Some((_, rest)) = stat.rsplit_once(')') else {
            continue;
        };
        let mut f = rest.split_whitespace();
        let state = f.next().unwrap_or("");
        let ppid: u32 = f.next().and_then(|p| p.parse().ok()).unwrap_or(0);
        if ppid == pid && state != "Z" {
            out.push(child);
        }
    }
    out
}

fn signal(pid: u32, sig: i32) {
    // SAFETY: kill(2) with a pid this test started; no memory is involved.
    unsafe {
        libc::kill(pid as i32, sig);
    }
}

/// Polls `done` until it holds; fails with `what` after `limit`.
fn wait_until(limit: Duration, what: &str, mut done: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !done() {
        assert!(t0.elapsed() < limit, "{what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn no_workers_left_of(pid: u32) {
    // Started workers are children of the coordinator: none may survive it.
    wait_until(
        Duration::from_secs(5),
        &format!("workers of {pid} left behind"),
        || children_of(pid).is_empty(),
    );
}

#[test]
fn a_stopped_run_resumes_to_the_same_plan() {
    let dir = tempfile::tempdir().unwrap();
    let want = reference(dir.path(), TINY);
    let ck = dir.path().join("run.checkpoint");
    let out = dir.path().join("part.json");
    // Stopped after 40 evaluations: partial plan, checkpoint kept.
    let o = plan(
        coordinator(),
        TINY,
        &out,
        &[
            "--workers",
            "2",
            "--max-evaluations",
            "40",
            "--checkpoint",
            ck.to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("--resume"), "{}", stderr(&o));
    assert_eq!(read(&out)["complete"], false);
    let resumed = dir.path().join("resumed.json");
    let o = plan(
        coordinator(),
        TINY,
        &resumed,
        &["--workers", "2", "--resume", ck.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("resuming from"), "{}", stderr(&o));
    assert_eq!(essence(&read(&resumed)), essence(&want));
    // A checkpoint of another run is refused with the field that differs.
    let o = plan(
        coordinator(),
        TINY,
        &resumed,
        &[
            "--workers",
            "1",
            "--seed",
            "7",
            "--resume",
            ck.to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("seed"), "{}", stderr(&o));
}

#[test]
fn ctrl_c_keeps_the_checkpoint_and_the_run_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path().join("int.checkpoint");
    let out = dir.path().join("int.json");
    // FORWARDCHECK on simple_frame through 2 workers, into `out`.
    let plan = |out: &Path| {
        let mut c = coordinator();
        c.args([
            "plan",
            SIMPLE,
            "--quiet",
            "--workers",
            "2",
            "--algorithm",
            "forwardcheck",
            "-o",
        ])
        .arg(out);
        c
    };
    let child = plan(&out)
        .arg("--checkpoint")
        .arg(&ck)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    // Interrupt once the search has consumed outcomes.
    wait_for_records(&ck);
    signal(pid, libc::SIGINT);
    let o = child.wait_with_output().unwrap();
    no_workers_left_of(pid);
    let finished_anyway = o.status.success();
    if !finished_anyway {
        assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
        assert_eq!(read(&out)["complete"], false);
        let resumed = dir.path().join("resumed.json");
        let o = plan(&resumed).arg("--resume").arg(&ck).output().unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        let want = reference_with(dir.path(), SIMPLE, &["--algorithm", "forwardcheck"]);
        assert_eq!(essence(&read(&resumed)), essence(&want));
    }
}

#[test]
fn two_runs_on_one_machine_do_not_cross() {
    let dir = tempfile::tempdir().unwrap();
    let want_tiny = reference(dir.path(), TINY);
    let want_simple = {
        let out = dir.path().join("simple1.json");
        assert!(plan(filament(), SIMPLE, &out, &["--threads", "1"])
            .status
            .success());
        read(&out)
    };
    let spawn = |problem: &str, out: &PathBuf| {
        coordinator()
            .args(["plan", problem, "--quiet", "--workers", "2", "-o"])
            .arg(out)
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (dir.path().join("a.json"), dir.path().join("b.json"));
    let (ca, cb) = (spawn(TINY, &a), spawn(SIMPLE, &b));
    let (oa, ob) = (
        ca.wait_with_output().unwrap(),
        cb.wait_with_output().unwrap(),
    );
    assert!(oa.status.success(), "{}", stderr(&oa));
    assert!(ob.status.success(), "{}", stderr(&ob));
    assert_eq!(essence(&read(&a)), essence(&want_tiny));
    assert_eq!(essence(&read(&b)), essence(&want_simple));
}

#[test]
fn malformed_payloads_are_dropped_by_both_sides() {
    use filament::protocol::PROTOCOL_VERSION;
    use filament_worker::ipc::{Endpoint, MessageHeader, Side, MAGIC};
    let dir = tempfile::tempdir().unwrap();
    let want = reference(dir.path(), TINY);
    let run = format!("garbage-test-{}", std::process::id());
    let out = dir.path().join("g.json");
    let stats = dir.path().join("g.stats.json");
    let mut child = coordinator()
        .args([
            "plan",
            TINY,
            "--quiet",
            "--workers",
            "2",
            "--run",
            &run,
            "-o",
        ])
        .arg(&out)
        .arg("--stats-json")
        .arg(&stats)
        .stderr(std::fs::File::create(dir.path().join("g.stderr")).unwrap())
        .spawn()
        .unwrap();
    // Pose as a worker (garbage to the coordinator) and as a second
    // coordinator (garbage to the workers) while the run goes.
    let mut as_worker = Endpoint::open(&run, Side::Worker).unwrap();
    let mut as_coordinator = Endpoint::open(&run, Side::Coordinator).unwrap();
    let garbage: [&[u8]; 4] = [
        b"",
        b"\xff\xff\xff\xff\xff",
        b"not bincode at all",
        &[2, 0, 0xfc, 0xff, 0xff, 0xff, 0x7f],
    ];
    let mut sent = 0;
    let (mut sink_w, mut sink_c) = (Vec::new(), Vec::new());
    while child.try_wait().unwrap().is_none() {
        // Subscribers must drain: the workers' outcomes wait for every one.
        as_worker
            .receive::<filament::protocol::ToWorker>(Some(u64::MAX), &mut sink_w)
            .unwrap();
        as_coordinator
            .receive::<filament::protocol::ToCoordinator>(None, &mut sink_c)
            .unwrap();
        sink_w.clear();
        sink_c.clear();
        for (i, g) in garbage.iter().enumerate() {
            let h = MessageHeader {
                magic: if i == 1 { 0xdead } else { MAGIC },
                version: PROTOCOL_VERSION,
                reserved: 0,
                session: 0,
                worker: 0,
                payload_len: g.len() as u64,
            };
            let _ = as_worker.send_raw(h, g);
            let _ = as_coordinator.send_raw(h, g);
            sent += 1;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let status = child.wait().unwrap();
    let err = std::fs::read_to_string(dir.path().join("g.stderr")).unwrap();
    assert!(status.success(), "{err}");
    assert!(sent > 0);
    assert!(err.contains("malformed"), "{err}");
    assert_eq!(essence(&read(&out)), essence(&want));
    let s = read(&stats);
    assert!(
        s["engine"]["malformed_messages"].as_u64().unwrap() > 0,
        "{s}"
    );
}

#[test]
fn workers_started_by_hand_join_a_named_run_and_leave_with_it() {
    let dir = tempfile::tempdir().unwrap();
    let want = reference(dir.path(), TINY);
    let run = format!("by-hand-{}", std::process::id());
    let out = dir.path().join("hand.json");
    let worker = || {
        filament()
            .args(["worker", "--run", &run, "--quiet"])
            .spawn()
            .unwrap()
    };
    // A worker may come before the coordinator…
    let mut first = worker();
    let coord = coordinator()
        .args(["coordinator", TINY, "--quiet", "--run", &run, "-o"])
        .arg(&out)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // …and another while it runs.
    std::thread::sleep(Duration::from_millis(300));
    let mut second = worker();
    let o = coord.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(essence(&read(&out)), essence(&want));
    // The run's shutdown reaches both.
    for w in [&mut first, &mut second] {
        wait_until(Duration::from_secs(10), "a worker outlived its run", || {
            w.try_wait()
                .unwrap()
                .inspect(|s| assert!(s.success()))
                .is_some()
        });
    }
}

#[test]
fn a_coordinator_needs_a_valid_run_name() {
    let o = coordinator().args(["coordinator", TINY]).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--run NAME"), "{}", stderr(&o));
    let o = coordinator()
        .args(["plan", TINY, "--workers", "1", "--run", "bad name!"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--run"), "{}", stderr(&o));
}

#[test]
fn silent_workers_are_given_up_after_the_heartbeat_timeout() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("stopped.json");
    let stats = dir.path().join("stopped.stats.json");
    let ck = dir.path().join("stopped.checkpoint");
    let mut child = coordinator()
        .args([
            "plan",
            SIMPLE,
            "--quiet",
            "--workers",
            "2",
            "--algorithm",
            "forwardcheck",
        ])
        .args(["--heartbeat-timeout", "0.5", "-o"])
        .arg(&out)
        .arg("--stats-json")
        .arg(&stats)
        .arg("--checkpoint")
        .arg(&ck)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    // Once the search runs, stop (SIGSTOP) both workers: they hold their
    // jobs and send no heartbeats, so the run can only go on without them.
    wait_for_records(&ck);
    let running = child.try_wait().unwrap().is_none();
    let workers = children_of(pid);
    let stopped = workers.len();
    for w in workers {
        signal(w, libc::SIGSTOP);
    }
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    no_workers_left_of(pid);
    let want = reference_with(dir.path(), SIMPLE, &["--algorithm", "forwardcheck"]);
    assert_eq!(essence(&read(&out)), essence(&want));
    if running && stopped == 2 {
        let s = read(&stats);
        assert!(s["engine"]["workers_lost"].as_u64().unwrap() >= 1, "{s}");
        assert!(stderr(&o).contains("heartbeat timeout"), "{}", stderr(&o));
    }
}

#[test]
fn workers_that_cannot_start_end_the_run_with_their_error() {
    let dir = tempfile::tempdir().unwrap();
    // Every worker dies before it joins (the test hook: after 0 jobs).
    let o = filament()
        .args(["plan", TINY, "--quiet", "--workers", "2", "-o"])
        .arg(dir.path().join("x.json"))
        .env("FILAMENT_TEST_WORKER_DIE_AFTER", "0")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("exit before joining"), "{err}");
}

/// Starts a coordinator of run `run` that plans `problem` on `workers`
/// workers of its own into `out`.
fn spawn_named(run: &str, problem: &str, out: &Path, workers: &str) -> std::process::Child {
    coordinator()
        .args([
            "coordinator",
            problem,
            "--quiet",
            "--run",
            run,
            "--workers",
            workers,
            "-o",
        ])
        .arg(out)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn validates(plan: &Path) -> bool {
    filament()
        .args(["validate"])
        .arg(plan)
        .output()
        .unwrap()
        .status
        .success()
}

#[test]
fn a_second_coordinator_with_a_run_name_in_use_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let want = reference(dir.path(), TINY);
    let run = format!("same-{}", std::process::id());
    let (a, b) = (dir.path().join("a.json"), dir.path().join("b.json"));
    let first = spawn_named(&run, TINY, &a, "1");
    // Once the first one holds the name…
    wait_until(
        Duration::from_secs(20),
        "the first coordinator never started",
        || filament_worker::ipc::coordinator_of(&run).is_some(),
    );
    // …a second start under it, on another problem, is refused at once.
    let second = spawn_named(&run, SIMPLE, &b, "1")
        .wait_with_output()
        .unwrap();
    assert_eq!(second.status.code(), Some(1), "{}", stderr(&second));
    assert!(
        stderr(&second).contains("in use by another coordinator"),
        "{}",
        stderr(&second)
    );
    assert!(!b.exists());
    let o = first.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(essence(&read(&a)), essence(&want));
    assert!(validates(&a));
}

#[test]
fn forged_outcomes_that_fit_the_index_ranges_are_rejected() {
    use filament::problem::DirectedElement;
    use filament::protocol::{ToCoordinator, ToWorker, WorkerStats};
    use filament::search::{Extrusion, Outcome, Task, TaskOutcome};
    use filament_worker::ipc::{Endpoint, Side};
    let dir = tempfile::tempdir().unwrap();
    let want = reference(dir.path(), TINY);
    let run = format!("forged-{}", std::process::id());
    let out = dir.path().join("f.json");
    let stats = dir.path().join("f.stats.json");
    // A coordinator with one honest worker of its own…
    let mut child = coordinator()
        .args([
            "coordinator",
            TINY,
            "--quiet",
            "--run",
            &run,
            "--workers",
            "1",
            "-o",
        ])
        .arg(&out)
        .arg("--stats-json")
        .arg(&stats)
        .stderr(std::fs::File::create(dir.path().join("f.stderr")).unwrap())
        .spawn()
        .unwrap();
    // …and an impostor that joins properly, then answers every job it is
    // given with a plausible lie: the right element, in range, but an
    // extrusion with no motion, or one the tool does not follow; a
    // transit that does not reach its goal (speculation hands out
    // transits during the search too).
    let mut ep = Endpoint::open(&run, Side::Worker).unwrap();
    let mut inbox = Vec::new();
    let (mut id, mut session, mut forged) = (0x1000u64, 0u64, 0u32);
    let mut hello_at = Instant::now() - Duration::from_secs(1);
    while child.try_wait().unwrap().is_none() {
        if session == 0 && hello_at.elapsed() > Duration::from_millis(200) {
            ep.send(
                id,
                0,
                &ToCoordinator::Hello {
                    pid: std::process::id(),
                },
            )
            .unwrap();
            hello_at = Instant::now();
        }
        ep.receive::<ToWorker>(Some(id), &mut inbox).unwrap();
        for r in inbox.drain(..) {
            match r.body {
                Ok(ToWorker::Setup(s)) if r.worker == id && session == 0 => {
                    session = s.session;
                    ep.send(id, session, &ToCoordinator::Ready).unwrap();
                }
                Ok(ToWorker::Job { id: job, task }) if r.session == session => {
                    let outcome = match task {
                        Task::Expand(j) => {
                            let d = DirectedElement {
                                element: j.element,
                                from: 0,
                                to: 1,
                            };
                            TaskOutcome::Expand(Outcome::Extruded(Extrusion::direction_only(d)))
                        }
                        // A transit that never leaves its start.
                        Task::Transit(t) => {
                            TaskOutcome::Transit(Some(std::sync::Arc::new(vec![t.start.0; 2])))
                        }
                    };
                    let done = ToCoordinator::Done {
                        id: job,
                        outcome,
                        stats: WorkerStats::default(),
                    };
                    ep.send(id, session, &done).unwrap();
                    forged += 1;
                    // Given up after a lie: join again under another id.
                    id += 1;
                    session = 0;
                }
                _ => {}
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let status = child.wait().unwrap();
    let err = std::fs::read_to_string(dir.path().join("f.stderr")).unwrap();
    assert!(status.success(), "{err}");
    assert!(forged > 0, "the impostor was never given a job");
    let s = read(&stats);
    assert_eq!(
        s["engine"]["rejected_outcomes"].as_u64().unwrap(),
        forged as u64,
        "{s}"
    );
    assert_eq!(essence(&read(&out)), essence(&want));
    assert!(validates(&out));
}

#[test]
fn bench_workers_runs_every_count_and_plots_the_scaling() {
    if !Path::new(TINY).exists() {
        eprintln!("skipping: {TINY} not present");
        return;
    }
    // Its own problem directory: the bench runs every file in it.
    let dir = tempfile::tempdir().unwrap();
    let problems = dir.path().join("problems");
    std::fs::create_dir_all(&problems).unwrap();
    std::fs::copy(TINY, problems.join("tiny.json")).unwrap();
    let csv = dir.path().join("out/workers.csv");
    let o = filament()
        .args(["bench", "workers", "--problems"])
        .arg(&problems)
        .args([
            "--algorithms",
            "regression",
            "--workers",
            "1,2",
            "--timeout",
            "60",
            "--csv",
        ])
        .arg(&csv)
        .output()
        .expect("runs");
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        stderr(&o)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), 2, "{text}");
    // Both counts plan, and the same plan (the digest column).
    let digest = |r: &str| r.split(',').nth(11).unwrap().to_string();
    assert!(
        rows.iter().all(|r| r.split(',').nth(3) == Some("true")),
        "{text}"
    );
    assert_eq!(digest(rows[0]), digest(rows[1]));
    let svg = std::fs::read_to_string(dir.path().join("out/workers_scaling.svg")).unwrap();
    assert!(svg.contains("data-label=\"tiny regression\"") && svg.contains("data-label=\"ideal\""));
}
