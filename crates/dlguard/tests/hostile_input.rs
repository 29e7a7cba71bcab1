//! Hostile input through the front door: long chains, deep nesting, huge output and typos end in
//! a verdict or a located exit-2 error, within the time and memory bounds each test states,
//! never in an abort (a stack overflow used to kill `check` on generated archives).

mod common;

use common::{
    head, repo, repo_text, scratch, spec_args, write, write_bytes, Cmd, ABZ25, FIRST_NET,
    IMPROVED_CONFIG, IMPROVED_NET, NN_ENTRY, REGIONS_FIXTURE,
};
use std::process::Stdio;
use std::time::{Duration, Instant};

/// A run of dlguard, measured.
struct Measured {
    code: Option<i32>,
    stdout_len: usize,
    stderr: String,
    wall: Duration,
    /// Peak resident memory of the command, bytes (from `wait4`, for this child alone).
    peak_rss: u64,
}

/// Runs `dlguard ARGS`, measuring its wall time and peak memory.
fn dlguard(args: &[&str]) -> Measured {
    measure(&Cmd::new(args))
}

/// Runs the command, measuring its wall time and peak memory.
// The child is reaped by `wait4` (which reports its resource use), not by `Child::wait`.
#[allow(clippy::zombie_processes)]
fn measure(cmd: &Cmd) -> Measured {
    use std::io::Read;
    let start = Instant::now();
    let mut child = cmd
        .command()
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run dlguard");
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut n = 0usize;
        let mut buf = [0u8; 1 << 16];
        while let Ok(k) = out.read(&mut buf) {
            if k == 0 {
                break;
            }
            n += k;
        }
        n
    });
    let mut stderr = Vec::new();
    let _ = err.read_to_end(&mut stderr);
    let stdout_len = reader.join().unwrap();
    let (code, peak_rss) = wait_measured(child.id());
    Measured {
        code,
        stdout_len,
        stderr: String::from_utf8_lossy(&stderr).into_owned(),
        wall: start.elapsed(),
        peak_rss,
    }
}

/// Reaps the child with `wait4`, which reports that child's own resource use.
fn wait_measured(pid: u32) -> (Option<i32>, u64) {
    let mut status = 0;
    // SAFETY: `rusage` is plain data that `wait4` fills in; the pid is our child, not yet reaped.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let r = unsafe { libc::wait4(pid as libc::pid_t, &mut status, 0, &mut usage) };
    assert_eq!(r, pid as libc::pid_t, "wait4 failed");
    let code = libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status));
    // Linux reports ru_maxrss in KiB.
    (code, usage.ru_maxrss as u64 * 1024)
}

/// The bound every run of this suite states: a verdict or a located error in `secs` seconds and
/// `mib` MiB of resident memory.
fn within(r: &Measured, what: &str, secs: u64, mib: u64) {
    assert!(
        r.wall < Duration::from_secs(secs),
        "{what}: {:?} (bound {secs} s)",
        r.wall
    );
    assert!(
        r.peak_rss < mib << 20,
        "{what}: {} MiB resident (bound {mib} MiB)",
        r.peak_rss >> 20
    );
}

/// Exit 2 with a message that names the file and a line:column, within the bounds.
fn located_error(r: &Measured, what: &str, file: &str) {
    assert_eq!(r.code, Some(2), "{what}: {}", cut(&r.stderr));
    let name = std::path::Path::new(file)
        .file_name()
        .unwrap()
        .to_string_lossy()
        .into_owned();
    assert!(
        r.stderr.contains(&format!("{name}:")),
        "{what}: not located: {}",
        cut(&r.stderr)
    );
    assert!(!r.stderr.contains("panicked"), "{what}: {}", cut(&r.stderr));
}

fn cut(s: &str) -> &str {
    head(s, 600)
}

fn entry(problem: &str) -> String {
    format!("ArchiveEntry \"e\"\n ProgramVariables Real x; End.\n Problem {problem} End.\nEnd.\n")
}

