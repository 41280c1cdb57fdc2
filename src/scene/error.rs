//! Why a request was refused: the broken rule and the JSON path it concerns.

/// What kind of rule the request broke; the HTTP layer maps each to one status.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    /// The body is not JSON at all (truncated, bad syntax, empty).
    Syntax,
    /// The JSON parses but does not fit the contract (type, unknown field, range).
    Invalid,
    /// The request is valid but over a size budget (pixels, lights).
    OverLimit,
}

/// A refused request. `path` names the offending field in the contract's
/// notation (`lights[1].cutoff_deg`); it is `None` only when no field is at fault.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{}{message}", path.as_deref().map(|p| format!("{p}: ")).unwrap_or_default())]
pub struct Error {
    /// Which kind of rule was broken.
    pub kind: ErrorKind,
    /// The JSON path of the offending field, if any.
    pub path: Option<String>,
    /// What is wrong, in words a user can act on.
    pub message: String,
}

impl Error {
    pub(crate) fn invalid(path: impl Into<String>, message: impl Into<String>) -> Self {
        let path = path.into();
        Error {
            kind: ErrorKind::Invalid,
            path: (!path.is_empty()).then_some(path),
            message: message.into(),
        }
    }
}
