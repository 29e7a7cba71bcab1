//! What the CLI tests share: running the built `dlguard` from the repository root, reading its
//! JSON, scratch files, the committed files and argument lists that several tests use, and the
//! artifact files in `../shared` (a visible SKIP where they are absent).
//!
//! Each test file is its own crate (`mod common;`) and uses only part of this module, so the
//! parts that only other test files use would be dead code in it: hence the allow below (for this
//! module only).
#![allow(dead_code)]

pub mod json_docs;

use std::ffi::{OsStr, OsString};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The bundled highway model, relative to the repository root (where `dlguard` runs).
pub const ABZ25: &str = "models/highway/abz25.kyx";
/// The model's NN property, in a file of its own beside the model.
pub const ABZ25_NN_PROPERTY: &str = "models/highway/abz25-nn-property.kyx";
/// The committed networks.
pub const IMPROVED_NET: &str = "nets/improved.onnx";
pub const FIRST_NET: &str = "nets/first.onnx";
/// A regions file of `nets/improved.onnx` that `dlguard replay` accepts.
pub const REGIONS_FIXTURE: &str = "crates/replay/tests/data/improved-regions.jsonl";
/// The committed training configuration of the improved network.
pub const IMPROVED_CONFIG: &str = include_str!("../../../../configs/train/improved.toml");

/// The model's NN controller step, its exported monitor, and the renaming of the network's
/// outputs onto the NCubeV property's names.
pub const NN_ENTRY: &str = "ABZ/NN controller step";
pub const NN_MONITOR_ENTRY: &str = "ABZ/NN controller step monitor";
pub const NN_RENAME: &str = "y1post=x1post,y2post=x2post,y3post=x3post";

/// The workspace root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .expect("the workspace root")
}

/// A committed file, by its path from the repository root, as an absolute path.
pub fn repo_file(rel: &str) -> String {
    repo().join(rel).display().to_string()
}

