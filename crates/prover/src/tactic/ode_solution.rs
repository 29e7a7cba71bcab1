//! The premise of the ODE solution axiom, `Γ, τ≥0, Q, Q(τ) ⊢ P(τ)`: the postcondition at the
//! solution's state at time `τ`, proved conjunct by conjunct ([`prove_solved`]) with quick
//! attempts first, then with the proved conjuncts as lemmas, case splits on the sign of the time
//! derivative at `τ`, and goals generalized to the state at `τ`.
//!
//! Not for: choosing between the solution and differential invariants (see [`super::ode`]), or
//! computing the solution and the premise (the kernel's [`crate::kernel::ode_solution`] and
//! [`crate::kernel::ode_solve_premise`]).

use super::failure::Failure;
use super::path::{push, short, Path, QUICK_MS};
use super::search::{with, Prover};
use crate::kernel::{self, Provable, Sequent};
use crate::syntax;
use logic::ast::{CmpOp, Formula, OdeSystem, Term};
use logic::poly::Poly;
use std::collections::BTreeMap;

/// Proves the premise of the solution axiom, `Γ, τ≥0, Q, Q(τ) ⊢ P(τ)`, conjunct by conjunct.
///
/// Pass 1 tries every conjunct of `P` directly with a short timeout. Conjuncts that resist are
/// retried with the proved ones as lemmas (cut), split on the sign of their time derivative at
/// `τ`, and (where the trajectory does not matter) *generalized*: the state at `τ` is replaced by
/// fresh variables and the goal is proved from what is known about that state alone (the domain,
/// the lemmas, the derivative sign), then instantiated back by the kernel's substitution rule.
pub(super) fn prove_solved(
    pr: &Prover,
    ode: &OdeSystem,
    post: &Formula,
    tau: &str,
    prem: Sequent,
    path: &Path,
) -> Result<Provable, Failure> {
    use rayon::prelude::*;
    let sol = kernel::ode_solution(ode, tau).map_err(|w| pr.unsupported(path, &prem, &w))?;
    let mut leaves = Vec::new();
    split_and(post, &mut leaves);
    let inst = |f: &Formula| syntax::subst_formula(f, &sol);
    let mut tau_leaves = Vec::new();
    for l in &leaves {
        tau_leaves.push(inst(l).ok_or_else(|| pr.unsupported(path, &prem, "substitution"))?);
    }
    let quick = path.quick(QUICK_MS);
    let first: Vec<Result<Provable, Failure>> = tau_leaves
        .par_iter()
        .enumerate()
        .map(|(i, g)| {
            let cx = push(&quick, conjunct_label(i, &leaves));
            pr.prove(Sequent::new(prem.ante.clone(), g.clone()), &cx)
        })
        .collect();
    if let Some(Err(f)) = first
        .iter()
        .find(|r| matches!(r, Err(f) if !f.is_unknown()))
    {
        return Err(f.clone());
    }
    let lemmas: Vec<(usize, Provable)> = first
        .iter()
        .enumerate()
        .filter_map(|(i, r)| r.as_ref().ok().map(|p| (i, p.clone())))
        .collect();
    let proofs: Vec<Result<Provable, Failure>> = first
        .into_par_iter()
        .enumerate()
        .map(|(i, r)| match r {
            Ok(p) => Ok(p),
            Err(_) => {
                let cx = push(path, conjunct_label(i, &leaves));
                let conjunct = Conjunct {
                    pr,
                    ode,
                    sol: &sol,
                    leaves: &leaves,
                    lemmas: &lemmas,
                    i,
                };
                conjunct.prove_hard(&prem, &tau_leaves, &cx)
            }
        })
        .collect();
    let proofs: Vec<Provable> = proofs.into_iter().collect::<Result<_, _>>()?;
    let mut it = proofs.into_iter();
    assemble(pr, &prem.ante, &prem.succ, &mut it, path)
}

/// The step label of conjunct `i` of `leaves`.
fn conjunct_label(i: usize, leaves: &[Formula]) -> String {
    format!(
        "postcondition conjunct {} of {}: {}",
        i + 1,
        leaves.len(),
        short(&leaves[i])
    )
}

fn split_and(f: &Formula, out: &mut Vec<Formula>) {
    match f {
        Formula::And(a, b) => {
            split_and(a, out);
            split_and(b, out);
        }
        other => out.push(other.clone()),
    }
}