/// Chains as long as the review's (5,000 `->`, 10,000 `;`, 20,000 `+`) are checked, parsed to
/// compact JSON and printed; each run under 10 s, the JSON linear in the input.
#[test]
fn long_chains_are_processed() {
    let dir = scratch("chains");
    let chains = [
        ("imp.kyx", entry(&vec!["x > 0"; 5_000].join(" -> "))),
        (
            "seq.kyx",
            entry(&format!(
                "[{}] x > 0",
                vec!["x := x + 1;"; 10_000].join(" ")
            )),
        ),
        (
            "plus.kyx",
            entry(&format!("{} > 0", vec!["x"; 20_000].join(" + "))),
        ),
    ];
    for (name, text) in &chains {
        let f = write(&dir, name, text);
        for args in [&["check", &f][..], &["parse", &f], &["parse", &f, "--json"]] {
            let r = dlguard(args);
            assert_eq!(r.code, Some(0), "{args:?}: {}", r.stderr);
            assert!(r.wall < Duration::from_secs(10), "{args:?}: {:?}", r.wall);
            // Compact JSON: at most a few hundred bytes per input byte, whatever the depth.
            assert!(
                r.stdout_len < 100 * text.len(),
                "{args:?}: {} bytes",
                r.stdout_len
            );
        }
    }
}

