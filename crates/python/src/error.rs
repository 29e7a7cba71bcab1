//! The one error type of the glue: a message (the command line's text, without its `error: `
//! prefix) and the Python exception it becomes (`TypeError`, `ValueError`, `RuntimeError`).

/// Which Python exception an error is raised as.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    /// A value of the wrong type (a float action, a string seed).
    Type,
    /// A value of the right type that cannot be used (an out-of-range action, a bad key).
    Value,
    /// Not the caller's fault: a panic caught at the boundary, or a failed thread pool.
    Runtime,
}

#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct GlueError {
    pub kind: ErrorKind,
    pub message: String,
}

impl GlueError {
    pub fn value(message: impl Into<String>) -> Self {
        GlueError {
            kind: ErrorKind::Value,
            message: message.into(),
        }
    }
    pub fn type_error(message: impl Into<String>) -> Self {
        GlueError {
            kind: ErrorKind::Type,
            message: message.into(),
        }
    }
    pub fn runtime(message: impl Into<String>) -> Self {
        GlueError {
            kind: ErrorKind::Runtime,
            message: message.into(),
        }
    }
}

impl From<highway::EnvError> for GlueError {
    fn from(e: highway::EnvError) -> Self {
        GlueError::value(e.to_string())
    }
}

impl From<highway::dict::DictError> for GlueError {
    fn from(e: highway::dict::DictError) -> Self {
        GlueError::value(e.to_string())
    }
}

impl From<logic::Diagnostic> for GlueError {
    fn from(d: logic::Diagnostic) -> Self {
        GlueError::value(d.render())
    }
}

/// Runs `f`, turning a panic into a `RuntimeError` that says it is an internal error (never
/// an answer), so that no panic unwinds into the interpreter.
pub fn catch<T>(f: impl FnOnce() -> Result<T, GlueError>) -> Result<T, GlueError> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => {
            let what = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(GlueError::runtime(format!(
                "internal error in dlguard (not an answer): {what}"
            )))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn panics_become_runtime_errors() {
        let r: Result<(), _> = catch(|| panic!("boom"));
        let e = r.unwrap_err();
        assert_eq!(e.kind, ErrorKind::Runtime);
        assert!(e.message.contains("boom"), "{}", e.message);
        assert_eq!(catch(|| Ok(3)).unwrap(), 3);
    }
}
