//! The report of a run: tables beside the paper's numbers, the figures, the commands; as a
//! self-contained HTML page (images embedded), Markdown and JSON.

use crate::{paper, Run, StepRecord};
use base64::Engine;
use serde_json::Value;
use std::fmt::Write as _;
use std::path::Path;

/// A table of the report, with the commands that produced its numbers.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Table {
    pub id: String,
    pub caption: String,
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
    pub commands: Vec<String>,
}

fn find<'a>(run: &'a Run, id: &str) -> Option<&'a StepRecord> {
    run.steps.iter().find(|s| s.id == id)
}

fn f(v: &Value) -> Option<f64> {
    v.as_f64()
}

fn secs(x: Option<f64>) -> String {
    x.map_or("—".into(), |t| {
        if t < 10.0 {
            format!("{t:.2} s")
        } else {
            format!("{t:.1} s")
        }
    })
}

fn pct(k: u64, n: u64) -> String {
    if n == 0 {
        "—".into()
    } else {
        format!("{:.1} %", 100.0 * k as f64 / n as f64)
    }
}

/// KeYmaera X's time (s) for `name` in the paper's table.
fn keymaera_x_s(name: &str) -> Option<f64> {
    paper::KEYMAERA_X_MS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, ms)| *ms as f64 / 1000.0)
}

