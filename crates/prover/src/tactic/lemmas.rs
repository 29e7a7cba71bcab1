//! The lemma store: proved modal and refinement sequents kept across the entries of one archive
//! run, looked up by succedent (annotations erased) and reused by weakening.
//!
//! Not for: proving anything; the dispatcher ([`super::dispatch`]) consults the store before a
//! modal goal is decomposed, and [`super::refine`] proves boxes through stored refinements.

use crate::kernel::{self, Provable, Sequent};
use logic::ast::{Formula, Program};
use std::collections::HashMap;
use std::sync::Mutex;

/// Proved sequents with a modality or a refinement in the succedent, kept across the entries of
/// one archive run:
/// * a later entry whose goal `Γ ⊢ [α]P` has a stored proof of `Γ' ⊢ [α]P` with `Γ' ⊆ Γ` closes
///   it by weakening (a kernel rule; annotations ignored), e.g. the safety theorems reuse the ODE
///   invariance lemma of the `safeBackT invariant` entry instead of re-proving the ODE step;
/// * a goal `Γ ⊢ [α]P` with a stored refinement `Γ1 ⊢ α <= β` is proved as the paper proves the
///   NN theorem: from `Γ ⊢ [β]P` (itself from stored lemmas) by the kernel's refinement rule.
#[derive(Default)]
pub struct LemmaStore {
    /// By the succedent with annotations erased.
    by_succ: Mutex<HashMap<Formula, Vec<Provable>>>,
    /// Refinements `α <= β`, by `α` with annotations erased.
    refinements: Mutex<HashMap<Program, Vec<Provable>>>,
}

impl std::fmt::Debug for LemmaStore {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "LemmaStore({} lemmas, {} refinements)",
            self.len(),
            count(&self.refinements)
        )
    }
}

fn count<K>(m: &Mutex<HashMap<K, Vec<Provable>>>) -> usize {
    m.lock().unwrap().values().map(Vec::len).sum()
}

/// Adds `p` to `list` unless a proof with fewer assumptions is there; drops those with more.
fn add_minimal(list: &mut Vec<Provable>, p: &Provable) {
    let ante = &p.conclusion().ante;
    if list.iter().any(|q| {
        q.conclusion().succ == p.conclusion().succ
            && q.conclusion().ante.iter().all(|f| ante.contains(f))
    }) {
        return;
    }
    list.retain(|q| {
        q.conclusion().succ != p.conclusion().succ
            || !ante.iter().all(|f| q.conclusion().ante.contains(f))
    });
    list.push(p.clone());
}

fn erased_program(a: &Program) -> Program {
    match kernel::erase_formula(&Formula::Box(Box::new(a.clone()), Box::new(Formula::True))) {
        Formula::Box(a, _) => *a,
        _ => unreachable!(),
    }
}

impl LemmaStore {
    pub fn new() -> Self {
        Self::default()
    }

    /// A stored proof of `Γ' ⊢ φ'` with `φ'` the goal's succedent up to annotations and `Γ' ⊆ Γ`.
    pub fn find(&self, goal: &Sequent) -> Option<Provable> {
        if let Formula::Refines(a, _) = &goal.succ {
            let key = kernel::erase_formula(&goal.succ);
            return self
                .refinements_of(&goal.ante, a)
                .into_iter()
                .find(|p| kernel::erase_formula(&p.conclusion().succ) == key);
        }
        let map = self.by_succ.lock().unwrap();
        map.get(&kernel::erase_formula(&goal.succ))?
            .iter()
            .find(|p| p.conclusion().ante.iter().all(|f| goal.ante.contains(f)))
            .cloned()
    }

    /// Stored refinements `Γ1 ⊢ α' <= β` with `α'` the program `a` up to annotations and
    /// `Γ1 ⊆ ante`.
    pub fn refinements_of(&self, ante: &[Formula], a: &Program) -> Vec<Provable> {
        let map = self.refinements.lock().unwrap();
        map.get(&erased_program(a))
            .map(|l| {
                l.iter()
                    .filter(|p| p.conclusion().ante.iter().all(|f| ante.contains(f)))
                    .cloned()
                    .collect()
            })
            .unwrap_or_default()
    }

    pub fn add(&self, p: &Provable) {
        if let Formula::Refines(a, _) = &p.conclusion().succ {
            let mut map = self.refinements.lock().unwrap();
            add_minimal(map.entry(erased_program(a)).or_default(), p);
            return;
        }
        let mut map = self.by_succ.lock().unwrap();
        add_minimal(
            map.entry(kernel::erase_formula(&p.conclusion().succ))
                .or_default(),
            p,
        );
    }

    /// Stored modal lemmas (refinements not counted).
    pub fn len(&self) -> usize {
        count(&self.by_succ)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}
