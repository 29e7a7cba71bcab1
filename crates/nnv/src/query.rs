//! From a [`Spec`] to search problems: the unsafe set's DNF is grouped by its input part
//! (one input polytope per group, usually one VNN-LIB input box) with the output constraints of
//! each disjunct as `f64` rows, and the exact re-check of candidate counterexamples.

use crate::lp::Row;
use crate::spec::{round_down, round_up, Disjunct, F64Row, LinearAtom, Spec, Var};
use crate::Rational;
use nn::Network;
use num_traits::Signed;

/// One input polytope and the disjuncts whose input part it is.
#[derive(Clone, Debug)]
pub struct InputGroup {
    /// Exact input atoms (re-checked on witnesses).
    pub input_atoms: Vec<LinearAtom>,
    /// Outer `f64` box (contains the exact box).
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    /// Inner `f64` box (inside the exact box): witnesses are clamped into it.
    pub inner_lo: Vec<f64>,
    pub inner_hi: Vec<f64>,
    /// Input atoms that are not single-variable bounds, as rows over `x`.
    pub rows: Vec<Row>,
    /// `(global disjunct index, exact output atoms, f64 rows)`.
    pub disjuncts: Vec<GroupDisjunct>,
}

#[derive(Clone, Debug)]
pub struct GroupDisjunct {
    pub index: usize,
    pub atoms: Vec<LinearAtom>,
    pub rows: Vec<F64Row>,
}

/// Whether an input atom is a bound of one input (it goes to the group's box); the others
/// are the group's rows, in order (`InputGroup::rows`, and the certificate's `R`).
pub fn is_input_bound(a: &LinearAtom) -> bool {
    a.expr.terms.len() == 1
}

/// Errors turning a specification into search problems.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum QueryError {
    #[error("the specification has {spec} inputs (X_0 .. X_{last}) but the network has {net}", last = spec.saturating_sub(1))]
    InputDim { spec: usize, net: usize },
    #[error("the specification has {spec} outputs (Y_0 .. Y_{last}) but the network has {net}", last = spec.saturating_sub(1))]
    OutputDim { spec: usize, net: usize },
    #[error("input X_{var} has no {side} bound in disjunct {disjunct} (input regions must be bounded boxes)")]
    Unbounded {
        var: usize,
        side: &'static str,
        disjunct: usize,
    },
    #[error(transparent)]
    Dnf(#[from] crate::spec::DnfTooLarge),
}

