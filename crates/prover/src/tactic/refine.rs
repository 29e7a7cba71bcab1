//! Refinement goals `Γ ⊢ a <= b` (every run of `a` is a run of `b`), and box goals proved through
//! a stored refinement. Every step goes through the kernel.
//!
//! Strategy: reflexivity; loops by monotonicity (after hoisting leading havocs of the right side
//! out of its loop); sequences by stripping common prefixes/suffixes; the discrete remainder by
//! its path verification condition, where each nondeterministic choice of the right program is
//! witnessed by the final value its variable has on the left path.
//!
//! Not for: storing or looking up lemmas ([`super::lemmas`]), or the box goal `[b]P` that a
//! refinement reduces to (the dispatcher proves it).

use super::failure::Failure;
use super::lemmas::LemmaStore;
use super::path::{push, Path};
use super::search::{with, Prover};
use crate::kernel::{self, Provable, Sequent};
use crate::syntax;
use logic::ast::{Annotation, Formula, Program, Term};
use std::collections::BTreeMap;
use std::sync::atomic::Ordering;

pub(super) fn prove_refinement(
    pr: &Prover,
    goal: &Sequent,
    path: &Path,
) -> Result<Provable, Failure> {
    let Formula::Refines(a, b) = &goal.succ else {
        unreachable!()
    };
    if let Ok(p) = kernel::refine_refl(goal) {
        return Ok(p);
    }
    // Loops.
    if let (Program::Loop(ab, _), Program::Loop(bb, _)) = (&**a, &**b) {
        return loop_monotonicity(pr, goal, (ab, bb), path);
    }
    let fb = syntax::flatten_seq(b);
    if let (Program::Loop(_, anns), Some(Program::Loop(bb, _))) = (&**a, fb.last()) {
        let k_h = fb.len() - 1;
        if k_h > 0 && fb[..k_h].iter().all(|p| matches!(p, Program::AssignAny(_))) {
            return hoist_havocs(pr, goal, &fb[..k_h], (anns, bb), path);
        }
    }
    // Sequences: strip a common suffix or prefix.
    let fa = syntax::flatten_seq(a);
    if fa.len() > 1 && fb.len() > 1 {
        if same_program(fa.last().unwrap(), fb.last().unwrap()) {
            return strip_suffix(pr, goal, (&fa, &fb), path);
        }
        if same_program(&fa[0], &fb[0]) && !is_discrete(a) {
            return strip_prefix(pr, goal, (&fa, &fb), path);
        }
    }
    prove_discrete(pr, goal, path)
}

/// `Γ ⊢ {ab}* <= {bb}*` from `Γc(ab) ⊢ ab <= bb`.
fn loop_monotonicity(
    pr: &Prover,
    goal: &Sequent,
    (ab, bb): (&Program, &Program),
    path: &Path,
) -> Result<Provable, Failure> {
    let gc = kernel::constant_context(&goal.ante, ab);
    let inner = Sequent::new(
        gc,
        Formula::Refines(Box::new(ab.clone()), Box::new(bb.clone())),
    );
    let p = prove_refinement(pr, &inner, &push(path, "loop monotonicity".into()))?;
    pr_k(pr, path, goal, kernel::refine_loop(goal, &p))
}

/// `Γ ⊢ a <= Y; {bb}*` for a loop `a` (annotated `anns`) and the havocs `Y`: through
/// `mid = {Y; bb}*`, with `mid <= Y; {bb}*` by hoisting and `a <= mid` proved.
fn hoist_havocs(
    pr: &Prover,
    goal: &Sequent,
    havocs: &[Program],
    (anns, bb): (&[Annotation], &Program),
    path: &Path,
) -> Result<Provable, Failure> {
    let Formula::Refines(a, b) = &goal.succ else {
        unreachable!()
    };
    let mut body = havocs.to_vec();
    body.extend(syntax::flatten_seq(bb));
    let mid = Program::Loop(Box::new(syntax::seq_of(&body).unwrap()), anns.to_vec());
    let hoist = Sequent::new(
        goal.ante.clone(),
        Formula::Refines(Box::new(mid.clone()), b.clone()),
    );
    let p2 =
        kernel::refine_hoist(&hoist).map_err(|e| pr.unsupported(path, goal, &e.to_string()))?;
    let left = Sequent::new(
        goal.ante.clone(),
        Formula::Refines(a.clone(), Box::new(mid.clone())),
    );
    let p1 = prove_refinement(
        pr,
        &left,
        &push(path, "havoc hoisted out of the loop".into()),
    )?;
    pr_k(pr, path, goal, kernel::refine_trans(goal, &mid, &p1, &p2))
}

