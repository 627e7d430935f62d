//! Round trip of one job/outcome pair: through iceoryx2 between two
//! processes (encode, shared memory, event, decode and validate on both
//! sides) versus the thread pool's in-process channels. The payload is a
//! typical one: a 909-element printed bitset out, a 100-waypoint extrusion
//! trajectory back.
//!
//! The same pair then goes over Zenoh (TCP; a remote worker's path) on
//! loopback, or across whatever `FILAMENT_BENCH_LISTEN` names
//! (`tcp/ADDR:PORT`, the coordinator's side) with the echo started under
//! `FILAMENT_BENCH_ECHO_NETNS` (`ip netns exec NS`) — a veth pair.
//!
//! `cargo bench -p filament-coordinator --bench ipc_round_trip`

use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use filament::motion::ExtrusionTrajectory;
use filament::problem::{DirectedElement, PrintedSet};
use filament::protocol::{
    validate_outcome, validate_task, Bounds, ToCoordinator, ToWorker, WorkerStats,
};
use filament::search::{Direction, Extrusion, Job, Outcome, Task, TaskOutcome};
use filament_worker::ipc::{Endpoint, Received, Side};
use filament_worker::remote::{ConnectOptions, CoordinatorLink, ListenOptions, WorkerLink};

const BENCH_SECRET: &str = "ipc-round-trip-bench-secret";

const ELEMENTS: usize = 909;
const BOUNDS: Bounds = Bounds {
    elements: ELEMENTS,
    nodes: 400,
};
const ROUND_TRIPS: usize = 20_000;

fn task() -> Task {
    let mut printed = PrintedSet::empty(ELEMENTS);
    for e in (0..ELEMENTS).step_by(2) {
        printed.insert(e);
    }
    Task::Expand(Job {
        element: 1,
        attempt: 0,
        direction: Direction::Progression,
        printed_before: printed,
        robot_at: None,
        forward_check: false,
    })
}

fn outcome() -> TaskOutcome {
    let path = |n: usize| (0..n).map(|i| [i as f64 * 1e-3; 6]).collect::<Vec<_>>();
    let directed = DirectedElement {
        element: 1,
        from: 3,
        to: 4,
    };
    TaskOutcome::Expand(Outcome::Extruded(Extrusion {
        directed,
        trajectory: Some(Arc::new(ExtrusionTrajectory {
            element: 1,
            from: 3,
            to: 4,
            tool_orientation: nalgebra::UnitQuaternion::identity(),
            approach: path(10),
            extrusion: path(80),
            retreat: path(10),
        })),
        transit: None,
        final_transit: None,
    }))
}

fn echo(run: &str) {
    let mut ep = Endpoint::open(run, Side::Worker).unwrap();
    let reply = outcome();
    let mut inbox = Vec::new();
    let t0 = Instant::now();
    let mut last_hello = None::<Instant>;
    loop {
        // Until the first job: say hello (the coordinator's ports may not
        // see this process yet).
        if last_hello.is_some_and(|t| t.elapsed() > Duration::from_millis(50))
            || last_hello.is_none()
        {
            ep.send(
                1,
                0,
                &ToCoordinator::Hello {
                    pid: std::process::id(),
                },
            )
            .unwrap();
            last_hello = Some(Instant::now());
        }
        let _ = ep.wait(Duration::from_millis(100));
        ep.receive::<ToWorker>(Some(1), &mut inbox).unwrap();
        for r in inbox.drain(..) {
            match r.body.unwrap() {
                ToWorker::Job { id, task } => {
                    last_hello = Some(t0 + Duration::from_secs(1_000_000));
                    validate_task(&task, BOUNDS).unwrap();
                    ep.send(
                        1,
                        0,
                        &ToCoordinator::Done {
                            id,
                            outcome: reply.clone(),
                            stats: WorkerStats::default(),
                        },
                    )
                    .unwrap();
                }
                ToWorker::Shutdown => return,
                _ => {}
            }
        }
        if t0.elapsed() > Duration::from_secs(120) {
            return;
        }
    }
}

