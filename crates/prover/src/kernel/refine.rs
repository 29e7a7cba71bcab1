//! Refinement rules (differential refinement logic, `a <= b`: every run of `a` is a run of `b`).
//!
//! Discrete loop-free programs are compared through their symbolic paths: each path is a list of
//! guards and a final symbolic state over fresh names for the nondeterministic choices. `a <= b`
//! holds in a state iff for every path of `a` and every choice satisfying its guards there is a
//! path of `b` and a choice satisfying its guards with the same final values of every variable.
//! Loops and sequences are handled by monotonicity rules.

use super::{need, ok, shape, KernelError, Provable, Sequent};
use crate::syntax::{self, Names};
use logic::ast::{Annotation, CmpOp, Formula, Program, Term};
use std::collections::BTreeMap;

/// One symbolic path of a discrete program.
#[derive(Clone, Debug)]
pub struct SymPath {
    pub guard: Vec<Formula>,
    pub state: BTreeMap<String, Term>,
    /// `(fresh name, program variable)` for each `x := *` on the path, in order.
    pub choices: Vec<(String, String)>,
}

struct NameGen<'a> {
    taken: &'a mut Names,
}

impl NameGen<'_> {
    fn fresh(&mut self, base: &str) -> String {
        let n = syntax::fresh_name(&format!("{base}_c"), self.taken);
        self.taken.insert(n.clone());
        n
    }
}

fn value(state: &BTreeMap<String, Term>, x: &str) -> Term {
    state
        .get(x)
        .cloned()
        .unwrap_or_else(|| Term::Var(x.to_string()))
}

fn exec(p: &Program, paths: Vec<SymPath>, gen: &mut NameGen) -> Result<Vec<SymPath>, String> {
    let mut out = Vec::new();
    match p {
        Program::Assign(x, e) => {
            for mut path in paths {
                let v = syntax::subst_term(e, &path.state);
                path.state.insert(x.clone(), v);
                out.push(path);
            }
        }
        Program::AssignAny(x) => {
            for mut path in paths {
                let n = gen.fresh(x);
                path.state.insert(x.clone(), Term::Var(n.clone()));
                path.choices.push((n, x.clone()));
                out.push(path);
            }
        }
        Program::Test(q) => {
            for mut path in paths {
                let g = syntax::subst_formula(q, &path.state).ok_or("a test is not first-order")?;
                path.guard.push(g);
                out.push(path);
            }
        }
        Program::Choice(a, b) => {
            out = exec(a, paths.clone(), gen)?;
            out.extend(exec(b, paths, gen)?);
        }
        Program::Seq(a, b) => {
            let mid = exec(a, paths, gen)?;
            out = exec(b, mid, gen)?;
        }
        Program::If(q, a, b) => {
            let mut yes = Vec::new();
            let mut no = Vec::new();
            for path in paths {
                let g = syntax::subst_formula(q, &path.state)
                    .ok_or("an if condition is not first-order")?;
                let mut p1 = path.clone();
                p1.guard.push(g.clone());
                yes.push(p1);
                let mut p2 = path;
                p2.guard.push(Formula::Not(Box::new(g)));
                no.push(p2);
            }
            out = exec(a, yes, gen)?;
            match b {
                Some(b) => out.extend(exec(b, no, gen)?),
                None => out.extend(no),
            }
        }
        Program::Ode(_) | Program::Loop(..) | Program::Const(_) => {
            return Err("not a discrete loop-free program".into());
        }
    }
    Ok(out)
}

/// The symbolic paths of a discrete loop-free program, with choice names fresh in `taken`.
pub fn symbolic_paths(p: &Program, taken: &mut Names) -> Result<Vec<SymPath>, String> {
    let start = SymPath {
        guard: Vec::new(),
        state: BTreeMap::new(),
        choices: Vec::new(),
    };
    exec(p, vec![start], &mut NameGen { taken })
}

/// The verification condition of `a <= b` (both discrete and loop-free), with the paths used.
#[derive(Clone, Debug)]
pub struct RefinementVc {
    pub vc: Formula,
    pub left: Vec<SymPath>,
    pub right: Vec<SymPath>,
    /// The existentially quantified choice names of the right program, in binder order.
    pub right_choices: Vec<(String, String)>,
}