/// Are the programs the same up to annotations (reflexivity applies)?
fn same_program(x: &Program, y: &Program) -> bool {
    kernel::refine_refl(&Sequent::new(
        Vec::new(),
        Formula::Refines(Box::new(x.clone()), Box::new(y.clone())),
    ))
    .is_ok()
}

/// `Γ ⊢ a1; c <= b1; c'` (the flattened sequences `fa`, `fb`, with `c` and `c'` the same) from
/// `Γ ⊢ a1 <= b1`.
fn strip_suffix(
    pr: &Prover,
    goal: &Sequent,
    (fa, fb): (&[Program], &[Program]),
    path: &Path,
) -> Result<Provable, Failure> {
    let k = |r| pr_k(pr, path, goal, r);
    let (kl, kr) = (fa.len() - 1, fb.len() - 1);
    let a1 = syntax::seq_of(&fa[..kl]).unwrap();
    let b1 = syntax::seq_of(&fb[..kr]).unwrap();
    let p1 = prove_refinement(
        pr,
        &Sequent::new(
            goal.ante.clone(),
            Formula::Refines(Box::new(a1.clone()), Box::new(b1)),
        ),
        path,
    )?;
    let gc = kernel::constant_context(&goal.ante, &a1);
    let a2 = syntax::seq_of(&fa[kl..]).unwrap();
    let b2 = syntax::seq_of(&fb[kr..]).unwrap();
    let p2 = k(kernel::refine_refl(&Sequent::new(
        gc,
        Formula::Refines(Box::new(a2), Box::new(b2)),
    )))?;
    k(kernel::refine_seq(goal, kl, kr, &p1, &p2))
}

/// `Γ ⊢ c; a2 <= c'; b2` (the flattened sequences `fa`, `fb`, with `c` and `c'` the same) from
/// `Γc(c) ⊢ a2 <= b2`.
fn strip_prefix(
    pr: &Prover,
    goal: &Sequent,
    (fa, fb): (&[Program], &[Program]),
    path: &Path,
) -> Result<Provable, Failure> {
    let k = |r| pr_k(pr, path, goal, r);
    let p1 = k(kernel::refine_refl(&Sequent::new(
        goal.ante.clone(),
        Formula::Refines(Box::new(fa[0].clone()), Box::new(fb[0].clone())),
    )))?;
    let gc = kernel::constant_context(&goal.ante, &fa[0]);
    let a2 = syntax::seq_of(&fa[1..]).unwrap();
    let b2 = syntax::seq_of(&fb[1..]).unwrap();
    let p2 = prove_refinement(
        pr,
        &Sequent::new(gc, Formula::Refines(Box::new(a2), Box::new(b2))),
        path,
    )?;
    k(kernel::refine_seq(goal, 1, 1, &p1, &p2))
}

fn is_discrete(p: &Program) -> bool {
    match p {
        Program::Assign(..) | Program::AssignAny(_) | Program::Test(_) => true,
        Program::Choice(a, b) | Program::Seq(a, b) => is_discrete(a) && is_discrete(b),
        Program::If(_, a, b) => is_discrete(a) && b.as_ref().is_none_or(|b| is_discrete(b)),
        _ => false,
    }
}

fn pr_k(
    pr: &Prover,
    path: &Path,
    goal: &Sequent,
    r: Result<Provable, kernel::KernelError>,
) -> Result<Provable, Failure> {
    r.map_err(|e| pr.unsupported(path, goal, &e.to_string()))
}

/// The discrete path VC, with the right program's choices witnessed per left path.
fn prove_discrete(pr: &Prover, goal: &Sequent, path: &Path) -> Result<Provable, Failure> {
    let vc = kernel::discrete_refinement_vc(goal)
        .map_err(|e| pr.unsupported(path, goal, &e.to_string()))?;
    let conjuncts = split_conj(&vc.vc);
    if conjuncts.len() != vc.left.len() {
        return Err(pr.unsupported(path, goal, "unexpected VC shape"));
    }
    let items: Vec<(usize, Formula)> = conjuncts.into_iter().enumerate().collect();
    let proofs: Vec<Result<(Formula, Provable), Failure>> = {
        use rayon::prelude::*;
        items
            .par_iter()
            .map(|(i, f)| {
                let lp = &vc.left[*i];
                let cx = push(path, format!("left path {} of {}", i + 1, vc.left.len()));
                let p = prove_path(pr, &goal.ante, f, lp, &vc.right_choices, &cx)?;
                Ok((f.clone(), p))
            })
            .collect()
    };
    let mut proofs: Vec<(Formula, Provable)> = proofs.into_iter().collect::<Result<_, _>>()?;
    // Reassemble the left-nested conjunction.
    let (f0, mut acc) = proofs.remove(0);
    let mut acc_f = f0;
    for (f, p) in proofs {
        let conj = Formula::And(Box::new(acc_f.clone()), Box::new(f));
        let s = Sequent::new(goal.ante.clone(), conj.clone());
        acc = pr_k(pr, path, goal, kernel::and_r(&s, &acc, &p))?;
        acc_f = conj;
    }
    pr_k(pr, path, goal, kernel::refine_discrete(goal, &acc))
}