/// Rebuilds the conjunction (same tree shape as `split_and` flattened) with ∧R.
fn assemble(
    pr: &Prover,
    ante: &[Formula],
    f: &Formula,
    it: &mut impl Iterator<Item = Provable>,
    path: &Path,
) -> Result<Provable, Failure> {
    let goal = Sequent::new(ante.to_vec(), f.clone());
    match f {
        Formula::And(a, b) => {
            let pa = assemble(pr, ante, a, it, path)?;
            let pb = assemble(pr, ante, b, it, path)?;
            kernel::and_r(&goal, &pa, &pb).map_err(|e| pr.fail(path, &goal, e))
        }
        _ => it
            .next()
            .ok_or_else(|| pr.unsupported(path, &goal, "conjunct count")),
    }
}

/// The Lie derivative of an atom's difference `l - r` along the ODE, as a polynomial term.
fn lie_term(ode: &OdeSystem, f: &Formula) -> Option<Term> {
    let Formula::Cmp(_, l, r) = f else {
        return None;
    };
    let p = Poly::from_term(l).ok()? - Poly::from_term(r).ok()?;
    let mut acc = Poly::zero();
    for (x, e) in &ode.equations {
        let pe = Poly::from_term(e).ok()?;
        acc = acc + &crate::ode::derivative(&p, &logic::poly::Symbol::Var(x.clone())) * &pe;
    }
    Some(acc.to_term())
}

/// One conjunct of the postcondition that resisted the quick first pass, with what every attempt
/// on it shares: the ODE, its solution at `τ` (`sol`), all the conjuncts (`leaves`), the
/// conjuncts proved in the first pass (`lemmas`, by index), and the conjunct's index `i`.
struct Conjunct<'p, 'a> {
    pr: &'p Prover<'a>,
    ode: &'p OdeSystem,
    sol: &'p BTreeMap<String, Term>,
    leaves: &'p [Formula],
    lemmas: &'p [(usize, Provable)],
    i: usize,
}

impl Conjunct<'_, '_> {
    /// The conjunct at `τ` (`tau_leaves[i]`) from `prem`'s facts, with the lemmas cut in.
    fn prove_hard(
        &self,
        prem: &Sequent,
        tau_leaves: &[Formula],
        path: &Path,
    ) -> Result<Provable, Failure> {
        let goal_f = tau_leaves[self.i].clone();
        let lemma_fs: Vec<Formula> = self
            .lemmas
            .iter()
            .map(|(j, _)| tau_leaves[*j].clone())
            .collect();
        let mut ante2 = prem.ante.clone();
        ante2.extend(lemma_fs.iter().cloned());
        let inner = self.prove_split(&Sequent::new(ante2, goal_f.clone()), path)?;
        // Cut the lemmas back out, last first.
        let mut p = inner;
        for k in (0..self.lemmas.len()).rev() {
            let mut ante_k = prem.ante.clone();
            ante_k.extend(lemma_fs[..k].iter().cloned());
            let c = Sequent::new(ante_k, goal_f.clone());
            p = kernel::cut(&c, &lemma_fs[k], &self.lemmas[k].1, &p)
                .map_err(|e| self.pr.fail(path, &c, e))?;
        }
        Ok(p)
    }

    fn prove_split(&self, goal: &Sequent, path: &Path) -> Result<Provable, Failure> {
        let Some(d) = lie_term(self.ode, &self.leaves[self.i]) else {
            return self.attempt(goal, &[], path);
        };
        self.split_on(goal, d, Vec::new(), 0, path)
    }

    /// Case split on the sign of `d` at `τ` (and, once more, on the sign of its own time
    /// derivative, which decides whether the goal's distance to its bound is convex or concave
    /// along the flow).
    fn split_on(
        &self,
        goal: &Sequent,
        d: Term,
        extras: Vec<Formula>,
        depth: usize,
        path: &Path,
    ) -> Result<Provable, Failure> {
        let pr = self.pr;
        if Poly::from_term(&d)
            .ok()
            .and_then(|p| p.as_constant())
            .is_some()
        {
            return self.attempt(goal, &extras, path);
        }
        let next = lie_term(self.ode, &Formula::Cmp(CmpOp::Ge, d.clone(), Term::int(0)));
        let up = Formula::Cmp(CmpOp::Ge, d.clone(), Term::int(0));
        let down = Formula::Cmp(CmpOp::Lt, d, Term::int(0));
        let inst = |f: &Formula| syntax::subst_formula(f, self.sol).unwrap();
        let (up_t, down_t) = (inst(&up), inst(&down));
        let split = Formula::Or(Box::new(up_t.clone()), Box::new(down_t.clone()));
        let p_split = pr.prove(Sequent::new(Vec::new(), split.clone()), path)?;
        let with_split = Sequent::new(with(&goal.ante, split.clone()), goal.succ.clone());
        let branch = |extra: &Formula, extra_t: &Formula, label: &str| {
            let g = Sequent::new(with(&goal.ante, extra_t.clone()), goal.succ.clone());
            let mut ex = extras.clone();
            ex.push(extra.clone());
            let cx = push(
                path,
                format!(
                    "{label} derivative at τ {}",
                    if extra == &up { "≥ 0" } else { "< 0" }
                ),
            );
            match (&next, depth) {
                (Some(n), 0) => {
                    // Try without the second split first.
                    let quick = cx.quick(2 * QUICK_MS);
                    if let Ok(p) = self.attempt(&g, &ex, &quick) {
                        return Ok(p);
                    }
                    self.split_on(&g, n.clone(), ex, depth + 1, &cx)
                }
                _ => self.attempt(&g, &ex, &cx),
            }
        };
        let label = if depth == 0 { "time" } else { "second time" };
        let (ra, rb) = rayon::join(
            || branch(&up, &up_t, label),
            || branch(&down, &down_t, label),
        );
        let (pa, pb) = (ra?, rb?);
        let idx = with_split.ante.len() - 1;
        let p_or =
            kernel::or_l(&with_split, idx, &pa, &pb).map_err(|e| pr.fail(path, &with_split, e))?;
        kernel::cut(goal, &split, &p_split, &p_or).map_err(|e| pr.fail(path, goal, e))
    }