pub fn discrete_refinement_vc(c: &Sequent) -> Result<RefinementVc, KernelError> {
    let Formula::Refines(a, b) = &c.succ else {
        return shape("refine", "not a <= b");
    };
    let mut taken = c.names();
    let left = symbolic_paths(a, &mut taken).map_err(|w| KernelError::Shape {
        rule: "refine",
        why: w,
    })?;
    let right = symbolic_paths(b, &mut taken).map_err(|w| KernelError::Shape {
        rule: "refine",
        why: w,
    })?;
    // `symbolic_paths` refuses program constants, so both sets are finite here.
    let mut bv = syntax::bound_vars(a);
    bv.union_with(&syntax::bound_vars(b));
    if bv.top {
        return shape("refine", "unexpanded program constant");
    }
    let vars = bv.names;
    let mut right_choices: Vec<(String, String)> = Vec::new();
    for q in &right {
        for ch in &q.choices {
            if !right_choices.contains(ch) {
                right_choices.push(ch.clone());
            }
        }
    }
    let mut conjuncts = Vec::new();
    for p in &left {
        let disjuncts = right.iter().map(|q| {
            let mut parts = q.guard.clone();
            for v in &vars {
                parts.push(Formula::Cmp(
                    CmpOp::Eq,
                    value(&p.state, v),
                    value(&q.state, v),
                ));
            }
            syntax::conj(parts)
        });
        let mut inner = syntax::disj(disjuncts);
        if !right_choices.is_empty() {
            inner = Formula::Exists(
                right_choices.iter().map(|(n, _)| n.clone()).collect(),
                Box::new(inner),
            );
        }
        let mut f = Formula::Imply(
            Box::new(syntax::conj(p.guard.iter().cloned())),
            Box::new(inner),
        );
        if !p.choices.is_empty() {
            f = Formula::Forall(
                p.choices.iter().map(|(n, _)| n.clone()).collect(),
                Box::new(f),
            );
        }
        conjuncts.push(f);
    }
    Ok(RefinementVc {
        vc: syntax::conj(conjuncts),
        left,
        right,
        right_choices,
    })
}

/// Discrete refinement: `Γ ⊢ a <= b` from `Γ ⊢ VC(a, b)` (see [`discrete_refinement_vc`]).
pub fn refine_discrete(c: &Sequent, p: &Provable) -> Result<Provable, KernelError> {
    let vc = discrete_refinement_vc(c)?;
    need("refine", p, &c.ante, &vc.vc)?;
    ok(c)
}

/// Programs equal up to annotations (which carry no semantics).
fn erase(p: &Program) -> Program {
    match p {
        Program::Ode(o) => Program::Ode(syntax::strip_ode(o)),
        Program::Loop(a, _) => Program::Loop(Box::new(erase(a)), Vec::<Annotation>::new()),
        Program::Choice(a, b) => Program::Choice(Box::new(erase(a)), Box::new(erase(b))),
        Program::Seq(a, b) => Program::Seq(Box::new(erase(a)), Box::new(erase(b))),
        Program::If(q, a, b) => Program::If(
            q.clone(),
            Box::new(erase(a)),
            b.as_ref().map(|b| Box::new(erase(b))),
        ),
        other => other.clone(),
    }
}

/// Sequences compared as flat lists (`;` is associative), annotations ignored.
fn same_program(a: &Program, b: &Program) -> bool {
    let fa: Vec<Program> = syntax::flatten_seq(&erase(a)).iter().map(erase).collect();
    let fb: Vec<Program> = syntax::flatten_seq(&erase(b)).iter().map(erase).collect();
    fa == fb
}

/// Reflexivity: `Γ ⊢ a <= a`.
pub fn refine_refl(c: &Sequent) -> Result<Provable, KernelError> {
    let Formula::Refines(a, b) = &c.succ else {
        return shape("refl", "not a <= b");
    };
    if same_program(a, b) {
        ok(c)
    } else {
        shape("refl", "programs differ")
    }
}

