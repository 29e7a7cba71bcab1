//! Proof search for refinements `a <= b` (untrusted; every step goes through the kernel).
//!
//! Strategy: reflexivity; loops by monotonicity (after hoisting leading havocs of the right side
//! out of its loop); sequences by stripping common prefixes/suffixes; the discrete remainder by
//! its path verification condition, where each nondeterministic choice of the right program is
//! witnessed by the final value its variable has on the left path.

use crate::kernel::{self, Provable, Sequent};
use crate::syntax;
use crate::tactic::{push, with, Failure, Path, Prover};
use logic::ast::{Formula, Program, Term};
use std::collections::BTreeMap;

pub fn prove_refinement(pr: &Prover, goal: &Sequent, path: &Path) -> Result<Provable, Failure> {
    let Formula::Refines(a, b) = &goal.succ else {
        unreachable!()
    };
    if let Ok(p) = kernel::refine_refl(goal) {
        return Ok(p);
    }
    let k = |r| pr_k(pr, path, goal, r);
    // Loops.
    if let (Program::Loop(ab, _), Program::Loop(bb, _)) = (&**a, &**b) {
        let gc = kernel::constant_context(&goal.ante, ab);
        let inner = Sequent::new(gc, Formula::Refines(ab.clone(), bb.clone()));
        let p = prove_refinement(pr, &inner, &push(path, "loop monotonicity".into()))?;
        return k(kernel::refine_loop(goal, &p));
    }
    let fb = syntax::flatten_seq(b);
    if let (Program::Loop(ab, anns), Some(Program::Loop(bb, _))) = (&**a, fb.last()) {
        let k_h = fb.len() - 1;
        if k_h > 0 && fb[..k_h].iter().all(|p| matches!(p, Program::AssignAny(_))) {
            let mut body = fb[..k_h].to_vec();
            body.extend(syntax::flatten_seq(bb));
            let mid = Program::Loop(Box::new(syntax::seq_of(&body).unwrap()), anns.clone());
            let hoist = Sequent::new(
                goal.ante.clone(),
                Formula::Refines(Box::new(mid.clone()), b.clone()),
            );
            let p2 = kernel::refine_hoist(&hoist)
                .map_err(|e| pr.unsupported(path, goal, &e.to_string()))?;
            let _ = ab;
            let left = Sequent::new(
                goal.ante.clone(),
                Formula::Refines(a.clone(), Box::new(mid.clone())),
            );
            let p1 = prove_refinement(
                pr,
                &left,
                &push(path, "havoc hoisted out of the loop".into()),
            )?;
            return k(kernel::refine_trans(goal, &mid, &p1, &p2));
        }
    }
    // Sequences: strip a common suffix or prefix.
    let fa = syntax::flatten_seq(a);
    if fa.len() > 1 && fb.len() > 1 {
        let same = |x: &Program, y: &Program| {
            kernel::refine_refl(&Sequent::new(
                Vec::new(),
                Formula::Refines(Box::new(x.clone()), Box::new(y.clone())),
            ))
            .is_ok()
        };
        if same(fa.last().unwrap(), fb.last().unwrap()) {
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
            return k(kernel::refine_seq(goal, kl, kr, &p1, &p2));
        }
        if same(&fa[0], &fb[0]) && !is_discrete(a) {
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
            return k(kernel::refine_seq(goal, 1, 1, &p1, &p2));
        }
    }
    prove_discrete(pr, goal, path)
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
    let _ = pr;
    r.map_err(|e| Failure {
        path: path.steps.clone(),
        goal: Box::new(goal.clone()),
        reason: Box::new(crate::tactic::FailReason::Unsupported(e.to_string())),
    })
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