/// The echo over Zenoh: a remote worker's end, answering every job.
fn zenoh_echo(run: &str, endpoint: &str) {
    let opts = ConnectOptions {
        endpoint: endpoint.to_string(),
        secret: BENCH_SECRET.to_string(),
        scouting: false,
        cache_dir: std::env::temp_dir().join("filament-bench-cache"),
    };
    let mut link = WorkerLink::connect(run, 1, &opts, Duration::from_secs(30)).unwrap();
    let reply = outcome();
    let mut inbox = Vec::new();
    let t0 = Instant::now();
    let mut started = false;
    let mut last_hello = None::<Instant>;
    while t0.elapsed() < Duration::from_secs(300) {
        if !started && last_hello.is_none_or(|t| t.elapsed() > Duration::from_millis(50)) {
            link.send(1, 0, &ToCoordinator::Hello { pid: 0 }).unwrap();
            last_hello = Some(Instant::now());
        }
        let _ = link.wait(Duration::from_millis(100));
        link.receive(&mut inbox);
        for r in inbox.drain(..) {
            match r.body.unwrap() {
                ToWorker::Job { id, task } => {
                    started = true;
                    validate_task(&task, BOUNDS).unwrap();
                    let done = ToCoordinator::Done {
                        id,
                        outcome: reply.clone(),
                        stats: WorkerStats::default(),
                    };
                    link.send(1, 0, &done).unwrap();
                }
                ToWorker::Shutdown => return,
                _ => {}
            }
        }
    }
}

/// The coordinator's end of one transport, for [`drive`].
trait CoordinatorSide {
    fn send(&mut self, msg: &ToWorker);
    /// Waits a little for messages and appends what arrived.
    fn poll(&mut self, out: &mut Vec<Received<ToCoordinator>>);
}

struct IceoryxSide<'a>(&'a mut Endpoint);

impl CoordinatorSide for IceoryxSide<'_> {
    fn send(&mut self, msg: &ToWorker) {
        self.0.send(0, 0, msg).unwrap();
    }
    fn poll(&mut self, out: &mut Vec<Received<ToCoordinator>>) {
        let _ = self.0.wait(Duration::from_millis(200));
        self.0.receive::<ToCoordinator>(None, out).unwrap();
    }
}

struct ZenohSide<'a> {
    /// What Zenoh's inbox wakes.
    ep: &'a Endpoint,
    link: &'a mut CoordinatorLink,
}

impl CoordinatorSide for ZenohSide<'_> {
    fn send(&mut self, msg: &ToWorker) {
        let to = if matches!(msg, ToWorker::Shutdown) {
            0
        } else {
            1
        };
        self.link.send(to, 0, msg).unwrap();
    }
    fn poll(&mut self, out: &mut Vec<Received<ToCoordinator>>) {
        let _ = self.ep.wait(Duration::from_millis(200));
        self.link.receive(out);
    }
}

/// Waits for the echo's hello, then times job/outcome round trips (the
/// first 200 connect the ports and are not timed), then shuts it down.
fn drive(task: &Task, child: &mut std::process::Child, side: &mut dyn CoordinatorSide) -> Vec<f64> {
    let mut inbox = Vec::new();
    'hello: loop {
        side.poll(&mut inbox);
        if inbox
            .drain(..)
            .any(|r| matches!(r.body, Ok(ToCoordinator::Hello { .. })))
        {
            break 'hello;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the echo process ended: {status}");
        }
    }
    let mut times = Vec::with_capacity(ROUND_TRIPS);
    for i in 0..(ROUND_TRIPS + 200) as u64 {
        let t0 = Instant::now();
        side.send(&ToWorker::Job {
            id: i,
            task: task.clone(),
        });
        'wait: loop {
            side.poll(&mut inbox);
            for r in inbox.drain(..) {
                if let Ok(ToCoordinator::Done { id, outcome, .. }) = r.body {
                    if id == i {
                        validate_outcome(task, &outcome, BOUNDS).unwrap();
                        break 'wait;
                    }
                }
            }
            if let Some(status) = child.try_wait().unwrap() {
                panic!("the echo process ended: {status}");
            }
        }
        if i >= 200 {
            times.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    side.send(&ToWorker::Shutdown);
    let _ = child.wait();
    times
}

