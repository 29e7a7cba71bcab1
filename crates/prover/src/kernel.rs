//! The proof kernel: the only code that can create a [`Provable`].
//!
//! A [`Provable`] certifies that its sequent `Γ ⊢ φ` is valid (every state satisfying all of `Γ`
//! satisfies `φ`; division by zero is read as in SMT-LIB, an arbitrary but fixed value, and a
//! proof holds for every such choice). Its field is private, so code outside this module (the
//! tactics) can only obtain one through the rules below. Every rule takes the *conclusion* the
//! tactic wants and proofs of the premises, recomputes the premises that rule demands for that
//! conclusion, and checks that the given proofs establish them. Premises may have *fewer*
//! antecedent formulas than demanded (weakening is sound), never more or different ones.
//!
//! Arithmetic facts come only from [`close_arith`]: the in-process Z3 must answer "valid", and in
//! cross-check mode no second solver process may answer "not valid".

use crate::clear::{self, Sign};
use crate::ode;
use crate::syntax::{self, Names};
use logic::ast::{CmpOp, Formula, OdeSystem, Program, Term};
use logic::poly::Poly;
use smt::{ArithOracle, Effort, QueryOptions, Validity};
use std::collections::BTreeMap;

/// A sequent `ante ⊢ succ`.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Sequent {
    pub ante: Vec<Formula>,
    pub succ: Formula,
}

impl Sequent {
    pub fn new(ante: Vec<Formula>, succ: Formula) -> Self {
        Sequent { ante, succ }
    }
    /// Every name occurring in the sequent.
    pub fn names(&self) -> Names {
        let mut n = syntax::names_of(self.ante.iter());
        syntax::formula_names(&self.succ, &mut n);
        n
    }
    /// The validity question as one formula `∧ante → succ`.
    pub fn as_formula(&self) -> Formula {
        if self.ante.is_empty() {
            self.succ.clone()
        } else {
            Formula::Imply(
                Box::new(syntax::conj(self.ante.iter().cloned())),
                Box::new(self.succ.clone()),
            )
        }
    }
}

/// A proved sequent. Only this module can construct one.
#[derive(Clone, Debug)]
pub struct Provable {
    conclusion: Sequent,
}

impl Provable {
    pub fn conclusion(&self) -> &Sequent {
        &self.conclusion
    }
}

/// Why a rule refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum KernelError {
    #[error("rule {rule} does not apply: {why}")]
    Shape { rule: &'static str, why: String },
    #[error("arithmetic not valid")]
    NotValid(Box<Validity>),
    #[error("arithmetic undecided: {0}")]
    Unknown(String),
    #[error("oracles disagree: {0}")]
    Disagree(String),
    #[error("solver error: {0}")]
    Solver(String),
}

fn shape<T>(rule: &'static str, why: impl Into<String>) -> Result<T, KernelError> {
    Err(KernelError::Shape {
        rule,
        why: why.into(),
    })
}

fn ok(conclusion: &Sequent) -> Result<Provable, KernelError> {
    Ok(Provable {
        conclusion: conclusion.clone(),
    })
}

/// `p` proves `succ` from antecedents that are all among `allowed`.
fn establishes(p: &Provable, allowed: &[Formula], succ: &Formula) -> bool {
    p.conclusion.succ == *succ && p.conclusion.ante.iter().all(|f| allowed.contains(f))
}

fn need(
    rule: &'static str,
    p: &Provable,
    allowed: &[Formula],
    succ: &Formula,
) -> Result<(), KernelError> {
    if establishes(p, allowed, succ) {
        Ok(())
    } else {
        shape(rule, "a premise proves a different sequent")
    }
}

fn with(ante: &[Formula], extra: impl IntoIterator<Item = Formula>) -> Vec<Formula> {
    let mut v = ante.to_vec();
    v.extend(extra);
    v
}

// ---------------------------------------------------------------- propositional / first-order

/// `Γ ⊢ φ` when `φ ∈ Γ` or `φ` is `true` or `false ∈ Γ`.
pub fn close(c: &Sequent) -> Result<Provable, KernelError> {
    if c.succ == Formula::True || c.ante.contains(&c.succ) || c.ante.contains(&Formula::False) {
        ok(c)
    } else {
        shape("close", "the goal is not an antecedent")
    }
}

/// Weakening: from `Γ' ⊢ φ` with `Γ' ⊆ Γ` conclude `Γ ⊢ φ`.
pub fn weaken(c: &Sequent, p: &Provable) -> Result<Provable, KernelError> {
    need("weaken", p, &c.ante, &c.succ)?;
    ok(c)
}