/// The text of a committed file.
pub fn repo_text(rel: &str) -> String {
    std::fs::read_to_string(repo().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// `../shared` beside the repository when `needs` (a path inside it) exists; otherwise a visible
/// `SKIP:` line saying what is missing, and None: the caller returns without testing.
pub fn shared(needs: &str) -> Option<PathBuf> {
    let dir = repo().join("../shared");
    if !dir.is_dir() {
        eprintln!("SKIP: ../shared is absent (this test needs ../shared/{needs})");
        None
    } else if !dir.join(needs).exists() {
        eprintln!("SKIP: ../shared/{needs} is absent");
        None
    } else {
        Some(dir)
    }
}

/// The ABZ'25 artifact in `../shared/abz25`.
pub struct Abz25 {
    pub dir: PathBuf,
}

/// The artifact when `needs` (a path inside `../shared/abz25`; "" for the folder itself) exists,
/// else a SKIP line and None.
pub fn abz25(needs: &str) -> Option<Abz25> {
    let needs = if needs.is_empty() {
        "abz25".to_string()
    } else {
        format!("abz25/{needs}")
    };
    shared(&needs).map(|s| Abz25 {
        dir: s.join("abz25"),
    })
}

impl Abz25 {
    /// A file of the artifact, by its path inside `abz25`.
    pub fn file(&self, rel: &str) -> String {
        self.dir.join(rel).display().to_string()
    }

    /// `--fixed spec/FIXED --mapping spec/mapping`.
    pub fn fixed_mapping(&self, fixed: &str) -> [String; 4] {
        [
            "--fixed".into(),
            self.file(&format!("spec/{fixed}")),
            "--mapping".into(),
            self.file("spec/mapping"),
        ]
    }

    /// `--spec spec/FORMULA --fixed spec/FIXED --mapping spec/mapping`.
    pub fn spec_args(&self, formula: &str, fixed: &str) -> Vec<String> {
        let mut args = vec!["--spec".into(), self.file(&format!("spec/{formula}"))];
        args.extend(self.fixed_mapping(fixed));
        args
    }
}

/// `--spec FORMULA --fixed FIXED --mapping MAPPING`, an NCubeV property in three files.
pub fn spec_args<'a>(formula: &'a str, fixed: &'a str, mapping: &'a str) -> [&'a str; 6] {
    ["--spec", formula, "--fixed", fixed, "--mapping", mapping]
}

/// A fresh directory for one test's files: per process (tests of other runs do not collide)
/// and per test (tests of one run do not either).
pub fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dlguard-test-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Writes `text` to `dir/name` (parent directories created) and returns the path.
pub fn write(dir: &Path, name: &str, text: &str) -> String {
    write_bytes(dir, name, text.as_bytes())
}

/// Writes `bytes` to `dir/name` (parent directories created) and returns the path.
pub fn write_bytes(dir: &Path, name: &str, bytes: &[u8]) -> String {
    let p = dir.join(name);
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(&p, bytes).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    p.display().to_string()
}

/// One JSON value per line (a regions or replays file, or a command's JSONL output).
pub fn json_lines(text: &str) -> Vec<serde_json::Value> {
    text.lines()
        .enumerate()
        .map(|(i, l)| {
            serde_json::from_str(l).unwrap_or_else(|e| panic!("line {}: {e}: {l}", i + 1))
        })
        .collect()
}

/// The JSON lines of a file.
pub fn read_json_lines(path: &str) -> Vec<serde_json::Value> {
    json_lines(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}")))
}

/// Whether `program --version` runs and succeeds (an optional tool is installed).
pub fn on_path(program: &str) -> bool {
    Command::new(program)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Runs `dlguard ARGS` from the repository root.
pub fn dlguard(args: &[&str]) -> Run {
    Cmd::new(args).run()
}

/// `dlguard monitor MODEL --entry "ABZ/NN controller step"`.
pub fn monitor_nn(model: &str) -> Cmd {
    Cmd::new(&["monitor", model, "--entry", NN_ENTRY])
}

/// The export of the NN controller monitor as a verification property: `dlguard monitor MODEL
/// --entry ... --kind ctrl --emit spec --invariant invariantSimplified --input-bounds BOUNDS
/// --rename ...`.
pub fn spec_export(model: &str, bounds: &str) -> Cmd {
    monitor_nn(model).args([
        "--kind",
        "ctrl",
        "--emit",
        "spec",
        "--invariant",
        "invariantSimplified",
        "--input-bounds",
        bounds,
        "--rename",
        NN_RENAME,
    ])
}

/// A `dlguard` command line, run from the repository root unless told otherwise.
pub struct Cmd {
    args: Vec<OsString>,
    envs: Vec<(OsString, OsString)>,
    dir: PathBuf,
}

impl Cmd {
    pub fn new(args: &[&str]) -> Cmd {
        Cmd {
            args: args.iter().map(OsString::from).collect(),
            envs: Vec::new(),
            dir: repo(),
        }
    }

    pub fn arg(mut self, arg: impl AsRef<OsStr>) -> Cmd {
        self.args.push(arg.as_ref().to_owned());
        self
    }

    pub fn args<S: AsRef<OsStr>>(mut self, args: impl IntoIterator<Item = S>) -> Cmd {
        self.args
            .extend(args.into_iter().map(|a| a.as_ref().to_owned()));
        self
    }

    pub fn env(mut self, key: &str, value: &str) -> Cmd {
        self.envs.push((key.into(), value.into()));
        self
    }

    pub fn current_dir(mut self, dir: &Path) -> Cmd {
        self.dir = dir.to_path_buf();
        self
    }

    /// The process to start, for runners that measure it themselves.
    pub fn command(&self) -> Command {
        let mut c = Command::new(env!("CARGO_BIN_EXE_dlguard"));
        c.args(&self.args).current_dir(&self.dir);
        for (k, v) in &self.envs {
            c.env(k, v);
        }
        c
    }

    /// The command line as a shell would take it (long arguments cut), for failure messages.
    pub fn line(&self) -> String {
        let mut line = String::from("dlguard");
        for a in &self.args {
            let a = a.to_string_lossy();
            let a = if a.len() > 200 {
                format!("{}...", head(&a, 200))
            } else {
                a.into_owned()
            };
            if a.is_empty() || a.contains(|c: char| c.is_whitespace() || c == '"') {
                line.push_str(&format!(" {a:?}"));
            } else {
                line.push_str(&format!(" {a}"));
            }
        }
        line
    }

    /// Runs the command to its end and collects what it printed.
    pub fn run(&self) -> Run {
        let out = self
            .command()
            .output()
            .unwrap_or_else(|e| panic!("cannot run {}: {e}", self.line()));
        Run {
            line: self.line(),
            code: out.status.code(),
            stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
            raw_stdout: out.stdout,
        }
    }
}

/// A finished `dlguard` run.
pub struct Run {
    /// The command line (for messages).
    pub line: String,
    /// The exit status; None when a signal ended the process.
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
    raw_stdout: Vec<u8>,
}

impl Run {
    /// What a failure message shows: the command, its exit status, the tail of stdout, stderr.
    pub fn describe(&self) -> String {
        format!(
            "{}\nexit status: {:?}\nstdout (tail): {}\nstderr: {}",
            self.line,
            self.code,
            tail(&self.stdout, 2_000),
            tail(&self.stderr, 8_000)
        )
    }

    /// Asserts the exit status.
    #[track_caller]
    pub fn assert_code(&self, expected: i32) -> &Run {
        assert_eq!(self.code, Some(expected), "{}", self.describe());
        self
    }

    /// Asserts that stderr contains `needle`.
    #[track_caller]
    pub fn assert_stderr(&self, needle: &str) -> &Run {
        assert!(
            self.stderr.contains(needle),
            "`{needle}` not in stderr of {}",
            self.describe()
        );
        self
    }

    /// Stdout, which must be valid UTF-8.
    #[track_caller]
    pub fn stdout_utf8(&self) -> &str {
        std::str::from_utf8(&self.raw_stdout)
            .unwrap_or_else(|e| panic!("stdout is not UTF-8 ({e}): {}", self.describe()))
    }

    /// Stdout as one JSON value.
    #[track_caller]
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_slice(&self.raw_stdout)
            .unwrap_or_else(|e| panic!("no JSON on stdout ({e}): {}", self.describe()))
    }

    /// Stdout as one JSON value a line.
    #[track_caller]
    pub fn json_lines(&self) -> Vec<serde_json::Value> {
        json_lines(self.stdout_utf8())
    }

    /// The `entries` array of the JSON on stdout (`check`, `parse` and `prove --json`).
    #[track_caller]
    pub fn entries(&self) -> Vec<serde_json::Value> {
        match self.json()["entries"].as_array() {
            Some(es) => es.clone(),
            None => panic!("no entries in the JSON of {}", self.describe()),
        }
    }

    /// The JSON summary of `verify`, whose exit status must match its verdict (0 safe, 1 unsafe,
    /// 3 otherwise).
    #[track_caller]
    pub fn verdict_json(&self) -> serde_json::Value {
        let v = self.json();
        let expected = match v["verdict"].as_str() {
            Some("safe") => 0,
            Some("unsafe") => 1,
            _ => 3,
        };
        assert_eq!(
            self.code,
            Some(expected),
            "exit status of {v}: {}",
            self.describe()
        );
        v
    }
}

/// At most the first `max` bytes of `s` (cut at a character boundary).
pub fn head(s: &str, max: usize) -> &str {
    let mut end = s.len().min(max);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    &s[..end]
}

/// At most the last `max` bytes of `s` (cut at a character boundary).
pub fn tail(s: &str, max: usize) -> &str {
    let mut start = s.len().saturating_sub(max);
    while !s.is_char_boundary(start) {
        start += 1;
    }
    &s[start..]
}

/// A two-input network for the polynomial-property tests (`FORMULA`, `MAPPING`, `FIXED`):
/// y0 = relu(a) - relu(b) + 1/4 * relu(a + b), y1 = 10 (exported as float32 ONNX).
pub fn tiny_net(dir: &Path, brake_always: bool) -> String {
    let l1 =
        nn::Layer::from_f64(2, 3, vec![1.0, 0.0, 0.0, 1.0, 1.0, 1.0], vec![0.0; 3], true).unwrap();
    let (w2, b2) = if brake_always {
        (vec![0.0, 0.0, 0.0, 1.0, -1.0, 0.25], vec![10.0, 0.0])
    } else {
        (vec![1.0, -1.0, 0.25, 0.0, 0.0, 0.0], vec![0.0, 10.0])
    };
    let l2 = nn::Layer::from_f64(3, 2, w2, b2, false).unwrap();
    let net = nn::Network::new(vec![l1, l2]).unwrap();
    let p = dir.join(if brake_always {
        "brake.onnx"
    } else {
        "tiny.onnx"
    });
    nn::onnx::save(&net, &p, nn::onnx::ExportPrecision::F32).unwrap();
    p.display().to_string()
}

pub const FORMULA: &str =
    "-1 <= a & a <= 1 & -1 <= b & b <= 1 -> a^2 + b^2 >= 1/4 | y0 <= a/2 | y1 < y0";
pub const MAPPING: &str =
    "\"a\" => (Input,1),\n\"b\" => (Input,2),\n\"y0\" => (Output,1),\n\"y1\" => (Output,2)\n";
pub const FIXED: &str = "\"speed\" => \"80*a\"\n";
