//! The adaptive tiling of the root tile ([`tiles_traced`]): bisect where an undecided
//! nonlinear atom's relaxation gap is largest, and keep the tree of bisections, which a
//! certificate's cover tree follows. What one tile is, and how it is bisected and tightened, is
//! [`super::tile`].

use super::tile::{self, Tile};
use super::{Nnf, Prepared};

/// Adaptive tiling of the root tile.
pub fn tiles(prep: &Prepared, root: Tile, max_gap: f64, max_depth: usize) -> Vec<Tile> {
    tiles_traced(prep, root, max_gap, max_depth).0
}

/// How the tiling reached its tiles (what a certificate's cover tree follows).
#[derive(Clone, Debug)]
pub enum TileTree {
    /// A tile of the list (its index).
    Tile(usize),
    /// The ranges of this tile decide the unsafe set false.
    Decided(Tile),
    /// The half is empty after tightening by its form ranges.
    Empty,
    /// `low`: the form (or input) `<= mid`; `high`: `>= mid`.
    Bisect {
        on: tile::SplitOn,
        mid: crate::Rational,
        low: Box<TileTree>,
        high: Box<TileTree>,
    },
}

/// [`tiles`] with the tree of its bisections.
pub fn tiles_traced(
    prep: &Prepared,
    root: Tile,
    max_gap: f64,
    max_depth: usize,
) -> (Vec<Tile>, TileTree) {
    let tol = crate::Rational::from_float(max_gap).unwrap_or_default();
    // Nonlinear magnitude of each atom over the root tile (the gap's scale).
    let scale: Vec<crate::Rational> = prep
        .relaxed
        .iter()
        .map(|a| {
            let r = root.ranges();
            a.dec.gaps(&r, 1).iter().sum::<crate::Rational>()
                * crate::Rational::from_integer(4.into())
        })
        .collect();
    let mut out = Vec::new();
    let tree = tile_rec(prep, root, &tol, max_depth, &scale, &mut out);
    (out, tree)
}

/// One tile of [`tiles_traced`]: the high half is done before the low one (the order of the
/// list).
fn tile_rec(
    prep: &Prepared,
    t: Tile,
    tol: &crate::Rational,
    max_depth: usize,
    scale: &[crate::Rational],
    out: &mut Vec<Tile>,
) -> TileTree {
    let f = prep.spec.unsafe_set.simplify(&|l| prep.decided(l, &t));
    if f == Nnf::False {
        return TileTree::Decided(t);
    }
    let mut lits = Vec::new();
    f.literals(&mut lits);
    let mut worst: Option<(tile::SplitOn, crate::Rational)> = None;
    // Positive literals first, then negative ones (ties go to the first).
    for positive in [true, false] {
        for l in lits.iter().filter(|l| l.positive == positive) {
            let a = prep.relaxed_lit(*l);
            if a.is_linear() {
                continue;
            }
            if let Some((on, g)) = tile::worst_term(a, &t, prep.tangents, &scale[l.atom]) {
                if worst.as_ref().is_none_or(|w| g > w.1) {
                    worst = Some((on, g));
                }
            }
        }
    }
    match worst {
        Some((on, g)) if g > *tol && t.depth < max_depth => {
            let [a, b] = tile::bisect(&t, on, &prep.forms);
            let mid = match on {
                tile::SplitOn::Form(k) => a.s[k].hi.clone(),
                tile::SplitOn::Var(v) => a.x[v].hi.clone(),
            };
            let mut rec = |h: Tile| match tile::tighten(h, &prep.forms, &[]) {
                Some(h) => tile_rec(prep, h, tol, max_depth, scale, out),
                None => TileTree::Empty,
            };
            let high = rec(b);
            let low = rec(a);
            TileTree::Bisect {
                on,
                mid,
                low: Box::new(low),
                high: Box::new(high),
            }
        }
        _ => {
            out.push(t);
            TileTree::Tile(out.len() - 1)
        }
    }
}