/// `Γ ⊢ A → B` from `Γ, A ⊢ B`.
pub fn imply_r(c: &Sequent, p: &Provable) -> Result<Provable, KernelError> {
    let Formula::Imply(a, b) = &c.succ else {
        return shape("→R", "not an implication");
    };
    need("→R", p, &with(&c.ante, [(**a).clone()]), b)?;
    ok(c)
}

/// `Γ ⊢ ¬A` from `Γ, A ⊢ false`.
pub fn not_r(c: &Sequent, p: &Provable) -> Result<Provable, KernelError> {
    let Formula::Not(a) = &c.succ else {
        return shape("¬R", "not a negation");
    };
    need("¬R", p, &with(&c.ante, [(**a).clone()]), &Formula::False)?;
    ok(c)
}

/// `Γ ⊢ A ∧ B` from `Γ ⊢ A` and `Γ ⊢ B`.
pub fn and_r(c: &Sequent, pa: &Provable, pb: &Provable) -> Result<Provable, KernelError> {
    let Formula::And(a, b) = &c.succ else {
        return shape("∧R", "not a conjunction");
    };
    need("∧R", pa, &c.ante, a)?;
    need("∧R", pb, &c.ante, b)?;
    ok(c)
}

/// `Γ ⊢ A ↔ B` from `Γ, A ⊢ B` and `Γ, B ⊢ A`.
pub fn equiv_r(c: &Sequent, pa: &Provable, pb: &Provable) -> Result<Provable, KernelError> {
    let Formula::Equiv(a, b) = &c.succ else {
        return shape("↔R", "not an equivalence");
    };
    need("↔R", pa, &with(&c.ante, [(**a).clone()]), b)?;
    need("↔R", pb, &with(&c.ante, [(**b).clone()]), a)?;
    ok(c)
}

/// `Γ ⊢ A ∨ B` from `Γ ⊢ A` (left) or `Γ ⊢ B`.
pub fn or_r(c: &Sequent, left: bool, p: &Provable) -> Result<Provable, KernelError> {
    let Formula::Or(a, b) = &c.succ else {
        return shape("∨R", "not a disjunction");
    };
    need("∨R", p, &c.ante, if left { a } else { b })?;
    ok(c)
}

/// `Γ, A ∧ B ⊢ φ` from `Γ, A, B ⊢ φ`.
pub fn and_l(c: &Sequent, idx: usize, p: &Provable) -> Result<Provable, KernelError> {
    let Some(Formula::And(a, b)) = c.ante.get(idx) else {
        return shape("∧L", "not a conjunction");
    };
    need(
        "∧L",
        p,
        &with(&c.ante, [(**a).clone(), (**b).clone()]),
        &c.succ,
    )?;
    ok(c)
}

/// `Γ, A ∨ B ⊢ φ` from `Γ, A ⊢ φ` and `Γ, B ⊢ φ`.
pub fn or_l(
    c: &Sequent,
    idx: usize,
    pa: &Provable,
    pb: &Provable,
) -> Result<Provable, KernelError> {
    let Some(Formula::Or(a, b)) = c.ante.get(idx) else {
        return shape("∨L", "not a disjunction");
    };
    need("∨L", pa, &with(&c.ante, [(**a).clone()]), &c.succ)?;
    need("∨L", pb, &with(&c.ante, [(**b).clone()]), &c.succ)?;
    ok(c)
}

/// `a ~ b` with `~` an order comparison, as `(lo, hi, strict)` meaning `lo < hi` / `lo ≤ hi`.
pub fn ordered(f: &Formula) -> Option<(Term, Term, bool)> {
    match f {
        Formula::Cmp(CmpOp::Lt, a, b) => Some((a.clone(), b.clone(), true)),
        Formula::Cmp(CmpOp::Le, a, b) => Some((a.clone(), b.clone(), false)),
        Formula::Cmp(CmpOp::Gt, a, b) => Some((b.clone(), a.clone(), true)),
        Formula::Cmp(CmpOp::Ge, a, b) => Some((b.clone(), a.clone(), false)),
        _ => None,
    }
}

/// Transitivity of the order: `Γ ⊢ lo ⊲ hi` from `Γ ⊢ lo ≤ c` and `Γ ⊢ d ≤ hi` where `c ◁ d` is
/// in `Γ` (`⊲` strict only if `◁` is). Sound for any real-valued terms (with SMT-LIB division
/// every term denotes a real in every state).
pub fn order_trans(c: &Sequent, p_lo: &Provable, p_hi: &Provable) -> Result<Provable, KernelError> {
    let Some((lo, hi, strict)) = ordered(&c.succ) else {
        return shape("trans", "the goal is not an order comparison");
    };
    let (Formula::Cmp(CmpOp::Le, lo1, mid_c), Formula::Cmp(CmpOp::Le, mid_d, hi1)) =
        (&p_lo.conclusion.succ, &p_hi.conclusion.succ)
    else {
        return shape("trans", "premises are not of the form a <= b");
    };
    if *lo1 != lo || *hi1 != hi {
        return shape("trans", "premises do not bound the goal's sides");
    }
    for p in [p_lo, p_hi] {
        if !p.conclusion.ante.iter().all(|f| c.ante.contains(f)) {
            return shape("trans", "a premise has other assumptions");
        }
    }
    let linked = c
        .ante
        .iter()
        .filter_map(ordered)
        .any(|(hc, hd, hs)| hc == *mid_c && hd == *mid_d && (hs || !strict));
    if !linked {
        return shape("trans", "no hypothesis links the two premises");
    }
    ok(c)
}

