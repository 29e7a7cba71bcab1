//! Invariant hints (untrusted): formulas read from an entry's KeYmaera X tactic text and the
//! prover's own candidates.
//!
//! A KeYmaera X user writes invariants into tactics (`loop("J", 1)`, `dC("F", 1)`,
//! `diffInvariant({`F`}, 'R)`) rather than as `@invariant` annotations. The tactic language is
//! not executed: its formula arguments are only *suggestions* that the proof search tries where
//! the problem has no annotation. Every proof is still built by the kernel, so a wrong hint can
//! only make a proof fail, never make a false formula proved.

use logic::archive::Entry;
use logic::ast::Formula;

/// Candidate invariants of one entry.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Hints {
    /// Loop invariants (from `loop(..)`), in the order the tactic gives them.
    pub loops: Vec<Formula>,
    /// Differential cuts (from `dC(..)`, `diffInvariant(..)`, `dc(..)`), in order.
    pub odes: Vec<Formula>,
    /// The same cuts grouped by the tactic definition (`tactic odeBrakeT as (..)`) they are
    /// written in, one group for those outside any: a tactic that handles ODEs of different
    /// branches gives each its own cuts.
    pub ode_groups: Vec<Vec<Formula>>,
}

/// The tactic calls whose first formula argument is a loop invariant or a differential cut.
const LOOP_TACTICS: [&str; 1] = ["loop"];
const ODE_TACTICS: [&str; 3] = ["dC", "diffInvariant", "dc"];

/// The hints of the entry's tactics, expanded with its definitions. Arguments that do not
/// parse or do not expand are skipped; `old(e)` stays (the ODE tactic ghosts it).
pub fn tactic_hints(entry: &Entry) -> Hints {
    let mut h = Hints::default();
    for t in &entry.tactics {
        let defs = tactic_definitions(&t.text);
        // Group 0: cuts outside every definition; group i+1: inside definition i.
        let mut groups: Vec<Vec<Formula>> = vec![Vec::new(); defs.len() + 1];
        for (at, name, arg) in formula_arguments(&t.text) {
            let Some(f) = read(entry, &arg) else {
                continue;
            };
            let list = if LOOP_TACTICS.contains(&name.as_str()) {
                &mut h.loops
            } else if ODE_TACTICS.contains(&name.as_str()) {
                let g = defs
                    .iter()
                    .position(|r| r.contains(&at))
                    .map_or(0, |i| i + 1);
                if !groups[g].contains(&f) {
                    groups[g].push(f.clone());
                }
                &mut h.odes
            } else {
                continue;
            };
            if !list.contains(&f) {
                list.push(f);
            }
        }
        h.ode_groups
            .extend(groups.into_iter().filter(|g| !g.is_empty()));
    }
    h
}

/// The byte ranges of the bodies of `tactic NAME as ( .. )` definitions.
fn tactic_definitions(text: &str) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(i) = text[from..].find("tactic ") {
        let start = from + i;
        from = start + 7;
        let rest = &text[from..];
        let Some(open) = rest.find('(') else { break };
        let head: Vec<&str> = rest[..open].split_whitespace().collect();
        if head.len() != 2 || head[1] != "as" {
            continue;
        }
        let body = from + open;
        let mut depth = 0usize;
        let mut end = text.len();
        for (k, c) in text[body..].char_indices() {
            match c {
                '(' => depth += 1,
                ')' => {
                    depth -= 1;
                    if depth == 0 {
                        end = body + k;
                        break;
                    }
                }
                _ => {}
            }
        }
        out.push(body..end);
        from = end.min(text.len());
    }
    out
}

fn read(entry: &Entry, text: &str) -> Option<Formula> {
    let f = logic::parse_formula(text).ok()?;
    entry.expand_formula(&f).ok()
}

