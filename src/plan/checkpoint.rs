//! Checkpoints (filament-checkpoint/2): a run's consumed outcomes, in the
//! search's order, appended to a file as they are consumed. Because the
//! search is a deterministic function of those outcomes, replaying them
//! onto a fresh search puts it exactly where the run stood; the resumed run
//! therefore ends with the same plan, and nothing found is lost.
//!
//! Layout: one JSON header line, then records `[u32 length, little
//! endian][bincode (Task, TaskOutcome)]`. A torn last record (a crash in
//! mid-write) is dropped on resume; every record is decoded as untrusted.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::motion::RobotSpec;
use crate::protocol::{self, Bounds};
use crate::search::{Journal, PlanRequest, Task, TaskOutcome};
use crate::Named;

pub const CHECKPOINT_FORMAT: &str = "filament-checkpoint/2";

/// What a checkpoint belongs to: a resume must match every field.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CheckpointHeader {
    pub format: String,
    pub problem_sha256: String,
    /// The robot description and planner settings, as one canonical string
    /// per field (compared field by field on resume).
    pub settings: Vec<(String, String)>,
}

impl CheckpointHeader {
    /// The header of a plan run: every setting that changes which tasks the
    /// search asks for, or their outcomes.
    pub fn for_plan(
        problem_sha256: &str,
        req: &PlanRequest,
        robot: &RobotSpec,
    ) -> anyhow::Result<Self> {
        Ok(CheckpointHeader {
            format: CHECKPOINT_FORMAT.into(),
            problem_sha256: problem_sha256.into(),
            settings: vec![
                ("filament version".into(), env!("CARGO_PKG_VERSION").into()),
                ("algorithm".into(), req.algorithm.name().into()),
                ("heuristic".into(), req.heuristic.name().into()),
                ("seed".into(), req.seed.to_string()),
                ("transit".into(), req.transit.name().into()),
                ("tolerance".into(), format!("{:e}", req.tolerance_m)),
                ("robot".into(), serde_json::to_string(robot)?),
                (
                    "robot URDF (SHA-256)".into(),
                    robot.urdf_sha256()?.unwrap_or_else(|| "embedded".into()),
                ),
            ],
        })
    }
}

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a {CHECKPOINT_FORMAT} file ({why})")]
    Format { path: PathBuf, why: String },
    #[error("{path}: the checkpoint was written for another {field}: it has `{theirs}`, this run has `{ours}`")]
    Mismatch {
        path: PathBuf,
        field: String,
        theirs: String,
        ours: String,
    },
    #[error("{path}: record {index} is corrupt: {why}")]
    Record {
        path: PathBuf,
        index: usize,
        why: String,
    },
}

/// Appends consumed outcomes to a checkpoint file, flushing at most every
/// `flush_every` (and on [`CheckpointWriter::flush`] and drop).
pub struct CheckpointWriter {
    path: PathBuf,
    out: BufWriter<File>,
    buf: Vec<u8>,
    last_flush: Instant,
    flush_every: Duration,
    records: usize,
    error: Option<std::io::Error>,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CheckpointError + '_ {
    move |source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    }
}

impl CheckpointWriter {
    /// Starts a new checkpoint at `path` (replacing any file there).
    pub fn create(path: &Path, header: &CheckpointHeader) -> Result<Self, CheckpointError> {
        let file = File::create(path).map_err(io(path))?;
        let mut out = BufWriter::new(file);
        let line = serde_json::to_string(header).expect("a header serialises");
        writeln!(out, "{line}").map_err(io(path))?;
        out.flush().map_err(io(path))?;
        Ok(Self::on(path, out, 0))
    }

    fn on(path: &Path, out: BufWriter<File>, records: usize) -> Self {
        CheckpointWriter {
            path: path.to_path_buf(),
            out,
            buf: Vec::new(),
            last_flush: Instant::now(),
            flush_every: Duration::from_secs(1),
            records,
            error: None,
        }
    }

