//! The checker on the hand-built network `y = |x|` (two ReLUs): a valid certificate using every
//! kind of step and end, and broken ones, each rejected at the step that breaks.

mod common;

use certcheck::number::{dot, round_rational, Dir, Dyadic};
use certcheck::{check, check_with, Invalid, Kind, Options};
use common::{certificate, tiny_net, TINY_BODY, TINY_SPEC};
use num_rational::BigRational;

fn run(body: &str) -> Result<certcheck::Summary, Invalid> {
    let onnx = tiny_net();
    check(&onnx, TINY_SPEC, &certificate(&onnx, TINY_SPEC, body))
}

/// `body` with `from` replaced by `to` (which must occur exactly once).
fn edit(from: &str, to: &str) -> String {
    assert_eq!(TINY_BODY.matches(from).count(), 1, "{from}");
    TINY_BODY.replace(from, to)
}

fn rejected(body: &str, at: &str, reason: &str) {
    let e = run(body).expect_err("must be rejected");
    assert_eq!(e.kind, Kind::Certificate, "{e}");
    assert!(
        e.at.contains(at),
        "at `{}`, expected `{at}` ({})",
        e.at,
        e.reason
    );
    assert!(
        e.reason.contains(reason),
        "reason `{}`, expected `{reason}`",
        e.reason
    );
}

#[test]
fn the_valid_certificate_is_accepted() {
    let s = run(TINY_BODY).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((s.groups, s.dnf_conjunctions), (2, 3));
    assert_eq!(s.nodes, 8);
    // 4 `leaf` ends, 1 `empty`, 1 `excluded`.
    assert_eq!(s.leaves, 6);
    assert_eq!(s.bound_checks, 4);
    assert_eq!(s.excludes, 2);
    // 4 leaf entries, 1 empty, 1 exclude by y.
    assert_eq!(s.farkas_checks, 6);
}

