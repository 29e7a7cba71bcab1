//! Certificates of polynomial specifications: the cover tree (docs/certificate.md,
//! "Polynomial specifications") that shows the engine's groups cover the unsafe set. It follows
//! what the pipeline did — the tiling's bisections ([`super::TileTree`]) and each tile's
//! enumeration of input literals ([`skeleton::Trace`]) — and makes every implicit step explicit:
//! a literal the interval ranges decide becomes a case whose other side is refuted (its
//! relaxation and a Farkas vector), a pruned branch gets its Farkas vector, and each cube ends
//! with the facts its group's input atoms are (box bounds, form ranges, the relaxation rows of
//! its literals, each with the polynomial identity that makes it valid).
//!
//! Not for: trusting. The checker re-derives every fact; the exact simplex here only finds the
//! multipliers (exact rationals, no floats enter the cover).

use super::exact_simplex;
use super::formula::{Lit, Nnf, Polynomial};
use super::relax::{RInterval, Why};
use super::skeleton::{Cube, RunEnd, Trace};
use super::tile::{propagate, to_box, Bounds, SplitOn, Tile};
use super::{Prepared, TileTree};
use crate::cert::{Atom, CEnd, CNode, CStep, Cover, JPoly, Sparse};
use crate::spec::{LinearAtom, LinearExpr, Rel, Var};
use crate::Rational;
use logic::decimal::exact_text;
use num_traits::{Signed, Zero};

type R<T> = Result<T, String>;

fn jpoly(p: &Polynomial, strict: bool) -> JPoly {
    JPoly {
        terms: p
            .terms
            .iter()
            .map(|(m, c)| (m.clone(), exact_text(c)))
            .collect(),
        strict,
    }
}

/// A literal the walk has assumed: one of the specification's, or a bisection's side.
#[derive(Clone, Debug, PartialEq)]
enum Known {
    Spec(Lit),
    Other,
}

/// The checker's state, mirrored (the box must be the same, or Farkas vectors found on a
/// tighter one would not prove the checker's claims).
#[derive(Clone)]
struct St {
    bx: Vec<RInterval>,
    facts: Vec<LinearAtom>,
    known: Vec<Known>,
    phi: Nnf,
}

/// A chain of steps and one-sided cases above the node still to be built.
#[derive(Default)]
struct Prefix {
    items: Vec<Item>,
}

enum Item {
    Steps(Vec<CStep>),
    /// A case whose `closed` side is refuted; the walk goes on in the other.
    Case {
        atom: JPoly,
        go_on_pos: bool,
        closed: CNode,
    },
}

impl Prefix {
    fn steps(&mut self, s: Vec<CStep>) {
        if !s.is_empty() {
            self.items.push(Item::Steps(s));
        }
    }

    fn finish(self, mut node: CNode) -> CNode {
        for item in self.items.into_iter().rev() {
            match item {
                Item::Steps(s) => node = with_steps(s, node),
                Item::Case {
                    atom,
                    go_on_pos,
                    closed,
                } => {
                    let (pos, neg) = match go_on_pos {
                        true => (node, closed),
                        false => (closed, node),
                    };
                    node = leaf(CEnd::Case {
                        atom,
                        pos: Box::new(pos),
                        neg: Box::new(neg),
                    });
                }
            }
        }
        node
    }
}

/// `node` with `steps` before its own.
fn with_steps(mut steps: Vec<CStep>, mut node: CNode) -> CNode {
    steps.append(&mut node.steps);
    node.steps = steps;
    node
}

fn leaf(end: CEnd) -> CNode {
    CNode {
        steps: Vec::new(),
        end,
    }
}

/// What the cover follows: the pipeline's tiles, cubes and traces, and each cube's group.
pub struct Writer<'a> {
    pub prep: &'a Prepared,
    pub cubes: &'a [Cube],
    /// Per tile: its enumeration's trace and the index of its first cube.
    pub traces: &'a [(Trace, usize)],
    /// Per cube: the certificate group of its engine disjuncts.
    pub group_of_cube: &'a [usize],
}