/// The report's tables, in order.
pub fn tables(run: &Run) -> Vec<Table> {
    let mut out = Vec::new();
    // The model's theorems.
    let mut rows = Vec::new();
    let mut commands = Vec::new();
    for id in ["prove", "lemma", "prove-euler"] {
        let Some(st) = find(run, id) else { continue };
        commands.push(st.command.clone());
        if id == "lemma" {
            let c = st.json.as_ref().map(|j| &j["check"]);
            rows.push(vec![
                "ModelPlex monitor = simplified NN property (lemma)".into(),
                c.and_then(|c| c["status"].as_str())
                    .unwrap_or("failed")
                    .to_string(),
                secs(c.and_then(|c| f(&c["time_s"]))),
                secs(keymaera_x_s("lemma")),
            ]);
            continue;
        }
        for e in st
            .json
            .as_ref()
            .and_then(|j| j["entries"].as_array())
            .into_iter()
            .flatten()
        {
            let name = e["name"].as_str().unwrap_or("?");
            // The Euler lemmas are new: the paper has no time for them.
            let paper = match keymaera_x_s(name) {
                Some(t) => secs(Some(t)),
                None if id == "prove-euler" => "— (new)".into(),
                None => "—".into(),
            };
            rows.push(vec![
                name.to_string(),
                e["status"].as_str().unwrap_or("?").to_string(),
                secs(f(&e["time_s"])),
                paper,
            ]);
        }
    }
    out.push(Table {
        id: "proofs".into(),
        caption: "The model's theorems: dlguard beside KeYmaera X (the paper's table, KeYmaera X with Mathematica)".into(),
        header: ["theorem", "status", "dlguard", "KeYmaera X (paper)"].map(String::from).to_vec(),
        rows,
        commands,
    });
    // Verification.
    // A run cut by the limit says so: its certain regions are a lower bound.
    let verdict_cell = |j: &Value| {
        let v = j["verdict"].as_str().unwrap_or("failed").to_string();
        if j["reason"].as_str().is_some_and(|r| r.contains("timeout")) {
            format!(
                "{v} (enumeration cut at the {}s limit: {} leaves undecided, so the certain regions are a lower bound)",
                crate::VERIFY_TIMEOUT_S,
                j["regions"]["uncertain"].as_u64().unwrap_or(0)
            )
        } else {
            v
        }
    };
    let mut rows = Vec::new();
    let mut commands = Vec::new();
    for n in &run.nets {
        let Some(st) = find(run, &format!("verify-{}", n.role)) else {
            continue;
        };
        commands.push(st.command.clone());
        let j = st.json.clone().unwrap_or(Value::Null);
        let p = paper::VERIFICATION.iter().find(|(r, _, _)| *r == n.role);
        rows.push(vec![
            format!("{} ({})", n.role, n.path),
            verdict_cell(&j),
            format!("{}", j["regions"]["certain"].as_u64().unwrap_or(0)),
            format!("{}", j["regions"]["pieces"].as_u64().unwrap_or(0)),
            secs(f(&j["time_s"])),
            p.map_or("—".into(), |p| format!("{} regions, {} h", p.2, p.1)),
        ]);
    }
    out.push(Table {
        id: "verification".into(),
        caption: "NN verification, all counterexample regions (the property exported from the model; the paper: NCubeV on the artifact's networks)".into(),
        header: ["network", "verdict", "certain regions", "pieces", "time", "paper (NCubeV)"].map(String::from).to_vec(),
        rows,
        commands,
    });
    // Replay.
    let mut rows = Vec::new();
    let mut commands = Vec::new();
    for n in &run.nets {
        for env in ["default", "weak-brake", "braking"] {
            let Some(st) = find(run, &format!("replay-{}-{env}", n.role)) else {
                continue;
            };
            commands.push(st.command.clone());
            let j = st.json.clone().unwrap_or(Value::Null);
            let u = |k: &str| j[k].as_u64().unwrap_or(0);
            let p = paper::REPLAY
                .iter()
                .find(|(r, e, ..)| *r == n.role && *e == env);
            rows.push(vec![
                n.role.clone(),
                env.to_string(),
                format!("{}", u("replayed")),
                format!("{} ({})", u("crashes"), pct(u("crashes"), u("replayed"))),
                format!("{} ({} Euler)", u("brake_crashes"), u("euler_crashes")),
                format!("{}", u("brake_crashes_inside_euler_invariant")),
                p.map_or("—".into(), |p| {
                    format!(
                        "{} of {} ({}); always-brake {}",
                        p.2,
                        p.4,
                        pct(p.2, p.4),
                        p.3
                    )
                }),
            ]);
        }
    }
    out.push(Table {
        id: "replay".into(),
        caption: "Counterexample replay: crashes of the network and of always-brake (the partitions differ from NCubeV's, so compare fractions)".into(),
        header: ["network", "env", "regions", "NN crashes", "always-brake crashes", "always-brake crashes inside the Euler invariant", "paper"].map(String::from).to_vec(),
        rows,
        commands,
    });
    // Table 1.
    for (suffix, what) in [("", "Table 1"), ("euler-", "Table 1 with the Euler margin")] {
        let mut rows = Vec::new();
        let mut commands = Vec::new();
        for n in &run.nets {
            let Some(st) = find(run, &format!("table1-{suffix}{}", n.role)) else {
                continue;
            };
            commands.push(st.command.clone());
            let runs = st
                .json
                .as_ref()
                .and_then(|j| j["runs"].as_array())
                .cloned()
                .unwrap_or_default();
            for r in runs {
                let env = r["env"].as_str().unwrap_or("?").to_string();
                let ctl = r["controller"].as_str().unwrap_or("?").to_string();
                let p = if n.role == "first" {
                    paper::TABLE1
                        .iter()
                        .find(|(e, c, ..)| *e == env && *c == ctl)
                        .map(|p| format!("{:.2} ± {:.2}, {:.1} %", p.2, p.3, p.4))
                } else if env == "Braking" && ctl == "Nn" {
                    let p = paper::IMPROVED_BRAKING;
                    Some(format!("{:.2} ± {:.2}, {:.1} %", p.0, p.1, p.2))
                } else {
                    None
                };
                rows.push(vec![
                    n.role.clone(),
                    env,
                    ctl,
                    format!(
                        "{:.2} ± {:.2}",
                        r["reward_mean"].as_f64().unwrap_or(f64::NAN),
                        r["reward_std"].as_f64().unwrap_or(f64::NAN)
                    ),
                    format!(
                        "{:.1} %",
                        100.0 * r["crash_rate"].as_f64().unwrap_or(f64::NAN)
                    ),
                    p.unwrap_or_else(|| "—".into()),
                ]);
            }
        }
        out.push(Table {
            id: format!("{suffix}table1"),
            caption: format!("{what}: 1000 episodes from the artifact's initial states, 15 Hz"),
            header: ["network", "env", "controller", "reward", "crashes", "paper"]
                .map(String::from)
                .to_vec(),
            rows,
            commands,
        });
    }
    // The controller proved safe.
    if let Some(st) = find(run, "verify-verified") {
        let mut rows = Vec::new();
        let mut commands = Vec::new();
        let status_of = |name: &str| {
            find(run, "prove")
                .and_then(|p| p.json.as_ref())
                .and_then(|j| j["entries"].as_array())
                .and_then(|es| es.iter().find(|e| e["name"].as_str() == Some(name)))
                .and_then(|e| e["status"].as_str())
                .unwrap_or("not run")
                .to_string()
        };
        for name in ["ABZ/Safety Back - NN", "ABZ/Refinement modelNN"] {
            rows.push(vec![
                format!("dL theorem {name} (continuous model)"),
                status_of(name),
            ]);
        }
        if let Some(p) = find(run, "verified-property") {
            commands.push(p.command.clone());
            let same = p
                .json
                .as_ref()
                .and_then(|j| j["same_as_committed"].as_bool())
                .unwrap_or(false);
            rows.push(vec![
                format!(
                    "NN property exported from the model (invariant -> controller monitor) = {}",
                    crate::VERIFIED_PROPERTY
                ),
                format!("{same}"),
            ]);
        }
        commands.push(st.command.clone());
        let j = st.json.clone().unwrap_or(Value::Null);
        let open = j["certificate"]["open_regions"].as_u64();
        rows.push(vec![
            "nets/verified.onnx against that property, every input (2 to 5 cars, Bmin = 5)".into(),
            format!(
                "{} ({} certain regions; certificate: {})",
                j["verdict"].as_str().unwrap_or("failed"),
                j["regions"]["certain"].as_u64().unwrap_or(0),
                match open {
                    Some(0) => "no open region, check with dlguard-certcheck".to_string(),
                    Some(n) => format!("{n} open regions"),
                    None => "none written".to_string(),
                }
            ),
        ]);
        out.push(Table {
            id: "verified".into(),
            caption: "A controller proved safe (docs/guarantee.md): Safety Back - NN says the NN-controlled loop never lets the ego reach the car ahead (xf + L <= xl for all time, continuous dynamics) provided every action the network picks passes the controller monitor; the NN property says exactly that for every observation inside the invariant, and the verifier proves it of nets/verified.onnx. Assumed: observation = state, braking within [Bmin, Bmax], decisions at least every T = 1 s, the car ahead within the model's accelerations. Not covered: the simulator's Euler integration, cars behind, lane changes".into(),
            header: ["claim", "result"].map(String::from).to_vec(),
            rows,
            commands,
        });
    }
    // Retraining.
    if let Some(st) = find(run, "retrain") {
        let j = st.json.clone().unwrap_or(Value::Null);
        out.push(Table {
            id: "retrain".into(),
            caption: "Retraining the improved regime (DQN, configs/train/improved.toml)".into(),
            header: ["network", "bit-identical to nets/improved.onnx", "time"]
                .map(String::from)
                .to_vec(),
            rows: vec![vec![
                "improved".into(),
                format!(
                    "{}",
                    j["bit_identical_to_committed"].as_bool().unwrap_or(false)
                ),
                secs(Some(st.time_s)),
            ]],
            commands: vec![st.command.clone()],
        });
    }
    out
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Writes `index.html` (self-contained), `report.md` and `results.json` into the run's directory.
pub fn write(run: &Run, out: &Path) -> Result<(), crate::ReproduceError> {
    let tables = tables(run);
    let w = |name: &str, text: &str| {
        let p = out.join(name);
        std::fs::write(&p, text).map_err(|e| crate::ReproduceError::Write {
            path: p.display().to_string(),
            message: e.to_string(),
        })
    };
    let json = serde_json::json!({ "run": run, "tables": tables });
    w(
        "results.json",
        &serde_json::to_string_pretty(&json).expect("json"),
    )?;

    let failed: Vec<&StepRecord> = run.steps.iter().filter(|s| !s.ok).collect();
    let m = &run.machine;
    let machine = format!(
        "dlguard {} (commit {}), {} {}, {} threads, {}",
        m.dlguard_version,
        m.git_commit.as_deref().unwrap_or("unknown"),
        m.os,
        m.arch,
        m.threads,
        m.date_utc.as_deref().unwrap_or("")
    );
    let machine = format!(
        "{machine}; seed {} for every sampled step (`--seed` in each command below), training seeds from its configuration file",
        crate::SEED
    );
    let mode = if run.quick {
        "--quick (the improved network only)"
    } else {
        "full (both networks)"
    };

    // Markdown.
    let mut md = String::new();
    let _ = writeln!(md, "# dlguard reproduce: the ABZ 2025 highway paper\n");
    let _ = writeln!(
        md,
        "{mode}; {} steps, {} failed; total {:.1} s. {machine}.\n",
        run.steps.len(),
        failed.len(),
        run.total_s
    );
    for t in &tables {
        let _ = writeln!(md, "## {}\n", t.caption);
        let _ = writeln!(md, "| {} |", t.header.join(" | "));
        let _ = writeln!(md, "|{}|", vec![" --- "; t.header.len()].join("|"));
        for r in &t.rows {
            let _ = writeln!(md, "| {} |", r.join(" | "));
        }
        let _ = writeln!(md, "\nCommands:\n");
        for c in &t.commands {
            let _ = writeln!(md, "    {c}");
        }
        let _ = writeln!(md);
    }
    let _ = writeln!(md, "## Figures\n");
    for (caption, p) in &run.figures {
        let _ = writeln!(md, "![{caption}]({p})\n");
    }
    let _ = writeln!(
        md,
        "## Every command\n\n| step | command | exit | time |\n| --- | --- | --- | --- |"
    );
    for s in &run.steps {
        let _ = writeln!(
            md,
            "| {} | `{}` | {} | {:.2} s |",
            s.title,
            s.command,
            s.exit.map_or("killed".into(), |c| c.to_string()),
            s.time_s
        );
    }
    w("report.md", &md)?;

    // HTML, self-contained: the images are embedded.
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>dlguard reproduce</title>\n<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}table{border-collapse:collapse;margin:.5em 0 1em}td,th{border:1px solid #bbb;padding:.25em .6em;text-align:left}th{background:#eee}figure{margin:1.5em 0}img{max-width:100%;border:1px solid #ddd}code,pre{background:#f6f6f6;font-size:90%}pre{padding:.4em;overflow-x:auto;white-space:pre-wrap}.bad{color:#b00}.ok{color:#070}</style></head><body>\n");
    let _ = writeln!(h, "<h1>dlguard reproduce: the ABZ 2025 highway paper</h1>");
    let _ = writeln!(
        h,
        "<p id=\"summary\">{} &middot; {} steps, <span class=\"{}\">{} failed</span> &middot; total {:.1} s &middot; {}</p>",
        esc(mode),
        run.steps.len(),
        if failed.is_empty() { "ok" } else { "bad" },
        failed.len(),
        run.total_s,
        esc(&machine)
    );
    for t in &tables {
        let _ = writeln!(
            h,
            "<h2>{}</h2>\n<table id=\"{}\"><thead><tr>",
            esc(&t.caption),
            esc(&t.id)
        );
        for c in &t.header {
            let _ = write!(h, "<th>{}</th>", esc(c));
        }
        h.push_str("</tr></thead><tbody>\n");
        for r in &t.rows {
            h.push_str("<tr>");
            for c in r {
                let _ = write!(h, "<td>{}</td>", esc(c));
            }
            h.push_str("</tr>\n");
        }
        h.push_str("</tbody></table>\n<p>Produced by:</p><pre>");
        for c in &t.commands {
            let _ = writeln!(h, "{}", esc(c));
        }
        h.push_str("</pre>\n");
    }
    h.push_str("<h2>Figures</h2>\n");
    for (caption, p) in &run.figures {
        let bytes = std::fs::read(out.join(p)).map_err(|e| crate::ReproduceError::Write {
            path: p.clone(),
            message: e.to_string(),
        })?;
        let b64 = base64::engine::general_purpose::STANDARD.encode(bytes);
        let _ = writeln!(
            h,
            "<figure><img alt=\"{}\" src=\"data:image/png;base64,{b64}\"><figcaption>{} (<code>{}</code>, SVG beside it)</figcaption></figure>",
            esc(caption),
            esc(caption),
            esc(p)
        );
    }
    h.push_str("<h2>Every command</h2>\n<table id=\"commands\"><thead><tr><th>step</th><th>command</th><th>exit</th><th>time</th></tr></thead><tbody>\n");
    for s in &run.steps {
        let _ = writeln!(
            h,
            "<tr><td class=\"{}\">{}</td><td><code>{}</code></td><td>{}</td><td>{:.2} s</td></tr>",
            if s.ok { "ok" } else { "bad" },
            esc(&s.title),
            esc(&s.command),
            s.exit.map_or("killed".into(), |c| c.to_string()),
            s.time_s
        );
    }
    h.push_str("</tbody></table>\n");
    for s in &failed {
        let _ = writeln!(
            h,
            "<h3 class=\"bad\">{} failed</h3><pre>{}</pre>",
            esc(&s.title),
            esc(&s.stderr_tail)
        );
    }
    h.push_str("</body></html>\n");
    w("index.html", &h)?;
    Ok(())
}