/// Cut: `Γ ⊢ φ` from `Γ ⊢ C` and `Γ, C ⊢ φ`.
pub fn cut(
    c: &Sequent,
    cut_formula: &Formula,
    pc: &Provable,
    p: &Provable,
) -> Result<Provable, KernelError> {
    need("cut", pc, &c.ante, cut_formula)?;
    need("cut", p, &with(&c.ante, [cut_formula.clone()]), &c.succ)?;
    ok(c)
}

/// `Γ ⊢ ∀x P` from `Γ ⊢ P[x:=y]`, `y` not free in `Γ` and (if `y ≠ x`) occurring nowhere in `P`.
/// Quantifiers over several names are opened one name at a time (the first).
pub fn forall_r(c: &Sequent, y: &str, p: &Provable) -> Result<Provable, KernelError> {
    let Formula::Forall(vs, body) = &c.succ else {
        return shape("∀R", "not a universal");
    };
    let Some((x, rest)) = vs.split_first() else {
        return shape("∀R", "empty binder");
    };
    let inner = if rest.is_empty() {
        (**body).clone()
    } else {
        Formula::Forall(rest.to_vec(), body.clone())
    };
    if c.ante.iter().any(|f| syntax::free_vars(f).contains(y)) {
        return shape("∀R", format!("{y} is free in the context"));
    }
    let instance = if y == x {
        inner
    } else {
        let mut n = Names::new();
        syntax::formula_names(&inner, &mut n);
        if n.contains(y) {
            return shape("∀R", format!("{y} is not fresh"));
        }
        match syntax::subst1(&inner, x, &Term::Var(y.to_string())) {
            Some(f) => f,
            None => return shape("∀R", "renaming not admissible"),
        }
    };
    need("∀R", p, &c.ante, &instance)?;
    ok(c)
}

/// `Γ ⊢ ∃x1..xn P` from `Γ ⊢ P[x1..xn := w1..wn]` (admissible substitution).
pub fn exists_r(c: &Sequent, witnesses: &[Term], p: &Provable) -> Result<Provable, KernelError> {
    let Formula::Exists(vs, body) = &c.succ else {
        return shape("∃R", "not an existential");
    };
    if vs.len() != witnesses.len() {
        return shape("∃R", "wrong number of witnesses");
    }
    let map: BTreeMap<String, Term> = vs.iter().cloned().zip(witnesses.iter().cloned()).collect();
    if map.len() != vs.len() {
        return shape("∃R", "repeated bound name");
    }
    let Some(instance) = syntax::subst_formula(body, &map) else {
        return shape("∃R", "substitution not admissible");
    };
    need("∃R", p, &c.ante, &instance)?;
    ok(c)
}

/// Equality rewriting: from `Γ[x:=e], ... ⊢ φ[x:=e]` conclude `Γ, x = e ⊢ φ` (for a variable
/// `x` not occurring in `e`; all formulas first-order). In every state where `x = e` holds,
/// each formula and its substitution instance have the same truth value.
pub fn eq_subst(c: &Sequent, idx: usize, p: &Provable) -> Result<Provable, KernelError> {
    let Some(Formula::Cmp(CmpOp::Eq, l, r)) = c.ante.get(idx) else {
        return shape("=L", "not an equation");
    };
    let (x, e) = match (l, r) {
        (Term::Var(x), e) if !syntax::term_free_vars(e).contains(x) => (x, e),
        (e, Term::Var(x)) if !syntax::term_free_vars(e).contains(x) => (x, e),
        _ => return shape("=L", "not of the form x = e with x not in e"),
    };
    let mut allowed = Vec::new();
    for f in &c.ante {
        match syntax::subst1(f, x, e) {
            Some(g) => allowed.push(g),
            None => {
                return shape(
                    "=L",
                    "context not first-order or substitution not admissible",
                )
            }
        }
    }
    let Some(succ) = syntax::subst1(&c.succ, x, e) else {
        return shape("=L", "goal not first-order");
    };
    need("=L", p, &allowed, &succ)?;
    ok(c)
}

