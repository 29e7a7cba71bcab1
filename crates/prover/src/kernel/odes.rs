//! ODE rules: the solution axiom for nilpotent systems, differential weakening, cut and
//! invariants. Every rule first checks the ODE is well-formed ([`ode_well_formed`]).

use super::{box_parts, constant_context, need, ok, shape, with, KernelError, Provable, Sequent};
use crate::ode;
use crate::syntax;
use logic::ast::{CmpOp, Formula, OdeSystem, Program, Term};
use logic::poly::Poly;
use std::collections::BTreeMap;

/// `Γ ⊢ [{x'=e & Q}]P` with a well-formed ODE, as every ODE rule requires: each variable has one
/// equation (KeYmaera X rejects `{x'=1, x'=-1}`, which has no meaning; a Lie derivative or a
/// solution computed from it would be wrong), the right-hand sides mention no differential
/// symbols, and the domain is first-order real arithmetic (no differential symbols either), so
/// that the rules can read `e` and `Q` as functions of the state.
fn ode_goal<'a>(
    c: &'a Sequent,
    rule: &'static str,
) -> Result<(&'a Program, &'a OdeSystem, &'a Formula), KernelError> {
    let Some((prog @ Program::Ode(ode), post)) = box_parts(c) else {
        return shape(rule, "not [ODE]P");
    };
    ode_well_formed(ode).map_err(|why| KernelError::Shape { rule, why })?;
    Ok((prog, ode, post))
}

/// See [`ode_goal`].
pub fn ode_well_formed(ode: &OdeSystem) -> Result<(), String> {
    if let Some(x) = logic::symbols::ode_duplicate(ode) {
        return Err(format!("the ODE writes {x} twice"));
    }
    for (x, e) in &ode.equations {
        if logic::symbols::term_vars(e)
            .names
            .iter()
            .any(|n| n.ends_with('\''))
        {
            return Err(format!(
                "the right-hand side of {x}' mentions a differential symbol"
            ));
        }
    }
    match &ode.domain {
        Some(q) if !syntax::is_first_order(q) => {
            Err("the evolution domain is not first-order real arithmetic".into())
        }
        _ => Ok(()),
    }
}

/// The solution of an ODE at time `tau` as a substitution, when it is polynomial.
pub fn ode_solution(ode: &OdeSystem, tau: &str) -> Result<BTreeMap<String, Term>, String> {
    let sol = ode::solve(&ode.equations, tau)?;
    Ok(sol.into_iter().map(|(x, p)| (x, p.to_term())).collect())
}

/// Is every conjunct of the domain an atom `l ~ r` (not `≠`) whose difference along the solution
/// is affine in the time `s`? Then the set of times in `[0, τ]` where the domain holds is an
/// intersection of intervals (each affine atom holds on an interval of times: a half-line, a
/// point, everything or nothing), hence convex, so it contains all of `[0, τ]` iff it contains
/// both endpoints. This is why checking the domain at `0` and `τ` is equivalent to checking it
/// along the whole flow.
fn domain_affine(q: &Formula, sol_s: &BTreeMap<String, Poly>, s: &str) -> bool {
    match q {
        Formula::True => true,
        Formula::And(a, b) => domain_affine(a, sol_s, s) && domain_affine(b, sol_s, s),
        Formula::Cmp(op, l, r) if *op != CmpOp::Ne => {
            let (Ok(pl), Ok(pr)) = (Poly::from_term(l), Poly::from_term(r)) else {
                return false;
            };
            let along = ode::substitute(&(pl - pr), sol_s);
            ode::degree_in(&along, s) <= 1
        }
        _ => false,
    }
}

