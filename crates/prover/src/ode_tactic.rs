//! Differential invariants and cuts for ODEs without a polynomial solution (untrusted).
//!
//! The user's `@invariant(...)` formulas on an ODE are cut in one after another (each proved by
//! a differential invariant, conjunctions split), and the postcondition then follows from the
//! strengthened domain by differential weakening.

use crate::kernel::{self, Provable, Sequent};
use crate::tactic::{push, with, Failure, Path, Prover};
use logic::ast::{CmpOp, Formula, OdeSystem, Program, Term};
use logic::poly::Poly;
use std::collections::BTreeMap;

fn prove_by_dinv(
    pr: &Prover,
    goal: &Sequent,
    ode: &OdeSystem,
    invs: &[Formula],
    post: &Formula,
    path: &Path,
) -> Result<Provable, Failure> {
    let k = |g: &Sequent, r: Result<Provable, kernel::KernelError>| {
        r.map_err(|e| pr.unsupported(path, g, &e.to_string()))
    };
    let Some((first, rest)) = invs.split_first() else {
        let gc = kernel::constant_context(&goal.ante, &Program::Ode(ode.clone()));
        let q = ode.domain.clone().unwrap_or(Formula::True);
        let p = pr.prove(
            Sequent::new(with(&gc, q), post.clone()),
            &push(path, "dW".into()),
        )?;
        return k(goal, kernel::ode_weaken(goal, &p));
    };
    let cut_goal = Sequent::new(
        goal.ante.clone(),
        Formula::Box(Box::new(Program::Ode(ode.clone())), Box::new(first.clone())),
    );
    let pc = prove_dinv(
        pr,
        &cut_goal,
        ode,
        first,
        &push(path, format!("dC {}", crate::tactic::short(first))),
    )?;
    let mut stronger = ode.clone();
    stronger.domain = Some(Formula::And(
        Box::new(ode.domain.clone().unwrap_or(Formula::True)),
        Box::new(first.clone()),
    ));
    let next = Sequent::new(
        goal.ante.clone(),
        Formula::Box(
            Box::new(Program::Ode(stronger.clone())),
            Box::new(post.clone()),
        ),
    );
    let pn = prove_by_dinv(pr, &next, &stronger, rest, post, path)?;
    k(goal, kernel::ode_cut(goal, first, &pc, &pn))
}

fn prove_dinv(
    pr: &Prover,
    goal: &Sequent,
    ode: &OdeSystem,
    f: &Formula,
    path: &Path,
) -> Result<Provable, Failure> {
    let k = |r: Result<Provable, kernel::KernelError>| {
        r.map_err(|e| pr.unsupported(path, goal, &e.to_string()))
    };
    let bx = |g: &Formula| Formula::Box(Box::new(Program::Ode(ode.clone())), Box::new(g.clone()));
    if let Formula::And(a, b) = f {
        let pa = prove_dinv(pr, &Sequent::new(goal.ante.clone(), bx(a)), ode, a, path)?;
        let pb = prove_dinv(pr, &Sequent::new(goal.ante.clone(), bx(b)), ode, b, path)?;
        return k(kernel::box_and(goal, &pa, &pb));
    }
    let cond = kernel::ode_dinv_condition(ode, f).map_err(|w| pr.unsupported(path, goal, &w))?;
    let gc = kernel::constant_context(&goal.ante, &Program::Ode(ode.clone()));
    let q = ode.domain.clone().unwrap_or(Formula::True);
    let pinit = pr.prove(
        Sequent::new(goal.ante.clone(), f.clone()),
        &push(path, "dI init".into()),
    )?;
    let pder = pr.prove(
        Sequent::new(with(&gc, q), cond),
        &push(path, "dI derivative".into()),
    )?;
    k(kernel::ode_dinv(goal, &pinit, &pder))
}

