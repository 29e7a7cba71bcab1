//! `dlguard reproduce --quick` end to end, from a copy of the repository's own files only (no
//! `../shared`), and its HTML report loaded in a real headless browser (chromium; the test says
//! SKIP when it is not installed, `.ci/run` installs it).

mod common;

use common::{on_path, repo, scratch, Cmd, Run};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// The tables the report must have (the HTML also has the commands table).
const TABLES: [&str; 7] = [
    "proofs",
    "verification",
    "replay",
    "table1",
    "euler-table1",
    "verified",
    "retrain",
];

/// A clone of what `reproduce` reads (models, nets, configs; no `../shared` beside it), and the
/// run's output directory, made once for all tests here.
fn quick_run() -> &'static (PathBuf, Run) {
    static RUN: OnceLock<(PathBuf, Run)> = OnceLock::new();
    RUN.get_or_init(|| {
        let clone = scratch("reproduce").join("clone");
        for dir in ["models", "nets", "configs"] {
            copy_dir(&repo().join(dir), &clone.join(dir));
        }
        assert!(!clone.join("../shared").exists());
        let out = Cmd::new(&["reproduce", "--quick", "--out", "report"])
            .current_dir(&clone)
            .run();
        (clone.join("report"), out)
    })
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let t = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &t);
        } else {
            std::fs::copy(e.path(), &t).unwrap();
        }
    }
}

/// The shared quick run's output directory, after checking that the run exited 0.
fn quick_run_succeeded() -> &'static PathBuf {
    let (dir, out) = quick_run();
    out.assert_code(0);
    dir
}

#[test]
#[ignore = "paper check (slow): run by .ci/run, or cargo test --release -- --ignored --skip probe_"]
fn results_json_is_documented() {
    // `results.json` is `{"run": <what reproduce --json prints>, "tables": [...]}`.
    let dir = quick_run_succeeded();
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).unwrap()).unwrap();
    let mut c = common::json_docs::Checker::new();
    c.value("`reproduce --json`", &v["run"]);
    c.value(
        "`reproduce --json`",
        &serde_json::json!({ "tables": v["tables"] }),
    );
    c.finish();
}

#[test]
#[ignore = "paper check (slow): run by .ci/run, or cargo test --release -- --ignored --skip probe_"]
fn quick_reproduction_runs_from_the_repository_alone() {
    let dir = quick_run_succeeded();
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).unwrap()).unwrap();
    let steps = v["run"]["steps"].as_array().unwrap();
    assert!(steps.len() >= 10);
    for s in steps {
        assert_eq!(s["ok"], true, "{}", s["title"]);
        let cmd = s["command"].as_str().unwrap();
        assert!(
            !cmd.contains("shared"),
            "{cmd} reads outside the repository"
        );
    }
    // Every theorem proved, the lemma proved, the network verified, the retrained network equal.
    let step = |id: &str| steps.iter().find(|s| s["id"] == id).unwrap();
    let prove = &step("prove")["json"]["entries"];
    assert!(prove
        .as_array()
        .unwrap()
        .iter()
        .all(|e| e["status"] == "proved"));
    assert_eq!(step("lemma")["json"]["check"]["status"], "proved");
    assert_eq!(step("verify-improved")["json"]["verdict"], "unsafe");
    assert!(
        step("verify-improved")["json"]["regions"]["certain"]
            .as_u64()
            .unwrap()
            > 100
    );
    assert_eq!(step("retrain")["json"]["bit_identical_to_committed"], true);
    // The controller proved safe: its property is the model's export, its verdict certified.
    assert_eq!(step("verified-property")["json"]["same_as_committed"], true);
    let verified = &step("verify-verified")["json"];
    assert_eq!(verified["verdict"], "safe");
    assert_eq!(verified["certificate"]["open_regions"], 0);
    // Tables beside the paper's numbers, and the figures on disk.
    let tables = v["tables"].as_array().unwrap();
    let ids: Vec<&str> = tables.iter().map(|t| t["id"].as_str().unwrap()).collect();
    for id in TABLES {
        assert!(ids.contains(&id), "table {id} missing: {ids:?}");
    }
    for t in tables {
        assert!(
            !t["rows"].as_array().unwrap().is_empty(),
            "{} is empty",
            t["id"]
        );
        assert!(
            !t["commands"].as_array().unwrap().is_empty(),
            "{} has no command",
            t["id"]
        );
    }
    let figures = v["run"]["figures"].as_array().unwrap();
    let captions: Vec<&str> = figures.iter().map(|f| f[0].as_str().unwrap()).collect();
    for want in [
        "Crash trajectory",
        "Euler crash",
        "Where the improved network is unsafe",
        "Table 1",
        "Learning curves",
    ] {
        assert!(
            captions.iter().any(|c| c.starts_with(want)),
            "figure `{want}` missing: {captions:?}"
        );
    }
    for f in figures {
        let p = dir.join(f[1].as_str().unwrap());
        assert!(
            p.is_file() && p.with_extension("svg").is_file(),
            "{}",
            p.display()
        );
    }
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(md.contains("KeYmaera X (paper)") && md.contains("104.6 s"));
}

