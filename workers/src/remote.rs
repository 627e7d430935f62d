//! The Zenoh transport, for workers on other hosts. The coordinator is a
//! Zenoh peer listening on an explicit endpoint (`tcp/ADDR:PORT`); each
//! remote worker is a Zenoh client connecting to it. Multicast scouting and
//! gossip are off unless asked for, so nothing is discovered or routed
//! beyond that one link. Per run NAME:
//!
//! - `filament/NAME/to-worker/ID` (hex) and `filament/NAME/to-worker/all`:
//!   coordinator → worker, the same [`MessageHeader`] + bincode payload as
//!   over iceoryx2, in one buffer ([`MessageHeader::to_bytes`]);
//! - `filament/NAME/to-coordinator`: worker → coordinator;
//! - `filament/NAME/file/SHA256`: a queryable that serves the run's files
//!   (problem, URDF, SRDF, meshes) by content hash;
//! - `filament/NAME/coordinator`: a liveliness token, so that a worker
//!   notices its coordinator is gone.
//!
//! Who may connect is Zenoh's own user/password authentication (an HMAC
//! challenge on every new link): the coordinator accepts the one user
//! `filament` with the run's secret; a peer without it cannot open a
//! session, so it can neither receive jobs nor publish outcomes.

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

use serde::de::DeserializeOwned;
use serde::Serialize;
use zenoh::qos::CongestionControl;
use zenoh::sample::SampleKind;
use zenoh::Wait;

use filament::protocol::{self, FileRef, ToCoordinator, ToWorker, MAX_MESSAGE_BYTES};

use crate::ipc::{open_message, MessageHeader, Received, Terminate, Waker};

/// The user name every worker authenticates as; the secret is the password.
const USER: &str = "filament";

/// How long a worker waits for a file it asked the coordinator for.
const FILE_TIMEOUT: Duration = Duration::from_secs(60);

/// A worker that reaches the coordinator's port but cannot open a session
/// for this long was refused (the wrong secret).
const REFUSED_AFTER: Duration = Duration::from_secs(5);

/// A worker whose coordinator's liveliness token has been gone this long
/// leaves (a short partition heals well within it, and the worker rejoins).
pub const COORDINATOR_LOST_GRACE: Duration = Duration::from_secs(30);

/// A Zenoh endpoint as the command line gives it: `tcp/HOST:PORT`.
pub fn check_endpoint(endpoint: &str, flag: &str) -> anyhow::Result<()> {
    let Some(addr) = endpoint.strip_prefix("tcp/") else {
        anyhow::bail!(
            "{flag} {endpoint}: expected tcp/HOST:PORT (e.g. tcp/192.168.1.10:7447); only TCP is built in"
        );
    };
    let port_ok = addr
        .rsplit_once(':')
        .is_some_and(|(host, port)| !host.is_empty() && port.parse::<u16>().is_ok());
    if !port_ok {
        anyhow::bail!("{flag} {endpoint}: expected tcp/HOST:PORT with a port number");
    }
    Ok(())
}

/// Reads a run secret: the first line of `path`, at least 16 characters.
pub fn read_secret(path: &Path) -> anyhow::Result<String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| anyhow::anyhow!("{}: cannot read the secret: {e}", path.display()))?;
    let secret = text.lines().next().unwrap_or("").trim().to_string();
    if secret.len() < 16 || secret.contains(':') {
        anyhow::bail!(
            "{}: the secret must be one line of at least 16 characters without `:`",
            path.display()
        );
    }
    Ok(secret)
}

