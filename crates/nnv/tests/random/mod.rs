//! Random small networks and linear properties for the differential tests, and the
//! independent MILP (big-M ReLU encoding, good_lp's microlp branch and bound) that decides them.

#![allow(dead_code)] // each test file uses a part

use good_lp::{constraint, microlp, variable, Expression, ProblemVariables, Solution, SolverModel};
use nn::{Interval, Layer, Network};
use nnv::spec::{Atom, Formula, LinearAtom, LinearExpr, Rel, Var};
use nnv::{Rational, Spec};

pub struct Rng(pub u64);
impl Rng {
    pub fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
    /// Numbers with few bits, so exact arithmetic stays cheap and ties are possible.
    pub fn coarse(&mut self, a: f64, b: f64) -> f64 {
        (self.range(a, b) * 64.0).round() / 64.0
    }
}

pub fn random_net(rng: &mut Rng, n_in: usize, hidden: &[usize], n_out: usize) -> Network {
    let mut dims = vec![n_in];
    dims.extend_from_slice(hidden);
    dims.push(n_out);
    let layers = dims
        .windows(2)
        .enumerate()
        .map(|(k, w)| {
            let ws = (0..w[0] * w[1]).map(|_| rng.coarse(-1.5, 1.5)).collect();
            let bs = (0..w[1]).map(|_| rng.coarse(-0.5, 0.5)).collect();
            Layer::from_f64(w[0], w[1], ws, bs, k + 2 < dims.len()).unwrap()
        })
        .collect();
    Network::new(layers).unwrap()
}

pub fn q(v: f64) -> Rational {
    Rational::from_float(v).unwrap()
}

pub fn le(expr: LinearExpr) -> Formula {
    Formula::Atom(Atom::Linear(LinearAtom { expr, rel: Rel::Le }))
}

/// Box `lo <= x <= hi` and an output DNF of `g·y <= h` atoms.
/// Output atoms `g · y <= h` of one disjunct.
pub type Atoms = Vec<(Vec<f64>, f64)>;

pub fn random_spec(rng: &mut Rng, net: &Network) -> (Spec, Vec<(f64, f64)>, Vec<Atoms>) {
    random_spec_pinned(rng, net, &|_| false)
}

/// [`random_spec`] with the inputs `pinned(i)` fixed to a point (`lo == hi`), as the paper's
/// specifications fix absent cars and constants.
pub fn random_spec_pinned(
    rng: &mut Rng,
    net: &Network,
    pinned: &dyn Fn(usize) -> bool,
) -> (Spec, Vec<(f64, f64)>, Vec<Atoms>) {
    let n_in = net.input_dim();
    let n_out = net.output_dim();
    let boxes: Vec<(f64, f64)> = (0..n_in)
        .map(|i| {
            let c = rng.coarse(-1.0, 1.0);
            let r = rng.coarse(0.1, 1.0);
            if pinned(i) {
                (c, c)
            } else {
                (c - r, c + r)
            }
        })
        .collect();
    // Pick thresholds around sampled output values so both verdicts occur.
    let samples: Vec<Vec<f64>> = (0..50)
        .map(|_| {
            let x: Vec<f64> = boxes.iter().map(|&(l, h)| rng.range(l, h)).collect();
            net.forward_f64(&x)
        })
        .collect();
    let n_disj = 1 + (rng.next() * 2.0) as usize;
    let mut disjuncts = Vec::new();
    for _ in 0..n_disj {
        let n_atoms = 1 + (rng.next() * 2.0) as usize;
        let mut atoms = Vec::new();
        for _ in 0..n_atoms {
            let g: Vec<f64> = (0..n_out).map(|_| rng.coarse(-1.0, 1.0)).collect();
            let vals: Vec<f64> = samples
                .iter()
                .map(|y| g.iter().zip(y).map(|(a, b)| a * b).sum())
                .collect();
            let min = vals.iter().cloned().fold(f64::INFINITY, f64::min);
            let max = vals.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            // Below the sampled minimum half the time: often unsat, sometimes barely sat.
            let h = (rng.range(min - 0.3 * (max - min + 0.1), min + 0.3 * (max - min)) * 64.0)
                .round()
                / 64.0;
            atoms.push((g, h));
        }
        disjuncts.push(atoms);
    }
    let mut conj = Vec::new();
    for (i, &(l, h)) in boxes.iter().enumerate() {
        conj.push(le(
            LinearExpr::var(Var::Input(i)).plus(&LinearExpr::constant(-q(h)))
        ));
        conj.push(le(
            LinearExpr::constant(q(l)).plus(&LinearExpr::var(Var::Input(i)).negated())
        ));
    }
    let disj = disjuncts
        .iter()
        .map(|atoms| {
            Formula::And(
                atoms
                    .iter()
                    .map(|(g, h)| {
                        let mut e = LinearExpr::constant(-q(*h));
                        for (j, &gj) in g.iter().enumerate() {
                            e = e.plus(&LinearExpr::var(Var::Output(j)).scale(&q(gj)));
                        }
                        le(e)
                    })
                    .collect(),
            )
        })
        .collect();
    conj.push(Formula::Or(disj));
    let spec = Spec {
        n_inputs: n_in,
        n_outputs: n_out,
        unsafe_set: Formula::And(conj),
    };
    (spec, boxes, disjuncts)
}

