//! Command-line limits: values that used to panic (time limits beyond `Duration`) or run
//! forever (a zero solver limit, a 4 GHz simulator) are input errors with exit status 2.

use std::path::PathBuf;
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn dlguard(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_dlguard"))
        .current_dir(repo())
        .args(args)
        .output()
        .expect("run dlguard");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn time_limits_are_bounded_and_positive() {
    let dir = std::env::temp_dir().join(format!("dlguard-limits-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let prop = dir.join("p.vnnlib");
    std::fs::write(&prop, "(declare-const X_0 Real)\n(declare-const Y_0 Real)\n(assert (<= X_0 1.0))\n(assert (>= X_0 0.0))\n(assert (>= Y_0 9.0))\n").unwrap();
    let prop = prop.display().to_string();
    let net = "nets/improved.onnx";
    for (flag, value) in [
        ("--timeout", "1e19"),
        ("--timeout", "0"),
        ("--timeout", "nan"),
    ] {
        let (code, err) = dlguard(&["verify", "--net", net, "--vnnlib", &prop, flag, value]);
        assert_eq!(code, Some(2), "{flag} {value}: {err}");
        assert!(err.contains(flag), "{err}");
    }
    let (code, err) = dlguard(&[
        "verify",
        "--net",
        net,
        "--spec",
        &prop,
        "--mapping",
        &prop,
        "--smt-timeout",
        "1e300",
    ]);
    assert_eq!(code, Some(2), "{err}");
    let model = "models/highway/abz25.kyx";
    for value in ["0", "18446744073709551615"] {
        let (code, err) = dlguard(&[
            "monitor",
            model,
            "--entry",
            "ABZ/NN controller step",
            "--timeout",
            value,
        ]);
        assert_eq!(code, Some(2), "--timeout {value}: {err}");
        assert!(err.contains("--timeout"), "{err}");
    }
    for value in ["1e19", "0"] {
        let (code, err) = dlguard(&["prove", model, "--timeout", value]);
        assert_eq!(code, Some(2), "prove --timeout {value}: {err}");
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn simulator_frequencies_and_ranges_are_checked() {
    for args in [
        &["sim", "trace", "--sim-freq", "4294967295"][..],
        &["sim", "trace", "--sim-freq", "0"][..],
        &["sim", "trace", "--accel-range", "5,-5"][..],
        &["sim", "trace", "--accel-range", "-1e308,1e308"][..],
    ] {
        let (code, err) = dlguard(args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains("error"), "{args:?}: {err}");
    }
    let (code, err) = dlguard(&["sim", "trace", "--sim-freq", "100", "--actions", "1,1"]);
    assert_eq!(code, Some(0), "{err}");
}