impl Writer<'_> {
    fn n(&self) -> usize {
        self.prep.spec.n_inputs()
    }

    /// The cover of the unsafe set from the root tile and the tiling's tree.
    pub fn cover(&self, root: &Tile, tree: &TileTree) -> R<Cover> {
        let n = self.n();
        // The root box: the unsafe set's top-level single-input bounds (the checker takes each
        // bound from one such atom, so no propagation between atoms).
        let units = self.prep.spec.unsafe_set.units();
        let single: Vec<LinearAtom> = units
            .iter()
            .filter(|l| !self.prep.spec.is_mixed(l.atom) && self.prep.relaxed[l.atom].is_linear())
            .map(|l| self.linear_row(*l))
            .filter(|a| a.expr.terms.len() == 1)
            .collect();
        let mut bounds: Bounds = vec![(None, None); n];
        if !propagate(&mut bounds, &single.iter().collect::<Vec<_>>(), 1) {
            return Err("internal: the top-level bounds are contradictory".into());
        }
        let bx = to_box(&bounds).map_err(|(i, _)| {
            format!(
                "input `{}` has no top-level bound of its own in the unsafe set",
                self.prep.spec.input_names[i]
            )
        })?;
        let mut st = St {
            bx: bx.clone(),
            facts: Vec::new(),
            known: Vec::new(),
            phi: self.prep.spec.unsafe_set.clone(),
        };
        let mut pre = Prefix::default();
        // Every top-level literal is assumed (its negation makes the formula false), the
        // linear ones become facts.
        for l in units {
            if self.prep.spec.is_mixed(l.atom) {
                continue;
            }
            self.assume(&mut st, &mut pre, l, None)?;
        }
        let mut steps = Vec::new();
        self.sync_box(&mut st, &mut steps, root)?;
        pre.steps(steps);
        let node = self.tile_tree(st, tree)?;
        Ok(Cover {
            bx: bx
                .iter()
                .map(|r| (exact_text(&r.lo), exact_text(&r.hi)))
                .collect(),
            root: pre.finish(node),
        })
    }

    fn tile_tree(&self, mut st: St, tree: &TileTree) -> R<CNode> {
        match tree {
            // The run starts with the tile's decisions (`trace`).
            TileTree::Tile(k) => {
                let (trace, first) = &self.traces[*k];
                self.trace(st, trace, *first)
            }
            TileTree::Decided(t) => {
                let mut pre = Prefix::default();
                self.decide_all(&mut st, &mut pre, t)?;
                Ok(pre.finish(self.false_end(&st)?))
            }
            TileTree::Empty => Ok(leaf(
                self.close(&st, "a tile half emptied by its form ranges")?,
            )),
            TileTree::Bisect { on, mid, low, high } => {
                // low: form - mid <= 0; high: its negation, mid - form < 0.
                let mut e = match on {
                    SplitOn::Var(v) => LinearExpr::var(Var::Input(*v)),
                    SplitOn::Form(k) => self.form_expr(*k),
                };
                e.constant = -mid.clone();
                let low_atom = LinearAtom {
                    expr: e.clone(),
                    rel: Rel::Le,
                };
                let high_atom = LinearAtom {
                    expr: e.clone().negated(),
                    rel: Rel::Lt,
                };
                let mut sides = Vec::new();
                for (atom, sub) in [(low_atom, low), (high_atom, high)] {
                    let mut s2 = st.clone();
                    s2.known.push(Known::Other);
                    let mut steps = Vec::new();
                    let k = s2.known.len() - 1;
                    self.relax_rows(&mut s2, &mut steps, k, vec![(atom, Vec::new())])?;
                    sides.push(with_steps(steps, self.tile_tree(s2, sub)?));
                }
                let high_node = sides.pop().expect("two");
                let low_node = sides.pop().expect("two");
                Ok(leaf(CEnd::Case {
                    atom: jpoly(&linear_poly(&e), false),
                    pos: Box::new(low_node),
                    neg: Box::new(high_node),
                }))
            }
        }
    }

    /// The cover below one run of a tile's enumeration.
    fn trace(&self, mut st: St, trace: &Trace, first: usize) -> R<CNode> {
        let mut pre = Prefix::default();
        let (mut tile, rounds, end) = match trace {
            Trace::Empty { tile, .. } => {
                let node = self.refute_on(&mut st, tile)?;
                return Ok(node);
            }
            Trace::Run { tile, rounds, end } => (tile.clone(), rounds, end),
        };
        self.decide_all(&mut st, &mut pre, &tile)?;
        for (new, t) in rounds {
            for l in new {
                self.assume(&mut st, &mut pre, *l, Some(&tile))?;
            }
            match t {
                None => return Ok(pre.finish(self.refute_on(&mut st, &tile)?)),
                Some(t) => {
                    tile = t.clone();
                    self.decide_all(&mut st, &mut pre, &tile)?;
                }
            }
        }
        let node = match end {
            RunEnd::False | RunEnd::NoConjunction => self.false_end(&st)?,
            RunEnd::Tightened => return Err("internal: a tightened run without its round".into()),
            RunEnd::Infeasible => self.refute_on(&mut st, &tile)?,
            RunEnd::Branch { atom, pos, neg } => {
                let mut sides = Vec::new();
                for (positive, sub) in [(true, pos), (false, neg)] {
                    let l = Lit {
                        atom: *atom,
                        positive,
                    };
                    let mut s2 = st.clone();
                    let mut steps = Vec::new();
                    self.know(&mut s2, &mut steps, l)?;
                    sides.push(with_steps(steps, self.trace(s2, sub, first)?));
                }
                let neg = sides.pop().expect("two");
                let pos = sides.pop().expect("two");
                leaf(CEnd::Case {
                    atom: self.atom_json(*atom),
                    pos: Box::new(pos),
                    neg: Box::new(neg),
                })
            }
            RunEnd::Cube(k) => self.cube(st, first + k)?,
        };
        Ok(pre.finish(node))
    }

    /// A cube: its box, form ranges and literal relaxations as facts, then its group.
    fn cube(&self, mut st: St, c: usize) -> R<CNode> {
        let cube = &self.cubes[c];
        let mut pre = Prefix::default();
        self.decide_all(&mut st, &mut pre, &cube.region)?;
        let mut steps = Vec::new();
        self.sync_tile(&mut st, &mut steps, &cube.region)?;
        for l in &cube.lits {
            self.relax_lit(&mut st, &mut steps, *l, &cube.region, false)?;
        }
        pre.steps(steps);
        Ok(pre.finish(leaf(CEnd::Group(self.group_of_cube[c]))))
    }

    /// Assumes a literal the formula forces (a top-level conjunct): a case whose other side
    /// makes the formula false, or is refuted on `tile`. A linear literal becomes a fact.
    fn assume(&self, st: &mut St, pre: &mut Prefix, l: Lit, tile: Option<&Tile>) -> R<()> {
        if st.known.contains(&Known::Spec(l)) {
            return Ok(());
        }
        let neg = Lit {
            atom: l.atom,
            positive: !l.positive,
        };
        let mut other = st.clone();
        other.phi = simplify(&other.phi, neg);
        other.known.push(Known::Spec(neg));
        let closed = match (&other.phi, tile) {
            (Nnf::False, _) => leaf(CEnd::False),
            (_, Some(t)) => {
                let mut p2 = Prefix::default();
                self.decide_all(&mut other, &mut p2, t)?;
                p2.finish(self.false_end(&other)?)
            }
            (_, None) => return Err("internal: an assumed literal is not forced".into()),
        };
        pre.items.push(Item::Case {
            atom: self.atom_json(l.atom),
            go_on_pos: l.positive,
            closed,
        });
        let mut steps = Vec::new();
        self.know(st, &mut steps, l)?;
        pre.steps(steps);
        Ok(())
    }

    /// Assumes `l` (the case above has just been written): the formula simplified, and a
    /// linear literal a fact.
    fn know(&self, st: &mut St, steps: &mut Vec<CStep>, l: Lit) -> R<()> {
        st.phi = simplify(&st.phi, l);
        st.known.push(Known::Spec(l));
        if self.prep.relaxed[l.atom].is_linear() && !self.prep.spec.is_mixed(l.atom) {
            let k = st.known.len() - 1;
            self.relax_rows(st, steps, k, vec![(self.linear_row(l), Vec::new())])?;
        }
        Ok(())
    }

    /// The specification's atom as a case writes it.
    fn atom_json(&self, atom: usize) -> JPoly {
        let a = &self.prep.spec.atoms[atom];
        jpoly(&a.poly, a.strict)
    }

    fn linear_row(&self, l: Lit) -> LinearAtom {
        let r = self.prep.relaxed_lit(l);
        LinearAtom {
            expr: r.dec.linear.clone(),
            rel: if r.atom.strict { Rel::Lt } else { Rel::Le },
        }
    }

    /// Cases on every input literal of the formula that `tile`'s ranges decide, each with the
    /// refuted side closed (as the pipeline's `simplify` with the tile's decisions).
    fn decide_all(&self, st: &mut St, pre: &mut Prefix, tile: &Tile) -> R<()> {
        loop {
            let mut lits = Vec::new();
            st.phi.literals(&mut lits);
            let next = lits.iter().find_map(|l| {
                let positive = Lit {
                    atom: l.atom,
                    positive: true,
                };
                self.prep.decided(positive, tile).map(|v| (l.atom, v))
            });
            let Some((atom, value)) = next else {
                return Ok(());
            };
            let (kept, refuted) = (
                Lit {
                    atom,
                    positive: value,
                },
                Lit {
                    atom,
                    positive: !value,
                },
            );
            let mut other = st.clone();
            other.phi = simplify(&other.phi, refuted);
            other.known.push(Known::Spec(refuted));
            let closed = match other.phi {
                Nnf::False => leaf(CEnd::False),
                _ => {
                    let mut steps = Vec::new();
                    self.sync_tile(&mut other, &mut steps, tile)?;
                    self.relax_lit(&mut other, &mut steps, refuted, tile, true)?;
                    CNode {
                        steps,
                        end: self.close(&other, "a literal the ranges decide")?,
                    }
                }
            };
            pre.items.push(Item::Case {
                atom: self.atom_json(atom),
                go_on_pos: value,
                closed,
            });
            let mut steps = Vec::new();
            self.know(st, &mut steps, kept)?;
            pre.steps(steps);
        }
    }

    /// A branch the pipeline pruned on `tile`: every assumed input literal relaxed there, with
    /// the tile's box and form ranges, and a Farkas vector.
    fn refute_on(&self, st: &mut St, tile: &Tile) -> R<CNode> {
        let mut steps = Vec::new();
        self.sync_tile(st, &mut steps, tile)?;
        let lits: Vec<Lit> = st
            .known
            .iter()
            .filter_map(|k| match k {
                Known::Spec(l) if !self.prep.spec.is_mixed(l.atom) => Some(*l),
                _ => None,
            })
            .collect();
        for l in lits {
            self.relax_lit(st, &mut steps, l, tile, false)?;
        }
        let end = self.close(st, "a branch the enumeration pruned")?;
        Ok(CNode { steps, end })
    }

    fn false_end(&self, st: &St) -> R<CNode> {
        match st.phi {
            Nnf::False => Ok(leaf(CEnd::False)),
            _ => match st.phi.dnf(usize::MAX) {
                Some(d) if d.is_empty() => Ok(leaf(CEnd::False)),
                _ => Err("internal: a branch the pipeline found false is not false here".into()),
            },
        }
    }

    /// The tile's box and form ranges as facts.
    fn sync_tile(&self, st: &mut St, steps: &mut Vec<CStep>, tile: &Tile) -> R<()> {
        self.sync_box(st, steps, tile)?;
        for r in tile.form_rows(&self.prep.forms) {
            self.derive(st, steps, r)?;
        }
        Ok(())
    }

    /// Tightens the box to `tile`'s by derived bounds.
    fn sync_box(&self, st: &mut St, steps: &mut Vec<CStep>, tile: &Tile) -> R<()> {
        for (i, r) in tile.x.iter().enumerate() {
            if r.lo > st.bx[i].lo {
                self.derive(st, steps, bound_row(i, false, &r.lo, &r.hi))?;
            }
            if r.hi < st.bx[i].hi {
                self.derive(st, steps, bound_row(i, true, &r.lo, &r.hi))?;
            }
        }
        Ok(())
    }

    /// The index of the fact `row` (non-strict), derived if it is not one yet: by the box
    /// alone, or by the exact simplex's Farkas vector for the facts and `row`'s negation.
    fn derive(&self, st: &mut St, steps: &mut Vec<CStep>, row: LinearAtom) -> R<usize> {
        if let Some(i) = st.facts.iter().position(|f| *f == row) {
            return Ok(i);
        }
        let max = super::relax::linear_range(&row.expr, &st.bx)
            .ok_or("internal: a derived row mentions outputs")?
            .hi;
        let y: Sparse = if !max.is_positive() {
            Vec::new()
        } else if let Some((j, fmin)) = empty_box_fact(st) {
            // An empty box: fact j alone is positive on it, and a large enough multiple of it
            // outweighs -row (min of a sum >= sum of the minima).
            let rmin = -max;
            let w = (-rmin).max(Rational::zero()) / fmin + Rational::from_integer(1.into());
            vec![(j, exact_text(&w))]
        } else {
            let mut rows = st.facts.clone();
            rows.push(LinearAtom {
                expr: row.expr.clone().negated(),
                rel: Rel::Lt,
            });
            let y = exact_simplex::farkas(&st.bx, &rows)
                .ok_or_else(|| format!("no Farkas vector derives {}", show(&row)))?;
            let w = y.last().cloned().unwrap_or_default();
            if !w.is_positive() {
                return Err(
                    "internal: the facts alone are infeasible where a row is derived".into(),
                );
            }
            sparse_of(&y[..y.len() - 1], Some(&w))
        };
        steps.push(CStep::Derive {
            row: Atom::of(&row),
            y,
        });
        add_fact(st, row);
        Ok(st.facts.len() - 1)
    }

    /// Relaxes an assumed specification literal on `tile` (its pipeline rows; `refute`: rows
    /// at least as strong as its interval range).
    fn relax_lit(
        &self,
        st: &mut St,
        steps: &mut Vec<CStep>,
        l: Lit,
        tile: &Tile,
        refute: bool,
    ) -> R<()> {
        let k = st
            .known
            .iter()
            .rposition(|x| *x == Known::Spec(l))
            .ok_or("internal: relaxing a literal that is not assumed")?;
        let r = self.prep.relaxed_lit(l);
        let rows = match r.is_linear() {
            true => vec![(self.linear_row(l), Vec::new())],
            false => r.dec.relax_why(
                &self.prep.forms,
                &tile.ranges(),
                r.atom.strict,
                self.prep.tangents,
                self.prep.max_rows,
                refute,
            ),
        };
        self.relax_rows(st, steps, k, rows)
    }

    /// One `relax` step per row, after the facts its products need.
    fn relax_rows(
        &self,
        st: &mut St,
        steps: &mut Vec<CStep>,
        lit: usize,
        rows: Vec<(LinearAtom, Vec<(Rational, Why)>)>,
    ) -> R<()> {
        for (row, why) in rows {
            if row.expr.terms.keys().any(|v| matches!(v, Var::Output(_))) {
                return Err("a relaxation row mentions outputs".into());
            }
            if st.facts.contains(&row) {
                continue;
            }
            let mut products = Vec::new();
            let mut squares = Vec::new();
            for (coef, w) in why {
                let lambda = exact_text(&coef.abs());
                match w {
                    Why::Tangent { form, t } => {
                        let mut e = self.form_expr(form);
                        e.constant = -t;
                        squares.push((lambda, Atom::of(&le(e))));
                    }
                    Why::Secant { form, lo, hi } => {
                        let s = self.form_expr(form);
                        let mut a = s.clone().negated();
                        a.constant = lo;
                        let mut b = s;
                        b.constant = -hi;
                        let fa = self.derive(st, steps, le(a))?;
                        let fb = self.derive(st, steps, le(b))?;
                        products.push((lambda, ("f", fa), ("f", fb)));
                    }
                    Why::Corner {
                        i,
                        j,
                        i_hi,
                        j_hi,
                        lo_i,
                        hi_i,
                        lo_j,
                        hi_j,
                    } => {
                        let fa = self.derive(st, steps, bound_row(i, i_hi, &lo_i, &hi_i))?;
                        let fb = self.derive(st, steps, bound_row(j, j_hi, &lo_j, &hi_j))?;
                        products.push((lambda, ("f", fa), ("f", fb)));
                    }
                    Why::Interval => {
                        return Err("a monomial of degree 3 or more is relaxed by its interval range, which a certificate cannot state yet".into())
                    }
                }
            }
            steps.push(CStep::Relax {
                lit,
                row: Atom::of(&row),
                products,
                squares,
            });
            add_fact(st, row);
        }
        Ok(())
    }

    fn form_expr(&self, k: usize) -> LinearExpr {
        let mut e = LinearExpr::default();
        for (v, c) in &self.prep.forms.forms[k] {
            e.terms.insert(Var::Input(*v), c.clone());
        }
        e
    }

    /// `empty`: the facts are infeasible on the box.
    fn close(&self, st: &St, what: &str) -> R<CEnd> {
        if let Some((j, _)) = empty_box_fact(st) {
            return Ok(CEnd::Empty(vec![(j, "1".into())]));
        }
        let y = exact_simplex::farkas(&st.bx, &st.facts).ok_or_else(|| {
            format!(
                "no Farkas vector refutes {what} ({} facts; exact simplex)",
                st.facts.len()
            )
        })?;
        Ok(CEnd::Empty(sparse_of(&y, None)))
    }
}