#[test]
fn a_wrong_farkas_multiplier_is_named() {
    rejected(
        &edit(r#"[[0,"1"],[1,"1"]]"#, r#"[[0,"1/2"],[1,"1"]]"#),
        "group 0 / root.steps[2].other.end (leaf, disjunct 0)",
        "Farkas check fails: min over the box is 0, must be > 0",
    );
    rejected(
        &edit(r#"[[0,"1"],[2,"1p0"]]"#, r#"[[0,"1"],[2,"1p-2"]]"#),
        "group 0 / root.split(active).steps[1] (exclude disjunct 0)",
        "Farkas check fails: min over the box is -5/8",
    );
}

#[test]
fn a_leaf_missing_a_live_disjunct_is_named() {
    rejected(
        &edit(
            r#"{"exclude":{"disjunct":1,"bounds":"backsub","by":{"row":0}}},"#,
            "",
        ),
        "group 0 / root.steps[0].other.end (leaf)",
        "the live disjuncts are [0, 1]",
    );
}

#[test]
fn next_with_an_undecided_neuron_is_named() {
    rejected(
        &edit(r#"{"fix":{"neuron":1,"phase":"inactive","y":[]}},"#, ""),
        "group 0 / root.steps[1].other.steps[1] (next from layer 0)",
        "neuron 1 of layer 0 is undecided",
    );
}

#[test]
fn a_fix_whose_bound_fails_is_named() {
    rejected(
        &edit(
            r#"{"fix":{"neuron":0,"phase":"active","y":[]}},{"fix":{"neuron":1"#,
            r#"{"fix":{"neuron":0,"phase":"inactive","y":[]}},{"fix":{"neuron":1"#,
        ),
        "group 0 / root.steps[1].other.steps[0] (fix neuron 0 of layer 0 inactive)",
        "bound check fails: min over the box is -1, must be >= 0",
    );
    // A fix of an already decided neuron, and of a neuron that does not exist.
    rejected(
        &edit(
            r#"{"fix":{"neuron":1,"phase":"inactive","y":[[0,"1"]]}}"#,
            r#"{"fix":{"neuron":0,"phase":"active","y":[[0,"1"]]}}"#,
        ),
        "root.steps[2].other.steps[0]",
        "neuron 0 is already decided",
    );
    rejected(
        &edit(
            r#"{"fix":{"neuron":1,"phase":"inactive","y":[[0,"1"]]}}"#,
            r#"{"fix":{"neuron":7,"phase":"active","y":[[0,"1"]]}}"#,
        ),
        "root.steps[2].other.steps[0]",
        "layer 0 has 2 neurons",
    );
}

#[test]
fn an_exclude_by_row_that_fails_is_named() {
    // With the disjunct Y_0 <= 3/2 the relaxation's bound 2 - ... is not positive everywhere.
    let body = TINY_BODY.replace(r#""y":[[0,"-1"]],"k":"3""#, r#""y":[[0,"-1"]],"k":"1/2""#);
    let onnx = tiny_net();
    let spec = TINY_SPEC.replace("(>= Y_0 3)", "(>= Y_0 0.5)");
    let e = check(&onnx, &spec, &certificate(&onnx, &spec, &body)).unwrap_err();
    assert_eq!(e.at, "group 0 / root.steps[0] (exclude disjunct 1)");
    assert!(
        e.reason
            .contains("lower bound of atom 0 is -1/2, must be > 0"),
        "{e}"
    );
}

#[test]
fn exclusions_the_float_tier_cannot_prove_fall_back_to_the_exact_rules() {
    // As the last test, with Y_0 >= 1 + 10^-30: the exact lower bound of the atom is 10^-30,
    // far below the float tier's rounding slack.
    let k = format!("1{}1/1{}", "0".repeat(29), "0".repeat(30));
    let body = TINY_BODY.replace(
        r#""y":[[0,"-1"]],"k":"3""#,
        &format!(r#""y":[[0,"-1"]],"k":"{k}""#),
    );
    let onnx = tiny_net();
    let spec = TINY_SPEC.replace("(>= Y_0 3)", &format!("(>= Y_0 1.{}1)", "0".repeat(29)));
    let cert = certificate(&onnx, &spec, &body);
    let both = check(&onnx, &spec, &cert).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(both.exact_excludes, 1, "{both:?}");
    let exact = Options {
        float_tier: false,
        threads: 1,
    };
    let only_exact = check_with(&onnx, &spec, &cert, &exact).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        (only_exact.excludes, only_exact.exact_excludes),
        (both.excludes, 0)
    );
    // The margin of 10^-30 is needed: at 0 the exact rules reject too.
    let body0 = TINY_BODY.replace(r#""y":[[0,"-1"]],"k":"3""#, r#""y":[[0,"-1"]],"k":"1""#);
    let spec0 = TINY_SPEC.replace("(>= Y_0 3)", "(>= Y_0 1)");
    let e = check(&onnx, &spec0, &certificate(&onnx, &spec0, &body0)).unwrap_err();
    assert!(
        e.reason.contains("lower bound of atom 0 is 0, must be > 0"),
        "{e}"
    );
    // The original certificate needs no exact exclusion; with the exact rules only it is the
    // same summary.
    let s = run(TINY_BODY).unwrap();
    assert_eq!(s.exact_excludes, 0);
    let e = check_with(
        &onnx,
        TINY_SPEC,
        &certificate(&onnx, TINY_SPEC, TINY_BODY),
        &exact,
    )
    .unwrap();
    assert_eq!(
        (e.nodes, e.excludes, e.farkas_checks),
        (s.nodes, s.excludes, s.farkas_checks)
    );
}

#[test]
fn next_relax_must_contain_the_range_of_undecided_neurons() {
    // The root's exclusion (layer 0, x in [-1, 1], z_0 = x): the relaxation of layer 1's
    // bounds may use any interval containing [-1, 1] for an undecided neuron.
    let with = |relax: &str| {
        edit(
            r#"{"exclude":{"disjunct":1,"bounds":"backsub","by":{"row":0}}}"#,
            &format!(
                r#"{{"exclude":{{"disjunct":1,"bounds":"backsub","by":{{"row":0}},"next_relax":{relax}}}}}"#
            ),
        )
    };
    let s = run(&with(r#"[[0,"-2","3p-1"]]"#)).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.excludes, 2);
    assert!(run(&with(r#"[[0,"-1","1"],[1,"-1","1"]]"#)).is_ok());
    let at = "group 0 / root.steps[0] (exclude disjunct 1)";
    rejected(
        &with(r#"[[0,"-1/2","2"]]"#),
        at,
        "does not contain its range",
    );
    rejected(
        &with(r#"[[1,"-2","1/2"]]"#),
        at,
        "does not contain its range",
    );
    rejected(&with(r#"[[0,"1/4","2"]]"#), at, "does not contain 0 inside");
    rejected(
        &with(r#"[[1,"-2","2"],[0,"-2","2"]]"#),
        at,
        "increasing order",
    );
    rejected(&with(r#"[[2,"-2","2"]]"#), at, "not an undecided neuron");
    // A decided neuron (the first group's input_split_one side fixes both, then `next`; the
    // exclusion after a `next` is at the output layer, not a ReLU layer).
    rejected(
        &edit(
            r#"{"exclude":{"disjunct":0,"bounds":"interval_next","by":{"y":[[0,"1"],[2,"1p0"]]}}}"#,
            r#"{"exclude":{"disjunct":0,"bounds":"interval_next","by":{"y":[[0,"1"],[2,"1p0"]]},"next_relax":[]}}"#,
        ),
        "exclude disjunct 0",
        "next_relax needs the backsub method",
    );
}

#[test]
fn leaf_multipliers_index_rows_then_atoms_then_phase_rows() {
    // The first group's low half: R is empty (both input atoms are box bounds), one atom, then
    // the phase rows of layer 0's two neurons: indices 0, 1, 2 exist, 3 does not.
    let leaf = r#"{"leaf":[[0,[[0,"1"]]]]}}}}"#;
    assert!(run(TINY_BODY).is_ok());
    rejected(
        &edit(leaf, r#"{"leaf":[[0,[[3,"1"]]]]}}}}"#),
        "root.steps[1].other.end (leaf, disjunct 0)",
        "multiplier index 3 is out of range (3 rows)",
    );
    // A phase row alone proves nothing here.
    rejected(
        &edit(leaf, r#"{"leaf":[[0,[[2,"1"]]]]}}}}"#),
        "root.steps[1].other.end (leaf, disjunct 0)",
        "Farkas check fails",
    );
}

#[test]
fn regions_ends_need_a_regions_certificate_and_are_listed() {
    let body = edit(
        r#"{"leaf":[[0,[[1,"1"]]]]}"#,
        r#"{"regions":{"refuted":[],"open":[0]}}"#,
    );
    rejected(&body, "(regions)", "an open region in an unsat certificate");
    let onnx = tiny_net();
    let cert = certificate(&onnx, TINY_SPEC, &body);
    let regions = String::from_utf8(cert).unwrap().replacen(
        r#""verdict": "unsat""#,
        r#""verdict": "regions""#,
        1,
    );
    let s = check(&onnx, TINY_SPEC, regions.as_bytes()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.regions.len(), 1);
    let r = &s.regions[0];
    assert!(
        r.path.starts_with("group 1 / root.split(inactive)"),
        "{}",
        r.path
    );
    assert_eq!((r.disjunct, r.pattern.clone()), (0, vec![vec![1, 0]]));
    assert_eq!(
        (r.lo.clone(), r.hi.clone()),
        (vec!["2".to_string()], vec!["3".to_string()])
    );
    // A live disjunct neither refuted nor open, or both, is rejected.
    let both = edit(
        r#"{"leaf":[[0,[[1,"1"]]]]}"#,
        r#"{"regions":{"refuted":[[0,[[1,"1"]]]],"open":[0]}}"#,
    );
    let cert = certificate(&onnx, TINY_SPEC, &both);
    let cert = String::from_utf8(cert).unwrap().replacen(
        r#""verdict": "unsat""#,
        r#""verdict": "regions""#,
        1,
    );
    let e = check(&onnx, TINY_SPEC, cert.as_bytes()).unwrap_err();
    assert!(e.reason.contains("the live disjuncts are [0]"), "{e}");
}

#[test]
fn coverage_missing_a_conjunction_is_named() {
    let cut = TINY_BODY
        .find(",\n{\"input\":[{\"x\":[[0,\"-1\"]],\"y\":[],\"k\":\"2\"")
        .unwrap();
    let body = format!("{}\n]}}", &TINY_BODY[..cut]);
    rejected(
        &body,
        "coverage",
        "DNF conjunction 2 (of 3) is covered by no group",
    );
    // An atom that is a negative multiple does not imply.
    rejected(
        &edit(
            r#"{"x":[[0,"2"]],"y":[],"k":"-2","strict":false}"#,
            r#"{"x":[[0,"-2"]],"y":[],"k":"2","strict":false}"#,
        ),
        "coverage",
        "DNF conjunction 0",
    );
    // Strict where the property is not.
    rejected(
        &edit(
            r#"{"x":[[0,"2"]],"y":[],"k":"-2","strict":false}"#,
            r#"{"x":[[0,"2"]],"y":[],"k":"-2","strict":true}"#,
        ),
        "coverage",
        "DNF conjunction 0",
    );
}

#[test]
fn malformed_multipliers_are_named() {
    rejected(
        &edit(r#"[[0,"1"],[1,"1"]]"#, r#"[[1,"1"],[0,"1"]]"#),
        "root.steps[2].other.end (leaf, disjunct 0)",
        "not strictly increasing",
    );
    rejected(
        &edit(r#"[[0,"1"],[1,"1"]]"#, r#"[[0,"0"],[1,"1"]]"#),
        "root.steps[2].other.end (leaf, disjunct 0)",
        "multiplier 0 is not positive",
    );
    rejected(
        &edit(r#"[[0,"1"],[1,"1"]]"#, r#"[[0,"1"],[5,"1"]]"#),
        "root.steps[2].other.end (leaf, disjunct 0)",
        "out of range",
    );
    rejected(
        &edit(r#"[[0,"1"],[1,"1"]]"#, r#"[[0,"1"],[1,"one"]]"#),
        "root.steps[2].other.end (leaf, disjunct 0)",
        "malformed number",
    );
}

#[test]
fn malformed_files_are_rejected() {
    rejected(
        &edit(r#""end":"excluded""#, r#""end":"excluded","foo":1"#),
        "",
        "unknown field `foo`",
    );
    let onnx = tiny_net();
    let good = certificate(&onnx, TINY_SPEC, TINY_BODY);
    let mut trailing = good.clone();
    trailing.push(b' ');
    let e = check(&onnx, TINY_SPEC, &trailing).unwrap_err();
    assert!(e.reason.contains("1 trailing bytes"), "{e}");
    let mut short = good.clone();
    short.pop();
    assert!(check(&onnx, TINY_SPEC, &short)
        .unwrap_err()
        .reason
        .contains("the header says"));
    // A body changed without its hash.
    let mut bad = good.clone();
    let at = bad.len() - 10;
    bad[at] = b' ';
    let e = check(&onnx, TINY_SPEC, &bad).unwrap_err();
    assert!(e.reason.contains("fnv64 of the body"), "{e}");
    // The certificate of another property or network.
    let other = TINY_SPEC.replace("(<= Y_0 1)", "(<= Y_0 1.5)");
    let e = check(&onnx, &other, &good).unwrap_err();
    assert!(e.reason.contains("fnv64 of the VNN-LIB file"), "{e}");
    let header_edit = |from: &str, to: &str| {
        let s = String::from_utf8(good.clone())
            .unwrap()
            .replacen(from, to, 1);
        check(&onnx, TINY_SPEC, s.as_bytes()).unwrap_err()
    };
    assert!(header_edit("\"version\": 1", "\"version\": 2")
        .reason
        .contains("version 2"));
    assert!(header_edit("[2, true]", "[2, false]")
        .reason
        .contains("layers"));
    assert!(
        header_edit("\"verdict\": \"unsat\"", "\"verdict\": \"sat\"")
            .reason
            .contains("verdict")
    );
    assert!(header_edit("\"spec\": {", "\"spec\": {\"x\": 1, ")
        .reason
        .contains("unknown field"));
}

#[test]
fn network_and_property_errors_are_input_errors() {
    let onnx = tiny_net();
    let cert = certificate(&onnx, TINY_SPEC, TINY_BODY);
    let e = check(&onnx[..onnx.len() - 3], TINY_SPEC, &cert).unwrap_err();
    assert_eq!(e.kind, Kind::Network, "{e}");
    let e = check(&onnx, "(assert (<= X_0 1)", &cert).unwrap_err();
    assert_eq!(e.kind, Kind::Spec, "{e}");
    let e = check(
        &onnx,
        "(declare-const X_0 Real)(declare-const X_1 Real)",
        &cert,
    )
    .unwrap_err();
    assert_eq!(e.kind, Kind::Spec, "{e}");
}

/// A chain of `depth` input splits, each proving its low half and recursing into the high one:
/// far deeper than serde_json's default limit.
#[test]
fn deep_trees_are_checked_without_overflow() {
    let proof = r#"{"steps":[{"fix":{"neuron":0,"phase":"active","y":[]}},{"fix":{"neuron":1,"phase":"inactive","y":[]}},{"next":{}}],"end":{"leaf":[[0,[[0,"1"]]]]}}"#;
    let depth = 20_000;
    let mut node = String::new();
    for _ in 0..depth {
        node.push_str(r#"{"steps":[],"end":{"input_split":{"input":0,"at":"5/2","low":"#);
        node.push_str(proof);
        node.push_str(r#","high":"#);
    }
    node.push_str(proof);
    node.push_str(&"}}}".repeat(depth));
    let group2 = TINY_BODY
        .find("\"root\":{\"steps\":[],\"end\":{\"split\"")
        .unwrap();
    let body = format!("{}\"root\":{node}}}\n]}}", &TINY_BODY[..group2]);
    let s = run(&body).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.nodes as usize, 5 + 2 * depth + 1);
    // The same depth through `input_split_one`: each node proves its low half after the step.
    let steps = r#"{"fix":{"neuron":0,"phase":"active","y":[]}},{"fix":{"neuron":1,"phase":"inactive","y":[]}},{"next":{}}],"end":{"leaf":[[0,[[0,"1"]]]]}}"#;
    let mut node = String::new();
    for _ in 0..depth {
        node.push_str(
            r#"{"steps":[{"input_split_one":{"input":0,"at":"5/2","kept":"low","other":"#,
        );
    }
    node.push_str(proof);
    node.push_str(&format!("}}}},{steps}").repeat(depth));
    let body = format!("{}\"root\":{node}}}\n]}}", &TINY_BODY[..group2]);
    let s = run(&body).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.nodes as usize, 5 + depth + 1);
    // Deeper than the limit: an error, not an overflow.
    let body = format!("{}{}", "[".repeat(200_000), "]".repeat(200_000));
    assert!(run(&body).unwrap_err().reason.contains("levels deep"));
}

#[test]
fn the_command_line_reports_and_exits() {
    let dir = std::env::temp_dir().join(format!("certcheck-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let onnx = tiny_net();
    let (n, p, c, bad) = (
        dir.join("n.onnx"),
        dir.join("p.vnnlib"),
        dir.join("c.cert"),
        dir.join("bad.cert"),
    );
    std::fs::write(&n, &onnx).unwrap();
    std::fs::write(&p, TINY_SPEC).unwrap();
    std::fs::write(&c, certificate(&onnx, TINY_SPEC, TINY_BODY)).unwrap();
    std::fs::write(
        &bad,
        certificate(
            &onnx,
            TINY_SPEC,
            &edit(r#"[[0,"1"],[1,"1"]]"#, r#"[[0,"1/2"],[1,"1"]]"#),
        ),
    )
    .unwrap();
    let cli = |args: &[&std::path::Path], json: bool| {
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_dlguard-certcheck"));
        if json {
            cmd.arg("--json");
        }
        let out = cmd.args(args).output().unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (code, out, _) = cli(&[&n, &p, &c], false);
    assert_eq!(code, Some(0));
    assert!(
        out.starts_with("valid\n2 groups, 8 nodes, 6 leaves, 6 Farkas checks"),
        "{out}"
    );
    let (code, out, _) = cli(&[&n, &p, &bad], false);
    assert_eq!(code, Some(1));
    assert!(
        out.starts_with(
            "invalid: group 0 / root.steps[2].other.end (leaf, disjunct 0): Farkas check fails"
        ),
        "{out}"
    );
    let (code, out, _) = cli(&[&n, &p, &bad], true);
    assert_eq!(code, Some(1));
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["result"], "invalid");
    let (code, out, _) = cli(&[&n, &p, &c], true);
    assert_eq!(code, Some(0));
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["nodes"], 8);
    let (code, _, err) = cli(&[&p, &p, &c], false);
    assert_eq!(code, Some(2));
    assert!(err.contains("n.onnx") || err.contains("p.vnnlib"), "{err}");
    let (code, _, err) = cli(&[&n, &p, &dir.join("missing")], false);
    assert_eq!(code, Some(2));
    assert!(err.contains("missing"), "{err}");
    let (code, _, _) = cli(&[&n, &p], false);
    assert_eq!(code, Some(2));
    std::fs::remove_dir_all(&dir).unwrap();
}

fn json_atom(a: &certcheck::atom::Atom) -> String {
    let list = |v: &[(usize, BigRational)]| {
        let items: Vec<String> = v.iter().map(|(i, c)| format!("[{i},\"{c}\"]")).collect();
        format!("[{}]", items.join(","))
    };
    format!(
        "{{\"x\":{},\"y\":{},\"k\":\"{}\",\"strict\":{}}}",
        list(&a.x),
        list(&a.y),
        a.k,
        a.strict
    )
}

/// A tree of input bisections `depth` deep (inputs in turn), every leaf excluding disjunct 0.
fn bisections(lo: &[BigRational], hi: &[BigRational], depth: usize, bounds: &str) -> String {
    if depth == 0 {
        return format!(
            r#"{{"steps":[{{"exclude":{{"disjunct":0,"bounds":"{bounds}","by":{{"row":0}}}}}}],"end":"excluded"}}"#
        );
    }
    let i = depth % lo.len();
    let mid = (&lo[i] + &hi[i]) / BigRational::from_integer(2.into());
    let (mut hi_low, mut lo_high) = (hi.to_vec(), lo.to_vec());
    hi_low[i] = mid.clone();
    lo_high[i] = mid.clone();
    format!(
        r#"{{"steps":[],"end":{{"input_split":{{"input":{i},"at":"{mid}","low":{},"high":{}}}}}}}"#,
        bisections(lo, &hi_low, depth - 1, bounds),
        bisections(&lo_high, hi, depth - 1, bounds)
    )
}

/// The input box and the atoms of a one-conjunction property (its input and output atoms).
fn one_conjunction(spec: &str) -> (Vec<BigRational>, Vec<BigRational>, String, String) {
    let dnf = certcheck::vnnlib::read(spec).unwrap().dnf;
    assert_eq!(dnf.len(), 1);
    let (input, output): (Vec<_>, Vec<_>) = dnf[0].iter().partition(|a| a.y.is_empty());
    let n = input.len() / 2;
    let (mut lo, mut hi) = (
        vec![BigRational::default(); n],
        vec![BigRational::default(); n],
    );
    for a in &input {
        match a.input_bound().unwrap() {
            (i, true, v) => hi[i] = v,
            (i, false, v) => lo[i] = v,
        }
    }
    let atoms =
        |v: &[&certcheck::atom::Atom]| v.iter().map(|a| json_atom(a)).collect::<Vec<_>>().join(",");
    (lo, hi, atoms(&input), atoms(&output))
}

/// Certifies a one-conjunction property by the shallowest uniform bisection (up to `max`
/// levels) whose leaves the relaxation excludes: `(depth, bounds method, summary)`.
fn certify_by_bisection(
    onnx: &[u8],
    spec: &str,
    max: usize,
) -> Option<(usize, &'static str, certcheck::Summary)> {
    let (lo, hi, input, output) = one_conjunction(spec);
    for depth in 0..=max {
        for bounds in ["interval_next", "backsub"] {
            let root = bisections(&lo, &hi, depth, bounds);
            let body = format!(
                r#"{{"groups":[{{"input":[{input}],"disjuncts":[[{output}]],"root":{root}}}]}}"#
            );
            match check(onnx, spec, &certificate(onnx, spec, &body)) {
                Ok(s) => return Some((depth, bounds, s)),
                Err(e) => assert!(e.reason.contains("lower bound of atom 0"), "{e}"),
            }
        }
    }
    None
}

fn benchmark(name: &str) -> Option<(Vec<u8>, String)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/vnncomp/rl_benchmarks");
    let net = name.split("_case").next().unwrap_or(name);
    match (
        std::fs::read(dir.join(format!("onnx/{net}.onnx"))),
        std::fs::read_to_string(dir.join(format!("vnnlib/{name}.vnnlib"))),
    ) {
        (Ok(o), Ok(s)) => Some((o, s)),
        _ => {
            println!("SKIP: {name} is absent under {}", dir.display());
            None
        }
    }
}

/// End to end on a VNN-COMP network and property: the shallowest bisection whose leaves the
/// relaxation excludes is accepted, and the property holds at sampled points (exactly).
#[test]
fn a_benchmark_property_is_certified_by_bisection() {
    let Some((onnx, spec)) = benchmark("cartpole_case_safe_14") else {
        return;
    };
    let (lo, hi, _, _) = one_conjunction(&spec);
    let (depth, bounds, s) =
        certify_by_bisection(&onnx, &spec, 6).expect("some bisection depth suffices");
    println!("cartpole safe_14: depth {depth} with {bounds}: {s:?}");
    // The property is true: Y_0 > Y_1 at sampled points inside the box, evaluated exactly.
    let net = certcheck::onnx::read(&onnx).unwrap();
    let mut r = common::Rng(9);
    for _ in 0..1000 {
        let t =
            |r: &mut common::Rng| BigRational::new((1 + r.below(998) as i64).into(), 1000.into());
        let mut h: Vec<Dyadic> = (0..4)
            .map(|i| round_rational(&(&lo[i] + (&hi[i] - &lo[i]) * t(&mut r)), Dir::Down).unwrap())
            .collect();
        for l in &net.layers {
            h =
                l.w.iter()
                    .zip(&l.b)
                    .map(|(w, b)| {
                        let z = dot(w.iter().zip(&h)).add(b);
                        if l.relu && z.is_negative() {
                            Dyadic::zero()
                        } else {
                            z
                        }
                    })
                    .collect();
        }
        assert!(h[0].cmp_to(&h[1]).is_gt());
    }
}

/// Profiling aid: bisection certificates for every safe RL benchmark instance present.
#[test]
#[ignore = "probe: timing only"]
fn probe_bisection_certificates() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/vnncomp/rl_benchmarks/vnnlib");
    let Ok(entries) = std::fs::read_dir(&dir) else {
        println!("SKIP: {} is absent", dir.display());
        return;
    };
    let mut names: Vec<String> = entries
        .filter_map(|e| {
            e.ok()?
                .file_name()
                .into_string()
                .ok()?
                .strip_suffix(".vnnlib")
                .map(String::from)
        })
        .filter(|n| n.contains("_safe_"))
        .collect();
    names.sort();
    for name in names {
        let Some((onnx, spec)) = benchmark(&name) else {
            continue;
        };
        if certcheck::vnnlib::read(&spec).map_or(true, |s| s.dnf.len() != 1) {
            continue; // several conjunctions: not a one-group certificate
        }
        let t0 = std::time::Instant::now();
        match certify_by_bisection(&onnx, &spec, 6) {
            Some((d, b, s)) => println!(
                "{name}: depth {d} {b}: {} nodes, check {:.3} s (search {:.3} s)",
                s.nodes,
                s.seconds,
                t0.elapsed().as_secs_f64()
            ),
            None => println!(
                "{name}: not within depth 6 ({:.3} s)",
                t0.elapsed().as_secs_f64()
            ),
        }
    }
}

#[test]
fn the_command_line_reads_ncubev_properties_and_refuses_bad_ones() {
    let dir = std::env::temp_dir().join(format!("certcheck-ncubev-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let onnx = tiny_net();
    let formula = "(-1 <= a & a <= 1) -> o >= 1000";
    let mapping = "\"a\" => (Input,1),\n\"o\" => (Output,1)\n";
    let file = |name: &str, text: &[u8]| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let n = file("n.onnx", &onnx);
    let f = file("f", formula.as_bytes());
    let x = file("fixed", b"");
    let m = file("mapping", mapping.as_bytes());
    // A VNN-LIB body hashed for the NCubeV files: read, then invalid (no cover tree).
    let spec = format!("{formula}\0\0{mapping}");
    let c = file("c.cert", &certificate(&onnx, &spec, TINY_BODY));
    let cli = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_dlguard-certcheck"))
            .args(args)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (code, out, _) = cli(&[&n, &f, &c, "--fixed", &x, "--mapping", &m]);
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains("no cover tree"), "{out}");
    // The same files read as VNN-LIB: an error about the property file, exit 2.
    let (code, _, err) = cli(&[&n, &f, &c]);
    assert_eq!(code, Some(2), "{err}");
    // Flags without their partner or value, and a bad thread count: usage, exit 2.
    for args in [
        vec![n.as_str(), &f, &c, "--fixed", &x],
        vec![n.as_str(), &f, &c, "--mapping"],
        vec![n.as_str(), &f, &c, "--threads", "many"],
    ] {
        let (code, _, err) = cli(&args);
        assert_eq!(code, Some(2), "{args:?}");
        assert!(err.contains("usage"), "{err}");
    }
    // Hostile property files: each an error naming the file, exit 2, never a panic.
    let hostile: [(&str, String, &str); 4] = [
        ("non-ASCII", "(-1 <= ä & ä <= 1) -> o >= 1".into(), mapping),
        (
            "deep",
            format!("{}a{} <= 1 -> o >= 1", "(".repeat(5000), ")".repeat(5000)),
            mapping,
        ),
        ("garbage", "-> & | (((".into(), mapping),
        // Two inputs mapped for a one-input network.
        (
            "dimensions",
            formula.into(),
            "\"a\" => (Input,1),\n\"b\" => (Input,2),\n\"o\" => (Output,1)\n",
        ),
    ];
    for (name, text, map) in hostile {
        let f2 = file(&format!("f-{name}"), text.as_bytes());
        let m2 = file(&format!("m-{name}"), map.as_bytes());
        let (code, out, err) = cli(&[&n, &f2, &c, "--fixed", &x, "--mapping", &m2]);
        assert_eq!(code, Some(2), "{name}: {out} {err}");
        assert!(err.contains(&format!("f-{name}")), "{name}: {err}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