/// Substitution instance (generalization read backwards): from `Γ' ⊢ φ'` conclude `Γ ⊢ φ` when
/// `φ'σ = φ` and every `ψσ` (ψ ∈ Γ') is in `Γ`, for an admissible substitution `σ` of terms for
/// variables in first-order formulas. Valid first-order sequents stay valid under substitution:
/// a state `ω` satisfies `ψσ` iff the state `ω` updated with the values of `σ` satisfies `ψ`.
pub fn instantiate(
    c: &Sequent,
    sigma: &BTreeMap<String, Term>,
    p: &Provable,
) -> Result<Provable, KernelError> {
    let pc = &p.conclusion;
    if !pc.ante.iter().all(syntax::is_first_order) || !syntax::is_first_order(&pc.succ) {
        return shape("inst", "not first-order");
    }
    for f in &pc.ante {
        match syntax::subst_formula(f, sigma) {
            Some(g) if c.ante.contains(&g) => {}
            _ => return shape("inst", "an antecedent instance is not in the context"),
        }
    }
    if syntax::subst_formula(&pc.succ, sigma).as_ref() != Some(&c.succ) {
        return shape("inst", "the goal is not the instance");
    }
    ok(c)
}

/// The Boolean-linear abstraction of a quantifier-free sequent: every atom `l ~ r` becomes
/// `z ~' 0` for a fresh variable `z` standing for the canonical form of `l - r` (expanded
/// polynomial with leading coefficient 1, the comparison flipped when the sign was changed; the
/// plain difference when it has divisions). Equal canonical forms share one variable.
pub fn abstraction(c: &Sequent) -> Option<Sequent> {
    let mut names = c.names();
    let mut table: Vec<(Term, String)> = Vec::new();
    let mut abs = |f: &Formula| abstract_formula(f, &mut names, &mut table);
    let ante: Option<Vec<Formula>> = c.ante.iter().map(&mut abs).collect();
    let succ = abs(&c.succ)?;
    Some(Sequent::new(ante?, succ))
}

fn canonical_atom(op: CmpOp, l: &Term, r: &Term) -> Result<(CmpOp, Term), bool> {
    let diff = Term::Sub(Box::new(l.clone()), Box::new(r.clone()));
    let Ok(p) = Poly::from_term(&diff) else {
        return Ok((op, diff));
    };
    if let Some(c) = p.as_constant() {
        use num_traits::{Signed, Zero};
        return Err(match op {
            CmpOp::Eq => c.is_zero(),
            CmpOp::Ne => !c.is_zero(),
            CmpOp::Lt => c.is_negative(),
            CmpOp::Le => !c.is_positive(),
            CmpOp::Gt => c.is_positive(),
            CmpOp::Ge => !c.is_negative(),
        });
    }
    let lead = p
        .terms()
        .next()
        .map(|(_, c)| c.clone())
        .expect("non-constant");
    use num_traits::Signed;
    let op = if lead.is_negative() {
        match op {
            CmpOp::Lt => CmpOp::Gt,
            CmpOp::Le => CmpOp::Ge,
            CmpOp::Gt => CmpOp::Lt,
            CmpOp::Ge => CmpOp::Le,
            o => o,
        }
    } else {
        op
    };
    // Dividing by the leading coefficient: by a positive number after the sign flip above.
    Ok((op, p.scale(&lead.recip()).to_term()))
}

fn abstract_formula(
    f: &Formula,
    names: &mut Names,
    table: &mut Vec<(Term, String)>,
) -> Option<Formula> {
    let mut r = |a: &Formula| abstract_formula(a, names, table).map(Box::new);
    Some(match f {
        Formula::True | Formula::False => f.clone(),
        Formula::Cmp(op, l, rt) => match canonical_atom(*op, l, rt) {
            Err(true) => Formula::True,
            Err(false) => Formula::False,
            Ok((op, key)) => {
                let z = match table.iter().find(|(k, _)| *k == key) {
                    Some((_, z)) => z.clone(),
                    None => {
                        let z = syntax::fresh_name("atom", names);
                        names.insert(z.clone());
                        table.push((key, z.clone()));
                        z
                    }
                };
                Formula::Cmp(op, Term::Var(z), Term::int(0))
            }
        },
        Formula::Not(a) => Formula::Not(r(a)?),
        Formula::And(a, b) => Formula::And(r(a)?, r(b)?),
        Formula::Or(a, b) => Formula::Or(r(a)?, r(b)?),
        Formula::Imply(a, b) => Formula::Imply(r(a)?, r(b)?),
        Formula::Equiv(a, b) => Formula::Equiv(r(a)?, r(b)?),
        _ => return None,
    })
}

