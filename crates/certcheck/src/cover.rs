//! The coverage check: every conjunction of the specification's DNF is empty by its own input
//! bounds, or some group and disjunct of the certificate claim a superset of it (each of their
//! atoms is a positive multiple of one of its atoms, strict only where that one is).

use crate::atom::{Atom, Key};
use num_rational::BigRational;
use std::cmp::Ordering;
use std::collections::HashMap;

/// Atoms by key, with their strictness.
type Keyed = Vec<(Key, bool)>;

/// A group as the coverage check sees it: its input atoms and its disjuncts.
pub struct Claim<'a> {
    pub input: &'a [Atom],
    pub disjuncts: &'a [Vec<Atom>],
}

/// Whether `c` is empty by its single-input atoms (a lower bound above an upper bound, or equal
/// with one of them strict) or by a false atom without variables.
fn empty(c: &[Atom]) -> bool {
    // Per input: the tightest (bound, strict) from below and from above.
    let mut lo: HashMap<usize, (BigRational, bool)> = HashMap::new();
    let mut hi: HashMap<usize, (BigRational, bool)> = HashMap::new();
    for a in c {
        if a.is_false_constant() {
            return true;
        }
        if let Some((i, upper, v)) = a.input_bound() {
            let (map, tighter) = if upper {
                (&mut hi, Ordering::Less)
            } else {
                (&mut lo, Ordering::Greater)
            };
            let e = map.entry(i).or_insert((v.clone(), a.strict));
            match v.cmp(&e.0) {
                o if o == tighter => *e = (v, a.strict),
                Ordering::Equal => e.1 |= a.strict,
                _ => {}
            }
        }
    }
    lo.iter().any(|(i, (l, ls))| {
        hi.get(i)
            .is_some_and(|(h, hs)| l > h || (l == h && (*ls || *hs)))
    })
}

/// `Ok` when every conjunction is covered, else the first one that is not, with a rendering.
pub fn check(dnf: &[Vec<Atom>], claims: &[Claim]) -> Result<(), String> {
    let keyed = |atoms: &[Atom]| -> Keyed { atoms.iter().map(|a| (a.key(), a.strict)).collect() };
    let claims: Vec<(Keyed, Vec<Keyed>)> = claims
        .iter()
        .map(|c| {
            (
                keyed(c.input),
                c.disjuncts.iter().map(|d| keyed(d)).collect(),
            )
        })
        .collect();
    for (n, c) in dnf.iter().enumerate() {
        if empty(c) {
            continue;
        }
        // For each key of `c`: whether a strict atom with that key is among its atoms.
        let mut have: HashMap<&Key, bool> = HashMap::new();
        let keys: Keyed = keyed(c);
        for (k, s) in &keys {
            *have.entry(k).or_insert(false) |= *s;
        }
        let implied = |atoms: &[(Key, bool)]| {
            atoms
                .iter()
                .all(|(k, s)| have.get(k).is_some_and(|hs| *hs || !*s))
        };
        let ok = claims
            .iter()
            .any(|(input, ds)| implied(input) && ds.iter().any(|d| implied(d)));
        if !ok {
            let shown: Vec<String> = c.iter().map(show).collect();
            return Err(format!(
                "DNF conjunction {n} (of {}) is covered by no group and disjunct: {}",
                dnf.len(),
                shown.join(" and ")
            ));
        }
    }
    Ok(())
}

pub(crate) fn show(a: &Atom) -> String {
    let mut s: Vec<String> = a.x.iter().map(|(i, c)| format!("{c}*X_{i}")).collect();
    s.extend(a.y.iter().map(|(j, c)| format!("{c}*Y_{j}")));
    s.push(a.k.to_string());
    format!("{} {} 0", s.join(" + "), if a.strict { "<" } else { "<=" })
}