    /// Opens the checkpoint at `path` to continue it: checks that it belongs
    /// to `header`, returns its records (checked against `bounds`) and a
    /// writer that appends after the last whole record.
    pub fn resume(
        path: &Path,
        header: &CheckpointHeader,
        bounds: Bounds,
    ) -> Result<(Self, Vec<(Task, TaskOutcome)>), CheckpointError> {
        let (theirs, records, end) = read_checkpoint(path, bounds)?;
        if theirs.problem_sha256 != header.problem_sha256 {
            return Err(CheckpointError::Mismatch {
                path: path.into(),
                field: "problem (SHA-256)".into(),
                theirs: theirs.problem_sha256,
                ours: header.problem_sha256.clone(),
            });
        }
        for (field, ours) in &header.settings {
            let t = theirs
                .settings
                .iter()
                .find(|(f, _)| f == field)
                .map_or("(absent)".to_string(), |(_, v)| v.clone());
            if &t != ours {
                return Err(CheckpointError::Mismatch {
                    path: path.into(),
                    field: field.clone(),
                    theirs: t,
                    ours: ours.clone(),
                });
            }
        }
        let file = OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(io(path))?;
        file.set_len(end).map_err(io(path))?;
        let mut file = file;
        file.seek(SeekFrom::End(0)).map_err(io(path))?;
        let n = records.len();
        Ok((Self::on(path, BufWriter::new(file), n), records))
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Records written, the replayed ones included.
    pub fn records(&self) -> usize {
        self.records
    }

    /// Writes buffered records to the file.
    pub fn flush(&mut self) -> Result<(), CheckpointError> {
        if let Some(e) = self.error.take() {
            return Err(CheckpointError::Io {
                path: self.path.clone(),
                source: e,
            });
        }
        self.last_flush = Instant::now();
        self.out.flush().map_err(io(&self.path))
    }
}

impl Journal for CheckpointWriter {
    fn record(&mut self, task: &Task, outcome: &TaskOutcome) {
        if self.error.is_some() {
            return;
        }
        protocol::encode(&(task, outcome), &mut self.buf);
        let r = self
            .out
            .write_all(&(self.buf.len() as u32).to_le_bytes())
            .and_then(|_| self.out.write_all(&self.buf));
        self.records += 1;
        if let Err(e) = r {
            self.error = Some(e);
            return;
        }
        if self.last_flush.elapsed() >= self.flush_every {
            if let Err(e) = self.out.flush() {
                self.error = Some(e);
            }
            self.last_flush = Instant::now();
        }
    }
}

impl Drop for CheckpointWriter {
    fn drop(&mut self) {
        let _ = self.out.flush();
    }
}

/// Reads a checkpoint: its header, its whole records, and the byte offset
/// after the last whole record.
pub fn read_checkpoint(
    path: &Path,
    bounds: Bounds,
) -> Result<(CheckpointHeader, Vec<(Task, TaskOutcome)>, u64), CheckpointError> {
    let file = File::open(path).map_err(io(path))?;
    let mut r = BufReader::new(file);
    let mut line = String::new();
    r.read_line(&mut line).map_err(io(path))?;
    let header: CheckpointHeader =
        serde_json::from_str(line.trim_end()).map_err(|e| CheckpointError::Format {
            path: path.into(),
            why: format!("header: {e}"),
        })?;
    if header.format != CHECKPOINT_FORMAT {
        return Err(CheckpointError::Format {
            path: path.into(),
            why: format!("format `{}`", header.format),
        });
    }
    let mut end = line.len() as u64;
    let mut records = Vec::new();
    let mut buf = Vec::new();
    loop {
        let mut len = [0u8; 4];
        match r.read_exact(&mut len) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => break,
            Err(e) => return Err(io(path)(e)),
        }
        let n = u32::from_le_bytes(len) as usize;
        if n > protocol::MAX_MESSAGE_BYTES {
            return Err(CheckpointError::Record {
                path: path.into(),
                index: records.len(),
                why: format!("length {n}"),
            });
        }
        buf.resize(n, 0);
        match r.read_exact(&mut buf) {
            Ok(()) => {}
            // A record torn by a crash: the run resumes before it.
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => break,
            Err(e) => return Err(io(path)(e)),
        }
        let bad = |why: String| CheckpointError::Record {
            path: path.into(),
            index: records.len(),
            why,
        };
        let (task, outcome): (Task, TaskOutcome) =
            protocol::decode(&buf).map_err(|e| bad(e.to_string()))?;
        protocol::validate_task(&task, bounds).map_err(|e| bad(e.to_string()))?;
        protocol::validate_outcome(&task, &outcome, bounds).map_err(|e| bad(e.to_string()))?;
        records.push((task, outcome));
        end += 4 + n as u64;
    }
    Ok((header, records, end))
}