/// When the box is empty (some `lo > hi`): a single-input fact whose minimum over the box is
/// positive (the one that set the bound past the other), with that minimum.
fn empty_box_fact(st: &St) -> Option<(usize, Rational)> {
    let i = (0..st.bx.len()).find(|&i| st.bx[i].lo > st.bx[i].hi)?;
    st.facts.iter().enumerate().find_map(|(j, f)| {
        let c = f.expr.terms.get(&Var::Input(i))?;
        if f.expr.terms.len() != 1 {
            return None;
        }
        // min over the box of c x_i + k: at lo for c > 0, at hi for c < 0.
        let at = if c.is_positive() {
            &st.bx[i].lo
        } else {
            &st.bx[i].hi
        };
        let m = c * at + &f.expr.constant;
        m.is_positive().then_some((j, m))
    })
}

fn le(expr: LinearExpr) -> LinearAtom {
    LinearAtom { expr, rel: Rel::Le }
}

/// `lo - x_i <= 0` or `x_i - hi <= 0`.
fn bound_row(i: usize, upper: bool, lo: &Rational, hi: &Rational) -> LinearAtom {
    let x = LinearExpr::var(Var::Input(i));
    let mut e = match upper {
        true => x,
        false => x.negated(),
    };
    e.constant = match upper {
        true => -hi.clone(),
        false => lo.clone(),
    };
    le(e)
}

