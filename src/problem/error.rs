use std::path::PathBuf;

/// Everything that can be wrong with a problem file, each naming the file,
/// the field and the reason.
#[derive(Debug, thiserror::Error)]
pub enum ProblemError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: malformed JSON at line {line}, column {column}: {reason}")]
    Json {
        file: PathBuf,
        line: usize,
        column: usize,
        reason: String,
    },
    #[error("{file}: field `{field}`: {reason}")]
    Field {
        file: PathBuf,
        field: String,
        reason: String,
    },
    #[error("{file}: {reason}")]
    Structure { file: PathBuf, reason: String },
}

impl ProblemError {
    pub(crate) fn field(
        file: &std::path::Path,
        field: impl Into<String>,
        reason: impl Into<String>,
    ) -> Self {
        ProblemError::Field {
            file: file.to_path_buf(),
            field: field.into(),
            reason: reason.into(),
        }
    }
}