/// The premise the solution axiom demands for `Γ ⊢ [{x'=e & Q}]P` with the fresh time `tau`
/// (and `s`, used only when the domain must be checked along the flow): the antecedent extension
/// and the new goal. Shared by the rule and by tactics that want to know the premise.
pub fn ode_solve_premise(
    c: &Sequent,
    tau: &str,
    s: &str,
) -> Result<(Vec<Formula>, Formula), KernelError> {
    let (_, ode, post) = ode_goal(c, "solve")?;
    let names = c.names();
    if names.contains(tau) || names.contains(s) || tau == s {
        return shape("solve", "time names not fresh");
    }
    if !syntax::is_first_order(post) {
        return shape("solve", "postcondition not first-order");
    }
    let sol_tau = ode_solution(ode, tau).map_err(|w| KernelError::Shape {
        rule: "solve",
        why: w,
    })?;
    let sol_s_poly = ode::solve(&ode.equations, s).map_err(|w| KernelError::Shape {
        rule: "solve",
        why: w,
    })?;
    let sol_s: BTreeMap<String, Term> = sol_s_poly
        .iter()
        .map(|(x, p)| (x.clone(), p.to_term()))
        .collect();
    let q = ode.domain.clone().unwrap_or(Formula::True);
    if !syntax::is_first_order(&q) {
        return shape("solve", "domain not first-order");
    }
    let Some(post_tau) = syntax::subst_formula(post, &sol_tau) else {
        return shape("solve", "substitution into P not admissible");
    };
    let Some(q_tau) = syntax::subst_formula(&q, &sol_tau) else {
        return shape("solve", "substitution into Q not admissible");
    };
    let zero = Term::int(0);
    let mut extra = vec![Formula::Cmp(
        CmpOp::Ge,
        Term::Var(tau.to_string()),
        zero.clone(),
    )];
    if domain_affine(&q, &sol_s_poly, s) {
        // Convexity (see `domain_affine`): the domain at both ends of the flow.
        extra.push(q.clone());
        extra.push(q_tau);
    } else {
        // The general solution axiom: the domain at every intermediate time.
        let Some(q_s) = syntax::subst_formula(&q, &sol_s) else {
            return shape("solve", "substitution into Q not admissible");
        };
        let sv = Term::Var(s.to_string());
        let range = Formula::And(
            Box::new(Formula::Cmp(CmpOp::Le, zero, sv.clone())),
            Box::new(Formula::Cmp(CmpOp::Le, sv, Term::Var(tau.to_string()))),
        );
        extra.push(q.clone());
        extra.push(Formula::Forall(
            vec![s.to_string()],
            Box::new(Formula::Imply(Box::new(range), Box::new(q_s))),
        ));
    }
    Ok((with(&c.ante, extra), post_tau))
}

/// The solution axiom for nilpotent ODEs: `Γ ⊢ [{x'=e & Q}]P` from
/// `Γ, τ ≥ 0, Q, Q(x(τ)) ⊢ P(x(τ))` (domain affine in time) or with `∀s (0≤s≤τ → Q(x(s)))`.
/// The ODE's right-hand side must not depend on `τ`; the symbols it mentions that the ODE does
/// not change are constants along the flow, which is exactly what the solution assumes.
pub fn ode_solve(c: &Sequent, tau: &str, s: &str, p: &Provable) -> Result<Provable, KernelError> {
    let (allowed, goal) = ode_solve_premise(c, tau, s)?;
    need("solve", p, &allowed, &goal)?;
    ok(c)
}

/// Differential weakening: `Γ ⊢ [{x'=e & Q}]P` from `Γc, Q ⊢ P` (Γc: facts the ODE cannot change).
pub fn ode_weaken(c: &Sequent, p: &Provable) -> Result<Provable, KernelError> {
    let (prog, ode, post) = ode_goal(c, "dW")?;
    let gc = constant_context(&c.ante, prog);
    let q = ode.domain.clone().unwrap_or(Formula::True);
    need("dW", p, &with(&gc, [q]), post)?;
    ok(c)
}

/// Differential cut: `Γ ⊢ [{x'=e & Q}]P` from `Γ ⊢ [{x'=e & Q}]C` and `Γ ⊢ [{x'=e & Q ∧ C}]P`.
pub fn ode_cut(
    c: &Sequent,
    cut_f: &Formula,
    pc: &Provable,
    p: &Provable,
) -> Result<Provable, KernelError> {
    let (_, ode, post) = ode_goal(c, "dC")?;
    if !syntax::is_first_order(cut_f) {
        return shape("dC", "the cut is not first-order real arithmetic");
    }
    let q = ode.domain.clone().unwrap_or(Formula::True);
    let mut stronger = ode.clone();
    stronger.domain = Some(Formula::And(Box::new(q), Box::new(cut_f.clone())));
    need(
        "dC",
        pc,
        &c.ante,
        &Formula::Box(Box::new(Program::Ode(ode.clone())), Box::new(cut_f.clone())),
    )?;
    need(
        "dC",
        p,
        &c.ante,
        &Formula::Box(Box::new(Program::Ode(stronger)), Box::new(post.clone())),
    )?;
    ok(c)
}

/// The Lie derivative of a polynomial along the ODE. An equation `x'=e` of a variable that `p`
/// does not mention contributes `0·e = 0` (∂p/∂x is the zero polynomial), so its right-hand
/// side need not be polynomial (`w'=a/r` beside an invariant in `dx`, `dy`). Right-hand sides
/// are read by [`ConstantAtoms::poly`] (constant subterms such as `b/ms` as symbols).
fn lie(p: &Poly, ode: &OdeSystem, atoms: &mut ConstantAtoms) -> Result<Poly, String> {
    let mut acc = Poly::zero();
    for (x, e) in &ode.equations {
        let dp = ode::derivative(p, &logic::poly::Symbol::Var(x.clone()));
        if dp.is_zero() {
            continue;
        }
        let pe = atoms.poly(e)?;
        acc = acc + &dp * &pe;
    }
    Ok(acc)
}