/// Transitivity: `Γ ⊢ a <= c` from `Γ ⊢ a <= b` and `Γ ⊢ b <= c`.
pub fn refine_trans(
    c: &Sequent,
    mid: &Program,
    p1: &Provable,
    p2: &Provable,
) -> Result<Provable, KernelError> {
    let Formula::Refines(a, cc) = &c.succ else {
        return shape("trans", "not a <= b");
    };
    need(
        "trans",
        p1,
        &c.ante,
        &Formula::Refines(a.clone(), Box::new(mid.clone())),
    )?;
    need(
        "trans",
        p2,
        &c.ante,
        &Formula::Refines(Box::new(mid.clone()), cc.clone()),
    )?;
    ok(c)
}

/// Sequential monotonicity: split both (flattened) sequences after `kl` resp. `kr` parts;
/// `Γ ⊢ a1;a2 <= b1;b2` from `Γ ⊢ a1 <= b1` and `Γc ⊢ a2 <= b2`, where `Γc` are the facts `a1`
/// cannot change (they hold in every intermediate state).
pub fn refine_seq(
    c: &Sequent,
    kl: usize,
    kr: usize,
    p1: &Provable,
    p2: &Provable,
) -> Result<Provable, KernelError> {
    let Formula::Refines(a, b) = &c.succ else {
        return shape("seq", "not a <= b");
    };
    let fa = syntax::flatten_seq(a);
    let fb = syntax::flatten_seq(b);
    if kl == 0 || kr == 0 || kl >= fa.len() || kr >= fb.len() {
        return shape("seq", "split point out of range");
    }
    let (a1, a2) = (
        syntax::seq_of(&fa[..kl]).unwrap(),
        syntax::seq_of(&fa[kl..]).unwrap(),
    );
    let (b1, b2) = (
        syntax::seq_of(&fb[..kr]).unwrap(),
        syntax::seq_of(&fb[kr..]).unwrap(),
    );
    let gc = super::constant_context(&c.ante, &a1);
    need(
        "seq",
        p1,
        &c.ante,
        &Formula::Refines(Box::new(a1), Box::new(b1)),
    )?;
    need(
        "seq",
        p2,
        &gc,
        &Formula::Refines(Box::new(a2), Box::new(b2)),
    )?;
    ok(c)
}

/// Loop monotonicity: `Γ ⊢ a* <= b*` from `Γc ⊢ a <= b` (Γc: facts `a` cannot change, which hold
/// before every iteration of a run of `a*`).
pub fn refine_loop(c: &Sequent, p: &Provable) -> Result<Provable, KernelError> {
    let Formula::Refines(la, lb) = &c.succ else {
        return shape("loop<=", "not a <= b");
    };
    let (Program::Loop(a, _), Program::Loop(b, _)) = (&**la, &**lb) else {
        return shape("loop<=", "not a* <= b*");
    };
    let gc = super::constant_context(&c.ante, a);
    need("loop<=", p, &gc, &Formula::Refines(a.clone(), b.clone()))?;
    ok(c)
}

/// Hoisting havocs out of a loop: `Γ ⊢ {Y; b}* <= Y; b*` where `Y` is a sequence of `y := *` of
/// distinct variables none of which occurs in `b`. A run of `{Y; b}*` ends with the values of `y`
/// chosen last (or the old ones after zero iterations) and `b` never reads or writes them, so
/// choosing those values first and then running `b*` gives the same final state.
pub fn refine_hoist(c: &Sequent) -> Result<Provable, KernelError> {
    let Formula::Refines(l, r) = &c.succ else {
        return shape("hoist", "not a <= b");
    };
    let Program::Loop(body, _) = &**l else {
        return shape("hoist", "left is not a loop");
    };
    let fl = syntax::flatten_seq(body);
    let fr = syntax::flatten_seq(r);
    let k = fr.len().saturating_sub(1);
    if k == 0
        || k >= fl.len()
        || fl[..k] != fr[..k]
        || !fr[..k].iter().all(|p| matches!(p, Program::AssignAny(_)))
    {
        return shape("hoist", "not {Y; b}* <= Y; b*");
    }
    let ys: Vec<&String> = fl[..k]
        .iter()
        .map(|p| match p {
            Program::AssignAny(y) => y,
            _ => unreachable!(),
        })
        .collect();
    let mut distinct = ys.clone();
    distinct.sort();
    distinct.dedup();
    if distinct.len() != ys.len() {
        return shape("hoist", "repeated havoc");
    }
    let b = syntax::seq_of(&fl[k..]).unwrap();
    let Program::Loop(rb, _) = &fr[k] else {
        return shape("hoist", "right does not end in a loop");
    };
    if !same_program(&b, rb) {
        return shape("hoist", "loop bodies differ");
    }
    // `b` neither reads nor writes any `y` (a program constant or predicational in `b` reads
    // and writes everything; the names check also keeps `y` out of its binders and annotations).
    let mut touched = logic::symbols::program_free_vars(&b);
    touched.union_with(&syntax::bound_vars(&b));
    let names = syntax::program_names(&b);
    if ys.iter().any(|y| touched.contains(y) || names.contains(*y)) {
        return shape("hoist", "a hoisted variable occurs in the loop body");
    }
    ok(c)
}