/// Proves the premise of the solution axiom, `Γ, τ≥0, Q, Q(τ) ⊢ P(τ)`, conjunct by conjunct.
///
/// Pass 1 tries every conjunct of `P` directly with a short timeout. Conjuncts that resist are
/// retried with the proved ones as lemmas (cut), split on the sign of their time derivative at
/// `τ`, and (where the trajectory does not matter) *generalized*: the state at `τ` is replaced by
/// fresh variables and the goal is proved from what is known about that state alone (the domain,
/// the lemmas, the derivative sign), then instantiated back by the kernel's substitution rule.
pub fn prove_solved(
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
    let inst = |f: &Formula| crate::syntax::subst_formula(f, &sol);
    let mut tau_leaves = Vec::new();
    for l in &leaves {
        tau_leaves.push(inst(l).ok_or_else(|| pr.unsupported(path, &prem, "substitution"))?);
    }
    let quick = path.quick(crate::tactic::QUICK_MS);
    let first: Vec<Result<Provable, Failure>> = tau_leaves
        .par_iter()
        .enumerate()
        .map(|(i, g)| {
            let cx = push(
                &quick,
                format!(
                    "postcondition conjunct {} of {}: {}",
                    i + 1,
                    leaves.len(),
                    crate::tactic::short(&leaves[i])
                ),
            );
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
                let cx = push(
                    path,
                    format!(
                        "postcondition conjunct {} of {}: {}",
                        i + 1,
                        leaves.len(),
                        crate::tactic::short(&leaves[i])
                    ),
                );
                prove_hard(pr, ode, &sol, &prem, &leaves, &tau_leaves, i, &lemmas, &cx)
            }
        })
        .collect();
    let proofs: Vec<Provable> = proofs.into_iter().collect::<Result<_, _>>()?;
    let mut it = proofs.into_iter();
    assemble(pr, &prem.ante, &prem.succ, &mut it, path)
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