/// Deeper than the documented limit: a located error (exit 2), not an abort.
#[test]
fn trees_beyond_the_depth_limit_are_located_errors() {
    let dir = scratch("depth");
    let n = logic::parser::MAX_TREE_DEPTH + 10;
    let f = write(
        &dir,
        "deep.kyx",
        &entry(&format!("{} > 0", vec!["x"; n].join(" + "))),
    );
    let r = dlguard(&["check", &f]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(
        r.stderr.contains("nested more than"),
        "{}",
        head(&r.stderr, 500)
    );
    assert!(
        r.stderr.contains(":3:"),
        "located: {}",
        head(&r.stderr, 500)
    );
    // The message shows an excerpt, not the megabyte-long line.
    assert!(r.stderr.len() < 2_000, "{} bytes of error", r.stderr.len());
    // VNN-LIB nesting.
    let v = write(
        &dir,
        "deep.vnnlib",
        &format!(
            "(declare-const X_0 Real)\n(declare-const Y_0 Real)\n(assert {}(>= X_0 0.0){})\n",
            "(and ".repeat(10_000),
            ")".repeat(10_000)
        ),
    );
    let r = dlguard(&["verify", "--net", IMPROVED_NET, "--vnnlib", &v]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("nested parentheses"), "{}", r.stderr);
    // The legacy reader, on the same chains.
    let legacy = format!(
        "Lemma \"l\".\nProgramVariables. R x. End.\nProblem. {} End.\nEnd.\n",
        vec!["x > 0"; 5_000].join(" -> ")
    );
    let l = write(&dir, "legacy.kyx", &legacy);
    let r = dlguard(&["check", "--legacy", &l]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
}

/// Names that the command does not know are typos: refused, not silently ignored.
#[test]
fn unknown_names_are_refused() {
    let dir = scratch("names");
    let r = dlguard(&[
        "monitor",
        ABZ25,
        "--entry",
        NN_ENTRY,
        "--rename",
        "y9post=x1post",
    ]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("no variable `y9post`"), "{}", r.stderr);
    let f = write(&dir, "eval.kyx", &entry("x > 0"));
    let r = dlguard(&[
        "eval",
        &f,
        "--entry",
        "e",
        "--formula",
        "problem",
        "--at",
        "x=1,y=2",
    ]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("does not mention `y`"), "{}", r.stderr);
}

/// Straight-line code costs linear time (the kernel's assignment block): 10,000 assignments are
/// proved, and the false variant refuted with an abbreviated report, each in 10 s and 400 MiB
/// (measured: 0.5 s and 160 MiB; before the block rule, 3,000 assignments took over 120 s and
/// 12.8 GB).
#[test]
fn straight_line_code_proves_in_linear_time() {
    let dir = scratch("straight");
    let body = "x := x + 1; ".repeat(10_000);
    let t = write(
        &dir,
        "seq.kyx",
        &entry(&format!("x >= 0 -> [{body}] x > 0")),
    );
    let r = dlguard(&["prove", &t]);
    assert_eq!(r.code, Some(0), "{}", cut(&r.stderr));
    within(&r, "10,000 assignments", 10, 400);
    let f = write(
        &dir,
        "seqf.kyx",
        &entry(&format!("x >= 0 -> [{body}] x > 10000")),
    );
    let r = dlguard(&["prove", &f]);
    assert_eq!(r.code, Some(1), "{}", cut(&r.stderr));
    within(&r, "10,000 assignments, false", 10, 400);
    // The report shows the goal's ends and the count in between, not 20,000 lines.
    assert!(r.stdout_len < 20_000, "{} bytes of report", r.stdout_len);
}

/// Numbers every reader refuses with the rule named: exponents in `.kyx` (KeYmaera X has none),
/// magnitudes beyond the finite doubles in NCubeV and VNN-LIB (never a silent infinity),
/// mantissas beyond 10,000 digits, exponents that would build a billion-digit integer.
#[test]
fn hostile_numbers_are_located_errors() {
    let dir = scratch("numbers");
    let kyx = [
        ("exp.kyx", entry("x < 1e308"), "no exponent"),
        (
            "digits.kyx",
            entry(&format!("x < {}", "9".repeat(20_000))),
            "digits",
        ),
    ];
    for (name, text, why) in &kyx {
        let f = write(&dir, name, text);
        let r = dlguard(&["check", &f]);
        located_error(&r, name, &f);
        assert!(r.stderr.contains(why), "{name}: {}", cut(&r.stderr));
        within(&r, name, 10, 1024);
    }
    let mapping = write(&dir, "map", "\"x\" => (Input, 1),\n\"y\" => (Output, 1)\n");
    for (name, formula, fixed, why) in [
        ("f-big", "x <= 1e400 -> y <= 0", "", "out of range"),
        (
            "f-huge-exp",
            "x <= 1e999999999 -> y <= 0",
            "",
            "out of range",
        ),
        ("f-tiny", "x <= 1e-400 -> y <= 0", "", "out of range"),
        (
            "fixed-big",
            "x <= c -> y <= 0",
            "\"c\" => 2e308",
            "out of range",
        ),
        (
            "f-digits",
            &format!("x <= {} -> y <= 0", "1".repeat(20_000)),
            "",
            "digits",
        ),
    ] {
        let f = write(&dir, name, formula);
        let x = write(&dir, &format!("{name}.fixed"), fixed);
        let r = measure(&Cmd::new(&["check"]).args(spec_args(&f, &x, &mapping)));
        assert_eq!(r.code, Some(2), "{name}: {}", cut(&r.stderr));
        assert!(r.stderr.contains(why), "{name}: {}", cut(&r.stderr));
        assert!(
            r.stderr.contains(":1:"),
            "{name}: not located: {}",
            cut(&r.stderr)
        );
        within(&r, name, 10, 1024);
    }
    for (name, bound) in [("big.vnnlib", "1e400"), ("exp.vnnlib", "1e999999999")] {
        let v = write(
            &dir,
            name,
            &format!(
                "(declare-const X_0 Real)\n(declare-const Y_0 Real)\n(assert (<= X_0 {bound}))\n(assert (>= X_0 0))\n(assert (>= Y_0 0))\n"
            ),
        );
        let r = dlguard(&["verify", "--net", FIRST_NET, "--vnnlib", &v]);
        located_error(&r, name, &v);
        assert!(
            r.stderr.contains("out of range"),
            "{name}: {}",
            cut(&r.stderr)
        );
        within(&r, name, 10, 1024);
    }
}

/// Non-ASCII characters in every text reader: a located error (byte offsets rendered right),
/// never a panic inside a UTF-8 character.
#[test]
fn non_ascii_input_is_located() {
    let dir = scratch("non-ascii");
    // (KeYmaera X's Unicode operators such as `≥` and `∧` are syntax; these are not.)
    for (i, bad) in ["x ≥ 0 ∧ xé < 1", "x > 0 & 𝑥 > 1", "x > «0»"]
        .iter()
        .enumerate()
    {
        let k = write(&dir, &format!("u{i}.kyx"), &entry(bad));
        located_error(&dlguard(&["check", &k]), bad, &k);
    }
    let l = write(
        &dir,
        "u-legacy.kyx",
        "Lemma \"l\".\nProgramVariables. R x. End.\nProblem. x ≥ 0 & xé > 1 End.\nEnd.\n",
    );
    located_error(&dlguard(&["check", "--legacy", &l]), "legacy", &l);
    let mapping = write(&dir, "umap", "\"x\" => (Input, 1),\n\"y\" => (Output, 1)\n");
    let f = write(&dir, "uformula", "x <= 1 -> y <= 0 ∧ 𝑥 > 1");
    let empty = write(&dir, "ufixed", "");
    let r = measure(&Cmd::new(&["check"]).args(spec_args(&f, &empty, &mapping)));
    located_error(&r, "ncubev formula", &f);
    let m = write(
        &dir,
        "umap2",
        "\"ẋ\" => (Input, 1),\n\"y\" => (Output, 1)\n",
    );
    let f2 = write(&dir, "uformula2", "y <= 0");
    let r = measure(&Cmd::new(&["check"]).args(spec_args(&f2, &empty, &m)));
    assert_eq!(r.code, Some(2), "{}", cut(&r.stderr));
    let v = write(
        &dir,
        "u.vnnlib",
        "(declare-const X_0 Real)\n(declare-const Y_0 Real)\n(assert (≤ X_0 1))\n",
    );
    let r = dlguard(&["verify", "--net", FIRST_NET, "--vnnlib", &v]);
    located_error(&r, "vnnlib", &v);
    let cfg = write(
        &dir,
        "u.toml",
        &IMPROVED_CONFIG.replace("steps = 40000", "stéps = 40000"),
    );
    let out = write(&dir, "u-out/n.onnx", "");
    let r = dlguard(&["train", "--config", &cfg, "--out", &out]);
    located_error(&r, "toml", &cfg);
    within(&r, "toml", 10, 1024);
}

/// ONNX files cut short or with flipped bytes: a verdict or an error that names the file, exit 2
/// for every truncation, never a panic or an abort; 10 s and 1 GiB each.
#[test]
fn damaged_onnx_files_are_refused() {
    let dir = scratch("onnx");
    let good = std::fs::read(repo().join(FIRST_NET)).expect("bundled network");
    let v = write(
        &dir,
        "ok.vnnlib",
        &format!(
            "{}{}(assert (>= Y_0 1000000))\n",
            (0..25)
                .map(|i| format!(
                    "(declare-const X_{i} Real)\n(assert (>= X_{i} 0))\n(assert (<= X_{i} 0.01))\n"
                ))
                .collect::<String>(),
            (0..3)
                .map(|j| format!("(declare-const Y_{j} Real)\n"))
                .collect::<String>()
        ),
    );
    // The undamaged network answers (a verdict, not an input error).
    let ok = dlguard(&["verify", "--net", FIRST_NET, "--vnnlib", &v, "--quiet"]);
    assert!(matches!(ok.code, Some(0 | 1 | 3)), "{}", cut(&ok.stderr));
    for k in 1..=12 {
        let cut_at = good.len() * k / 13;
        let p = write_bytes(&dir, &format!("trunc{k}.onnx"), &good[..cut_at]);
        let r = dlguard(&["verify", "--net", &p, "--vnnlib", &v, "--quiet"]);
        assert_eq!(r.code, Some(2), "truncated at {cut_at}: {}", cut(&r.stderr));
        assert!(
            r.stderr.contains(&format!("trunc{k}.onnx")),
            "{}",
            cut(&r.stderr)
        );
        within(&r, "truncated ONNX", 10, 1024);
    }
    // Deterministic byte flips (a 64-bit LCG): any verdict or a clean error.
    let mut lcg = Lcg(0x9E37_79B9_7F4A_7C15);
    for k in 0..24 {
        let mut bad = good.clone();
        for _ in 0..8 {
            let state = lcg.next();
            let i = (state >> 33) as usize % bad.len();
            bad[i] ^= (state >> 13) as u8 | 1;
        }
        let p = write_bytes(&dir, &format!("flip{k}.onnx"), &bad);
        let r = dlguard(&[
            "verify",
            "--net",
            &p,
            "--vnnlib",
            &v,
            "--quiet",
            "--timeout",
            "5",
        ]);
        assert!(
            matches!(r.code, Some(0..=3)),
            "flip {k}: exit {:?}: {}",
            r.code,
            cut(&r.stderr)
        );
        assert!(
            !r.stderr.contains("panicked"),
            "flip {k}: {}",
            cut(&r.stderr)
        );
        within(&r, "flipped ONNX", 15, 1024);
    }
}

/// TOML configurations: deep nesting, a megabyte string, huge and non-finite numbers end in a
/// located exit-2 error within 10 s and 1 GiB.
#[test]
fn hostile_training_configs_are_located_errors() {
    let dir = scratch("toml");
    let base = IMPROVED_CONFIG;
    let cases = [
        (
            "deep.toml",
            format!("x = {}1{}\n{base}", "[".repeat(10_000), "]".repeat(10_000)),
        ),
        (
            "long.toml",
            format!("x = \"{}\"\n{base}", "a".repeat(1 << 20)),
        ),
        (
            "huge.toml",
            base.replace("steps = 40000", "steps = 99999999999999999999999"),
        ),
        ("inf.toml", base.replace("gamma = 0.9", "gamma = inf")),
        ("nan.toml", base.replace("gamma = 0.9", "gamma = nan")),
        ("float.toml", base.replace("steps = 40000", "steps = 1e400")),
    ];
    for (name, text) in &cases {
        assert_ne!(text, base, "{name}: the replacement did not apply");
        let cfg = write(&dir, name, text);
        let out = write(&dir, &format!("{name}-out/n.onnx"), "");
        let r = dlguard(&["train", "--config", &cfg, "--out", &out]);
        located_error(&r, name, &cfg);
        within(&r, name, 10, 1024);
    }
}

/// Regions files for `dlguard replay`: byte flips, deep JSON nesting, a megabyte of digits and
/// huge rationals in a witness end in exit 2 naming the line (or a clean replay where a flip
/// kept the line valid), within 20 s and 1 GiB.
#[test]
fn hostile_regions_files_are_located_errors() {
    let dir = scratch("regions");
    let good = repo_text(REGIONS_FIXTURE);
    let first = good.lines().next().unwrap();
    let replay = |p: &str| dlguard(&["replay", "--net", IMPROVED_NET, "--regions", p, "--json"]);
    let cases = [
        (
            "deep.jsonl",
            format!("{}{}\n", "[".repeat(100_000), "]".repeat(100_000)),
        ),
        (
            "digits.jsonl",
            first.replacen("\"1\"", &format!("\"{}\"", "9".repeat(1 << 20)), 1),
        ),
        (
            "huge.jsonl",
            first.replacen("\"1\"", &format!("\"1{}/3\"", "0".repeat(5000)), 1),
        ),
        ("nul.jsonl", "\0\0\0\n".to_string()),
        (
            "number.jsonl",
            first.replacen("\"status\"", "\"statuz\"", 1),
        ),
    ];
    for (name, text) in &cases {
        let p = write(&dir, name, text);
        let r = replay(&p);
        assert_eq!(r.code, Some(2), "{name}: {}", cut(&r.stderr));
        assert!(r.stderr.contains("line 1:"), "{name}: {}", cut(&r.stderr));
        within(&r, name, 20, 1024);
    }
    let mut lcg = Lcg(0x2545_F491_4F6C_DD1D);
    let bytes = good.as_bytes();
    for k in 0..16 {
        let mut bad = bytes.to_vec();
        for _ in 0..4 {
            let state = lcg.next();
            let i = (state >> 33) as usize % bad.len();
            bad[i] = b"0123456789-./,:[]{}\"e"[(state >> 20) as usize % 21];
        }
        let p = write_bytes(&dir, &format!("flip{k}.jsonl"), &bad);
        let r = replay(&p);
        assert!(
            matches!(r.code, Some(0 | 2)),
            "flip {k}: {:?}: {}",
            r.code,
            cut(&r.stderr)
        );
        assert!(
            !r.stderr.contains("panicked"),
            "flip {k}: {}",
            cut(&r.stderr)
        );
        if r.code == Some(2) {
            assert!(r.stderr.contains("line "), "flip {k}: {}", cut(&r.stderr));
        }
        within(&r, "flipped regions", 20, 1024);
    }
}

/// Knuth's 64-bit LCG: deterministic damage for the byte-flip cases.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0
    }
}