/// From a proof of the [`abstraction`] conclude the sequent. Sound because the original is the
/// instance of the abstraction with each `z` replaced by the value of the difference it stands
/// for: `l ~ r` holds iff `l - r ~ 0` iff (after scaling by the leading coefficient, flipping for a
/// negative one) the canonical form compares to 0 as the abstract atom says.
pub fn close_by_abstraction(c: &Sequent, p: &Provable) -> Result<Provable, KernelError> {
    let Some(a) = abstraction(c) else {
        return shape("abstract", "quantified or non-arithmetic");
    };
    need("abstract", p, &a.ante, &a.succ)?;
    ok(c)
}

/// `Γ ⊢ φ` when its [`abstraction`] is valid by sign classes ([`signs::decide`]): the conclusion
/// of [`close_by_abstraction`], with the abstraction decided here instead of by an oracle. Sound
/// for the same reason as that rule, plus: each abstract atom `z ~ 0` depends only on the sign
/// class of `z`, the variables are independent, and every class is inhabited, so truth under
/// every assignment of classes is validity over the reals.
pub fn close_by_signs(c: &Sequent) -> Result<Provable, KernelError> {
    let Some(a) = abstraction(c) else {
        return shape("signs", "quantified or non-arithmetic");
    };
    match signs::decide(&a) {
        SignVerdict::Valid => ok(c),
        SignVerdict::Invalid => shape("signs", "the abstraction is not valid"),
        SignVerdict::Undecided => shape("signs", "the abstraction is too large to decide here"),
    }
}

/// What [`signs::decide`] says about the sequent's [`abstraction`] (for the proof search: an
/// invalid abstraction need not be sent to an oracle).
pub fn abstraction_verdict(c: &Sequent) -> SignVerdict {
    match abstraction(c) {
        Some(a) => signs::decide(&a),
        None => SignVerdict::Undecided,
    }
}

/// Clearing denominators: given proofs `Γ ⊢ q > 0` / `Γ ⊢ q < 0` of signs of divisors, from the
/// cleared sequent (see [`crate::clear`]) conclude `Γ ⊢ φ`. In every state satisfying `Γ` the
/// certified signs hold, so each rewritten atom is equivalent to the original one there.
pub fn clear_div(c: &Sequent, facts: &[Provable], p: &Provable) -> Result<Provable, KernelError> {
    let mut signs = Vec::new();
    for f in facts {
        if !f.conclusion.ante.iter().all(|a| c.ante.contains(a)) {
            return shape("clearDiv", "a sign fact has a different context");
        }
        let (q, s) = match &f.conclusion.succ {
            Formula::Cmp(CmpOp::Gt, q, z) | Formula::Cmp(CmpOp::Lt, z, q) if is_zero(z) => {
                (q, Sign::Positive)
            }
            Formula::Cmp(CmpOp::Lt, q, z) | Formula::Cmp(CmpOp::Gt, z, q) if is_zero(z) => {
                (q, Sign::Negative)
            }
            _ => return shape("clearDiv", "a sign fact is not q > 0 or q < 0"),
        };
        let Ok(poly) = Poly::from_term(q) else {
            return shape("clearDiv", "sign fact not polynomial");
        };
        signs.push((poly, s));
    }
    if !c.ante.iter().all(syntax::is_first_order) || !syntax::is_first_order(&c.succ) {
        return shape("clearDiv", "not first-order");
    }
    let allowed: Vec<Formula> = c
        .ante
        .iter()
        .map(|f| clear::clear_formula(f, &signs))
        .collect();
    let succ = clear::clear_formula(&c.succ, &signs);
    need("clearDiv", p, &allowed, &succ)?;
    ok(c)
}

fn is_zero(t: &Term) -> bool {
    Poly::from_term(t)
        .ok()
        .and_then(|p| p.as_constant())
        .is_some_and(|c| num_traits::Zero::is_zero(&c))
}

/// The outcome of an arithmetic query to one oracle (for statistics and failure reports).
#[derive(Clone, Debug)]
pub struct OracleAnswer {
    pub oracle: String,
    pub verdict: Validity,
}

/// Closes a first-order sequent. The first oracle (the in-process Z3) decides; when it says valid,
/// every further oracle (cross-check mode: second solver processes) is asked too, and a
/// "not valid" from any of them rejects the goal as a disagreement. A second oracle that cannot
/// decide does not block the goal (the second solvers are incomplete for nonlinear arithmetic;
/// the cross-check records these answers). Without further oracles the verdict is the first
/// oracle's alone.
pub fn close_arith(
    c: &Sequent,
    oracles: &[(&str, &(dyn ArithOracle + Sync))],
    opts: &QueryOptions,
) -> Result<Provable, KernelError> {
    close_arith_within(c, oracles, opts, None)
}

