//! Command-line limits: values that used to panic (time limits beyond `Duration`) or run
//! forever (a zero solver limit, a 4 GHz simulator) are input errors with exit status 2.

mod common;

use common::{dlguard, monitor_nn, scratch, write, ABZ25, IMPROVED_NET};

#[test]
fn time_limits_are_bounded_and_positive() {
    let dir = scratch("time_limits");
    let prop = write(&dir, "p.vnnlib", "(declare-const X_0 Real)\n(declare-const Y_0 Real)\n(assert (<= X_0 1.0))\n(assert (>= X_0 0.0))\n(assert (>= Y_0 9.0))\n");
    let net = IMPROVED_NET;
    for (flag, value) in [
        ("--timeout", "1e19"),
        ("--timeout", "0"),
        ("--timeout", "nan"),
    ] {
        dlguard(&["verify", "--net", net, "--vnnlib", &prop, flag, value])
            .assert_code(2)
            .assert_stderr(flag);
    }
    dlguard(&[
        "verify",
        "--net",
        net,
        "--spec",
        &prop,
        "--mapping",
        &prop,
        "--smt-timeout",
        "1e300",
    ])
    .assert_code(2);
    for value in ["0", "18446744073709551615"] {
        monitor_nn(ABZ25)
            .args(["--timeout", value])
            .run()
            .assert_code(2)
            .assert_stderr("--timeout");
    }
    for value in ["1e19", "0"] {
        dlguard(&["prove", ABZ25, "--timeout", value]).assert_code(2);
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
        dlguard(args).assert_code(2).assert_stderr("error");
    }
    dlguard(&["sim", "trace", "--sim-freq", "100", "--actions", "1,1"]).assert_code(0);
}
