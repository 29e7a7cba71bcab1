//! `dlguard reproduce`: the paper end to end, as a script of `dlguard` commands.
//!
//! Every number in the report comes from one `dlguard` command run as a child process (the
//! command line is in the report beside the number, with its exit status and time), so the report
//! can be checked by rerunning any line. The steps: prove the model and the Euler lemmas (the
//! paper's KeYmaera X table), prove the ModelPlex monitor equal to the simplified NN property
//! (the paper's lemma), export the NN property from the model and verify both networks, all
//! regions (the verification table), replay the regions (crash counts, Euler crashes), Table 1,
//! retrain the improved regime and compare it with the committed network bit for bit, and draw
//! the figures. Nothing outside the repository is read unless `--paper-nets` names it.

pub mod paper;
pub mod report;

use serde::Serialize;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// The verification time limit per network (s): the full run stays within its 15-minute budget
/// (a network whose search runs out reports `unknown` with the regions found so far).
pub const VERIFY_TIMEOUT_S: u32 = 360;

/// The seed of every sampled step (replay scenes, Table 1's initial states, the Euler-crash
/// search), passed explicitly so that each command in the report states it (training takes
/// its seed from its configuration file).
/// The NN property `nets/verified.onnx` is proved against (the model's export, committed).
pub const VERIFIED_PROPERTY: &str = "models/highway/nn-interface/all-cars-property.txt";

pub const SEED: u64 = 0;

/// What to run.
pub struct Options {
    /// The `dlguard` binary that runs each step.
    pub exe: PathBuf,
    /// The repository root (holds `models/`, `nets/`, `configs/`).
    pub root: PathBuf,
    /// Where the report and every intermediate file go.
    pub out: PathBuf,
    /// Only the improved network (the first one's verification takes minutes).
    pub quick: bool,
    /// The artifact's networks instead of the project's own.
    pub paper_nets: Option<PathBuf>,
}

/// One command of the run.
#[derive(Clone, Debug, Serialize)]
pub struct StepRecord {
    pub id: String,
    pub title: String,
    /// The command line, as a reader would type it (relative to the repository root).
    pub command: String,
    pub exit: Option<i32>,
    pub ok: bool,
    pub time_s: f64,
    /// The command's JSON output, where it prints one.
    pub json: Option<Value>,
    /// The end of its standard error, for failures.
    pub stderr_tail: String,
}

/// A network of the run.
#[derive(Clone, Debug, Serialize)]
pub struct NetChoice {
    /// `first` or `improved` (the paper's two regimes).
    pub role: String,
    pub path: String,
    /// The constants file of its verification (the first network: Bmin = 3, the improved: 5).
    pub fixed: String,
    pub b_min: f64,
    /// The observation bounds of its property (the first network: two cars, the improved one:
    /// up to five, as in the paper).
    pub bounds: String,
}

#[derive(Debug, thiserror::Error)]
pub enum ReproduceError {
    #[error("cannot run {exe}: {message}")]
    Spawn { exe: String, message: String },
    #[error("cannot write {path}: {message}")]
    Write { path: String, message: String },
    #[error("{0}")]
    Setup(String),
}

/// Everything the run produced.
#[derive(Clone, Debug, Serialize)]
pub struct Run {
    pub quick: bool,
    pub nets: Vec<NetChoice>,
    pub steps: Vec<StepRecord>,
    /// Figure files (relative to the output directory).
    pub figures: Vec<(String, String)>,
    pub machine: Machine,
    pub total_s: f64,
}

/// Where and with what the run happened.
#[derive(Clone, Debug, Serialize)]
pub struct Machine {
    pub dlguard_version: String,
    pub git_commit: Option<String>,
    pub os: String,
    pub arch: String,
    pub threads: usize,
    pub date_utc: Option<String>,
}