/// [`close_arith`] with a deterministic work limit for the first oracle (second opinions use
/// their own limits). A limit can only make the answer "undecided", never "valid".
pub fn close_arith_within(
    c: &Sequent,
    oracles: &[(&str, &(dyn ArithOracle + Sync))],
    opts: &QueryOptions,
    effort: Option<Effort>,
) -> Result<Provable, KernelError> {
    if !c.ante.iter().all(syntax::is_first_order) || !syntax::is_first_order(&c.succ) {
        return shape("QE", "not first-order real arithmetic");
    }
    let Some(((primary_name, primary), others)) = oracles.split_first() else {
        return shape("QE", "no oracle");
    };
    let goal = c.as_formula();
    let ask = |name: &str, o: &(dyn ArithOracle + Sync), effort: Option<Effort>| {
        o.valid_within(&goal, opts, effort)
            .map_err(|e| KernelError::Solver(format!("{name}: {e}")))
    };
    match ask(primary_name, *primary, effort)? {
        Validity::Valid => {}
        v @ Validity::Invalid(_) => return Err(KernelError::NotValid(Box::new(v))),
        Validity::Unknown(r) => return Err(KernelError::Unknown(format!("{primary_name}: {r}"))),
    }
    for (name, o) in others {
        if let Validity::Invalid(_) = ask(name, *o, None)? {
            return Err(KernelError::Disagree(format!(
                "{primary_name}: valid, {name}: not valid"
            )));
        }
    }
    ok(c)
}

// ---------------------------------------------------------------- hybrid programs

fn box_parts(c: &Sequent) -> Option<(&Program, &Formula)> {
    match &c.succ {
        Formula::Box(a, p) => Some((a, p)),
        _ => None,
    }
}

/// `Γ ⊢ [a](P ∧ Q)` from `Γ ⊢ [a]P` and `Γ ⊢ [a]Q` (the box distributes over ∧).
pub fn box_and(c: &Sequent, pa: &Provable, pb: &Provable) -> Result<Provable, KernelError> {
    let Some((a, Formula::And(p, q))) = box_parts(c) else {
        return shape("[]∧", "not [a](P∧Q)");
    };
    need(
        "[]∧",
        pa,
        &c.ante,
        &Formula::Box(Box::new(a.clone()), p.clone()),
    )?;
    need(
        "[]∧",
        pb,
        &c.ante,
        &Formula::Box(Box::new(a.clone()), q.clone()),
    )?;
    ok(c)
}

/// `[x:=e]` by substitution: `Γ ⊢ [x:=e]P` from `Γ ⊢ P[x:=e]` (P first-order, admissible).
pub fn box_assign(c: &Sequent, p: &Provable) -> Result<Provable, KernelError> {
    let Some((Program::Assign(x, e), post)) = box_parts(c) else {
        return shape("[:=]", "not [x:=e]P");
    };
    let Some(inst) = syntax::subst1(post, x, e) else {
        return shape("[:=]", "substitution not admissible");
    };
    need("[:=]", p, &c.ante, &inst)?;
    ok(c)
}

/// Renames the free occurrences of `x` in the (first-order) context to `x0`; formulas that do not
/// mention `x` at all are kept as they are, whatever they contain.
fn rename_context(ante: &[Formula], x: &str, x0: &str) -> Option<Vec<Formula>> {
    ante.iter()
        .map(|f| {
            let mut n = Names::new();
            syntax::formula_names(f, &mut n);
            if !n.contains(x) {
                Some(f.clone())
            } else {
                syntax::subst1(f, x, &Term::Var(x0.to_string()))
            }
        })
        .collect()
}

/// `[x:=e]` by an equation (KeYmaera X's "[:=] assign equality" with the old value renamed):
/// `Γ ⊢ [x:=e]P` from `Γ[x:=x0], x = e[x:=x0] ⊢ P` for a name `x0` occurring nowhere in the
/// conclusion. The state after the assignment, extended by `x0` = the old value of `x`, satisfies
/// the premise's antecedent; `P` does not mention `x0`, so it holds after the assignment.
pub fn box_assign_eq(c: &Sequent, x0: &str, p: &Provable) -> Result<Provable, KernelError> {
    let Some((Program::Assign(x, e), post)) = box_parts(c) else {
        return shape("[:=]=", "not [x:=e]P");
    };
    if c.names().contains(x0) {
        return shape("[:=]=", format!("{x0} is not fresh"));
    }
    let Some(mut allowed) = rename_context(&c.ante, x, x0) else {
        return shape("[:=]=", "context cannot be renamed");
    };
    let old = BTreeMap::from([(x.clone(), Term::Var(x0.to_string()))]);
    allowed.push(Formula::Cmp(
        CmpOp::Eq,
        Term::Var(x.clone()),
        syntax::subst_term(e, &old),
    ));
    need("[:=]=", p, &allowed, post)?;
    ok(c)
}