/// `(offset, tactic name, first argument)` for every call `name("F", ..)` or `name({`F`}, ..)`
/// in the tactic text (the first argument only: later quoted arguments are position locators
/// such as `'R=="..."`).
pub fn formula_arguments(text: &str) -> Vec<(usize, String, String)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if !(b[i].is_ascii_alphabetic()) || (i > 0 && (b[i - 1].is_ascii_alphanumeric())) {
            i += 1;
            continue;
        }
        let start = i;
        while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
            i += 1;
        }
        let name = &text[start..i];
        if i >= b.len() || b[i] != b'(' {
            continue;
        }
        let rest = &text[i + 1..];
        let arg = if let Some(r) = rest.strip_prefix('"') {
            r.find('"').map(|e| &r[..e])
        } else if let Some(r) = rest.strip_prefix("{`") {
            r.find("`}").map(|e| &r[..e])
        } else {
            None
        };
        if let Some(a) = arg {
            out.push((start, name.to_string(), a.to_string()));
        }
    }
    out
}

/// The prover's own loop-invariant candidates at a loop with facts `facts` and postcondition
/// `post`: the postcondition, the first-order facts (the precondition as it reaches the loop),
/// and their conjunction.
pub fn loop_candidates(facts: &[Formula], post: &Formula) -> Vec<Formula> {
    let pre: Vec<Formula> = facts
        .iter()
        .filter(|f| crate::syntax::is_first_order(f))
        .cloned()
        .collect();
    let mut out = Vec::new();
    if crate::syntax::is_first_order(post) {
        out.push(post.clone());
    }
    if !pre.is_empty() {
        let p = crate::syntax::conj(pre.iter().cloned());
        out.push(p.clone());
        if crate::syntax::is_first_order(post) {
            out.push(Formula::And(Box::new(p), Box::new(post.clone())));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_first_arguments_only() {
        let t = "implyR(1); loop(\"v>=0 & x<=m\", 'R==\"[{x'=v}]x<=m\"); <(\"Init\": QE, \"Step\": dC(\"t>=0\", 1); diffInvariant({`v<=V`},'R); dI(1))";
        let args = formula_arguments(t);
        let names: Vec<&str> = args.iter().map(|(_, n, _)| n.as_str()).collect();
        assert_eq!(names, ["loop", "dC", "diffInvariant"]);
        assert_eq!(args[0].2, "v>=0 & x<=m");
        assert_eq!(args[2].2, "v<=V");
    }

    #[test]
    fn cuts_are_grouped_by_tactic_definition() {
        let t = "tactic a as (dC(\"x>=0\", 1); dW(1));\ntactic b as (dC(\"y>=0\", 1));\ndC(\"z>=0\", 1)";
        let defs = tactic_definitions(t);
        assert_eq!(defs.len(), 2);
        let args = formula_arguments(t);
        let group_of = |i: usize| defs.iter().position(|r| r.contains(&args[i].0));
        assert_eq!(
            (group_of(0), group_of(1), group_of(2)),
            (Some(0), Some(1), None)
        );
    }

    /// Tactic text is whatever the archive holds: unbalanced parentheses, unterminated strings,
    /// non-ASCII and long inputs give hints or none, never a panic.
    #[test]
    fn hostile_tactic_text_gives_no_panic() {
        for t in [
            "tactic a as ((((dC(\"x>=0\"",
            "dC(\"x >= 0",
            "dC({`x ≥ 0`}, 1); loop(\"ü > 0\", 1); tactic",
            "tactic  as (dC(\"y>=0\"))",
            ")))) tactic b as ) dC(",
            "é(\"x\")",
        ] {
            let args = formula_arguments(t);
            let defs = tactic_definitions(t);
            assert!(defs.iter().all(|r| r.start <= r.end && r.end <= t.len()));
            assert!(args.iter().all(|(at, _, _)| *at < t.len()));
        }
        let long = "dC(\"x>=0\", 1); ".repeat(20_000);
        assert_eq!(formula_arguments(&long).len(), 20_000);
        let nested = format!("tactic a as {}{}", "(".repeat(50_000), ")".repeat(50_000));
        assert_eq!(tactic_definitions(&nested).len(), 1);
    }

    #[test]
    fn candidates_are_post_pre_and_both() {
        let post = logic::parse_formula("x <= m").unwrap();
        let facts = vec![logic::parse_formula("b > 0").unwrap()];
        let c = loop_candidates(&facts, &post);
        assert_eq!(c.len(), 3);
        assert_eq!(c[0], post);
    }
}
