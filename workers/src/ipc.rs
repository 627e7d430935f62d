//! The iceoryx2 transport between a coordinator and its workers, shared by
//! both crates. Per run NAME there are four services:
//!
//! - `filament/NAME/to-workers`: publish-subscribe, coordinator → every
//!   worker; the header names the addressee (0: all), the others skip it;
//! - `filament/NAME/to-coordinator`: publish-subscribe, workers → coordinator;
//! - `filament/NAME/wake-workers`, `filament/NAME/wake-coordinator`: events,
//!   so that both sides block instead of polling.
//!
//! Every message is a fixed `#[repr(C)]` [`MessageHeader`] plus a byte-slice
//! payload: a bincode 2 encoding of a `filament::protocol` message. Limits
//! are set explicitly (iceoryx2's defaults are small and lossy), overflow
//! never overwrites, and payload slices grow on demand.

use std::time::Duration;

use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use serde::de::DeserializeOwned;
use serde::Serialize;

use filament::protocol::{self, DecodeError, PROTOCOL_VERSION};

/// The most workers one run accepts.
pub const MAX_WORKERS: usize = 64;

/// Messages one publisher may have queued for one subscriber.
const CONNECTION_BUFFER: usize = 16;

/// "FLMT": a header that does not start with it is not ours.
pub const MAGIC: u32 = 0x464c_4d54;

/// The fixed-size part of every message.
#[derive(Debug, Default, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("filament_MessageHeader")]
pub struct MessageHeader {
    pub magic: u32,
    pub version: u16,
    pub reserved: u16,
    /// The coordinator start this message belongs to ([`Setup::session`];
    /// 0 in a worker's hello, before it knows one).
    ///
    /// [`Setup::session`]: filament::protocol::Setup::session
    pub session: u64,
    /// To workers: the addressee (0: every worker). To the coordinator: the sender.
    pub worker: u64,
    /// Payload length in bytes (checked against the slice).
    pub payload_len: u64,
}

type Pub = Publisher<ipc::Service, [u8], MessageHeader>;
type Sub = Subscriber<ipc::Service, [u8], MessageHeader>;

/// Which end of a run this endpoint is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    Coordinator,
    Worker,
}

/// One process's (or thread's) connection to a run.
pub struct Endpoint {
    node: Node<ipc::Service>,
    publisher: Pub,
    subscriber: Sub,
    notifier: Notifier<ipc::Service>,
    listener: Listener<ipc::Service>,
    buf: Vec<u8>,
}

/// A received message: the header's worker id and session, and the decoded
/// body or why it could not be decoded (the message is then dropped).
#[derive(Debug)]
pub struct Received<T> {
    pub worker: u64,
    pub session: u64,
    pub body: Result<T, DecodeError>,
}

/// The iceoryx2 node name of run `run`'s coordinator: one alive node with
/// it means the run name is taken.
fn coordinator_node_name(run: &str) -> String {
    format!("filament-coordinator/{run}")
}

fn service_name(run: &str, what: &str) -> anyhow::Result<ServiceName> {
    let name = format!("filament/{run}/{what}");
    ServiceName::new(&name).map_err(|e| anyhow::anyhow!("service name `{name}`: {e:?}"))
}

/// Nodes one run's services admit: every worker's two endpoints, and spares.
const MAX_NODES: usize = 2 * MAX_WORKERS + 16;

/// Event service `what` of run `run`, opened or created with the same limits
/// by every endpoint (iceoryx2 refuses an open that asks for more).
fn event_service(
    node: &Node<ipc::Service>,
    run: &str,
    what: &str,
) -> anyhow::Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>> {
    node.service_builder(&service_name(run, what)?)
        .event()
        .max_notifiers(2 * MAX_WORKERS + 8)
        .max_listeners(MAX_WORKERS + 8)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| anyhow::anyhow!("event {what} of run {run}: {e:?}"))
}

