//! Linear programs through a narrow trait, so the search does not depend on one solver.
//!
//! Problems are small and dense: `minimise c·x` subject to `A x <= b` and `lo <= x <= hi`
//! (every variable bounded, so the problem is never unbounded). The results are floating point;
//! the search only uses them in ways that are guarded (see the `engine` module comment).

use good_lp::{
    constraint, microlp, variable, Expression, ProblemVariables, ResolutionError, Solution,
    SolverModel, Variable,
};

/// One inequality row `a · x <= b`.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub a: Vec<f64>,
    pub b: f64,
}

/// An LP: `minimise objective · x` s.t. rows and the box `lo <= x <= hi`.
#[derive(Clone, Debug)]
pub struct Lp<'a> {
    pub lo: &'a [f64],
    pub hi: &'a [f64],
    pub rows: &'a [Row],
    pub objective: &'a [f64],
}

/// Outcome of an LP solve.
#[derive(Clone, Debug, PartialEq)]
pub enum LpOutcome {
    Optimal {
        x: Vec<f64>,
        value: f64,
    },
    Infeasible,
    /// Numerical trouble or a solver error: callers must treat it as "don't know".
    Failed(String),
}

/// An LP solver. Implementations must be usable from many threads at once.
pub trait LpSolver: Send + Sync {
    fn minimise(&self, lp: &Lp) -> LpOutcome;
    fn name(&self) -> &'static str;
    /// As [`LpSolver::minimise`], plus one multiplier `y_i >= 0` per row when the solver has
    /// them: at an optimum the dual solution (`c + A^T y` is then cancelled by the box), when
    /// infeasible a Farkas ray (`min over the box of (y^T A) x > y^T b`). The search checks them
    /// exactly before it prunes; for a solver without them (`None`) it asks the dense simplex.
    fn minimise_with_duals(&self, lp: &Lp) -> (LpOutcome, Option<Vec<f64>>) {
        (self.minimise(lp), None)
    }
}

/// The default backend: `good_lp` with the pure-Rust `microlp` simplex.
#[derive(Clone, Copy, Debug, Default)]
pub struct GoodLp;

impl LpSolver for GoodLp {
    fn name(&self) -> &'static str {
        "good_lp/microlp"
    }

    fn minimise(&self, lp: &Lp) -> LpOutcome {
        let n = lp.lo.len();
        for j in 0..n {
            if lp.lo[j] > lp.hi[j] {
                return LpOutcome::Infeasible;
            }
        }
        let mut vars = ProblemVariables::new();
        let xs: Vec<Variable> = (0..n)
            .map(|j| vars.add(variable().min(lp.lo[j]).max(lp.hi[j])))
            .collect();
        let lin = |a: &[f64]| -> Expression {
            let mut e = Expression::with_capacity(n);
            for (x, &c) in xs.iter().zip(a) {
                if c != 0.0 {
                    e.add_mul(c, *x);
                }
            }
            e
        };
        let mut model = vars.minimise(lin(lp.objective)).using(microlp);
        for r in lp.rows {
            if r.a.iter().all(|&c| c == 0.0) {
                if r.b < 0.0 {
                    return LpOutcome::Infeasible;
                }
                continue;
            }
            model = model.with(constraint!(lin(&r.a) <= r.b));
        }
        match model.solve() {
            Ok(sol) => {
                let x: Vec<f64> = xs.iter().map(|v| sol.value(*v)).collect();
                if x.iter().any(|v| !v.is_finite()) {
                    return LpOutcome::Failed("non-finite solution".into());
                }
                let value = x.iter().zip(lp.objective).map(|(a, b)| a * b).sum();
                LpOutcome::Optimal { x, value }
            }
            Err(ResolutionError::Infeasible) => LpOutcome::Infeasible,
            Err(e) => LpOutcome::Failed(e.to_string()),
        }
    }
}

/// `microlp` called directly (no `good_lp` expression building): the same simplex with less
/// allocation. The default in the CLI; tests cross-check it against [`GoodLp`].
#[derive(Clone, Copy, Debug, Default)]
pub struct MicroLp;

impl LpSolver for MicroLp {
    fn name(&self) -> &'static str {
        "microlp"
    }

    fn minimise(&self, lp: &Lp) -> LpOutcome {
        let n = lp.lo.len();
        if (0..n).any(|j| lp.lo[j] > lp.hi[j]) {
            return LpOutcome::Infeasible;
        }
        let mut p = microlp::Problem::new(microlp::OptimizationDirection::Minimize);
        let vars: Vec<microlp::Variable> = (0..n)
            .map(|j| p.add_var(lp.objective[j], (lp.lo[j], lp.hi[j])))
            .collect();
        for r in lp.rows {
            let terms: Vec<(microlp::Variable, f64)> = vars
                .iter()
                .zip(&r.a)
                .filter(|(_, &c)| c != 0.0)
                .map(|(v, &c)| (*v, c))
                .collect();
            if terms.is_empty() {
                if r.b < 0.0 {
                    return LpOutcome::Infeasible;
                }
                continue;
            }
            p.add_constraint(terms.as_slice(), microlp::ComparisonOp::Le, r.b);
        }
        match p.solve() {
            Ok(outcome) => match outcome.into_solution() {
                Ok(sol) => {
                    let x: Vec<f64> = vars.iter().map(|v| sol.var_value(*v)).collect();
                    if x.iter().any(|v| !v.is_finite()) {
                        return LpOutcome::Failed("non-finite solution".into());
                    }
                    let value = x.iter().zip(lp.objective).map(|(a, b)| a * b).sum();
                    LpOutcome::Optimal { x, value }
                }
                Err(_) => LpOutcome::Failed("interrupted".into()),
            },
            Err(microlp::Error::Infeasible) => LpOutcome::Infeasible,
            Err(e) => LpOutcome::Failed(e.to_string()),
        }
    }
}