    /// Generalized to the state at `τ` (quick), direct (quick), generalized, then direct with the
    /// full timeout.
    fn attempt(&self, goal: &Sequent, extra: &[Formula], path: &Path) -> Result<Provable, Failure> {
        let quick = path.quick(2 * QUICK_MS);
        // The generalized goal is small (no trajectory, only the facts about the state at τ): when
        // it holds it is decided in milliseconds, where the direct goal with the whole trajectory
        // took dozens of case-split queries (measured: safeFrontT's `xl+L <= xf` with the
        // derivative at τ ≥ 0, 22 ms generalized after 1.6 s of direct attempts).
        if let Some(p) = self.generalized(goal, extra, &quick) {
            return Ok(p);
        }
        match self.pr.prove(goal.clone(), &quick) {
            Ok(p) => return Ok(p),
            Err(f) if !f.is_unknown() => return Err(f),
            Err(_) => {}
        }
        if let Some(p) = self.generalized(goal, extra, path) {
            return Ok(p);
        }
        self.pr.prove(goal.clone(), path)
    }

    fn generalized(&self, goal: &Sequent, extra: &[Formula], path: &Path) -> Option<Provable> {
        let (pr, ode, sol) = (self.pr, self.ode, self.sol);
        let mut names = goal.names();
        let mut rename = BTreeMap::new();
        let mut sigma = BTreeMap::new();
        for (x, _) in &ode.equations {
            let xt = pr.fresh(&format!("{x}_at"), names.clone());
            names.insert(xt.clone());
            rename.insert(x.clone(), Term::Var(xt.clone()));
            sigma.insert(xt, sol.get(x)?.clone());
        }
        let abs = |f: &Formula| syntax::subst_formula(f, &rename);
        let ode_vars: Vec<&String> = ode.equations.iter().map(|(x, _)| x).collect();
        // The flow time: names in the solution that are neither ODE variables nor constants of it.
        let time_names: Vec<String> = sol
            .values()
            .flat_map(syntax::term_free_vars)
            .filter(|v| !ode_vars.contains(&v) && !is_constant_of(v, ode))
            .collect();
        // Facts about neither the ODE's variables nor the flow time (unchanged by σ).
        let mut ante: Vec<Formula> = goal
            .ante
            .iter()
            .filter(|f| {
                let fv = syntax::free_vars(f);
                !fv.top
                    && fv
                        .names
                        .iter()
                        .all(|v| !ode_vars.contains(&v) && !time_names.contains(v))
            })
            .cloned()
            .collect();
        if let Some(q) = &ode.domain {
            ante.push(abs(q)?);
        }
        for (j, _) in self.lemmas {
            ante.push(abs(&self.leaves[*j])?);
        }
        for e in extra {
            ante.push(abs(e)?);
        }
        let succ = abs(&self.leaves[self.i])?;
        let g = Sequent::new(ante, succ);
        let p = pr
            .prove(g, &push(path, "generalized to the state at τ".into()))
            .ok()?;
        kernel::instantiate(goal, &sigma, &p).ok()
    }
}

/// Symbols in the ODE's right-hand sides that it does not change (constants along the flow).
fn is_constant_of(v: &str, ode: &OdeSystem) -> bool {
    ode.equations.iter().all(|(x, _)| x != v)
        && ode
            .equations
            .iter()
            .any(|(_, e)| syntax::term_free_vars(e).contains(v))
}