fn machine(root: &Path) -> Machine {
    let git = Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .current_dir(root)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    let date = Command::new("date")
        .args(["-u", "+%Y-%m-%d %H:%M UTC"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    Machine {
        dlguard_version: env!("CARGO_PKG_VERSION").to_string(),
        git_commit: git,
        os: std::env::consts::OS.to_string(),
        arch: std::env::consts::ARCH.to_string(),
        threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
        date_utc: date,
    }
}

/// Runs `dlguard ARGS` from the repository root; `expect` are the exit statuses that count as
/// success (verification exits 1 when it finds counterexamples, which the paper's networks have).
/// `stdout_to` keeps the standard output in a file instead of parsing it as JSON.
fn step(
    opts: &Options,
    id: &str,
    title: &str,
    args: &[String],
    expect: &[i32],
    stdout_to: Option<&Path>,
) -> Result<StepRecord, ReproduceError> {
    let started = Instant::now();
    let out = Command::new(&opts.exe)
        .args(args)
        .current_dir(&opts.root)
        .output()
        .map_err(|e| ReproduceError::Spawn {
            exe: opts.exe.display().to_string(),
            message: e.to_string(),
        })?;
    let time_s = started.elapsed().as_secs_f64();
    let code = out.status.code();
    let json = match stdout_to {
        Some(p) => {
            std::fs::write(p, &out.stdout).map_err(|e| ReproduceError::Write {
                path: p.display().to_string(),
                message: e.to_string(),
            })?;
            None
        }
        None => serde_json::from_slice(&out.stdout).ok(),
    };
    let err = String::from_utf8_lossy(&out.stderr);
    let tail: String = err
        .lines()
        .rev()
        .take(12)
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect::<Vec<_>>()
        .join("\n");
    let quoted: Vec<String> = args
        .iter()
        .map(|a| {
            if a.contains(' ') || a.contains('"') {
                format!("'{a}'")
            } else {
                a.clone()
            }
        })
        .collect();
    let mut command = format!("dlguard {}", quoted.join(" "));
    if let Some(p) = stdout_to {
        command.push_str(&format!(" > {}", rel(opts, p)));
    }
    Ok(StepRecord {
        id: id.into(),
        title: title.into(),
        command,
        exit: code,
        ok: code.is_some_and(|c| expect.contains(&c)),
        time_s,
        json,
        stderr_tail: tail,
    })
}

/// A path as the report shows it: relative to the repository root where it is inside it.
fn rel(opts: &Options, p: &Path) -> String {
    p.strip_prefix(&opts.root)
        .map(|r| r.display().to_string())
        .unwrap_or_else(|_| p.display().to_string())
}

fn s(x: &str) -> String {
    x.to_string()
}

/// The networks of the run: the project's own, or the artifact's from `--paper-nets`.
pub fn nets(opts: &Options) -> Result<Vec<NetChoice>, ReproduceError> {
    let iface = "models/highway/nn-interface";
    let (first, improved) = match &opts.paper_nets {
        Some(d) => (
            d.join("highspeed-rew-1-adjusted.onnx"),
            d.join("nn_small_improved-ld-adjusted.onnx"),
        ),
        None => (
            opts.root.join("nets/first.onnx"),
            opts.root.join("nets/improved.onnx"),
        ),
    };
    let mut out = Vec::new();
    for (role, p, fixed, b_min, bounds) in [
        (
            "improved",
            improved,
            "fixed-bmin",
            5.0,
            "all-cars-bounds.txt",
        ),
        ("first", first, "fixed", 3.0, "two-cars-bounds.txt"),
    ] {
        if role == "first" && opts.quick {
            continue;
        }
        if !p.is_file() {
            return Err(ReproduceError::Setup(format!(
                "the {role} network {} does not exist",
                p.display()
            )));
        }
        out.push(NetChoice {
            role: role.into(),
            path: rel(opts, &p),
            fixed: format!("{iface}/{fixed}"),
            b_min,
            bounds: format!("{iface}/{bounds}"),
        });
    }
    Ok(out)
}

/// Runs every step, reporting progress through `progress(step title)`. A failing step is
/// recorded and the run goes on, so that the report shows what did and did not reproduce.
pub fn run(opts: &Options, progress: &dyn Fn(&str)) -> Result<Run, ReproduceError> {
    let started = Instant::now();
    let mkdir = |p: &Path| {
        std::fs::create_dir_all(p).map_err(|e| ReproduceError::Write {
            path: p.display().to_string(),
            message: e.to_string(),
        })
    };
    mkdir(&opts.out)?;
    let figs = opts.out.join("figures");
    mkdir(&figs)?;
    let nets = nets(opts)?;
    let model = s("models/highway/abz25.kyx");
    let rename = s("y1post=x1post,y2post=x2post,y3post=x3post");
    let mut steps = Vec::new();
    let o = |p: &Path| p.display().to_string();

    progress("proving the model");
    steps.push(step(
        opts,
        "prove",
        "Prove the model's theorems (the paper's KeYmaera X table)",
        &[s("prove"), model.clone(), s("--json")],
        &[0],
        None,
    )?);
    steps.push(step(
        opts,
        "prove-euler",
        "Prove the Euler-margin lemmas",
        &[
            s("prove"),
            s("models/highway/euler-margin.kyx"),
            s("--json"),
        ],
        &[0],
        None,
    )?);

    progress("proving the monitor equal to the simplified NN property");
    steps.push(step(
        opts,
        "lemma",
        "ModelPlex monitor = simplified NN property (the paper's lemma)",
        &[
            s("monitor"),
            model.clone(),
            s("--entry"),
            s("ABZ/NN controller step"),
            s("--rename"),
            rename.clone(),
            s("--check-against"),
            s("models/highway/abz25-nn-property.kyx"),
            s("--json"),
        ],
        &[0],
        None,
    )?);

    for n in &nets {
        progress(&format!(
            "exporting the NN property for the {} network",
            n.role
        ));
        let spec = opts.out.join(format!("monitor-spec-{}.kyx", n.role));
        steps.push(step(
            opts,
            &format!("export-{}", n.role),
            &format!("Export the NN property from the model ({})", n.bounds),
            &[
                s("monitor"),
                model.clone(),
                s("--entry"),
                s("ABZ/NN controller step"),
                s("--kind"),
                s("ctrl"),
                s("--emit"),
                s("spec"),
                s("--invariant"),
                s("invariantSimplified"),
                s("--input-bounds"),
                n.bounds.clone(),
                s("--rename"),
                rename.clone(),
            ],
            &[0],
            Some(&spec),
        )?);
        progress(&format!("verifying the {} network (all regions)", n.role));
        let regions = opts.out.join(format!("regions-{}.jsonl", n.role));
        steps.push(step(
            opts,
            &format!("verify-{}", n.role),
            &format!("Verify the {} network, all regions", n.role),
            &[
                s("verify"),
                s("--net"),
                n.path.clone(),
                s("--spec-kyx"),
                o(&spec),
                s("--entry"),
                s("ABZ/NN controller step monitor"),
                s("--fixed"),
                n.fixed.clone(),
                s("--mapping"),
                s("models/highway/nn-interface/mapping"),
                s("--all-regions"),
                s("--timeout"),
                format!("{VERIFY_TIMEOUT_S}"),
                s("--quiet"),
                s("--json"),
                s("--regions"),
                o(&regions),
            ],
            &[0, 1],
            None,
        )?);
        for env in ["default", "weak-brake", "braking"] {
            if env == "weak-brake" && n.role != "first" {
                continue;
            }
            progress(&format!(
                "replaying the {} network's regions ({env})",
                n.role
            ));
            let args = vec![
                s("replay"),
                s("--net"),
                n.path.clone(),
                s("--regions"),
                o(&regions),
                s("--env"),
                s(env),
                s("--bmin"),
                format!("{}", n.b_min),
                s("--seed"),
                format!("{SEED}"),
                s("--json"),
                s("--figures"),
                o(&figs.join(&n.role).join(env)),
            ];
            steps.push(step(
                opts,
                &format!("replay-{}-{env}", n.role),
                &format!("Replay the {} network's regions, {env}", n.role),
                &args,
                &[0],
                None,
            )?);
        }
        progress(&format!("Table 1 for the {} network", n.role));
        // Table 1 as in the paper (with its figures), and with the Euler margin: flags before
        // and after the common ones.
        for (id, title, before, after) in [
            (
                "table1",
                "Table 1",
                vec![],
                vec![s("--figures"), o(&figs.join(&n.role))],
            ),
            (
                "table1-euler",
                "Table 1 with the Euler margin",
                vec![s("--euler-margin")],
                vec![],
            ),
        ] {
            let mut args = vec![s("evaluate"), s("--net"), n.path.clone(), s("--table")];
            args.extend(before);
            args.extend([s("--seed"), format!("{SEED}"), s("--json")]);
            args.extend(after);
            steps.push(step(
                opts,
                &format!("{id}-{}", n.role),
                &format!("{title}, the {} network", n.role),
                &args,
                &[0],
                None,
            )?);
        }
    }

    progress("searching an Euler crash");
    let euler_dir = figs.join("euler");
    steps.push(step(
        opts,
        "euler-crash",
        "An Euler crash: always-brake inside the invariant at 15 Hz and 100 Hz",
        &[
            s("sim"),
            s("euler-crash"),
            s("--out"),
            o(&euler_dir),
            s("--seed"),
            format!("{SEED}"),
            s("--json"),
        ],
        &[0],
        None,
    )?);

    // The controller proved safe (issue 21): the committed property is the one the model
    // exports, and the committed network is safe against it, with a certificate.
    let improved_spec = opts.out.join("monitor-spec-improved.kyx");
    if improved_spec.is_file() {
        progress("checking the verified network's property against the model's export");
        let exported = opts.out.join("verified-property.txt");
        let mut st = step(
            opts,
            "verified-property",
            "The exported NN property, as a formula (compared with the committed one)",
            &[
                s("parse"),
                o(&improved_spec),
                s("--problem"),
                s("ABZ/NN controller step monitor"),
            ],
            &[0],
            Some(&exported),
        )?;
        let same = match (
            std::fs::read(&exported),
            std::fs::read(opts.root.join(VERIFIED_PROPERTY)),
        ) {
            (Ok(a), Ok(b)) => a == b,
            _ => false,
        };
        st.json = Some(serde_json::json!({ "same_as_committed": same }));
        st.ok &= same;
        steps.push(st);
    }
    progress("verifying the verified network (all regions, certificate)");
    steps.push(step(
        opts,
        "verify-verified",
        "Verify nets/verified.onnx against the paper's full NN property, with a certificate",
        &[
            s("verify"),
            s("--net"),
            s("nets/verified.onnx"),
            s("--spec"),
            s(VERIFIED_PROPERTY),
            s("--fixed"),
            s("models/highway/nn-interface/fixed-bmin"),
            s("--mapping"),
            s("models/highway/nn-interface/mapping"),
            s("--all-regions"),
            s("--setting"),
            s("exact_leaves=true"),
            s("--certificate"),
            o(&opts.out.join("verified.cert.gz")),
            s("--timeout"),
            format!("{VERIFY_TIMEOUT_S}"),
            s("--quiet"),
            s("--json"),
        ],
        &[0],
        None,
    )?);

    progress("retraining the improved regime");
    let retrained = opts.out.join("retrained");
    mkdir(&retrained)?;
    let onnx = retrained.join("improved.onnx");
    steps.push(step(
        opts,
        "retrain",
        "Retrain the improved regime",
        &[
            s("train"),
            s("--config"),
            s("configs/train/improved.toml"),
            s("--out"),
            o(&onnx),
            s("--compare"),
            s("nets/improved-shielded.csv"),
            s("--json"),
        ],
        &[0],
        None,
    )?);
    let same = match (
        std::fs::read(&onnx),
        std::fs::read(opts.root.join("nets/improved.onnx")),
    ) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if let Some(last) = steps.last_mut() {
        let mut j = last.json.take().unwrap_or(Value::Null);
        if j.is_object() {
            j["bit_identical_to_committed"] = Value::Bool(same);
        }
        last.json = Some(j);
        last.ok &= same;
    }

    progress("collecting the figures");
    let mut figures = Vec::new();
    let mut add = |caption: &str, p: PathBuf| {
        if p.is_file() {
            let r = p
                .strip_prefix(&opts.out)
                .map(|r| r.display().to_string())
                .unwrap_or_else(|_| p.display().to_string());
            figures.push((caption.to_string(), r));
        }
    };
    let envs = ["default", "braking", "weak-brake"];
    for n in &nets {
        let d = figs.join(&n.role);
        // The first environment (default first) whose replay had a crash, an Euler crash.
        let first_with = |name: &str| {
            envs.iter()
                .map(|e| (e, d.join(e).join(name)))
                .find(|(_, p)| p.is_file())
        };
        if let Some((env, p)) = first_with("crash-trajectory.png") {
            add(&format!("Crash trajectory of the {} network, replayed from a counterexample region ({env})", n.role), p);
        }
        if let Some((env, p)) = first_with("euler-crash.png") {
            add(&format!("Euler crash: always-brake at 15 Hz and 100 Hz from a counterexample region of the {} network ({env})", n.role), p);
        }
        add(
            &format!(
                "Where the {} network is unsafe: ego speed against the gap, by the action it takes",
                n.role
            ),
            d.join("default").join("region-map-gap.png"),
        );
        add(
            &format!(
                "Where the {} network is unsafe: front car speed against ego speed",
                n.role
            ),
            d.join("default").join("region-map-speeds.png"),
        );
        add(
            &format!("Table 1 as a chart, the {} network", n.role),
            d.join("table1.png"),
        );
    }
    add("Euler crash: always-brake from a state inside the invariant, the car ahead braking to a stop; the crash at 15 Hz is gone at 100 Hz", euler_dir.join("euler-crash.png"));
    add(
        "Learning curves: the improved regime retrained, beside the shielded run",
        retrained.join("improved.png"),
    );
    Ok(Run {
        quick: opts.quick,
        nets,
        steps,
        figures,
        machine: machine(&opts.root),
        total_s: started.elapsed().as_secs_f64(),
    })
}