/// Quiet iceoryx2's own logging (it warns when no config file exists).
pub fn quiet_logs() {
    set_log_level_from_env_or(LogLevel::Error);
}

impl Endpoint {
    /// Connects to run `run` as `side`, creating the services if this is
    /// the first endpoint. `heartbeat`: a second endpoint of a worker, for
    /// its heartbeat thread (it only publishes).
    pub fn open(run: &str, side: Side) -> anyhow::Result<Self> {
        Self::open_with(run, side, NodeBuilder::new())
    }

    /// The endpoint of run `run`'s coordinator: refused while another
    /// coordinator of that name is alive on this machine (its iceoryx2
    /// node carries the run's name), so two runs never share services.
    pub fn open_coordinator(run: &str) -> anyhow::Result<Self> {
        quiet_logs();
        if let Some(pid) = coordinator_of(run) {
            anyhow::bail!(
                "run name `{run}` is in use by another coordinator on this machine (pid {pid}); choose another --run NAME, or leave --run out for a unique one"
            );
        }
        let name = NodeName::new(&coordinator_node_name(run))
            .map_err(|e| anyhow::anyhow!("run name `{run}`: {e:?}"))?;
        Self::open_with(run, Side::Coordinator, NodeBuilder::new().name(&name))
    }

    fn open_with(run: &str, side: Side, builder: NodeBuilder) -> anyhow::Result<Self> {
        quiet_logs();
        let node = builder
            .create::<ipc::Service>()
            .map_err(|e| anyhow::anyhow!("iceoryx2 node: {e:?}"))?;
        let nodes = MAX_NODES;
        let pubsub = |what: &str, publishers: usize, subscribers: usize, buffer: usize| {
            node.service_builder(&service_name(run, what)?)
                .publish_subscribe::<[u8]>()
                .user_header::<MessageHeader>()
                .max_publishers(publishers)
                .max_subscribers(subscribers)
                .max_nodes(nodes)
                .subscriber_max_buffer_size(buffer)
                .history_size(0)
                .enable_safe_overflow(false)
                .open_or_create()
                .map_err(|e| anyhow::anyhow!("service {what} of run {run}: {e:?}"))
        };
        // Port counts for the worst case: every worker's publishers (main +
        // heartbeat), and a spare for tools and tests. The buffer is per
        // connection (one publisher → one subscriber), and each side has at
        // most a few messages in flight to the other (one job per worker),
        // so it stays small: connections are allocated in full in /dev/shm.
        let to_workers = pubsub("to-workers", 4, MAX_WORKERS + 4, CONNECTION_BUFFER)?;
        let to_coordinator = pubsub("to-coordinator", 2 * MAX_WORKERS + 4, 4, CONNECTION_BUFFER)?;
        let wake_workers = event_service(&node, run, "wake-workers")?;
        let wake_coordinator = event_service(&node, run, "wake-coordinator")?;
        let (out, inp, wake_out, wake_in) = match side {
            Side::Coordinator => (
                &to_workers,
                &to_coordinator,
                &wake_workers,
                &wake_coordinator,
            ),
            Side::Worker => (
                &to_coordinator,
                &to_workers,
                &wake_coordinator,
                &wake_workers,
            ),
        };
        let publisher = out
            .publisher_builder()
            .initial_max_slice_len(64 << 10)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            // A coordinator must not block on a stalled worker's full
            // buffer (that worker is given up by its heartbeat); a worker's
            // outcome must not be lost.
            .backpressure_strategy(match side {
                Side::Coordinator => BackpressureStrategy::DiscardData,
                Side::Worker => BackpressureStrategy::RetryUntilDelivered,
            })
            .max_loaned_samples(4)
            .create()
            .map_err(|e| anyhow::anyhow!("publisher: {e:?}"))?;
        let subscriber = inp
            .subscriber_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("subscriber: {e:?}"))?;
        let notifier = wake_out
            .notifier_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("notifier: {e:?}"))?;
        let listener = wake_in
            .listener_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("listener: {e:?}"))?;
        Ok(Endpoint {
            node,
            publisher,
            subscriber,
            notifier,
            listener,
            buf: Vec::new(),
        })
    }

    /// Sends `message` (to worker `worker`, 0 for all, from a coordinator;
    /// with the sender's id from a worker) in `session`, and wakes the other side.
    pub fn send<T: Serialize>(
        &mut self,
        worker: u64,
        session: u64,
        message: &T,
    ) -> anyhow::Result<()> {
        let mut buf = std::mem::take(&mut self.buf);
        protocol::encode(message, &mut buf);
        let r = self.send_raw(MessageHeader::new(session, worker, buf.len()), &buf);
        self.buf = buf;
        r
    }

    /// Sends arbitrary bytes under `header` (tests use it to inject garbage).
    pub fn send_raw(&mut self, header: MessageHeader, payload: &[u8]) -> anyhow::Result<()> {
        let sample = self
            .publisher
            .loan_slice_uninit(payload.len())
            .map_err(|e| anyhow::anyhow!("loan of {} bytes: {e:?}", payload.len()))?;
        let mut sample = sample.write_from_slice(payload);
        *sample.user_header_mut() = header;
        sample.send().map_err(|e| anyhow::anyhow!("send: {e:?}"))?;
        self.notifier
            .notify()
            .map_err(|e| anyhow::anyhow!("notify: {e:?}"))?;
        Ok(())
    }

    /// Drains every waiting message. `for_worker`: a worker's id, so that
    /// messages addressed to other workers are skipped undecoded.
    pub fn receive<T: DeserializeOwned>(
        &self,
        for_worker: Option<u64>,
        out: &mut Vec<Received<T>>,
    ) -> anyhow::Result<()> {
        while let Some(sample) = self
            .subscriber
            .receive()
            .map_err(|e| anyhow::anyhow!("receive: {e:?}"))?
        {
            let h = *sample.user_header();
            if let Some(me) = for_worker {
                if h.worker != 0 && h.worker != me {
                    continue;
                }
            }
            let body = open_message(&h, sample.payload());
            out.push(Received {
                worker: h.worker,
                session: h.session,
                body,
            });
        }
        Ok(())
    }

    /// Blocks until the other side signals or `timeout` passes. Returns
    /// `Err` when this process was asked to terminate (Ctrl-C, SIGTERM).
    pub fn wait(&self, timeout: Duration) -> Result<(), Terminate> {
        // A signal interrupts the wait; the node then reports it.
        let _ = self.listener.timed_wait(|_| {}, timeout);
        self.node.wait(Duration::ZERO).map_err(|_| Terminate)
    }

    /// Returns at once: `Err` if termination was requested.
    pub fn check_signals(&self) -> Result<(), Terminate> {
        self.node.wait(Duration::ZERO).map_err(|_| Terminate)
    }

    /// Releases the resources of processes that died holding ports of any
    /// run (a SIGKILLed worker), so that their slots can be reused.
    pub fn cleanup_dead_nodes(&self) {
        let _ = self.node.try_cleanup_dead_nodes();
    }
}

