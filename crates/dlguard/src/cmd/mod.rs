//! Subcommands. Each returns `Ok(exit_code)` or a [`Failure`] that `main` prints to stderr.

pub mod check;
pub mod euler_crash;
pub mod eval;
pub mod evaluate;
pub mod merge;
pub mod monitor;
pub mod parse;
pub mod prove;
pub mod replay;
pub mod reproduce;
pub mod sim;
pub mod spec;
pub mod train;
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

/// The archive syntax of a command's `--legacy` switch (detected when it is off).
pub fn syntax(legacy: bool) -> logic::archive::Syntax {
    if legacy {
        logic::archive::Syntax::Legacy
    } else {
        logic::archive::Syntax::Auto
    }
}

/// Reads a file, turning I/O errors into exit-status-2 failures that name the path.
pub fn read_file(path: &std::path::Path) -> Result<String, Failure> {
    std::fs::read_to_string(path)
        .map_err(|e| Failure::input(format!("error: cannot read {}: {e}", path.display())))
}

pub type CmdResult = Result<i32, Failure>;

/// The largest time limit a flag accepts, in seconds (11.6 days): larger values overflow the
/// clocks of the solvers and of `std::time` (`--timeout 1e19` used to panic).
pub const MAX_SECONDS: f64 = 1e6;

/// A time limit from a command-line flag: a positive number of seconds up to [`MAX_SECONDS`].
/// Zero is refused because the solvers read it as "no limit".
pub fn seconds(flag: &str, v: f64) -> Result<std::time::Duration, Failure> {
    if v.is_finite() && v > 0.0 && v <= MAX_SECONDS {
        Ok(std::time::Duration::from_secs_f64(v))
    } else {
        Err(Failure::input(format!(
            "error: {flag} {v}: need a number of seconds in (0, {MAX_SECONDS:e}]"
        )))
    }
}

/// The bundled highway model, so that commands have a default model on a fresh clone and from
/// any working directory.
pub const BUNDLED_MODEL: &str = shield::model::BUNDLED_MODEL;

/// Parses `path`, or the bundled model when `path` is `None`.
pub fn load_model(path: Option<&std::path::Path>) -> Result<logic::Archive, Failure> {
    match path {
        Some(p) => {
            let src = read_file(p)?;
            Ok(logic::parse_archive(&p.display().to_string(), &src)?)
        }
        None => Ok(logic::parse_archive(
            shield::model::BUNDLED_MODEL_NAME,
            BUNDLED_MODEL,
        )?),
    }
}

/// The model entry that defines the NN controller (`NNctrl`), the source of every monitor.
pub fn nn_controller_entry(archive: &logic::Archive) -> Result<&logic::Entry, Failure> {
    shield::model::nn_controller_entry(archive).map_err(|e| Failure::input(format!("error: {e}")))
}