/// Formulas equal up to program annotations (`@invariant` hints carry no semantics).
pub fn erase_formula(f: &Formula) -> Formula {
    let e = |g: &Formula| Box::new(erase_formula(g));
    match f {
        Formula::Not(a) => Formula::Not(e(a)),
        Formula::And(a, b) => Formula::And(e(a), e(b)),
        Formula::Or(a, b) => Formula::Or(e(a), e(b)),
        Formula::Imply(a, b) => Formula::Imply(e(a), e(b)),
        Formula::Equiv(a, b) => Formula::Equiv(e(a), e(b)),
        Formula::Forall(v, a) => Formula::Forall(v.clone(), e(a)),
        Formula::Exists(v, a) => Formula::Exists(v.clone(), e(a)),
        Formula::Box(a, p) => Formula::Box(Box::new(erase(a)), e(p)),
        Formula::Diamond(a, p) => Formula::Diamond(Box::new(erase(a)), e(p)),
        Formula::Refines(a, b) => Formula::Refines(Box::new(erase(a)), Box::new(erase(b))),
        Formula::ProgEq(a, b) => Formula::ProgEq(Box::new(erase(a)), Box::new(erase(b))),
        Formula::Differential(a) => Formula::Differential(e(a)),
        other => other.clone(),
    }
}

/// Safety transfers along refinement (the paper's route from Lemma 4 to the NN theorem):
/// `Γ ⊢ [a]P` from `Γ1 ⊢ a' <= b` and `Γ2 ⊢ [b']P`, where `Γ1, Γ2 ⊆ Γ` and `a`/`a'` and `b`/`b'`
/// are the same programs up to annotations and associativity of `;`.
///
/// Soundness: in a state ω satisfying Γ, every run of `a` from ω is a run of `b` (first premise),
/// and every run of `b` from ω ends in a state satisfying P (second premise), so every run of `a`
/// ends in P. Annotations do not change runs, and flattening `;` does not either.
pub fn box_refine(c: &Sequent, pr: &Provable, pb: &Provable) -> Result<Provable, KernelError> {
    let Formula::Box(a, post) = &c.succ else {
        return shape("[]<=", "not [a]P");
    };
    let Formula::Refines(a1, b1) = &pr.conclusion().succ else {
        return shape("[]<=", "the first premise is not a refinement");
    };
    let Formula::Box(b2, post2) = &pb.conclusion().succ else {
        return shape("[]<=", "the second premise is not [b]P");
    };
    if !same_program(a, a1) {
        return shape("[]<=", "the refinement is about another program");
    }
    if !same_program(b1, b2) {
        return shape("[]<=", "the safety premise is about another program");
    }
    if erase_formula(post) != erase_formula(post2) {
        return shape("[]<=", "the safety premise has another postcondition");
    }
    let within = |p: &Provable| p.conclusion().ante.iter().all(|f| c.ante.contains(f));
    if !within(pr) || !within(pb) {
        return shape("[]<=", "a premise has antecedents the goal lacks");
    }
    ok(c)
}