/// MILP: minimal `t` such that some input makes every atom of the disjunct hold up to `t`.
pub fn milp_min_violation(net: &Network, boxes: &[(f64, f64)], atoms: &[(Vec<f64>, f64)]) -> f64 {
    let mut vars = ProblemVariables::new();
    let x: Vec<_> = boxes
        .iter()
        .map(|&(l, h)| vars.add(variable().min(l).max(h)))
        .collect();
    let t = vars.add(variable().min(-1e4).max(1e4));
    let mut cons = Vec::new();
    // Interval bounds (outward-rounded, hence valid big-M constants).
    let mut bounds: Vec<Interval> = boxes.iter().map(|&(l, h)| Interval::new(l, h)).collect();
    let mut cur: Vec<Expression> = x.iter().map(|v| Expression::from(*v)).collect();
    for layer in &net.layers {
        let mut next = Vec::new();
        let mut next_bounds = Vec::new();
        for i in 0..layer.outputs {
            let mut z: Expression = layer.b[i].into();
            let mut zb = Interval::point(layer.b[i]);
            for (j, &w) in layer.row(i).iter().enumerate() {
                z += w * cur[j].clone();
                zb = zb + Interval::point(w) * bounds[j];
            }
            if !layer.relu {
                next.push(z);
                next_bounds.push(zb);
                continue;
            }
            let (l, u) = (zb.lo - 1e-6, zb.hi + 1e-6);
            if l >= 0.0 {
                next.push(z);
            } else if u <= 0.0 {
                next.push(Expression::from(0.0));
            } else {
                let h = vars.add(variable().min(0.0).max(u));
                let d = vars.add(variable().binary());
                cons.push(constraint!(h >= z.clone()));
                cons.push(constraint!(h <= z.clone() - l * (1.0 - d)));
                cons.push(constraint!(h <= u * d));
                next.push(Expression::from(h));
            }
            next_bounds.push(zb.relu());
        }
        cur = next;
        bounds = next_bounds;
    }
    for (g, h) in atoms {
        let mut e = Expression::from(-h);
        for (j, &gj) in g.iter().enumerate() {
            e += gj * cur[j].clone();
        }
        cons.push(constraint!(e <= t));
    }
    let mut model = vars.minimise(t).using(microlp);
    for c in cons {
        model = model.with(c);
    }
    let sol = model.solve().expect("MILP is feasible (t is free)");
    sol.value(t)
}
