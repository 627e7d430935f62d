//! Workers on other hosts, over Zenoh on loopback: the same plan as one
//! thread with local and remote workers mixed, files fetched by hash (a
//! mesh robot included), and a worker without the run's secret refused.
//! The network-namespace tests (a veth pair, delay, loss, partitions) are
//! in `netns.rs`.

use std::net::TcpListener;
use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

const TINY: &str = "../../shared/problems/extrusion/topopt-101_tiny.json";
const MESH_ROBOT: &str = "../../shared/robots/kuka_kr6_r900/urdf/kuka_kr6_r900_extrusion.urdf";

mod common;
use common::{essence, filament, read, stderr, threads1_plan, wait_exit};

/// A loopback port nobody listens on now.
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn write_secret(dir: &Path, name: &str, secret: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, format!("{secret}\n")).unwrap();
    p
}

/// `filament plan TINY` for `run`, listening on `endpoint` with `secret`,
/// writing `dir/plan.json` and `dir/stats.json`.
fn listening_coordinator(
    dir: &Path,
    run: &str,
    endpoint: &str,
    secret: &Path,
    extra: &[&str],
) -> Child {
    filament()
        .args(["plan", TINY, "--quiet", "--run", run, "--listen", endpoint])
        .arg("--secret-file")
        .arg(secret)
        .arg("-o")
        .arg(dir.join("plan.json"))
        .arg("--stats-json")
        .arg(dir.join("stats.json"))
        .args(extra)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// `filament worker --connect` to `endpoint` for `run`.
fn remote_worker(endpoint: &str, run: &str, secret: &Path, cache: &Path) -> Child {
    filament()
        .args(["worker", "--quiet", "--connect", endpoint, "--run", run])
        .arg("--secret-file")
        .arg(secret)
        .arg("--cache-dir")
        .arg(cache)
        .args(["--join-timeout", "60"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Plans `TINY` with `robot` (extra args) on one thread, then with one
/// local and two remote workers; both plans must be the same, and the
/// remote workers must have fetched every file into their caches.
fn mixed_run_plans_like_one_thread(robot: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let want = threads1_plan(dir.path(), TINY, robot);
    assert_eq!(want["complete"], true);

    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let run = format!("remote-{}-{}", std::process::id(), robot.len());
    let secret = write_secret(dir.path(), "secret", "0123456789abcdef0123456789abcdef");
    let out = dir.path().join("plan.json");
    let stats = dir.path().join("stats.json");
    let coord = listening_coordinator(
        dir.path(),
        &run,
        &endpoint,
        &secret,
        &[
            &[
                "--workers",
                "1",
                "--wait-for-workers",
                "3",
                "--timeout",
                "120",
            ],
            robot,
        ]
        .concat(),
    );
    // Remote workers may come before the coordinator listens: they retry.
    let caches: Vec<_> = (0..2)
        .map(|k| dir.path().join(format!("cache{k}")))
        .collect();
    let mut workers: Vec<Child> = caches
        .iter()
        .map(|c| remote_worker(&endpoint, &run, &secret, c))
        .collect();
    let o = coord.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(essence(&read(&out)), essence(&want));
    let s = read(&stats);
    let e = &s["engine"];
    assert_eq!(e["remote_workers_joined"], 2, "{e}");
    assert_eq!(e["workers_joined"], 3, "{e}");
    assert_eq!(e["malformed_messages"], 0, "{e}");
    assert_eq!(e["rejected_outcomes"], 0, "{e}");
    for (w, cache) in workers.iter_mut().zip(&caches) {
        let status =
            wait_exit(w, Duration::from_secs(15)).expect("the run's end reaches a remote worker");
        assert!(status.success());
        // Each fetched file sits in the cache under its own hash.
        let files: Vec<_> = std::fs::read_dir(cache.join("files"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        // The problem; with the mesh robot also its URDF, SRDF and meshes.
        if robot.is_empty() {
            assert_eq!(files.len(), 1, "{files:?}");
        } else {
            assert!(files.len() >= 10, "{files:?}");
        }
        for f in files {
            let bytes = std::fs::read(&f).unwrap();
            let name = f.file_name().unwrap().to_str().unwrap().to_string();
            assert_eq!(filament::problem::sha256_hex(&bytes), name);
        }
    }
}

#[test]
fn one_local_and_two_remote_workers_plan_what_one_thread_plans() {
    mixed_run_plans_like_one_thread(&[]);
}

#[test]
fn remote_workers_fetch_a_mesh_robot_by_hash_and_plan_the_same() {
    mixed_run_plans_like_one_thread(&["--robot", MESH_ROBOT]);
}

#[test]
fn a_worker_without_the_secret_is_refused_and_cannot_take_part() {
    let dir = tempfile::tempdir().unwrap();
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let run = format!("secret-{}", std::process::id());
    let secret = write_secret(dir.path(), "secret", "the-right-secret-0123456789");
    let wrong = write_secret(dir.path(), "wrong", "a-wrong-secret-0123456789ab");
    let out = dir.path().join("plan.json");
    let stats = dir.path().join("stats.json");
    // No local worker: only a remote one with the secret can plan.
    let coord = listening_coordinator(dir.path(), &run, &endpoint, &secret, &["--timeout", "60"]);
    std::thread::sleep(Duration::from_millis(800));
    let mut intruder = remote_worker(&endpoint, &run, &wrong, &dir.path().join("c0"));
    let status = wait_exit(&mut intruder, Duration::from_secs(30)).expect("refused promptly");
    assert!(!status.success());
    let mut err = String::new();
    use std::io::Read;
    intruder
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(err.contains("refused this worker"), "{err}");
    // The rightful worker then plans the whole structure.
    let mut worker = remote_worker(&endpoint, &run, &secret, &dir.path().join("c1"));
    let o = coord.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(read(&out)["complete"], true);
    let e = &read(&stats)["engine"];
    assert_eq!(e["remote_workers_joined"], 1, "{e}");
    assert_eq!(e["malformed_messages"], 0, "{e}");
    assert!(wait_exit(&mut worker, Duration::from_secs(15)).is_some_and(|s| s.success()));
}

#[test]
fn a_worker_pointed_at_nothing_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let secret = write_secret(dir.path(), "secret", "0123456789abcdef0123");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let o = filament()
        .args(["worker", "--connect", &endpoint, "--run", "nobody"])
        .args(["--join-timeout", "1"])
        .arg("--secret-file")
        .arg(&secret)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("nothing answers there"),
        "{}",
        stderr(&o)
    );
    let o = filament()
        .args(["worker", "--connect", "localhost:7447", "--run", "x"])
        .arg("--secret-file")
        .arg(&secret)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("tcp/HOST:PORT"), "{}", stderr(&o));
}

#[test]
fn garbage_from_an_authenticated_peer_is_dropped_and_counted() {
    use filament_worker::ipc::MessageHeader;
    use filament_worker::remote::{ConnectOptions, WorkerLink};
    let dir = tempfile::tempdir().unwrap();
    let want = threads1_plan(dir.path(), TINY, &[]);
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let run = format!("garbage-{}", std::process::id());
    let secret_text = "garbage-test-secret-0123456789";
    let secret = write_secret(dir.path(), "secret", secret_text);
    let out = dir.path().join("plan.json");
    let stats = dir.path().join("stats.json");
    // No worker yet: the run waits until the garbage is in.
    let coord = listening_coordinator(dir.path(), &run, &endpoint, &secret, &[]);
    std::thread::sleep(Duration::from_millis(800));
    let opts = ConnectOptions {
        endpoint: endpoint.clone(),
        secret: secret_text.into(),
        scouting: false,
        cache_dir: dir.path().join("cache"),
    };
    let mut peer = WorkerLink::connect(&run, 99, &opts, Duration::from_secs(60)).unwrap();
    let good_header = |len: usize| MessageHeader::new(0, 99, len).to_bytes().to_vec();
    let mut wrong_magic = good_header(3);
    wrong_magic[0] ^= 0xff;
    wrong_magic.extend_from_slice(&[1, 2, 3]);
    let mut lying_length = good_header(1000);
    lying_length.extend_from_slice(&[0; 10]);
    let mut nonsense = good_header(64);
    nonsense.extend((0..64u8).map(|b| b.wrapping_mul(37)));
    let oversized = vec![0u8; 17 << 20];
    for bytes in [
        vec![1, 2, 3],
        wrong_magic,
        lying_length,
        nonsense,
        oversized,
    ] {
        peer.send_raw(bytes).unwrap();
    }
    std::thread::sleep(Duration::from_millis(500));
    let mut worker = remote_worker(&endpoint, &run, &secret, &dir.path().join("c1"));
    let o = coord.wait_with_output().unwrap();
    let _ = wait_exit(&mut worker, Duration::from_secs(15));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(essence(&read(&out)), essence(&want));
    let e = &read(&stats)["engine"];
    assert!(e["malformed_messages"].as_u64().unwrap() >= 5, "{e}");
    assert_eq!(e["rejected_outcomes"], 0, "{e}");
}

/// A TCP proxy on loopback that delays every byte by `delay` in each
/// direction (order kept): a slow link without `tc netem`, which not every
/// kernel has. Returns the port it listens on.
fn delaying_proxy(target: u16, delay: Duration) -> u16 {
    use std::io::{Read, Write};
    use std::net::TcpStream;
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let pump = move |mut from: TcpStream, mut to: TcpStream| {
        let (tx, rx) = std::sync::mpsc::channel::<(Instant, Vec<u8>)>();
        std::thread::spawn(move || {
            let mut buf = vec![0u8; 1 << 16];
            while let Ok(n) = from.read(&mut buf) {
                if n == 0 || tx.send((Instant::now(), buf[..n].to_vec())).is_err() {
                    break;
                }
            }
        });
        std::thread::spawn(move || {
            for (t, bytes) in rx {
                let due = t + delay;
                if let Some(wait) = due.checked_duration_since(Instant::now()) {
                    std::thread::sleep(wait);
                }
                if to.write_all(&bytes).is_err() {
                    break;
                }
            }
            let _ = to.shutdown(std::net::Shutdown::Write);
        });
    };
    std::thread::spawn(move || {
        for client in listener.incoming().flatten() {
            let Ok(upstream) = TcpStream::connect(("127.0.0.1", target)) else {
                continue;
            };
            let _ = client.set_nodelay(true);
            let _ = upstream.set_nodelay(true);
            pump(client.try_clone().unwrap(), upstream.try_clone().unwrap());
            pump(upstream, client);
        }
    });
    port
}

#[test]
fn remote_workers_behind_a_slow_link_plan_the_same() {
    let dir = tempfile::tempdir().unwrap();
    let want = threads1_plan(dir.path(), TINY, &[]);
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    // 5 ms each way: a 10 ms round trip on every message.
    let slow = format!(
        "tcp/127.0.0.1:{}",
        delaying_proxy(port, Duration::from_millis(5))
    );
    let run = format!("slow-{}", std::process::id());
    let secret = write_secret(dir.path(), "secret", "slow-link-secret-0123456789");
    let out = dir.path().join("plan.json");
    let stats = dir.path().join("stats.json");
    let coord = listening_coordinator(
        dir.path(),
        &run,
        &endpoint,
        &secret,
        &["--wait-for-workers", "2", "--timeout", "120"],
    );
    let mut workers: Vec<Child> = (0..2)
        .map(|k| remote_worker(&slow, &run, &secret, &dir.path().join(format!("c{k}"))))
        .collect();
    let o = coord.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(essence(&read(&out)), essence(&want));
    let e = &read(&stats)["engine"];
    assert_eq!(e["remote_workers_joined"], 2, "{e}");
    assert_eq!(e["jobs_reissued"], 0, "{e}");
    // Every job crossed the slow link both ways.
    assert!(e["mean_round_trip_us"].as_f64().unwrap() > 10_000.0, "{e}");
    for w in &mut workers {
        assert!(wait_exit(w, Duration::from_secs(15)).is_some_and(|s| s.success()));
    }
}