/// `[x:=*]`: `Γ ⊢ [x:=*]P` from `Γ[x:=x0] ⊢ P`, `x0` fresh (P must hold for every new value of x).
pub fn box_havoc(c: &Sequent, x0: &str, p: &Provable) -> Result<Provable, KernelError> {
    let Some((Program::AssignAny(x), post)) = box_parts(c) else {
        return shape("[:*]", "not [x:=*]P");
    };
    if c.names().contains(x0) {
        return shape("[:*]", format!("{x0} is not fresh"));
    }
    let Some(allowed) = rename_context(&c.ante, x, x0) else {
        return shape("[:*]", "context cannot be renamed");
    };
    need("[:*]", p, &allowed, post)?;
    ok(c)
}

/// `[?Q]P` from `Γ, Q ⊢ P`.
pub fn box_test(c: &Sequent, p: &Provable) -> Result<Provable, KernelError> {
    let Some((Program::Test(q), post)) = box_parts(c) else {
        return shape("[?]", "not [?Q]P");
    };
    need("[?]", p, &with(&c.ante, [q.clone()]), post)?;
    ok(c)
}

/// `[a ++ b]P` from `[a]P` and `[b]P`.
pub fn box_choice(c: &Sequent, pa: &Provable, pb: &Provable) -> Result<Provable, KernelError> {
    let Some((Program::Choice(a, b), post)) = box_parts(c) else {
        return shape("[++]", "not [a++b]P");
    };
    need(
        "[++]",
        pa,
        &c.ante,
        &Formula::Box(a.clone(), Box::new(post.clone())),
    )?;
    need(
        "[++]",
        pb,
        &c.ante,
        &Formula::Box(b.clone(), Box::new(post.clone())),
    )?;
    ok(c)
}

/// `[a;b]P` from `[a][b]P`.
pub fn box_seq(c: &Sequent, p: &Provable) -> Result<Provable, KernelError> {
    let Some((Program::Seq(a, b), post)) = box_parts(c) else {
        return shape("[;]", "not [a;b]P");
    };
    let inner = Formula::Box(
        a.clone(),
        Box::new(Formula::Box(b.clone(), Box::new(post.clone()))),
    );
    need("[;]", p, &c.ante, &inner)?;
    ok(c)
}

/// Monotonicity with an intermediate condition: `Γ ⊢ [a1;a2]P` from `Γ ⊢ [a1]C` and
/// `Γc, C ⊢ [a2]P`, where the sequence is split after its first `k` parts (`;` is associative)
/// and `Γc` are the facts `a1` cannot change. After any run of `a1`, `C` and `Γc` hold, so every
/// run of `a2` from there ends in `P`.
pub fn box_seq_cut(
    c: &Sequent,
    k: usize,
    mid: &Formula,
    p1: &Provable,
    p2: &Provable,
) -> Result<Provable, KernelError> {
    let Some((prog @ Program::Seq(..), post)) = box_parts(c) else {
        return shape("[;]cut", "not [a;b]P");
    };
    let parts = syntax::flatten_seq(prog);
    if k == 0 || k >= parts.len() {
        return shape("[;]cut", "split point out of range");
    }
    let a1 = syntax::seq_of(&parts[..k]).expect("non-empty");
    let a2 = syntax::seq_of(&parts[k..]).expect("non-empty");
    let Some(gc) = constant_context(&c.ante, &a1) else {
        return shape("[;]cut", "unexpanded constant");
    };
    need(
        "[;]cut",
        p1,
        &c.ante,
        &Formula::Box(Box::new(a1), Box::new(mid.clone())),
    )?;
    need(
        "[;]cut",
        p2,
        &with(&gc, [mid.clone()]),
        &Formula::Box(Box::new(a2), Box::new(post.clone())),
    )?;
    ok(c)
}

/// `[if (Q) a else b]P` from `Γ, Q ⊢ [a]P` and `Γ, ¬Q ⊢ [b]P` (`Γ, ¬Q ⊢ P` without `else`).
pub fn box_if(c: &Sequent, pa: &Provable, pb: &Provable) -> Result<Provable, KernelError> {
    let Some((Program::If(q, a, b), post)) = box_parts(c) else {
        return shape("[if]", "not [if..]P");
    };
    need(
        "[if]",
        pa,
        &with(&c.ante, [q.clone()]),
        &Formula::Box(a.clone(), Box::new(post.clone())),
    )?;
    let else_goal = match b {
        Some(b) => Formula::Box(b.clone(), Box::new(post.clone())),
        None => post.clone(),
    };
    need(
        "[if]",
        pb,
        &with(&c.ante, [Formula::Not(Box::new(q.clone()))]),
        &else_goal,
    )?;
    ok(c)
}

