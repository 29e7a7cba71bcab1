//! `dlguard train --verify-loop`: verification-guided training (crate `repair`) until the
//! network is proved safe, with its certificate.
//!
//! Files beside OUT: `OUT.rounds.csv` (one row per round) and its curve `OUT.rounds.png`/`.svg`, `OUT.cert.gz` (the certificate of the
//! `safe` verdict, for `dlguard-certcheck`), `OUT.regions.jsonl` (the last regions when the
//! loop ends without `safe`), and, when the loop trained the starting network, the training
//! log and learning curve as plain `train` writes them.

use super::{beside, failure, Args};
use crate::cmd::verify::verify_poly;
use crate::cmd::{read_file, CmdResult, Failure};
use rl::TrainConfig;
use shield::ActionMonitor;
use std::path::{Path, PathBuf};

fn repair_failure(e: repair::RepairError) -> Failure {
    match e {
        repair::RepairError::Train(t) => failure(t),
        e => Failure {
            code: 1,
            message: format!("error: {e}"),
        },
    }
}

pub fn run(args: &Args, cfg: &TrainConfig, monitor: &ActionMonitor) -> CmdResult {
    let Some(lc) = cfg.verify_loop.clone() else {
        return Err(Failure::input(format!(
            "error: {}: --verify-loop needs a [verify_loop] section (see configs/train/verified.toml)",
            args.config.display()
        )));
    };
    let mut lc = lc;
    if let Some(r) = args.rounds {
        if r == 0 {
            return Err(Failure::input("error: --rounds must be positive"));
        }
        lc.max_rounds = r;
    }
    let formula = PathBuf::from(&lc.formula);
    let fixed = (!lc.fixed.is_empty()).then(|| PathBuf::from(&lc.fixed));
    let mapping = PathBuf::from(&lc.mapping);
    let text = read_file(&formula)?;
    let (spec, spec_bytes) = verify_poly::load(
        &formula.display().to_string(),
        &text,
        fixed.as_deref(),
        &mapping,
        args.json,
    )?;
    let init = match &lc.init {
        Some(p) => Some(
            nn::onnx::load(Path::new(p)).map_err(|e| Failure::input(format!("error: {p}: {e}")))?,
        ),
        None => None,
    };
    // Before training (minutes): the property must be about the Q-network's inputs and outputs.
    let (n_in, n_out) = match &init {
        Some(n) => (n.input_dim(), n.output_dim()),
        None => (rl::qnet::N_INPUTS, rl::qnet::N_ACTIONS),
    };
    if (spec.n_inputs(), spec.n_outputs()) != (n_in, n_out) {
        return Err(Failure::input(format!(
            "error: {}: the property has {} inputs and {} outputs, the network {n_in} and {n_out}",
            formula.display(),
            spec.n_inputs(),
            spec.n_outputs()
        )));
    }
    let rounds_csv = beside(&args.out, "rounds.csv");
    let log = csv::Writer::from_path(&rounds_csv).map_err(|e| Failure {
        code: 1,
        message: format!("error: cannot write {}: {e}", rounds_csv.display()),
    })?;
    let log_cell = std::sync::Mutex::new(log);
    let quiet = args.json;
    let on_round = |r: &repair::RoundRow| {
        if !quiet {
            eprintln!(
                "round {}: {} ({} certain, {} uncertain, {} refuted, {} leaves) in {:.1} s; {} points, {} violated after repair ({:.1} s); eval reward {:.2}, crashes {:.1}%",
                r.round, r.verdict, r.certain, r.uncertain, r.refuted, r.leaves, r.verify_s,
                r.points, r.violated_points, r.repair_s, r.eval_reward, 100.0 * r.eval_crash_rate
            );
        }
        let mut w = log_cell.lock().expect("lock");
        let _ = w.serialize(r);
        let _ = w.flush();
    };
    let inputs = repair::LoopInputs {
        cfg,
        loop_cfg: &lc,
        spec: &spec,
        monitor,
        init,
        progress: !args.json,
    };
    let outcome = repair::verify_loop(&inputs, &on_round).map_err(repair_failure)?;
    let mut log = log_cell.into_inner().expect("lock");
    log.flush().map_err(|e| Failure {
        code: 1,
        message: format!("error: cannot write {}: {e}", rounds_csv.display()),
    })?;
    let write_err = |p: &Path, e: std::io::Error| Failure {
        code: 1,
        message: format!("error: cannot write {}: {e}", p.display()),
    };
    nn::onnx::save(&outcome.network, &args.out, nn::onnx::ExportPrecision::F32)
        .map_err(|e| write_err(&args.out, e))?;
    // The certificate hashes the bytes as written, so the file is read back.
    let onnx = std::fs::read(&args.out).map_err(|e| write_err(&args.out, e))?;
    let exported = nn::onnx::from_bytes(&onnx)
        .map_err(|e| Failure::input(format!("error: {}: {e}", args.out.display())))?;
    // The file must hold exactly the verified weights (they are f32, so F32 export is exact).
    let same = |a: &nn::Network, b: &nn::Network| {
        a.layers.len() == b.layers.len()
            && a.layers
                .iter()
                .zip(&b.layers)
                .all(|(x, y)| x.w == y.w && x.b == y.b && x.relu == y.relu && x.inputs == y.inputs)
    };
    if !same(&exported, &outcome.network) {
        return Err(Failure {
            code: 1,
            message: "error: the exported network differs from the verified one".into(),
        });
    }
    let mut cert = None;
    if let (true, Some(Ok(body))) = (outcome.verdict == "safe", &outcome.last.proof) {
        let path = beside(&args.out, "cert.gz");
        cert = Some(crate::cmd::verify::certificate::write_body(
            body,
            &outcome.network,
            (&onnx, &spec_bytes),
            &path,
        )?);
    }
    let regions_path = beside(&args.out, "regions.jsonl");
    if outcome.verdict != "safe" {
        let w = crate::cmd::verify::RegionWriter::create(Some(&regions_path))?;
        for r in outcome
            .regions
            .iter()
            .filter(|r| r.status != nnv::poly::Status::Refuted)
        {
            w.write(r);
        }
        w.finish(true)?;
    }
    if let Some(t) = &outcome.train {
        let csv = beside(&args.out, "csv");
        rl::log::write_csv(&csv, &t.log).map_err(failure)?;
        let name = args
            .out
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        rl::plot::learning_curve(&beside(&args.out, "png"), &[(&name, &t.log)]).map_err(failure)?;
    }
    // The loop's curve; a figure that cannot be drawn is reported, the results stay written.
    let curve = beside(&args.out, "rounds.png");
    if let Err(e) = repair::plot::rounds_curve(&curve, &outcome.rounds) {
        eprintln!("note: no rounds curve: {e}");
    }
    let used = beside(&args.out, "toml");
    let header = format!(
        "# The configuration of {} (from {}, --verify-loop).\n",
        args.out.display(),
        args.config.display()
    );
    let mut used_cfg = cfg.clone();
    used_cfg.verify_loop = Some(lc.clone());
    std::fs::write(&used, header + &used_cfg.to_toml()).map_err(|e| write_err(&used, e))?;
    let last = outcome.rounds.last();
    if args.json {
        let j = serde_json::json!({
            "verdict": outcome.verdict,
            "rounds": outcome.rounds,
            "time_s": outcome.time_s,
            "method": lc.method,
            "out": args.out,
            "rounds_log": rounds_csv,
            "certificate": cert,
            "regions": (outcome.verdict != "safe").then_some(&regions_path),
            "final": {
                "certain": outcome.last.certain,
                "uncertain": outcome.last.uncertain,
                "refuted": outcome.last.refuted,
                "leaves": outcome.last.leaf_regions,
                "time_s": outcome.last.time_s,
            },
            "eval_reward": last.map(|r| r.eval_reward),
            "eval_crash_rate": last.map(|r| r.eval_crash_rate),
        });
        println!("{}", serde_json::to_string_pretty(&j).expect("json"));
    } else {
        println!(
            "{} after {} round(s) in {:.1} s ({:?})",
            outcome.verdict,
            outcome.rounds.len(),
            outcome.time_s,
            lc.method
        );
        if let Some(c) = &cert {
            println!(
                "certificate: {} ({} bytes, {} groups, {} open regions)",
                c.path, c.bytes, c.groups, c.open_regions
            );
        } else {
            println!(
                "last verification: {} certain, {} uncertain, {} refuted; regions in {}",
                outcome.last.certain,
                outcome.last.uncertain,
                outcome.last.refuted,
                regions_path.display()
            );
        }
        println!("wrote {}, {}", args.out.display(), rounds_csv.display());
    }
    Ok(if outcome.verdict == "safe" { 0 } else { 1 })
}
