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
        certificate: false,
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

// ---------------------------------------------------------------------------------------------
// The rigorous over-approximation (`certify::rigorous_bounds` / `rigorous_row_lower`): its
// linear lower bounds must lie below the exact rational network at every point of the box.
// ---------------------------------------------------------------------------------------------

use nnv::certify::{box_min_down, rigorous_bounds, rigorous_row_lower, StarMap};
use proptest::prelude::*;

/// A random network with full-mantissa `f64` weights (so every product rounds). With
/// `stable`, inputs, weights and biases are positive, so every ReLU is active on a positive box
/// and the back-substitution bound equals the network up to rounding: dropping any rounding
/// term then puts the bound above the exact value at some point.
fn random_net(dims: &[usize], seed: u64, stable: bool) -> Network {
    let mut state = seed | 1;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let layers = dims
        .windows(2)
        .enumerate()
        .map(|(k, w)| {
            let mut draw = || {
                let v = next();
                if stable {
                    0.1 + v
                } else {
                    2.0 * v - 1.0
                }
            };
            let ws = (0..w[0] * w[1]).map(|_| draw()).collect();
            let bs = (0..w[1]).map(|_| draw() / 3.0).collect();
            Layer::from_f64(w[0], w[1], ws, bs, k + 2 < dims.len()).unwrap()
        })
        .collect();
    Network::new(layers).unwrap()
}

fn eval_exact(f: &[f64], k: f64, x: &[Rational]) -> Rational {
    f.iter().zip(x).fold(q(k), |acc, (a, xi)| acc + q(*a) * xi)
}

/// Checks the rigorous bounds on `net` over the box at `points`; returns the largest gap
/// `exact - bound` relative to the output magnitude (to show the bound is not vacuous).
fn check_rigorous(
    net: &Network,
    lo: &[f64],
    hi: &[f64],
    points: &[Vec<f64>],
    rows: &[(Vec<f64>, Vec<f64>)],
) -> f64 {
    let l0 = &net.layers[0];
    let err = vec![0.0; l0.outputs];
    let decided = vec![false; l0.outputs];
    let map = StarMap {
        layer: 0,
        m: &l0.w,
        c: &l0.b,
        err: &err,
        decided: &decided,
        lo,
        hi,
    };
    let mut worst_gap: f64 = 0.0;
    for coarse in [false, true] {
        let rb = rigorous_bounds(net, &map, true, coarse);
        let last = rb.bounds.last().unwrap();
        for p in points {
            let x: Vec<Rational> = p.iter().map(|&v| q(v)).collect();
            let y = net.forward_exact(&x);
            for (j, yj) in y.iter().enumerate() {
                assert!(
                    q(last.0[j]) <= *yj && *yj <= q(last.1[j]),
                    "output {j} outside its rigorous bounds at {p:?}"
                );
            }
            for (a_x, a_y) in rows {
                let (f, k) = rigorous_row_lower(net, &map, &rb, a_x, a_y, 0.0);
                let exact = a_x
                    .iter()
                    .zip(&x)
                    .chain(a_y.iter().zip(&y))
                    .fold(q(0.0), |acc, (a, v)| acc + q(*a) * v);
                let bound = eval_exact(&f, k, &x);
                assert!(
                    bound <= exact,
                    "lower bound {} above the exact value {} at {p:?}",
                    bound,
                    exact
                );
                // The box minimum of the bound is below it everywhere (in particular here).
                assert!(q(box_min_down(&f, k, lo, hi)) <= bound);
                use num_traits::ToPrimitive;
                let gap = (exact - bound).to_f64().unwrap();
                let scale = 1.0 + y.iter().map(|v| v.to_f64().unwrap().abs()).sum::<f64>();
                if !coarse {
                    worst_gap = worst_gap.max(gap / scale);
                }
            }
        }
    }
    worst_gap
}