/// The context facts a program cannot change: those whose (over-approximated) free variables
/// avoid the program's bound variables.
pub fn constant_context(ante: &[Formula], a: &Program) -> Option<Vec<Formula>> {
    let bv = syntax::bound_vars(a)?;
    Some(
        ante.iter()
            .filter(|f| syntax::free_vars(f).is_disjoint(&bv))
            .cloned()
            .collect(),
    )
}

/// Loop induction (KeYmaera X's `loop(J)`): `Γ ⊢ [a*]P` from `Γ ⊢ J` (init), `J, Γc ⊢ [a]J`
/// (step) and `J, Γc ⊢ P` (use), where `Γc` are the facts of `Γ` that `a` cannot change.
pub fn loop_inv(
    c: &Sequent,
    j: &Formula,
    init: &Provable,
    step: &Provable,
    use_: &Provable,
) -> Result<Provable, KernelError> {
    let Some((Program::Loop(a, _), post)) = box_parts(c) else {
        return shape("loop", "not [a*]P");
    };
    let Some(gc) = constant_context(&c.ante, a) else {
        return shape("loop", "unexpanded program constant");
    };
    let inner = with(&gc, [j.clone()]);
    need("loop init", init, &c.ante, j)?;
    need(
        "loop step",
        step,
        &inner,
        &Formula::Box(a.clone(), Box::new(j.clone())),
    )?;
    need("loop use", use_, &inner, post)?;
    ok(c)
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
    let Some((Program::Ode(ode), post)) = box_parts(c) else {
        return shape("solve", "not [ODE]P");
    };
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
    let Some((prog @ Program::Ode(ode), post)) = box_parts(c) else {
        return shape("dW", "not [ODE]P");
    };
    let gc = constant_context(&c.ante, prog).unwrap_or_default();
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
    let Some((Program::Ode(ode), post)) = box_parts(c) else {
        return shape("dC", "not [ODE]P");
    };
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

/// The Lie derivative of a polynomial along the ODE.
fn lie(p: &Poly, ode: &OdeSystem) -> Result<Poly, String> {
    let mut acc = Poly::zero();
    for (x, e) in &ode.equations {
        let pe = Poly::from_term(e).map_err(|err| format!("{err}"))?;
        acc = acc + &ode::derivative(p, &logic::poly::Symbol::Var(x.clone())) * &pe;
    }
    Ok(acc)
}

/// The premise of a differential invariant for the atom `l ~ r` (`~` among ≥, >, ≤, <, =):
/// the derivative condition `Q ⊢ (l - r)' ~' 0` where `~'` is `≥` for ≥/>, `≤` for ≤/<, `=` for =.
pub fn ode_dinv_condition(ode: &OdeSystem, post: &Formula) -> Result<Formula, String> {
    let Formula::Cmp(op, l, r) = post else {
        return Err("a differential invariant must be an atom".into());
    };
    let p = Poly::from_term(l).map_err(|e| format!("{e}"))?
        - Poly::from_term(r).map_err(|e| format!("{e}"))?;
    let d = lie(&p, ode)?;
    let op2 = match op {
        CmpOp::Ge | CmpOp::Gt => CmpOp::Ge,
        CmpOp::Le | CmpOp::Lt => CmpOp::Le,
        CmpOp::Eq => CmpOp::Eq,
        CmpOp::Ne => return Err("≠ is not supported by dI".into()),
    };
    Ok(Formula::Cmp(op2, d.to_term(), Term::int(0)))
}

/// Differential invariant: `Γ ⊢ [{x'=e & Q}] l~r` from `Γ ⊢ l~r` and `Γc, Q ⊢ (l-r)' ~' 0`
/// (Γc: facts the ODE cannot change; the derivative is the Lie derivative, with `x'` replaced by
/// `e`). For `>`/`<` the non-strict derivative condition suffices: a function that starts
/// positive and never decreases stays positive.
pub fn ode_dinv(c: &Sequent, pinit: &Provable, pderiv: &Provable) -> Result<Provable, KernelError> {
    let Some((prog @ Program::Ode(ode), post)) = box_parts(c) else {
        return shape("dI", "not [ODE]P");
    };
    let cond =
        ode_dinv_condition(ode, post).map_err(|w| KernelError::Shape { rule: "dI", why: w })?;
    let gc = constant_context(&c.ante, prog).unwrap_or_default();
    let q = ode.domain.clone().unwrap_or(Formula::True);
    need("dI init", pinit, &c.ante, post)?;
    need("dI step", pderiv, &with(&gc, [q]), &cond)?;
    ok(c)
}

mod refine;
pub use refine::*;
mod signs;
pub use signs::SignVerdict;