/// Subterms that mention no variable the ODE changes, read as opaque constant symbols `#k` so
/// that a term like `v - b/ms*t` is a polynomial in the state (`v - #0*t` with `#0 = b/ms`).
///
/// Soundness: a subterm without a variable the ODE binds has the same value in every state of a
/// solution (coincidence: its free variables are not written, and it has no differential
/// symbols), so along the solution it is a constant `c`; the derivative of `p(x, c)` along it is
/// `Σ ∂p/∂x · e_x(x, c)`, computed here with `#k` for `c` and then written with the subterm in
/// place of `#k`. The subterm keeps its meaning in the derivative condition whatever division by
/// zero means (the same term, with the same interpretation, stands in the ODE, the invariant and
/// the condition). `#k` cannot clash with a name: identifiers have no `#`, and every `#k` is
/// replaced before the condition leaves this module.
struct ConstantAtoms {
    changed: std::collections::BTreeSet<String>,
    atoms: Vec<Term>,
}

impl ConstantAtoms {
    fn new(ode: &OdeSystem) -> Self {
        ConstantAtoms {
            changed: ode.equations.iter().map(|(x, _)| x.clone()).collect(),
            atoms: Vec::new(),
        }
    }

    fn is_constant(&self, t: &Term) -> bool {
        syntax::term_is_arith(t)
            && logic::symbols::term_vars(t)
                .names
                .iter()
                .all(|n| !self.changed.contains(n) && !n.ends_with('\''))
    }

    fn atom(&mut self, t: &Term) -> Poly {
        let k = match self.atoms.iter().position(|a| a == t) {
            Some(k) => k,
            None => {
                self.atoms.push(t.clone());
                self.atoms.len() - 1
            }
        };
        Poly::symbol(logic::poly::Symbol::Const(format!("#{k}")))
    }

    /// `t` as a polynomial in the state and the constant atoms.
    fn poly(&mut self, t: &Term) -> Result<Poly, String> {
        if let Ok(p) = Poly::from_term(t) {
            return Ok(p);
        }
        if self.is_constant(t) {
            return Ok(self.atom(t));
        }
        Ok(match t {
            Term::Neg(a) => -self.poly(a)?,
            Term::Add(a, b) => self.poly(a)? + self.poly(b)?,
            Term::Sub(a, b) => self.poly(a)? - self.poly(b)?,
            Term::Mul(a, b) => &self.poly(a)? * &self.poly(b)?,
            Term::Div(a, b) if self.is_constant(b) => {
                let inv = Term::Div(Box::new(Term::int(1)), b.clone());
                &self.poly(a)? * &self.atom(&inv)
            }
            _ => return Poly::from_term(t).map_err(|e| format!("{e}")),
        })
    }

    /// `d` as a term, each `#k` replaced by its subterm.
    fn term(&self, d: &Poly) -> Term {
        d.to_term().rewrite(&mut |s| match s {
            Term::FuncApp(n, args) if args.is_empty() && n.starts_with('#') => n[1..]
                .parse::<usize>()
                .ok()
                .and_then(|k| self.atoms.get(k).cloned()),
            _ => None,
        })
    }
}

/// The premise of a differential invariant for the atom `l ~ r` (`~` among ≥, >, ≤, <, =):
/// the derivative condition `Q ⊢ (l - r)' ~' 0` where `~'` is `≥` for ≥/>, `≤` for ≤/<, `=` for =.
pub fn ode_dinv_condition(ode: &OdeSystem, post: &Formula) -> Result<Formula, String> {
    ode_well_formed(ode)?;
    let Formula::Cmp(op, l, r) = post else {
        return Err("a differential invariant must be an atom".into());
    };
    let mut atoms = ConstantAtoms::new(ode);
    let p = atoms.poly(l)? - atoms.poly(r)?;
    let d = lie(&p, ode, &mut atoms)?;
    let op2 = match op {
        CmpOp::Ge | CmpOp::Gt => CmpOp::Ge,
        CmpOp::Le | CmpOp::Lt => CmpOp::Le,
        CmpOp::Eq => CmpOp::Eq,
        CmpOp::Ne => return Err("≠ is not supported by dI".into()),
    };
    Ok(Formula::Cmp(op2, atoms.term(&d), Term::int(0)))
}

/// Differential invariant: `Γ ⊢ [{x'=e & Q}] l~r` from `Γ ⊢ l~r` and `Γc, Q ⊢ (l-r)' ~' 0`
/// (Γc: facts the ODE cannot change; the derivative is the Lie derivative, with `x'` replaced by
/// `e`). For `>`/`<` the non-strict derivative condition suffices: a function that starts
/// positive and never decreases stays positive.
pub fn ode_dinv(c: &Sequent, pinit: &Provable, pderiv: &Provable) -> Result<Provable, KernelError> {
    let (prog, ode, post) = ode_goal(c, "dI")?;
    let cond =
        ode_dinv_condition(ode, post).map_err(|w| KernelError::Shape { rule: "dI", why: w })?;
    let gc = constant_context(&c.ante, prog);
    let q = ode.domain.clone().unwrap_or(Formula::True);
    need("dI init", pinit, &c.ante, post)?;
    need("dI step", pderiv, &with(&gc, [q]), &cond)?;
    ok(c)
}