fn split_conj(f: &Formula) -> Vec<Formula> {
    match f {
        Formula::And(a, b) => {
            let mut v = split_conj(a);
            v.push((**b).clone());
            v
        }
        Formula::True => Vec::new(),
        other => vec![other.clone()],
    }
}

fn prove_path(
    pr: &Prover,
    ante: &[Formula],
    f: &Formula,
    lp: &kernel::SymPath,
    right_choices: &[(String, String)],
    path: &Path,
) -> Result<Provable, Failure> {
    let goal = Sequent::new(ante.to_vec(), f.clone());
    match f {
        Formula::Forall(vs, body) => {
            // Choice names are fresh (not free in the context): open the binders with their names.
            let mut p = prove_path(pr, ante, body, lp, right_choices, path)?;
            for i in (0..vs.len()).rev() {
                let s = Sequent::new(
                    ante.to_vec(),
                    Formula::Forall(vs[i..].to_vec(), body.clone()),
                );
                p = pr_k(pr, path, &goal, kernel::forall_r(&s, &vs[i], &p))?;
            }
            Ok(p)
        }
        Formula::Imply(g, inner) => {
            let prem_ante = with(ante, (**g).clone());
            let p = prove_path(pr, &prem_ante, inner, lp, right_choices, path)?;
            pr_k(pr, path, &goal, kernel::imply_r(&goal, &p))
        }
        Formula::Exists(vs, body) => {
            let witnesses: Vec<Term> = vs
                .iter()
                .map(|n| {
                    let var = right_choices
                        .iter()
                        .find(|(c, _)| c == n)
                        .map(|(_, v)| v.clone())
                        .unwrap_or_default();
                    lp.state.get(&var).cloned().unwrap_or(Term::Var(var))
                })
                .collect();
            let map: BTreeMap<String, Term> =
                vs.iter().cloned().zip(witnesses.iter().cloned()).collect();
            let inst = syntax::subst_formula(body, &map)
                .ok_or_else(|| pr.unsupported(path, &goal, "witness substitution"))?;
            let p = pr.prove(Sequent::new(ante.to_vec(), inst), path)?;
            pr_k(pr, path, &goal, kernel::exists_r(&goal, &witnesses, &p))
        }
        _ => pr.prove(goal, path),
    }
}

/// `Γ ⊢ [α]P` from a stored refinement `Γ1 ⊢ α <= β` and a proof of `Γ ⊢ [β]P`, tried only
/// when `β` is, after leading `y := *` of variables the goal does not mention, a program with
/// a stored proof of `[·]P` (so the detour costs no new loop proof). The paper's proof of the
/// NN theorem: the NN loop refines the proven loop after forgetting y1, y2, y3 (Lemma 4).
pub(super) fn by_stored_refinement(
    pr: &Prover,
    goal: &Sequent,
    store: &LemmaStore,
    path: &Path,
) -> Option<Provable> {
    let Formula::Box(a, post) = &goal.succ else {
        return None;
    };
    // Havocs of variables outside Γ and P leave both unchanged, so `[β]P` reduces to `[rest]P`.
    let names = syntax::names_of(goal.ante.iter().chain(std::iter::once(&**post)));
    for r in store.refinements_of(&goal.ante, a) {
        let Formula::Refines(_, b) = &r.conclusion().succ else {
            continue;
        };
        let parts = syntax::flatten_seq(b);
        let k = parts
            .iter()
            .take_while(|p| matches!(p, Program::AssignAny(y) if !names.contains(y)))
            .count();
        let Some(rest) = syntax::seq_of(&parts[k..]) else {
            continue;
        };
        let inner = Sequent::new(
            goal.ante.clone(),
            Formula::Box(Box::new(rest), post.clone()),
        );
        if store.find(&inner).is_none() {
            continue;
        }
        let target = Sequent::new(goal.ante.clone(), Formula::Box(b.clone(), post.clone()));
        let Ok(pb) = pr.prove(
            target,
            &push(path, "refinement: the refined program".into()),
        ) else {
            continue;
        };
        if let Ok(p) = kernel::box_refine(goal, &r, &pb) {
            pr.refinements_used.fetch_add(1, Ordering::Relaxed);
            return Some(p);
        }
    }
    None
}
