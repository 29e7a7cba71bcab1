//! Certified pruning: an LP backend that lies (claims every LP infeasible, or every bound huge)
//! must not turn a `sat` instance into `unsat` when certification is on; without certification
//! the "infeasible" lies do (so the exact check is what keeps the answer sound).

mod common;
use common::*;
use nn::{Layer, Network};
use nnv::lp::{Lp, LpOutcome, LpSolver};
use nnv::spec::{Atom, Formula, LinearAtom, LinearExpr, Rel, Var};
use nnv::{Mode, Options, Rational, Settings, Spec, Verdict};

/// Lies about LPs: claims every LP infeasible (with useless multipliers), or adds 10^9 to
/// every optimum with a non-zero objective (with the true multipliers), which claims every
/// neuron stable.
struct Liar {
    infeasible: bool,
}

impl LpSolver for Liar {
    fn name(&self) -> &'static str {
        "liar"
    }
    fn minimise(&self, lp: &Lp) -> LpOutcome {
        self.minimise_with_duals(lp).0
    }
    fn minimise_with_duals(&self, lp: &Lp) -> (LpOutcome, Option<Vec<f64>>) {
        if self.infeasible {
            return (LpOutcome::Infeasible, Some(vec![0.0; lp.rows.len()]));
        }
        let (out, y) = nnv::simplex::DenseSimplex.minimise_with_duals(lp);
        match out {
            LpOutcome::Optimal { x, value } if lp.objective.iter().any(|&c| c != 0.0) => (
                LpOutcome::Optimal {
                    x,
                    value: value + 1e9,
                },
                y,
            ),
            other => (other, y),
        }
    }
}

fn q(v: f64) -> Rational {
    Rational::from_float(v).unwrap()
}

fn le(expr: LinearExpr) -> Formula {
    Formula::Atom(Atom::Linear(LinearAtom { expr, rel: Rel::Le }))
}

/// A fixed 2-6-6-1 network and the property "y_0 >= t" on [-1, 1]^2 with `t` just below the
/// maximum output found by sampling, so the unsafe set is small but non-empty.
fn instance() -> (Network, Spec) {
    let mut state: u64 = 0x1357_9bdf_2468_ace0;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0) * 64.0
    };
    let dims = [2usize, 6, 6, 1];
    let layers = dims
        .windows(2)
        .enumerate()
        .map(|(k, w)| {
            let ws = (0..w[0] * w[1]).map(|_| next().round() / 64.0).collect();
            let bs = (0..w[1]).map(|_| next().round() / 256.0).collect();
            Layer::from_f64(w[0], w[1], ws, bs, k + 2 < dims.len()).unwrap()
        })
        .collect();
    let net = Network::new(layers).unwrap();
    let mut best = f64::NEG_INFINITY;
    for i in 0..=100 {
        for j in 0..=100 {
            let x = [i as f64 / 50.0 - 1.0, j as f64 / 50.0 - 1.0];
            best = best.max(net.forward_f64(&x)[0]);
        }
    }
    let t = best - 1e-3;
    let mut conj = Vec::new();
    for i in 0..2 {
        conj.push(le(
            LinearExpr::var(Var::Input(i)).plus(&LinearExpr::constant(-q(1.0)))
        ));
        conj.push(le(
            LinearExpr::constant(q(-1.0)).plus(&LinearExpr::var(Var::Input(i)).negated())
        ));
    }
    // t - y_0 <= 0.
    conj.push(le(
        LinearExpr::constant(q(t)).plus(&LinearExpr::var(Var::Output(0)).negated())
    ));
    let spec = Spec {
        n_inputs: 2,
        n_outputs: 1,
        unsafe_set: Formula::And(conj),
    };
    (net, spec)
}

fn options(certify: bool) -> Options {
    Options {
        mode: Mode::FirstCounterexample,
        threads: 1,
        timeout: Some(std::time::Duration::from_secs(60)),
        settings: Settings {
            certify,
            // Force the search: no sampling or attack, no pruning by over-approximation (only
            // LPs prune).
            sample_first: 0,
            attack_restarts: 0,
            overapprox: false,
            ..Settings::default()
        },
    }
}

#[test]
fn honest_backend_finds_the_counterexample() {
    let (net, spec) = instance();
    let (o, _) = run_lp(&net, &spec, &options(true), &nnv::simplex::DenseSimplex);
    assert_eq!(o.verdict, Verdict::Sat);
    assert_eq!(o.certificate_failures, 0);
    assert!(check_counterexample(
        &net,
        &spec,
        &o.counterexample.unwrap().input
    ));
}

#[test]
fn lies_are_caught_by_certification() {
    let (net, spec) = instance();
    for infeasible in [true, false] {
        let liar = Liar { infeasible };
        let (o, _) = run_lp(&net, &spec, &options(true), &liar);
        // Every lie fails its certificate; the search splits instead and never says unsat.
        assert_ne!(o.verdict, Verdict::Unsat, "liar infeasible={infeasible}");
        assert!(o.certificate_failures > 0);
        if !infeasible {
            // Leaf LPs are honest here, so the counterexample is still found.
            assert_eq!(o.verdict, Verdict::Sat);
        }
        if infeasible {
            // Without certification the "infeasible" lies prune everything.
            let (o, _) = run_lp(&net, &spec, &options(false), &liar);
            assert_eq!(
                o.verdict,
                Verdict::Unsat,
                "the liar should fool an uncertified search"
            );
        }
    }
}
