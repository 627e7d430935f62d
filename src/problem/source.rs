//! Where a problem comes from: a file (named by its path and the SHA-256 of
//! its bytes) or the embedded default structure.

use std::path::Path;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::generate::default_problem;
use super::{problem_to_json, read_problem_str, Problem, ProblemError};

/// Which problem a file (sequence, plan, checkpoint) belongs to.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProblemRef {
    pub name: String,
    /// SHA-256 of the problem file's bytes (of the written JSON for embedded problems).
    pub sha256: String,
    /// Where the problem was read from; absent for the embedded default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<String>,
}

/// SHA-256 of `bytes`, lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let d = Sha256::digest(bytes);
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// A loaded problem and how to refer to it.
#[derive(Clone, Debug)]
pub struct LoadedProblem {
    pub problem: Problem,
    pub reference: ProblemRef,
}

/// Reads the problem file at `path`, or the embedded default structure when `None`.
pub fn load_problem(path: Option<&Path>) -> Result<LoadedProblem, ProblemError> {
    let Some(p) = path else {
        let problem = default_problem();
        let text = serde_json::to_string(&problem_to_json(&problem))
            .expect("a JSON value always serialises");
        let reference = ProblemRef {
            name: problem.name.clone(),
            sha256: sha256_hex(text.as_bytes()),
            path: None,
        };
        return Ok(LoadedProblem { problem, reference });
    };
    let bytes = std::fs::read(p).map_err(|source| ProblemError::Io {
        file: p.to_path_buf(),
        source,
    })?;
    let text = std::str::from_utf8(&bytes).map_err(|_| ProblemError::Structure {
        file: p.to_path_buf(),
        reason: "not UTF-8 text".into(),
    })?;
    let problem = read_problem_str(text, p)?;
    let path = std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let reference = ProblemRef {
        name: problem.name.clone(),
        sha256: sha256_hex(&bytes),
        path: Some(path.display().to_string()),
    };
    Ok(LoadedProblem { problem, reference })
}