/// Checks a received header against its payload and decodes the payload:
/// the same rules for every transport.
pub fn open_message<T: DeserializeOwned>(
    h: &MessageHeader,
    payload: &[u8],
) -> Result<T, DecodeError> {
    if h.magic != MAGIC {
        Err(DecodeError::Malformed(format!(
            "header magic {:#x}",
            h.magic
        )))
    } else if h.version != PROTOCOL_VERSION {
        Err(DecodeError::Malformed(format!(
            "protocol version {} (this is {PROTOCOL_VERSION})",
            h.version
        )))
    } else if h.payload_len != payload.len() as u64 {
        Err(DecodeError::Malformed(format!(
            "header says {} bytes, payload has {}",
            h.payload_len,
            payload.len()
        )))
    } else {
        protocol::decode(payload)
    }
}

impl MessageHeader {
    /// The header of a message of ours.
    pub fn new(session: u64, worker: u64, payload_len: usize) -> Self {
        MessageHeader {
            magic: MAGIC,
            version: PROTOCOL_VERSION,
            reserved: 0,
            session,
            worker,
            payload_len: payload_len as u64,
        }
    }

    /// Bytes of [`Self::to_bytes`].
    pub const ENCODED_LEN: usize = 32;

    /// Little-endian, fixed layout: for transports that carry bytes only.
    pub fn to_bytes(&self) -> [u8; Self::ENCODED_LEN] {
        let mut b = [0u8; Self::ENCODED_LEN];
        b[0..4].copy_from_slice(&self.magic.to_le_bytes());
        b[4..6].copy_from_slice(&self.version.to_le_bytes());
        b[6..8].copy_from_slice(&self.reserved.to_le_bytes());
        b[8..16].copy_from_slice(&self.session.to_le_bytes());
        b[16..24].copy_from_slice(&self.worker.to_le_bytes());
        b[24..32].copy_from_slice(&self.payload_len.to_le_bytes());
        b
    }