/// Round trips over Zenoh to an echo in another process.
fn zenoh_round_trips(task: &Task) -> Vec<f64> {
    let run = format!("zenoh-bench-{}", std::process::id());
    let endpoint = std::env::var("FILAMENT_BENCH_LISTEN").unwrap_or_else(|_| {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        format!("tcp/127.0.0.1:{port}")
    });
    // The coordinator's iceoryx2 endpoint is what Zenoh's inbox wakes.
    let ep = Endpoint::open_coordinator(&run).unwrap();
    let listen = ListenOptions {
        endpoint: endpoint.clone(),
        secret: BENCH_SECRET.to_string(),
        scouting: false,
    };
    let mut link = CoordinatorLink::listen(&run, &listen, Default::default()).unwrap();
    let exe = std::env::current_exe().unwrap();
    let mut cmd = match std::env::var("FILAMENT_BENCH_ECHO_NETNS") {
        Ok(ns) => {
            let mut c = std::process::Command::new("ip");
            c.args(["netns", "exec", &ns]).arg(&exe);
            c
        }
        Err(_) => std::process::Command::new(&exe),
    };
    let mut child = cmd
        .env("FILAMENT_ZENOH_ECHO", format!("{run} {endpoint}"))
        .spawn()
        .unwrap();
    let times = drive(
        task,
        &mut child,
        &mut ZenohSide {
            ep: &ep,
            link: &mut link,
        },
    );
    times
}

fn summary(name: &str, mut us: Vec<f64>) {
    us.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let q = |p: f64| us[((us.len() - 1) as f64 * p) as usize];
    println!(
        "{name:<34} median {:>7.1} µs   p90 {:>7.1} µs   p99 {:>7.1} µs   ({} round trips)",
        q(0.5),
        q(0.9),
        q(0.99),
        us.len()
    );
}

fn main() {
    if let Ok(run) = std::env::var("FILAMENT_IPC_ECHO") {
        echo(&run);
        return;
    }
    if let Ok(v) = std::env::var("FILAMENT_ZENOH_ECHO") {
        let (run, endpoint) = v.split_once(' ').expect("RUN ENDPOINT");
        zenoh_echo(run, endpoint);
        return;
    }
    let run = format!("ipc-bench-{}", std::process::id());
    let mut ep = Endpoint::open(&run, Side::Coordinator).unwrap();
    let mut child = std::process::Command::new(std::env::current_exe().unwrap())
        .env("FILAMENT_IPC_ECHO", &run)
        .spawn()
        .unwrap();
    let task = task();
    let mut buf = Vec::new();
    filament::protocol::encode(
        &ToWorker::Job {
            id: 0,
            task: task.clone(),
        },
        &mut buf,
    );
    let job_bytes = buf.len();
    filament::protocol::encode(
        &ToCoordinator::Done {
            id: 0,
            outcome: outcome(),
            stats: WorkerStats::default(),
        },
        &mut buf,
    );
    println!(
        "payload: job {job_bytes} bytes, outcome {} bytes (100 waypoints)",
        buf.len()
    );

    let times = drive(&task, &mut child, &mut IceoryxSide(&mut ep));
    summary("iceoryx2, two processes", times);
    let zenoh = zenoh_round_trips(&task);
    let over = std::env::var("FILAMENT_BENCH_LISTEN").map_or("loopback".to_string(), |e| e);
    summary(&format!("zenoh tcp, two processes ({over})"), zenoh);

    // The thread pool's path: a task over one channel, the outcome back over another.
    let (to_thread, rx) = mpsc::channel::<Task>();
    let (tx, from_thread) = mpsc::channel::<(Task, TaskOutcome)>();
    let reply = outcome();
    let worker = std::thread::spawn(move || {
        for t in rx {
            tx.send((t, reply.clone())).unwrap();
        }
    });
    let mut times = Vec::with_capacity(ROUND_TRIPS);
    for i in 0..ROUND_TRIPS + 200 {
        let t0 = Instant::now();
        to_thread.send(task.clone()).unwrap();
        let _ = from_thread.recv().unwrap();
        if i >= 200 {
            times.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    drop(to_thread);
    worker.join().unwrap();
    summary("in-process threads (mpsc)", times);
}