fn linear_poly(e: &LinearExpr) -> Polynomial {
    let mut p = Polynomial::default();
    for (v, c) in &e.terms {
        if let Var::Input(i) = v {
            p.terms.insert(vec![(*i, 1)], c.clone());
        }
    }
    if !e.constant.is_zero() {
        p.terms.insert(Vec::new(), e.constant.clone());
    }
    p
}

/// The positive entries (divided by `scale`).
fn sparse_of(y: &[Rational], scale: Option<&Rational>) -> Sparse {
    y.iter()
        .enumerate()
        .filter(|(_, v)| v.is_positive())
        .map(|(i, v)| {
            let v = match scale {
                Some(s) => v / s,
                None => v.clone(),
            };
            (i, exact_text(&v))
        })
        .collect()
}

fn simplify(f: &Nnf, l: Lit) -> Nnf {
    f.simplify(&|m: Lit| (m.atom == l.atom).then_some(m.positive == l.positive))
}

/// Appends a fact as the checker does: one bounding a single input tightens the box.
fn add_fact(st: &mut St, f: LinearAtom) {
    if let [(Var::Input(i), c)] = f.expr.terms.iter().collect::<Vec<_>>().as_slice() {
        let b = -f.expr.constant.clone() / *c;
        if c.is_positive() && b < st.bx[*i].hi {
            st.bx[*i].hi = b;
        } else if c.is_negative() && b > st.bx[*i].lo {
            st.bx[*i].lo = b;
        }
    }
    st.facts.push(f);
}

fn show(a: &LinearAtom) -> String {
    format!("{:?}", Atom::of(a))
}