#[allow(clippy::too_many_arguments)]
fn prove_hard(
    pr: &Prover,
    ode: &OdeSystem,
    sol: &BTreeMap<String, Term>,
    prem: &Sequent,
    leaves: &[Formula],
    tau_leaves: &[Formula],
    i: usize,
    lemmas: &[(usize, Provable)],
    path: &Path,
) -> Result<Provable, Failure> {
    let goal_f = tau_leaves[i].clone();
    let lemma_fs: Vec<Formula> = lemmas.iter().map(|(j, _)| tau_leaves[*j].clone()).collect();
    let mut ante2 = prem.ante.clone();
    ante2.extend(lemma_fs.iter().cloned());
    let inner = prove_split(
        pr,
        ode,
        sol,
        &Sequent::new(ante2, goal_f.clone()),
        leaves,
        lemmas,
        i,
        path,
    )?;
    // Cut the lemmas back out, last first.
    let mut p = inner;
    for k in (0..lemmas.len()).rev() {
        let mut ante_k = prem.ante.clone();
        ante_k.extend(lemma_fs[..k].iter().cloned());
        let c = Sequent::new(ante_k, goal_f.clone());
        p = kernel::cut(&c, &lemma_fs[k], &lemmas[k].1, &p).map_err(|e| pr.fail(path, &c, e))?;
    }
    Ok(p)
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

#[allow(clippy::too_many_arguments)]
fn prove_split(
    pr: &Prover,
    ode: &OdeSystem,
    sol: &BTreeMap<String, Term>,
    goal: &Sequent,
    leaves: &[Formula],
    lemmas: &[(usize, Provable)],
    i: usize,
    path: &Path,
) -> Result<Provable, Failure> {
    let Some(d) = lie_term(ode, &leaves[i]) else {
        return attempt(pr, ode, sol, goal, leaves, lemmas, i, &[], path);
    };
    split_on(
        pr,
        ode,
        sol,
        goal,
        leaves,
        lemmas,
        i,
        d,
        Vec::new(),
        0,
        path,
    )
}

/// Case split on the sign of `d` at `τ` (and, once more, on the sign of its own time derivative,
/// which decides whether the goal's distance to its bound is convex or concave along the flow).
#[allow(clippy::too_many_arguments)]
fn split_on(
    pr: &Prover,
    ode: &OdeSystem,
    sol: &BTreeMap<String, Term>,
    goal: &Sequent,
    leaves: &[Formula],
    lemmas: &[(usize, Provable)],
    i: usize,
    d: Term,
    extras: Vec<Formula>,
    depth: usize,
    path: &Path,
) -> Result<Provable, Failure> {
    if Poly::from_term(&d)
        .ok()
        .and_then(|p| p.as_constant())
        .is_some()
    {
        return attempt(pr, ode, sol, goal, leaves, lemmas, i, &extras, path);
    }
    let next = lie_term(ode, &Formula::Cmp(CmpOp::Ge, d.clone(), Term::int(0)));
    let up = Formula::Cmp(CmpOp::Ge, d.clone(), Term::int(0));
    let down = Formula::Cmp(CmpOp::Lt, d, Term::int(0));
    let inst = |f: &Formula| crate::syntax::subst_formula(f, sol).unwrap();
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
                let quick = cx.quick(2 * crate::tactic::QUICK_MS);
                if let Ok(p) = attempt(pr, ode, sol, &g, leaves, lemmas, i, &ex, &quick) {
                    return Ok(p);
                }
                split_on(
                    pr,
                    ode,
                    sol,
                    &g,
                    leaves,
                    lemmas,
                    i,
                    n.clone(),
                    ex,
                    depth + 1,
                    &cx,
                )
            }
            _ => attempt(pr, ode, sol, &g, leaves, lemmas, i, &ex, &cx),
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
#[allow(clippy::too_many_arguments)]
fn attempt(
    pr: &Prover,
    ode: &OdeSystem,
    sol: &BTreeMap<String, Term>,
    goal: &Sequent,
    leaves: &[Formula],
    lemmas: &[(usize, Provable)],
    i: usize,
    extra: &[Formula],
    path: &Path,
) -> Result<Provable, Failure> {
    let quick = path.quick(2 * crate::tactic::QUICK_MS);
    // The generalized goal is small (no trajectory, only the facts about the state at τ): when
    // it holds it is decided in milliseconds, where the direct goal with the whole trajectory
    // took dozens of case-split queries (measured: safeFrontT's `xl+L <= xf` with the derivative
    // at τ ≥ 0, 22 ms generalized after 1.6 s of direct attempts).
    if let Some(p) = generalized(pr, ode, sol, goal, leaves, lemmas, i, extra, &quick) {
        return Ok(p);
    }
    match pr.prove(goal.clone(), &quick) {
        Ok(p) => return Ok(p),
        Err(f) if !f.is_unknown() => return Err(f),
        Err(_) => {}
    }
    if let Some(p) = generalized(pr, ode, sol, goal, leaves, lemmas, i, extra, path) {
        return Ok(p);
    }
    pr.prove(goal.clone(), path)
}

#[allow(clippy::too_many_arguments)]
fn generalized(
    pr: &Prover,
    ode: &OdeSystem,
    sol: &BTreeMap<String, Term>,
    goal: &Sequent,
    leaves: &[Formula],
    lemmas: &[(usize, Provable)],
    i: usize,
    extra: &[Formula],
    path: &Path,
) -> Option<Provable> {
    let mut names = goal.names();
    let mut rename = BTreeMap::new();
    let mut sigma = BTreeMap::new();
    for (x, _) in &ode.equations {
        let xt = pr.fresh(&format!("{x}_at"), names.clone());
        names.insert(xt.clone());
        rename.insert(x.clone(), Term::Var(xt.clone()));
        sigma.insert(xt, sol.get(x)?.clone());
    }
    let abs = |f: &Formula| crate::syntax::subst_formula(f, &rename);
    let ode_vars: Vec<&String> = ode.equations.iter().map(|(x, _)| x).collect();
    // The flow time: names in the solution that are neither ODE variables nor constants of it.
    let time_names: Vec<String> = sol
        .values()
        .flat_map(crate::syntax::term_free_vars)
        .filter(|v| !ode_vars.contains(&v) && !is_constant_of(v, ode))
        .collect();
    // Facts about neither the ODE's variables nor the flow time (unchanged by σ).
    let mut ante: Vec<Formula> = goal
        .ante
        .iter()
        .filter(|f| {
            let fv = crate::syntax::free_vars(f);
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
    for (j, _) in lemmas {
        ante.push(abs(&leaves[*j])?);
    }
    for e in extra {
        ante.push(abs(e)?);
    }
    let succ = abs(&leaves[i])?;
    let g = Sequent::new(ante, succ);
    let p = pr
        .prove(g, &push(path, "generalized to the state at τ".into()))
        .ok()?;
    kernel::instantiate(goal, &sigma, &p).ok()
}

/// Symbols in the ODE's right-hand sides that it does not change (constants along the flow).
fn is_constant_of(v: &str, ode: &OdeSystem) -> bool {
    ode.equations.iter().all(|(x, _)| x != v)
        && ode
            .equations
            .iter()
            .any(|(_, e)| crate::syntax::term_free_vars(e).contains(v))
}

/// [`prove_by_dinv`] for invariants that may mention `old(e)`, the value of `e` when the ODE
/// starts (KeYmaera X's notation): each distinct `old(e)` becomes a fresh ghost `x0` with
/// `x0 = e` in the context (the kernel's [`kernel::ghost`]), constant along the ODE.
pub fn prove_by_dinv_with_old(
    pr: &Prover,
    goal: &Sequent,
    ode: &OdeSystem,
    invs: &[Formula],
    post: &Formula,
    path: &Path,
) -> Result<Provable, Failure> {
    let mut olds: Vec<(Term, String)> = Vec::new();
    let mut names = goal.names();
    names.extend(pr.reserved.iter().cloned());
    let invs: Vec<Formula> = invs
        .iter()
        .map(|f| replace_old(f, &mut olds, &mut names))
        .collect();
    if olds.is_empty() {
        return prove_by_dinv(pr, goal, ode, &invs, post, path);
    }
    // Goals with the ghosts' equations added one at a time: goals[i] has the first i.
    let mut goals = vec![goal.clone()];
    for (e, x0) in &olds {
        let last = goals.last().expect("non-empty");
        goals.push(Sequent::new(
            with(
                &last.ante,
                Formula::Cmp(CmpOp::Eq, Term::Var(x0.clone()), e.clone()),
            ),
            last.succ.clone(),
        ));
    }
    // Facts about a ghosted variable also hold of its ghost (`x0 = v`): copies in terms of the
    // ghosts, each cut in with an arithmetic proof, keep them through the ODE (they mention no
    // variable it changes once renamed), as KeYmaera X's `old` does.
    let ghosted = goals.last().expect("non-empty").clone();
    let mut with_copies = vec![ghosted.clone()];
    for f in goal
        .ante
        .iter()
        .filter(|f| crate::syntax::is_first_order(f))
    {
        let mut g = f.clone();
        for (e, x0) in &olds {
            if let Term::Var(v) = e {
                match crate::syntax::subst1(&g, v, &Term::Var(x0.clone())) {
                    Some(h) => g = h,
                    None => continue,
                }
            }
        }
        let last = with_copies.last().expect("non-empty");
        if g != *f && !last.ante.contains(&g) {
            with_copies.push(Sequent::new(with(&last.ante, g), last.succ.clone()));
        }
    }
    let inner = with_copies.last().expect("non-empty").clone();
    let mut p = prove_by_dinv(pr, &inner, ode, &invs, post, path)?;
    for k in (1..with_copies.len()).rev() {
        let before = &with_copies[k - 1];
        let copy = with_copies[k].ante.last().expect("a copy").clone();
        let pc = pr.prove(
            Sequent::new(before.ante.clone(), copy.clone()),
            &crate::tactic::push(path, "old: fact of the ghost".into()),
        )?;
        p = kernel::cut(before, &copy, &pc, &p)
            .map_err(|err| pr.unsupported(path, before, &err.to_string()))?;
    }
    for (i, (e, x0)) in olds.iter().enumerate().rev() {
        p = kernel::ghost(&goals[i], x0, e, &p)
            .map_err(|err| pr.unsupported(path, &goals[i], &err.to_string()))?;
    }
    Ok(p)
}

/// `f` with every `old(e)` (an arithmetic `e`) replaced by its ghost name, allocated in `olds`.
fn replace_old(
    f: &Formula,
    olds: &mut Vec<(Term, String)>,
    names: &mut std::collections::BTreeSet<String>,
) -> Formula {
    crate::syntax::rewrite_terms(f, &mut |s| match s {
        Term::FuncApp(n, args)
            if n == "old" && args.len() == 1 && crate::syntax::term_is_arith(&args[0]) =>
        {
            let e = &args[0];
            if let Some((_, x0)) = olds.iter().find(|(o, _)| o == e) {
                return Some(Term::Var(x0.clone()));
            }
            let base = match e {
                Term::Var(v) => format!("{v}old"),
                _ => "old".to_string(),
            };
            let x0 = logic::symbols::fresh_name(&base, names);
            names.insert(x0.clone());
            olds.push((e.clone(), x0.clone()));
            Some(Term::Var(x0))
        }
        _ => None,
    })
}
