use std::path::PathBuf;

/// Everything that can be wrong with a robot description, each naming the
/// file, the element or field, and the reason.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    #[error("{file}: cannot read: {reason}")]
    Io { file: PathBuf, reason: String },
    #[error("{file}: not a valid URDF: {reason}")]
    Urdf { file: PathBuf, reason: String },
    #[error("{file}: not a valid SRDF: {reason}")]
    Srdf { file: PathBuf, reason: String },
    #[error("{file}: {item}: {reason}")]
    Field {
        file: PathBuf,
        item: String,
        reason: String,
    },
    #[error("{file}: mesh `{mesh}`: {reason}")]
    Mesh {
        file: PathBuf,
        mesh: String,
        reason: String,
    },
    #[error("{file}: inverse kinematics: {reason}")]
    Kinematics { file: PathBuf, reason: String },
}

impl RobotError {
    pub(crate) fn field(
        file: &std::path::Path,
        item: impl Into<String>,
        reason: impl Into<String>,
    ) -> Self {
        RobotError::Field {
            file: file.to_path_buf(),
            item: item.into(),
            reason: reason.into(),
        }
    }
}
