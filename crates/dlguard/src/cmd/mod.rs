//! Subcommands. Each returns `Ok(exit_code)` or a [`Failure`] that `main` prints to stderr.

pub mod check;
pub mod eval;
pub mod monitor;
pub mod parse;
pub mod sim;
pub mod spec;
pub mod verify;

/// A failed command: the message goes to stderr, the code becomes the exit status.
#[derive(Debug)]
pub struct Failure {
    pub code: i32,
    pub message: String,
}

impl Failure {
    /// Bad input (malformed file, out-of-range value, unsupported construct): exit status 2.
    pub fn input(message: impl Into<String>) -> Self {
        Failure {
            code: 2,
            message: message.into(),
        }
    }
}

impl From<logic::Diagnostic> for Failure {
    fn from(d: logic::Diagnostic) -> Self {
        Failure::input(d.render())
    }
}

/// Reads a file, turning I/O errors into exit-status-2 failures that name the path.
pub fn read_file(path: &std::path::Path) -> Result<String, Failure> {
    std::fs::read_to_string(path)
        .map_err(|e| Failure::input(format!("error: cannot read {}: {e}", path.display())))
}

pub type CmdResult = Result<i32, Failure>;