/// A new random secret: 32 bytes from the OS-seeded CSPRNG, hex.
pub fn generate_secret() -> String {
    let bytes: [u8; 32] = rand::random();
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn key(run: &str, what: &str) -> String {
    format!("filament/{run}/{what}")
}

fn worker_key(run: &str, worker: u64) -> String {
    if worker == 0 {
        key(run, "to-worker/all")
    } else {
        key(run, &format!("to-worker/{worker:016x}"))
    }
}

fn zerr(what: &str, e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("{what}: {e}")
}

/// The Zenoh settings both ends share: explicit endpoints only, no
/// multicast scouting (unless `scouting`), no gossip.
fn base_config(mode: &str, scouting: bool) -> anyhow::Result<zenoh::Config> {
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, k: &str, v: &str| {
        c.insert_json5(k, v)
            .map_err(|e| anyhow::anyhow!("zenoh setting {k} = {v}: {e}"))
    };
    set(&mut c, "mode", &format!("\"{mode}\""))?;
    set(&mut c, "scouting/multicast/enabled", &scouting.to_string())?;
    set(&mut c, "scouting/gossip/enabled", "false")?;
    // Zenoh's own admin space and timestamps are not used.
    set(&mut c, "adminspace/enabled", "false")?;
    set(&mut c, "timestamping/enabled", "false")?;
    Ok(c)
}

/// Encodes `msg` behind its header (into `buf`, reused) and puts it on
/// `key`: reliable, blocking rather than dropping when the link is full,
/// and sent at once (no batching: a job waits for its answer).
fn put_message<T: Serialize>(
    z: &zenoh::Session,
    key: &str,
    buf: &mut Vec<u8>,
    session: u64,
    worker: u64,
    msg: &T,
) -> anyhow::Result<()> {
    protocol::encode(msg, buf);
    let mut bytes = Vec::with_capacity(MessageHeader::ENCODED_LEN + buf.len());
    bytes.extend_from_slice(&MessageHeader::new(session, worker, buf.len()).to_bytes());
    bytes.extend_from_slice(buf);
    put_bytes(z, key, bytes)
}

fn put_bytes(z: &zenoh::Session, key: &str, bytes: Vec<u8>) -> anyhow::Result<()> {
    z.put(key, bytes)
        .congestion_control(CongestionControl::Block)
        .express(true)
        .wait()
        .map_err(|e| zerr("zenoh put", e))
}

/// Opens a received buffer: the header, then the checks every transport applies.
fn unframe<T: DeserializeOwned>(bytes: &[u8]) -> Received<T> {
    if bytes.len() > MessageHeader::ENCODED_LEN + MAX_MESSAGE_BYTES {
        return Received {
            worker: 0,
            session: 0,
            body: Err(protocol::DecodeError::TooLarge(bytes.len())),
        };
    }
    match MessageHeader::split(bytes) {
        None => Received {
            worker: 0,
            session: 0,
            body: Err(protocol::DecodeError::Malformed(format!(
                "{} bytes, shorter than a header",
                bytes.len()
            ))),
        },
        Some((h, payload)) => Received {
            worker: h.worker,
            session: h.session,
            body: open_message(&h, payload),
        },
    }
}

/// The coordinator's end: listens, serves the run's files, and hands what
/// workers send to the coordinator's thread (waking it through iceoryx2,
/// which it already waits on).
pub struct CoordinatorLink {
    session: zenoh::Session,
    run: String,
    inbox: mpsc::Receiver<Vec<u8>>,
    forwarder: Option<std::thread::JoinHandle<()>>,
    _token: zenoh::liveliness::LivelinessToken,
    _files: zenoh::query::Queryable<()>,
    buf: Vec<u8>,
}

/// What a coordinator listens on and who it lets in.
pub struct ListenOptions {
    pub endpoint: String,
    pub secret: String,
    pub scouting: bool,
}

impl CoordinatorLink {
    /// Listens on `opts.endpoint` for run `run`; `files`: the run's files by
    /// SHA-256, served to workers that ask.
    pub fn listen(
        run: &str,
        opts: &ListenOptions,
        files: HashMap<String, Arc<Vec<u8>>>,
    ) -> anyhow::Result<Self> {
        check_endpoint(&opts.endpoint, "--listen")?;
        let mut c = base_config("peer", opts.scouting)?;
        c.insert_json5("listen/endpoints", &format!("[\"{}\"]", opts.endpoint))
            .map_err(|e| zerr("--listen", e))?;
        // Zenoh reads the accepted credentials from a file: one only this
        // user can read (mode 0600), removed once the session is open.
        let mut dict = tempfile::NamedTempFile::new()
            .map_err(|e| anyhow::anyhow!("a file for the run's credentials: {e}"))?;
        writeln!(dict, "{USER}:{}", opts.secret)
            .and_then(|_| dict.flush())
            .map_err(|e| anyhow::anyhow!("{}: {e}", dict.path().display()))?;
        let path_json =
            serde_json::to_string(&dict.path().display().to_string()).expect("a string");
        c.insert_json5("transport/auth/usrpwd/dictionary_file", &path_json)
            .map_err(|e| zerr("authentication", e))?;
        let opened = zenoh::open(c).wait();
        drop(dict);
        let session = opened.map_err(|e| {
            anyhow::anyhow!(
                "--listen {}: cannot listen: {e} (is the address this host's, and the port free?)",
                opts.endpoint
            )
        })?;
        let token = session
            .liveliness()
            .declare_token(key(run, "coordinator"))
            .wait()
            .map_err(|e| zerr("liveliness token", e))?;
        let files = Arc::new(files);
        let prefix = key(run, "file/");
        let queryable = session
            .declare_queryable(key(run, "file/*"))
            .callback(move |query| {
                let k = query.key_expr().as_str().to_string();
                let sha = k.strip_prefix(&prefix).unwrap_or("");
                let _ = match files.get(sha) {
                    Some(bytes) => query
                        .reply(query.key_expr().clone(), bytes.as_slice())
                        .wait(),
                    None => query.reply_err("no such file in this run").wait(),
                };
            })
            .wait()
            .map_err(|e| zerr("file queryable", e))?;
        let subscriber = session
            .declare_subscriber(key(run, "to-coordinator"))
            .wait()
            .map_err(|e| zerr("subscriber", e))?;
        let (tx, rx) = mpsc::channel();
        let waker_run = run.to_string();
        let forwarder = std::thread::Builder::new()
            .name("zenoh-inbox".into())
            .spawn(move || {
                let Ok(waker) = Waker::open(&waker_run) else {
                    return;
                };
                while let Ok(sample) = subscriber.recv() {
                    if tx.send(sample.payload().to_bytes().into_owned()).is_err() {
                        break;
                    }
                    waker.wake();
                }
            })
            .map_err(|e| anyhow::anyhow!("cannot start a thread: {e}"))?;
        Ok(CoordinatorLink {
            session,
            run: run.to_string(),
            inbox: rx,
            forwarder: Some(forwarder),
            _token: token,
            _files: queryable,
            buf: Vec::new(),
        })
    }

    /// Sends `msg` to remote worker `to` (0: every remote worker).
    pub fn send(&mut self, to: u64, session: u64, msg: &ToWorker) -> anyhow::Result<()> {
        let key = worker_key(&self.run, to);
        put_message(&self.session, &key, &mut self.buf, session, to, msg)
    }

    /// Every message that arrived, decoded or with why not.
    pub fn receive(&mut self, out: &mut Vec<Received<ToCoordinator>>) {
        while let Ok(bytes) = self.inbox.try_recv() {
            out.push(unframe(&bytes));
        }
    }
}

impl Drop for CoordinatorLink {
    fn drop(&mut self) {
        let _ = self.session.close().wait();
        if let Some(t) = self.forwarder.take() {
            let _ = t.join();
        }
    }
}

/// Where a remote worker connects and how it proves it may.
#[derive(Clone, Debug)]
pub struct ConnectOptions {
    pub endpoint: String,
    pub secret: String,
    pub scouting: bool,
    /// Fetched files are kept here, by SHA-256 (checked again when read).
    pub cache_dir: PathBuf,
}

/// A remote worker's end.
pub struct WorkerLink {
    session: zenoh::Session,
    run: String,
    subscriber:
        zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    broadcast:
        zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    pending: Vec<Vec<u8>>,
    sender: WorkerSender,
    coordinator: CoordinatorWatch,
    _watch: zenoh::pubsub::Subscriber<()>,
    cache_dir: PathBuf,
}

/// Since when the coordinator's liveliness token has been gone (`None`:
/// present, or not seen yet).
type CoordinatorWatch = Arc<Mutex<Option<Instant>>>;

impl WorkerLink {
    /// Connects to the coordinator at `opts.endpoint` for run `run`, as
    /// worker `id`, trying for up to `join_timeout` while nothing answers.
    pub fn connect(
        run: &str,
        id: u64,
        opts: &ConnectOptions,
        join_timeout: Duration,
    ) -> anyhow::Result<Self> {
        check_endpoint(&opts.endpoint, "--connect")?;
        let mut c = base_config("client", opts.scouting)?;
        c.insert_json5("connect/endpoints", &format!("[\"{}\"]", opts.endpoint))
            .map_err(|e| zerr("--connect", e))?;
        let user = serde_json::to_string(USER).expect("a string");
        let password = serde_json::to_string(&opts.secret).expect("a string");
        c.insert_json5("transport/auth/usrpwd/user", &user)
            .map_err(|e| zerr("authentication", e))?;
        c.insert_json5("transport/auth/usrpwd/password", &password)
            .map_err(|e| zerr("authentication", e))?;
        // A worker may start before its coordinator: nothing answering is
        // retried until `join_timeout`; a coordinator that answers and
        // refuses (the wrong secret) is final.
        let started = Instant::now();
        let session = loop {
            match zenoh::open(c.clone()).wait() {
                Ok(s) => break s,
                Err(e) => {
                    let addr = opts.endpoint.trim_start_matches("tcp/");
                    // Something accepts TCP there but the session failed:
                    // the coordinator refused the secret, or (through a
                    // proxy or while it starts) is not up yet; a few
                    // seconds of retries tell them apart.
                    if tcp_reachable(addr) && started.elapsed() >= REFUSED_AFTER.min(join_timeout) {
                        anyhow::bail!(
                            "--connect {}: the coordinator there refused this worker: the secret (--secret-file or FILAMENT_SECRET) is not the run's ({e})",
                            opts.endpoint
                        );
                    }
                    if started.elapsed() >= join_timeout {
                        anyhow::bail!(
                            "--connect {}: nothing answers there (tried for {:.0} s): start the coordinator with --listen {} first, or check the address and port",
                            opts.endpoint,
                            join_timeout.as_secs_f64(),
                            opts.endpoint
                        );
                    }
                    std::thread::sleep(Duration::from_millis(250));
                }
            }
        };
        let sub = |k: String| {
            session
                .declare_subscriber(k)
                .wait()
                .map_err(|e| zerr("subscriber", e))
        };
        let subscriber = sub(worker_key(run, id))?;
        let broadcast = sub(worker_key(run, 0))?;
        let lost_since = CoordinatorWatch::default();
        let w = lost_since.clone();
        let watcher = session
            .liveliness()
            .declare_subscriber(key(run, "coordinator"))
            .history(true)
            .callback(move |s| {
                if let Ok(mut lost) = w.lock() {
                    *lost = match s.kind() {
                        SampleKind::Put => None,
                        SampleKind::Delete => Some(Instant::now()),
                    };
                }
            })
            .wait()
            .map_err(|e| zerr("liveliness", e))?;
        let sender = WorkerSender {
            session: session.clone(),
            key: key(run, "to-coordinator"),
            buf: Vec::new(),
        };
        Ok(WorkerLink {
            session,
            run: run.to_string(),
            subscriber,
            broadcast,
            pending: Vec::new(),
            sender,
            coordinator: lost_since,
            _watch: watcher,
            cache_dir: opts.cache_dir.clone(),
        })
    }

    /// A second sender on the same session, for the heartbeat thread.
    pub fn sender(&self) -> WorkerSender {
        WorkerSender {
            session: self.session.clone(),
            key: self.sender.key.clone(),
            buf: Vec::new(),
        }
    }

    pub fn send(&mut self, id: u64, session: u64, msg: &ToCoordinator) -> anyhow::Result<()> {
        self.sender.send(id, session, msg)
    }

    /// Sends arbitrary bytes to the coordinator (tests inject garbage).
    pub fn send_raw(&mut self, bytes: Vec<u8>) -> anyhow::Result<()> {
        put_bytes(&self.session, &self.sender.key, bytes)
    }

    fn drain(&mut self) {
        for s in [&self.subscriber, &self.broadcast] {
            while let Ok(Some(sample)) = s.try_recv() {
                self.pending.push(sample.payload().to_bytes().into_owned());
            }
        }
    }

    /// Blocks until a message is waiting or `timeout` passes.
    pub fn wait(&mut self, timeout: Duration) -> Result<(), Terminate> {
        self.drain();
        if self.pending.is_empty() {
            // The addressed subscriber carries nearly everything; a
            // broadcast (shutdown) is picked up at the next drain.
            if let Ok(Some(sample)) = self
                .subscriber
                .recv_timeout(timeout.min(Duration::from_millis(100)))
            {
                self.pending.push(sample.payload().to_bytes().into_owned());
            }
            self.drain();
        }
        Ok(())
    }

    pub fn receive(&mut self, out: &mut Vec<Received<ToWorker>>) {
        self.drain();
        for bytes in self.pending.drain(..) {
            out.push(unframe(&bytes));
        }
    }

    /// False once the coordinator's token has been gone for
    /// [`COORDINATOR_LOST_GRACE`].
    pub fn coordinator_alive(&self) -> bool {
        self.coordinator.lock().map_or(true, |l| {
            l.is_none_or(|t| t.elapsed() < COORDINATOR_LOST_GRACE)
        })
    }

    /// The bytes of `file`: from the cache when it holds them with the
    /// right hash, else from the coordinator (then cached). `Err` when the
    /// coordinator does not have it, or what came has another hash.
    pub fn fetch(&self, file: &FileRef) -> anyhow::Result<Vec<u8>> {
        fetch_file(&self.session, &self.run, &self.cache_dir, file)
    }
}

/// A worker's second sender (heartbeats), on the same Zenoh session.
pub struct WorkerSender {
    session: zenoh::Session,
    key: String,
    buf: Vec<u8>,
}

impl WorkerSender {
    pub fn send(&mut self, id: u64, session: u64, msg: &ToCoordinator) -> anyhow::Result<()> {
        put_message(&self.session, &self.key, &mut self.buf, session, id, msg)
    }
}

/// Whether a TCP connection to `addr` (HOST:PORT) opens within a second.
fn tcp_reachable(addr: &str) -> bool {
    use std::net::ToSocketAddrs;
    addr.to_socket_addrs().is_ok_and(|mut it| {
        it.any(|a| std::net::TcpStream::connect_timeout(&a, Duration::from_secs(1)).is_ok())
    })
}

fn valid_sha(s: &str) -> bool {
    s.len() == 64
        && s.bytes()
            .all(|b| b.is_ascii_hexdigit() && !b.is_ascii_uppercase())
}

fn fetch_file(
    session: &zenoh::Session,
    run: &str,
    cache_dir: &Path,
    file: &FileRef,
) -> anyhow::Result<Vec<u8>> {
    if !valid_sha(&file.sha256) {
        anyhow::bail!(
            "{}: announced hash `{}` is not a SHA-256",
            file.name,
            file.sha256
        );
    }
    let cached = cache_dir.join("files").join(&file.sha256);
    if let Ok(bytes) = std::fs::read(&cached) {
        if filament::problem::sha256_hex(&bytes) == file.sha256 {
            return Ok(bytes);
        }
        // A damaged cache entry is fetched again, never used.
        let _ = std::fs::remove_file(&cached);
    }
    let replies = session
        .get(key(run, &format!("file/{}", file.sha256)))
        .timeout(FILE_TIMEOUT)
        .wait()
        .map_err(|e| zerr(&format!("{}: cannot ask the coordinator", file.name), e))?;
    let mut why = "no answer".to_string();
    while let Ok(reply) = replies.recv() {
        match reply.result() {
            Ok(sample) => {
                let bytes = sample.payload().to_bytes().into_owned();
                let got = filament::problem::sha256_hex(&bytes);
                if got != file.sha256 {
                    anyhow::bail!(
                        "{}: the coordinator sent content with SHA-256 {got}, not the announced {}",
                        file.name,
                        file.sha256
                    );
                }
                store(cache_dir, &file.sha256, &bytes);
                return Ok(bytes);
            }
            Err(e) => why = String::from_utf8_lossy(&e.payload().to_bytes()).into_owned(),
        }
    }
    anyhow::bail!(
        "{}: the coordinator did not send it within {} s ({why})",
        file.name,
        FILE_TIMEOUT.as_secs()
    )
}

/// Caches `bytes` under their hash; a cache that cannot be written only
/// costs a fetch next time.
fn store(cache_dir: &Path, sha: &str, bytes: &[u8]) {
    let dir = cache_dir.join("files");
    if std::fs::create_dir_all(&dir).is_err() {
        return;
    }
    let tmp = dir.join(format!(".{sha}.{}", std::process::id()));
    if std::fs::write(&tmp, bytes).is_ok() {
        let _ = std::fs::rename(&tmp, dir.join(sha));
    }
}

/// The default cache: `$XDG_CACHE_HOME/filament`, else `~/.cache/filament`,
/// else the temporary directory's `filament-cache`.
pub fn default_cache_dir() -> PathBuf {
    if let Some(x) = std::env::var_os("XDG_CACHE_HOME").filter(|v| !v.is_empty()) {
        return PathBuf::from(x).join("filament");
    }
    if let Some(h) = std::env::var_os("HOME").filter(|v| !v.is_empty()) {
        return PathBuf::from(h).join(".cache").join("filament");
    }
    std::env::temp_dir().join("filament-cache")
}
