//! Arithmetic rules: the oracle rule (the only place an arithmetic "valid" enters a proof), the
//! Boolean-linear abstraction (decided by an oracle or by sign classes), and clearing
//! denominators with certified signs.

use super::{need, ok, shape, signs, KernelError, Provable, Sequent, SignVerdict};
use crate::clear::{self, Sign};
use crate::syntax;
use logic::ast::{CmpOp, Formula, Term};
use logic::poly::Poly;
use logic::symbols::FreshNames;
use smt::{ArithOracle, Effort, QueryOptions, Validity};
use std::collections::HashMap;

/// The Boolean-linear abstraction of a quantifier-free sequent: every atom `l ~ r` becomes
/// `z ~' 0` for a fresh variable `z` standing for the canonical form of `l - r` (expanded
/// polynomial with leading coefficient 1, the comparison flipped when the sign was changed; the
/// plain difference when it has divisions). Equal canonical forms share one variable.
pub fn abstraction(c: &Sequent) -> Option<Sequent> {
    // Names are handed out in order of first occurrence, so the abstraction is a function of
    // the sequent (the tactic and this rule compute the same one); the hash map only finds
    // repeated atoms.
    let mut names = FreshNames::avoiding(c.names());
    let mut table: HashMap<Term, String> = HashMap::new();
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
        return Err(op.holds_against_zero(&c));
    }
    let lead = p
        .terms()
        .next()
        .map(|(_, c)| c.clone())
        .expect("non-constant");
    use num_traits::Signed;
    let op = if lead.is_negative() { op.flipped() } else { op };
    // Dividing by the leading coefficient: by a positive number after the sign flip above.
    Ok((op, p.scale(&lead.recip()).to_term()))
}

fn abstract_formula(
    f: &Formula,
    names: &mut FreshNames,
    table: &mut HashMap<Term, String>,
) -> Option<Formula> {
    let mut r = |a: &Formula| abstract_formula(a, names, table).map(Box::new);
    Some(match f {
        Formula::True | Formula::False => f.clone(),
        Formula::Cmp(op, l, rt) => match canonical_atom(*op, l, rt) {
            Err(true) => Formula::True,
            Err(false) => Formula::False,
            Ok((op, key)) => {
                let z = table
                    .entry(key)
                    .or_insert_with(|| names.name("atom"))
                    .clone();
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
///
/// `effort` is a deterministic work limit for the first oracle (second opinions use their own
/// limits); a limit can only make the answer "undecided", never "valid".
pub fn close_arith(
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