fn chromium() -> Option<&'static str> {
    ["chromium", "chromium-browser", "google-chrome"]
        .into_iter()
        .find(|b| on_path(b))
}

/// The report in a real browser: every table and figure present, every image decoded (natural
/// width > 0), nothing on the console. A screenshot is kept beside the report.
#[test]
#[ignore = "paper check (slow): run by .ci/run, or cargo test --release -- --ignored --skip probe_"]
fn the_report_loads_in_a_headless_browser() {
    let Some(browser) = chromium() else {
        eprintln!("SKIP: no chromium installed (.ci/run installs it)");
        return;
    };
    let dir = quick_run_succeeded();
    let html = std::fs::read_to_string(dir.join("index.html")).unwrap();
    let probe = r#"<script>
window.addEventListener('load', () => {
  const r = {
    images: [...document.images].map(i => i.complete ? i.naturalWidth : -1),
    tables: [...document.querySelectorAll('table')].map(t => t.id + ':' + t.querySelectorAll('tbody tr').length),
    figures: document.querySelectorAll('figure').length,
  };
  const p = document.createElement('pre');
  p.id = 'probe';
  p.textContent = JSON.stringify(r);
  document.body.appendChild(p);
});
</script></body>"#;
    assert_eq!(html.matches("</body>").count(), 1);
    let harness = dir.join("probe.html");
    std::fs::write(&harness, html.replace("</body>", probe)).unwrap();
    let url = format!("file://{}", harness.display());
    let flags = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--hide-scrollbars",
        "--enable-logging=stderr",
        "--v=0",
    ];
    let run = Command::new(browser)
        .args(flags)
        .args(["--virtual-time-budget=10000", "--dump-dom", &url])
        .output()
        .expect("run chromium");
    let dom = String::from_utf8_lossy(&run.stdout);
    let log = String::from_utf8_lossy(&run.stderr);
    let start = dom.find("<pre id=\"probe\">").expect("the probe ran") + "<pre id=\"probe\">".len();
    let end = start + dom[start..].find("</pre>").unwrap();
    let text = dom[start..end]
        .replace("&quot;", "\"")
        .replace("&amp;", "&");
    let probe: serde_json::Value = serde_json::from_str(&text).expect("probe JSON");
    let images = probe["images"].as_array().unwrap();
    assert!(images.len() >= 5, "{probe}");
    assert!(
        images.iter().all(|w| w.as_i64().unwrap() > 0),
        "an image did not load: {probe}"
    );
    assert_eq!(probe["figures"].as_u64().unwrap() as usize, images.len());
    let tables: Vec<&str> = probe["tables"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_str().unwrap())
        .collect();
    for id in TABLES.into_iter().chain(["commands"]) {
        let t = tables
            .iter()
            .find(|t| t.starts_with(&format!("{id}:")))
            .unwrap_or_else(|| panic!("table {id} missing: {tables:?}"));
        assert!(!t.ends_with(":0"), "table {id} has no rows");
    }
    let console: Vec<&str> = log.lines().filter(|l| l.contains("CONSOLE")).collect();
    assert!(console.is_empty(), "console output: {console:?}");
    // A screenshot to look at.
    let shot = dir.join("screenshot.png");
    let s = Command::new(browser)
        .args(&flags[..4])
        .args([
            "--window-size=1200,2400",
            &format!("--screenshot={}", shot.display()),
            &format!("file://{}", dir.join("index.html").display()),
        ])
        .output()
        .expect("screenshot");
    assert!(
        s.status.success() && shot.is_file(),
        "{}",
        String::from_utf8_lossy(&s.stderr)
    );
    eprintln!("screenshot: {}", shot.display());
}