/// Builds the input groups of a specification for a network.
pub fn groups(net: &Network, spec: &Spec, dnf_limit: usize) -> Result<Vec<InputGroup>, QueryError> {
    let (n_in, n_out) = (net.input_dim(), net.output_dim());
    // The declared variables are the network's, exactly: a property over fewer outputs (or
    // inputs) is about another network.
    if spec.n_inputs != n_in {
        return Err(QueryError::InputDim {
            spec: spec.n_inputs,
            net: n_in,
        });
    }
    if spec.n_outputs != n_out {
        return Err(QueryError::OutputDim {
            spec: spec.n_outputs,
            net: n_out,
        });
    }
    let disjuncts: Vec<Disjunct> = spec.disjuncts(dnf_limit)?;
    let mut out: Vec<InputGroup> = Vec::new();
    for (k, d) in disjuncts.into_iter().enumerate() {
        let gd = GroupDisjunct {
            index: k,
            rows: d
                .output_atoms
                .iter()
                .map(|a| a.to_f64_row(n_in, n_out))
                .collect(),
            atoms: d.output_atoms,
        };
        if let Some(g) = out.iter_mut().find(|g| g.input_atoms == d.input_atoms) {
            g.disjuncts.push(gd);
            continue;
        }
        let mut lo_ex: Vec<Option<Rational>> = vec![None; n_in];
        let mut hi_ex: Vec<Option<Rational>> = vec![None; n_in];
        let mut rows = Vec::new();
        let mut coeff_errs = Vec::new();
        for a in &d.input_atoms {
            if is_input_bound(a) {
                let (&v, c) = a.expr.terms.iter().next().expect("one term");
                let Var::Input(i) = v else {
                    unreachable!("input atom")
                };
                // c x + k <= 0  =>  x <= -k/c (c > 0) or x >= -k/c (c < 0).
                let bound = -a.expr.constant.clone() / c;
                if c.is_positive() {
                    if hi_ex[i].as_ref().is_none_or(|h| &bound < h) {
                        hi_ex[i] = Some(bound);
                    }
                } else if lo_ex[i].as_ref().is_none_or(|l| &bound > l) {
                    lo_ex[i] = Some(bound);
                }
                continue;
            }
            let r = a.to_f64_row(n_in, n_out);
            coeff_errs.push(r.coeff_err);
            rows.push(Row { a: r.a_x, b: r.rhs });
        }
        // A disjunct whose input box is empty (exactly: some lower bound above its upper bound)
        // holds nowhere; it is dropped, and a query with nothing left is vacuous.
        let empty =
            (0..n_in).any(|i| matches!((&lo_ex[i], &hi_ex[i]), (Some(l), Some(h)) if l > h));
        if empty {
            continue;
        }
        let mut g = InputGroup {
            input_atoms: d.input_atoms,
            lo: vec![0.0; n_in],
            hi: vec![0.0; n_in],
            inner_lo: vec![0.0; n_in],
            inner_hi: vec![0.0; n_in],
            rows,
            disjuncts: vec![gd],
        };
        for i in 0..n_in {
            let l = lo_ex[i].as_ref().ok_or(QueryError::Unbounded {
                var: i,
                side: "lower",
                disjunct: k,
            })?;
            let h = hi_ex[i].as_ref().ok_or(QueryError::Unbounded {
                var: i,
                side: "upper",
                disjunct: k,
            })?;
            g.lo[i] = round_down(l);
            g.hi[i] = round_up(h);
            g.inner_lo[i] = round_up(l);
            g.inner_hi[i] = round_down(h);
        }
        // The rows' coefficients are the exact ones rounded to `f64`, each off by at most
        // `coeff_err` (relative to the largest); over the box the row's value is then off by at
        // most `coeff_err · Σ |x|max`, so widening `b` by that (rounded up, with a factor for
        // the rounding of the sum) keeps every exact point of the atom inside the float row.
        let magnitude: f64 = (0..n_in).map(|i| g.lo[i].abs().max(g.hi[i].abs())).sum();
        for (row, err) in g.rows.iter_mut().zip(coeff_errs) {
            if err > 0.0 {
                let widen = err * magnitude * (1.0 + 4.0 * (n_in as f64 + 2.0) * f64::EPSILON);
                row.b = (row.b + widen.next_up()).next_up();
            }
        }
        out.push(g);
    }
    Ok(out)
}

/// An exact input and the exact network output there.
pub type ExactPoint = (Vec<Rational>, Vec<Rational>);

/// Exact check: does `x` (clamped into the inner box) satisfy the group's input atoms and the
/// disjunct's output atoms on the exact network? Returns the exact input and output if so.
pub fn exact_check(
    net: &Network,
    group: &InputGroup,
    disjunct: &GroupDisjunct,
    x: &[f64],
) -> Result<ExactPoint, ExactPoint> {
    let xs: Vec<f64> = clamp_inner(group, x);
    let xr: Vec<Rational> = xs
        .iter()
        .map(|&v| Rational::from_float(v).unwrap_or_default())
        .collect();
    let y = net.forward_exact(&xr);
    let ok = group.input_atoms.iter().all(|a| a.eval(&xr, &y))
        && disjunct.atoms.iter().all(|a| a.eval(&xr, &y));
    if ok {
        Ok((xr, y))
    } else {
        Err((xr, y))
    }
}

/// Clamps a point into the group's inner box (where the box is non-empty).
pub fn clamp_inner(group: &InputGroup, x: &[f64]) -> Vec<f64> {
    x.iter()
        .enumerate()
        .map(|(i, &v)| {
            if group.inner_lo[i] <= group.inner_hi[i] {
                v.clamp(group.inner_lo[i], group.inner_hi[i])
            } else {
                v
            }
        })
        .collect()
}