    /// The header at the front of `bytes` and the rest; `None` when too short.
    pub fn split(bytes: &[u8]) -> Option<(MessageHeader, &[u8])> {
        if bytes.len() < Self::ENCODED_LEN {
            return None;
        }
        let u64_at = |i: usize| u64::from_le_bytes(bytes[i..i + 8].try_into().expect("8 bytes"));
        let h = MessageHeader {
            magic: u32::from_le_bytes(bytes[0..4].try_into().expect("4 bytes")),
            version: u16::from_le_bytes(bytes[4..6].try_into().expect("2 bytes")),
            reserved: u16::from_le_bytes(bytes[6..8].try_into().expect("2 bytes")),
            session: u64_at(8),
            worker: u64_at(16),
            payload_len: u64_at(24),
        };
        Some((h, &bytes[Self::ENCODED_LEN..]))
    }
}

/// Wakes run `run`'s coordinator from another thread (one whose messages
/// arrive by another transport): an iceoryx2 notifier of its own node.
pub struct Waker {
    _node: Node<ipc::Service>,
    notifier: Notifier<ipc::Service>,
}

impl Waker {
    pub fn open(run: &str) -> anyhow::Result<Self> {
        quiet_logs();
        let node = NodeBuilder::new()
            .create::<ipc::Service>()
            .map_err(|e| anyhow::anyhow!("iceoryx2 node: {e:?}"))?;
        let notifier = event_service(&node, run, "wake-coordinator")?
            .notifier_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("notifier: {e:?}"))?;
        Ok(Waker {
            _node: node,
            notifier,
        })
    }

    pub fn wake(&self) {
        let _ = self.notifier.notify();
    }
}

/// The process id of the coordinator of run `run` alive on this machine, if any.
pub fn coordinator_of(run: &str) -> Option<u32> {
    let name = coordinator_node_name(run);
    let mut found = None;
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Alive(view) = &state {
            if let Some(d) = view.details() {
                if d.name().as_str() == name {
                    found = Some(d.process_id().value() as u32);
                    return CallbackProgression::Stop;
                }
            }
        }
        CallbackProgression::Continue
    });
    found
}

/// Ctrl-C or SIGTERM was received.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Terminate;

/// Whether process `pid` is alive (Linux: its /proc entry exists).
pub fn process_alive(pid: u32) -> bool {
    let proc_dir = std::path::Path::new("/proc");
    if !proc_dir.exists() {
        return true;
    }
    match std::fs::read_to_string(proc_dir.join(pid.to_string()).join("stat")) {
        // A zombie (state Z) has exited.
        Ok(stat) => !stat
            .rsplit_once(')')
            .is_some_and(|(_, rest)| rest.trim_start().starts_with('Z')),
        Err(_) => false,
    }
}
