//! ODE goals `Γ ⊢ [{x'=e & Q}]P`: by the solution axiom where the system has a polynomial
//! solution ([`super::ode_solution`] proves its premise), else by differential invariants and
//! cuts.
//!
//! The user's `@invariant(...)` formulas on an ODE are cut in one after another (each proved by
//! a differential invariant, conjunctions split), and the postcondition then follows from the
//! strengthened domain by differential weakening. Without an annotation the entry's tactic cuts,
//! the postcondition and the domain are tried in turn. Invariants may mention `old(e)`, the value
//! of `e` when the ODE starts, which becomes a discrete ghost.
//!
//! Not for: the arithmetic of the solution's premise (see [`super::ode_solution`]), or a program
//! around the ODE ([`super::boxes`] takes sequences apart first).

use super::failure::Failure;
use super::ode_solution::prove_solved;
use super::path::{push, short, Path};
use super::search::{with, Prover};
use crate::kernel::{self, Provable, Sequent};
use crate::syntax;
use logic::ast::{Annotation, CmpOp, Formula, OdeSystem, Program, Term};

/// `Γ ⊢ [ode]post`: the solution axiom where it applies, else differential invariants (the
/// annotated ones, else each of [`invariant_tries`] until one proves).
pub(super) fn prove_ode(
    pr: &Prover,
    goal: &Sequent,
    ode: &OdeSystem,
    post: &Formula,
    path: &Path,
) -> Result<Provable, Failure> {
    let mut names = goal.names();
    let tau = pr.fresh("tau", names.clone());
    names.insert(tau.clone());
    let s = pr.fresh("s", names);
    let e = match kernel::ode_solve_premise(goal, &tau, &s) {
        Ok((ante, succ)) => {
            let cx = push(path, "ODE solution".into());
            let p = prove_solved(pr, ode, post, &tau, Sequent::new(ante, succ), &cx)?;
            return pr.k(path, goal, kernel::ode_solve(goal, &tau, &s, &p));
        }
        Err(e) => e,
    };
    let invs: Vec<Formula> = ode
        .annotations
        .iter()
        .filter_map(|a| match a {
            Annotation::Invariant(fs) => Some(fs.clone()),
            _ => None,
        })
        .flatten()
        .collect();
    if !invs.is_empty() {
        return prove_by_dinv_with_old(pr, goal, ode, &invs, post, path);
    }
    let mut first: Option<Failure> = None;
    for (invs, from) in &invariant_tries(pr, ode, post) {
        let cx = push(path, format!("ODE invariant ({from})"));
        match prove_by_dinv_with_old(pr, goal, ode, invs, post, &cx) {
            Ok(p) => return Ok(p),
            Err(f) => {
                first.get_or_insert(f);
            }
        }
    }
    Err(first.unwrap_or_else(|| pr.fail(path, goal, e)))
}

/// The invariants to try on an ODE without a solution and without annotations, in order, each
/// with where it came from.
fn invariant_tries(pr: &Prover, ode: &OdeSystem, post: &Formula) -> Vec<(Vec<Formula>, String)> {
    // No annotation: the tactic's cuts (all, in order; then with the
    // postcondition as one more differential invariant), the postcondition
    // alone, each cut alone, and the domain alone (differential weakening).
    let mut tries: Vec<(Vec<Formula>, String)> = Vec::new();
    let mut groups = vec![pr.hints.odes.clone()];
    if pr.hints.ode_groups.len() > 1 {
        groups.extend(pr.hints.ode_groups.iter().cloned());
    }
    for (i, g) in groups.iter().filter(|g| !g.is_empty()).enumerate() {
        let what = if i == 0 {
            "tactic cuts".to_string()
        } else {
            format!("tactic cuts, group {i}")
        };
        tries.push((g.clone(), what.clone()));
        if syntax::is_first_order(post) {
            let mut then_post = g.clone();
            then_post.push(post.clone());
            tries.push((then_post, format!("{what}, then the postcondition")));
        }
    }
    if syntax::is_first_order(post) {
        tries.push((vec![post.clone()], "postcondition".into()));
    }
    if pr.hints.odes.len() > 1 {
        for h in &pr.hints.odes {
            tries.push((vec![h.clone()], format!("tactic cut {}", short(h))));
        }
    }
    if ode.domain.is_some() {
        tries.push((Vec::new(), "domain".into()));
    }
    tries
}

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
        &push(path, format!("dC {}", short(first))),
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

/// [`prove_by_dinv`] for invariants that may mention `old(e)`, the value of `e` when the ODE
/// starts (KeYmaera X's notation): each distinct `old(e)` becomes a fresh ghost `x0` with
/// `x0 = e` in the context (the kernel's [`kernel::ghost`]), constant along the ODE.
fn prove_by_dinv_with_old(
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
    let ghosted = goals.last().expect("non-empty").clone();
    let with_copies = ghost_copies(goal, &olds, ghosted);
    let inner = with_copies.last().expect("non-empty").clone();
    let mut p = prove_by_dinv(pr, &inner, ode, &invs, post, path)?;
    for k in (1..with_copies.len()).rev() {
        let before = &with_copies[k - 1];
        let copy = with_copies[k].ante.last().expect("a copy").clone();
        let pc = pr.prove(
            Sequent::new(before.ante.clone(), copy.clone()),
            &push(path, "old: fact of the ghost".into()),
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

/// `ghosted` (the goal with the ghosts' equations) with copies of the goal's first-order facts
/// in terms of the ghosts added one at a time: the last sequent has them all, each one more than
/// the one before it.
fn ghost_copies(goal: &Sequent, olds: &[(Term, String)], ghosted: Sequent) -> Vec<Sequent> {
    // Facts about a ghosted variable also hold of its ghost (`x0 = v`): copies in terms of the
    // ghosts, each cut in with an arithmetic proof, keep them through the ODE (they mention no
    // variable it changes once renamed), as KeYmaera X's `old` does.
    let mut with_copies = vec![ghosted];
    for f in goal.ante.iter().filter(|f| syntax::is_first_order(f)) {
        let mut g = f.clone();
        for (e, x0) in olds {
            if let Term::Var(v) = e {
                match syntax::subst1(&g, v, &Term::Var(x0.clone())) {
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
    with_copies
}

/// `f` with every `old(e)` (an arithmetic `e`) replaced by its ghost name, allocated in `olds`.
fn replace_old(
    f: &Formula,
    olds: &mut Vec<(Term, String)>,
    names: &mut std::collections::BTreeSet<String>,
) -> Formula {
    syntax::rewrite_terms(f, &mut |s| match s {
        Term::FuncApp(n, args)
            if n == "old" && args.len() == 1 && syntax::term_is_arith(&args[0]) =>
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