/// Corners of the box plus some interior points.
fn box_points(lo: &[f64], hi: &[f64], seed: u64) -> Vec<Vec<f64>> {
    let n = lo.len();
    let mut pts: Vec<Vec<f64>> = (0..1usize << n)
        .map(|mask| {
            (0..n)
                .map(|j| if mask >> j & 1 == 1 { hi[j] } else { lo[j] })
                .collect()
        })
        .collect();
    let mut state = seed | 1;
    for _ in 0..8 {
        pts.push(
            (0..n)
                .map(|j| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    let t = (state >> 11) as f64 / (1u64 << 53) as f64;
                    lo[j] + t * (hi[j] - lo[j])
                })
                .collect(),
        );
    }
    pts
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// All ReLUs active: the relaxation is exact, so the bound is tight up to rounding and only
    /// the rounding terms keep it below the exact value (this fails when they are dropped).
    #[test]
    fn rigorous_bound_below_exact_network_when_tight(
        seed in any::<u64>(),
        width in 2usize..6,
        depth in 1usize..4,
        gs in proptest::collection::vec(-1.0f64..1.0, 3),
    ) {
        let mut dims = vec![3usize];
        dims.extend(std::iter::repeat_n(width, depth));
        dims.push(3);
        let net = random_net(&dims, seed, true);
        let (lo, hi) = (vec![1.0 / 3.0; 3], vec![2.0 / 3.0 + 0.1; 3]);
        let rows = vec![
            (vec![0.0; 3], gs.clone()),
            (vec![0.7, -0.3, 0.1], gs.iter().map(|g| -g).collect()),
        ];
        let gap = check_rigorous(&net, &lo, &hi, &box_points(&lo, &hi, seed), &rows);
        // Tight: the bound is within rounding of the exact value.
        prop_assert!(gap < 1e-12, "gap {gap}");
    }

    /// Random signs (unstable ReLUs, triangle relaxations): the bounds still contain the exact
    /// network at every sampled point.
    #[test]
    fn rigorous_bound_below_exact_network_random(
        seed in any::<u64>(),
        width in 2usize..8,
        depth in 1usize..4,
        gs in proptest::collection::vec(-1.0f64..1.0, 2),
        lo in proptest::collection::vec(-1.0f64..0.0, 2),
        ext in proptest::collection::vec(0.01f64..2.0, 2),
    ) {
        let mut dims = vec![2usize];
        dims.extend(std::iter::repeat_n(width, depth));
        dims.push(2);
        let net = random_net(&dims, seed, false);
        let hi: Vec<f64> = lo.iter().zip(&ext).map(|(l, e)| l + e).collect();
        let rows = vec![(vec![0.0; 2], gs.clone()), (vec![0.5, 0.25], vec![1.0, -1.0])];
        check_rigorous(&net, &lo, &hi, &box_points(&lo, &hi, seed), &rows);
    }
}

/// The engine with the over-approximation on (certified re-checks of its prunes) still finds
/// the counterexample of the fixed instance and proves the slightly stronger property, with no
/// failed re-check.
#[test]
fn certified_overapprox_keeps_verdicts() {
    let (net, spec) = instance();
    let mut opts = options(true);
    opts.settings.overapprox = true;
    let (o, _) = run_lp(&net, &spec, &opts, &nnv::simplex::DenseSimplex);
    assert_eq!(o.verdict, Verdict::Sat);
    assert_eq!(o.certificate_failures, 0);
}

/// Input splitting prunes halves of the box only through the certified over-approximation:
/// LP lies (every LP "infeasible", or every bound far too high) must not make it answer
/// `unsat` on the fixed `sat` instance either.
#[test]
fn input_splitting_prunes_only_when_certified() {
    let (net, spec) = instance();
    for infeasible in [true, false] {
        let mut opts = options(true);
        opts.settings.overapprox = true;
        opts.settings.input_split_depth = 10;
        let (o, _) = run_lp(&net, &spec, &opts, &Liar { infeasible });
        assert_ne!(o.verdict, Verdict::Unsat, "liar infeasible={infeasible}");
        // Honest LPs: the counterexample is found through the split boxes.
        let (o, _) = run_lp(&net, &spec, &opts, &nnv::simplex::DenseSimplex);
        assert_eq!(o.verdict, Verdict::Sat);
        assert_eq!(o.certificate_failures, 0);
    }
}
