//! The walk over one group's tree (docs/certificate.md, "Nodes"): the state of a node, every
//! step and end with the check it must pass, and the Farkas and bound checks. Nodes are taken
//! from an explicit stack, so a deep tree costs memory, not native stack.

use crate::affine::{shown, Acc, DForm, Form, InBox, QForm, Row};
use crate::atom::Atom;
use crate::cert::{BoundsMethod, By, End, Exclude, Fix, Half, Node, PhaseName, Sparse, Step};
use crate::fast::FloatForms;
use crate::number::{self, Dyadic, Num};
use crate::onnx::Network;
use crate::relax::{Bounds, Phase, View};
use num_bigint::BigInt;
use num_integer::Integer;
use num_rational::BigRational;
use num_traits::{One, Signed, Zero};
use std::rc::Rc;

/// What a walk did, for the summary line.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    /// The open regions of a `regions` certificate (`regions` ends), in walk order.
    pub regions: Vec<OpenRegion>,
    pub nodes: u64,
    pub leaves: u64,
    pub farkas: u64,
    pub bound_checks: u64,
    pub excludes: u64,
    /// Exclusions the float tier did not prove, checked by the exact rules.
    pub exact_excludes: u64,
}

/// A region a `regions` certificate leaves open: every counterexample of the group lies in
/// one of them. `path` is its node (`group G / root...`), `lo`/`hi` its box, `pattern` the
/// phases of every ReLU layer (1 active, 0 inactive), `disjunct` the group's disjunct.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct OpenRegion {
    pub path: String,
    pub lo: Vec<String>,
    pub hi: Vec<String>,
    pub pattern: Vec<Vec<u8>>,
    pub disjunct: usize,
}

/// Where a check failed (`at`, e.g. `root.split(active).steps[4] (fix neuron 12 ...)`) and why.
#[derive(Debug)]
pub struct Fail {
    pub at: String,
    pub reason: String,
}

/// Reads a sparse vector over `n` rows: strictly increasing indices, positive numbers.
pub(crate) fn sparse(y: &Sparse, n: usize) -> Result<Vec<(usize, Num)>, String> {
    let mut out: Vec<(usize, Num)> = Vec::new();
    for (i, v) in y {
        if out.last().is_some_and(|(j, _)| j >= i) {
            return Err(format!(
                "multiplier indices are not strictly increasing at {i}"
            ));
        }
        if *i >= n {
            return Err(format!("multiplier index {i} is out of range ({n} rows)"));
        }
        let v = number::parse(v)?;
        if !v.is_positive() {
            return Err(format!("multiplier {i} is not positive"));
        }
        out.push((*i, v));
    }
    Ok(out)
}

/// A ReLU layer the walk has left: its forms and phases.
type PastLayer = (Rc<Vec<DForm>>, Vec<Phase>);

#[derive(Clone)]
struct State {
    bx: InBox,
    rows: Vec<Row>,
    k: usize,
    z: Rc<Vec<DForm>>,
    phase: Vec<Phase>,
    live: Vec<bool>,
    /// The relaxation's bounds per method, valid until the box, `k` or a phase changes.
    cache: [Option<Rc<Bounds>>; 2],
    /// The ReLU layers before `k`: their forms and (all decided) phases, for the phase rows a
    /// `leaf` may use.
    past: Rc<Vec<PastLayer>>,
}

impl State {
    /// Sets neuron `j`'s phase and, for a split, appends its phase row (`-z_j` active, `z_j`
    /// inactive). `j` is a neuron of layer `k`.
    fn decide(&mut self, j: usize, p: PhaseName, row: bool) {
        self.phase[j] = match p {
            PhaseName::Active => Phase::Active,
            PhaseName::Inactive => Phase::Inactive,
        };
        if row {
            let z = &self.z[j];
            let r = if p == PhaseName::Active {
                z.neg()
            } else {
                z.clone()
            };
            self.rows.push(Row::D(Rc::new(r)));
        }
        self.cache = [None, None];
    }
}

/// A node's path from the root, rendered only when a check fails.
struct Path {
    parent: Option<Rc<Path>>,
    seg: String,
}

fn render(p: &Path) -> String {
    match &p.parent {
        None => p.seg.clone(),
        Some(parent) => {
            let mut segs = vec![p.seg.as_str()];
            let mut cur = Some(parent);
            while let Some(n) = cur {
                segs.push(&n.seg);
                cur = n.parent.as_ref();
            }
            segs.into_iter().rev().collect()
        }
    }
}

fn child(p: &Rc<Path>, seg: String) -> Rc<Path> {
    Rc::new(Path {
        parent: Some(p.clone()),
        seg,
    })
}

/// A node to check from step `from` on, in state `st`.
struct Item<'a>(&'a Node, usize, State, Rc<Path>);

/// Layer forms and the float tier's copy of them (`None`: not `f64`-finite).
type FormsCache = (Rc<Vec<DForm>>, Option<Rc<FloatForms>>);

pub struct Walk<'a> {
    net: &'a Network,
    disjuncts: Vec<Vec<Atom>>,
    counts: Counts,
    /// The float tier's copy of the last layer forms it read (holding the `Rc` keeps its
    /// address from being reused by other forms); `None` inside: they are not `f64`-finite.
    forms: Option<FormsCache>,
    /// Try the relaxation's float tier before its exact rules (`crate::Options::float_tier`).
    float_tier: bool,
    /// `regions` ends are allowed (the header's verdict is `regions`).
    allow_regions: bool,
}

impl<'a> Walk<'a> {
    /// Builds the root state from the group's atoms and walks the tree.
    pub fn group(
        net: &'a Network,
        input: &[Atom],
        disjuncts: Vec<Vec<Atom>>,
        root: &'a Node,
        counts: Counts,
        float_tier: bool,
        allow_regions: bool,
    ) -> Result<Counts, Fail> {
        let n_x = net.inputs;
        let mut lo: Vec<Option<BigRational>> = vec![None; n_x];
        let mut hi = lo.clone();
        let mut rows = Vec::new();
        for a in input {
            match a.input_bound() {
                Some((j, true, v)) => hi[j] = Some(hi[j].take().map_or(v.clone(), |h| h.min(v))),
                Some((j, false, v)) => lo[j] = Some(lo[j].take().map_or(v.clone(), |l| l.max(v))),
                None => rows.push(Row::Q(Rc::new(x_form(a, n_x)))),
            }
        }
        if let Some(i) = (0..n_x).find(|i| lo[*i].is_none() || hi[*i].is_none()) {
            return Err(Fail {
                at: "input".into(),
                reason: format!("X_{i} needs a lower and an upper bound"),
            });
        }
        let (lo, hi): (Vec<_>, Vec<_>) = (
            lo.into_iter().flatten().collect(),
            hi.into_iter().flatten().collect(),
        );
        let first = &net.layers[0];
        let st = State {
            bx: InBox::new(&lo, &hi),
            rows,
            k: 0,
            z: Rc::new(first.forms()),
            phase: vec![Phase::Undecided; first.outputs()],
            live: vec![true; disjuncts.len()],
            cache: [None, None],
            past: Rc::new(Vec::new()),
        };
        let mut w = Walk {
            net,
            disjuncts,
            counts,
            forms: None,
            float_tier,
            allow_regions,
        };
        let path = Rc::new(Path {
            parent: None,
            seg: "root".into(),
        });
        let mut stack = vec![Item(root, 0, st, path)];
        while let Some(it) = stack.pop() {
            w.item(it, &mut stack)?;
        }
        Ok(w.counts)
    }

    fn item(
        &mut self,
        Item(node, from, mut st, path): Item<'a>,
        stack: &mut Vec<Item<'a>>,
    ) -> Result<(), Fail> {
        self.counts.nodes += u64::from(from == 0);
        for (i, step) in node.steps.iter().enumerate().skip(from) {
            let k = st.k;
            let fail = |reason| Fail {
                at: format!("{}.steps[{i}] ({})", render(&path), describe(step, k)),
                reason,
            };
            let split = match step {
                Step::Fix(f) => self.fix(&mut st, f).map(|_| None),
                Step::Next(_) => self.next(&mut st).map(|_| None),
                Step::Exclude(e) => self.exclude(&mut st, e).map(|_| None),
                Step::SplitOne(s) => self.split(&st, s.neuron).map(|(a, n)| match s.kept {
                    PhaseName::Active => Some((a, n, &*s.other)),
                    PhaseName::Inactive => Some((n, a, &*s.other)),
                }),
                Step::InputSplitOne(s) => {
                    self.halves(&st, s.input, &s.at).map(|(l, h)| match s.kept {
                        Half::Low => Some((l, h, &*s.other)),
                        Half::High => Some((h, l, &*s.other)),
                    })
                }
            };
            if let Some((kept, other, other_node)) = split.map_err(fail)? {
                stack.push(Item(node, i + 1, kept, path.clone()));
                stack.push(Item(
                    other_node,
                    0,
                    other,
                    child(&path, format!(".steps[{i}].other")),
                ));
                return Ok(());
            }
        }
        let tag = |what: String| move |reason| (what, reason);
        let children = match &node.end {
            End::Leaf(entries) => self.leaf(&st, entries).map(|_| None),
            End::Empty(y) => self
                .farkas(&st, y, 0, &mut |_| unreachable())
                .map(|_| None)
                .map_err(tag("empty".into())),
            End::Regions(_) if !self.allow_regions => Err((
                "regions".into(),
                "an open region in an unsat certificate (header verdict `regions` needed)".into(),
            )),
            End::Regions(r) => self.leaf_with_open(&st, &r.refuted, &r.open).map(|_| {
                let pattern = self.pattern(&st);
                let (lo, hi) = (0..st.bx.dim())
                    .map(|i| {
                        let (l, h) = st.bx.bounds(i);
                        (l.to_string(), h.to_string())
                    })
                    .unzip::<_, _, Vec<_>, Vec<_>>();
                for d in &r.open {
                    self.counts.regions.push(OpenRegion {
                        path: render(&path),
                        lo: lo.clone(),
                        hi: hi.clone(),
                        pattern: pattern.clone(),
                        disjunct: *d,
                    });
                }
                None
            }),
            End::Excluded => match st.live.iter().position(|l| *l) {
                Some(d) => Err(("excluded".into(), format!("disjunct {d} is still live"))),
                None => Ok(None),
            },
            End::Split(s) => self
                .split(&st, s.neuron)
                .map(|(a, n)| {
                    Some([
                        (&*s.active, a, "split(active)"),
                        (&*s.inactive, n, "split(inactive)"),
                    ])
                })
                .map_err(tag(format!("split neuron {} of layer {}", s.neuron, st.k))),
            End::InputSplit(s) => self
                .halves(&st, s.input, &s.at)
                .map(|(l, h)| {
                    Some([
                        (&*s.low, l, "input_split(low)"),
                        (&*s.high, h, "input_split(high)"),
                    ])
                })
                .map_err(tag(format!("input_split X_{}", s.input))),
        };
        let children = children.map_err(|(what, reason)| Fail {
            at: format!("{}.end ({what})", render(&path)),
            reason,
        })?;
        match children {
            None => self.counts.leaves += 1,
            Some(cs) => {
                for (n, s, seg) in cs.into_iter().rev() {
                    stack.push(Item(n, 0, s, child(&path, format!(".{seg}"))));
                }
            }
        }
        Ok(())
    }

    /// Neuron `j` of layer `k` must be undecided, in a ReLU layer.
    fn undecided(&self, st: &State, j: usize) -> Result<(), String> {
        if !self.net.layers[st.k].relu {
            return Err(format!("layer {} has no ReLU", st.k));
        }
        match st.phase.get(j) {
            None => Err(format!("layer {} has {} neurons", st.k, st.phase.len())),
            Some(Phase::Undecided) => Ok(()),
            Some(_) => Err(format!("neuron {j} is already decided")),
        }
    }

    fn all_decided(&self, st: &State) -> Result<(), String> {
        match st.phase.iter().position(|p| *p == Phase::Undecided) {
            Some(j) if self.net.layers[st.k].relu => {
                Err(format!("neuron {j} of layer {} is undecided", st.k))
            }
            _ => Ok(()),
        }
    }

    /// `s = ±z_j` is `>= 0` on the node: `min over B of s + Σ y_i r_i >= 0`.
    fn fix(&mut self, st: &mut State, f: &Fix) -> Result<(), String> {
        self.undecided(st, f.neuron)?;
        let z = &st.z[f.neuron];
        let s = if f.phase == PhaseName::Active {
            z.clone()
        } else {
            z.neg()
        };
        let y = sparse(&f.y, st.rows.len())?;
        self.counts.bound_checks += 1;
        let m = self.sum(st, &y, Some(&s), &mut |_| unreachable())?;
        if m.is_negative() {
            return Err(format!(
                "bound check fails: min over the box is {}, must be >= 0",
                shown(&m)
            ));
        }
        st.decide(f.neuron, f.phase, false);
        Ok(())
    }

    /// The two children of a neuron split: (active, inactive).
    fn split(&self, st: &State, j: usize) -> Result<(State, State), String> {
        self.undecided(st, j)?;
        let (mut a, mut n) = (st.clone(), st.clone());
        a.decide(j, PhaseName::Active, true);
        n.decide(j, PhaseName::Inactive, true);
        Ok((a, n))
    }

    /// The two halves of an input split: (low, high).
    fn halves(&self, st: &State, i: usize, at: &str) -> Result<(State, State), String> {
        if i >= self.net.inputs {
            return Err(format!("there are {} inputs", self.net.inputs));
        }
        let v = number::parse_rational(at)?;
        let (mut low, mut high) = (st.clone(), st.clone());
        low.bx.cut(i, &v, true);
        high.bx.cut(i, &v, false);
        low.cache = [None, None];
        high.cache = [None, None];
        Ok((low, high))
    }

    /// `z := W_{k+1} h + b_{k+1}`, exactly.
    fn next(&self, st: &mut State) -> Result<(), String> {
        self.all_decided(st)?;
        let layer = self
            .net
            .layers
            .get(st.k + 1)
            .ok_or(format!("layer {} is the last layer", st.k))?;
        let relu = self.net.layers[st.k].relu;
        let z = layer.w.iter().zip(&layer.b).map(|(w, b)| {
            let h = w.iter().zip(&st.phase);
            let w: Vec<Dyadic> = h
                .map(|(w, p)| {
                    if relu && *p == Phase::Inactive {
                        Dyadic::zero()
                    } else {
                        w.clone()
                    }
                })
                .collect();
            let mut f = DForm::combine(&w, &st.z, self.net.inputs);
            f.k = f.k.add(b);
            f
        });
        let z = Rc::new(z.collect());
        if relu {
            let old = std::mem::replace(&mut st.z, z);
            let phase = std::mem::take(&mut st.phase);
            Rc::make_mut(&mut st.past).push((old, phase));
        } else {
            st.z = z;
        }
        st.phase = vec![Phase::Undecided; layer.outputs()];
        st.k += 1;
        st.cache = [None, None];
        Ok(())
    }

    /// The exact minimum over the box of `base + Σ y_i r_i`, where `r_i` is a row of the state
    /// for `i < |R|` and `extra(i - |R|)` after them.
    fn sum(
        &self,
        st: &State,
        y: &[(usize, Num)],
        base: Option<&DForm>,
        extra: &mut dyn FnMut(usize) -> Result<QForm, String>,
    ) -> Result<BigRational, String> {
        let mut acc = Acc::new(self.net.inputs);
        if let Some(b) = base {
            acc.add_d(&Num::D(Dyadic::int(1)), b);
        }
        for (i, v) in y {
            match st.rows.get(*i) {
                Some(r) => acc.add_row(v, r),
                None => acc.add_q(v, &extra(*i - st.rows.len())?),
            }
        }
        Ok(acc.min(&st.bx))
    }

    /// A Farkas check of `y` over the rows of the state followed by `n_extra` more rows.
    fn farkas(
        &mut self,
        st: &State,
        y: &Sparse,
        n_extra: usize,
        extra: &mut dyn FnMut(usize) -> Result<QForm, String>,
    ) -> Result<(), String> {
        self.farkas_strict(st, y, n_extra, extra, &|_| false)
    }

    /// [`Walk::farkas`], where the extra rows `strict(i)` are strict (`< 0`): a minimum of 0
    /// then passes too if one of them has a positive multiplier.
    fn farkas_strict(
        &mut self,
        st: &State,
        y: &Sparse,
        n_extra: usize,
        extra: &mut dyn FnMut(usize) -> Result<QForm, String>,
        strict: &dyn Fn(usize) -> bool,
    ) -> Result<(), String> {
        let y = sparse(y, st.rows.len() + n_extra)?;
        let m = self.sum(st, &y, None, extra)?;
        self.counts.farkas += 1;
        let n = st.rows.len();
        let strict_weight = || y.iter().any(|(i, _)| *i >= n && strict(*i - n));
        match m.is_positive() || (m.is_zero() && strict_weight()) {
            true => Ok(()),
            false => Err(format!(
                "Farkas check fails: min over the box is {}, must be > 0 (or 0 with weight on a strict atom)",
                shown(&m)
            )),
        }
    }

    /// One Farkas check per live disjunct, over `R` and its atoms with `Y = h(x)`.
    fn leaf(&mut self, st: &State, entries: &[(usize, Sparse)]) -> Result<(), (String, String)> {
        self.leaf_with_open(st, entries, &[])
    }

    /// A `leaf`, except that the disjuncts `open` (increasing, none of them refuted) are left
    /// open: the live set must be exactly the refuted and the open ones.
    fn leaf_with_open(
        &mut self,
        st: &State,
        entries: &[(usize, Sparse)],
        open: &[usize],
    ) -> Result<(), (String, String)> {
        let leaf = |r| ("leaf".to_string(), r);
        self.all_decided(st).map_err(leaf)?;
        if st.k + 1 != self.net.layers.len() {
            return Err(leaf(format!("layer {} is not the last layer", st.k)));
        }
        let live: Vec<usize> = (0..st.live.len()).filter(|d| st.live[*d]).collect();
        let increasing = |v: &[usize]| v.windows(2).all(|w| w[0] < w[1]);
        let mut listed: Vec<usize> = entries.iter().map(|e| e.0).collect();
        if !increasing(&listed) || !increasing(open) {
            return Err(leaf("refuted and open disjuncts must be increasing".into()));
        }
        listed.extend_from_slice(open);
        listed.sort_unstable();
        if live != listed {
            return Err(leaf(format!(
                "the entries are for disjuncts {listed:?}, the live disjuncts are {live:?}"
            )));
        }
        let relu = self.net.layers[st.k].relu;
        // After the atoms: the phase rows of every earlier ReLU layer, then of layer k (each
        // neuron decided: `-z_j` active, `z_j` inactive).
        let mut phase_rows: Vec<(&DForm, Phase)> = Vec::new();
        for (z, phase) in st.past.iter() {
            phase_rows.extend(z.iter().zip(phase.iter().copied()));
        }
        if relu {
            phase_rows.extend(st.z.iter().zip(st.phase.iter().copied()));
        }
        for (d, y) in entries {
            let atoms = std::mem::take(&mut self.disjuncts[*d]);
            let n_atoms = atoms.len();
            let mut row = |a: usize| {
                if a >= n_atoms {
                    let (z, p) = phase_rows
                        .get(a - n_atoms)
                        .ok_or("multiplier index out of range")?;
                    let r = if *p == Phase::Active {
                        z.neg()
                    } else {
                        (*z).clone()
                    };
                    return Ok(r.to_rational());
                }
                let (mut c, den) = scaled_y(&atoms[a], self.net.outputs());
                for (c, p) in c.iter_mut().zip(&st.phase) {
                    if relu && *p == Phase::Inactive {
                        *c = Dyadic::zero(); // h_j = 0
                    }
                }
                Ok(with_x(
                    &atoms[a],
                    DForm::combine(&c, &st.z, self.net.inputs),
                    &den,
                ))
            };
            let strict = |a: usize| atoms.get(a).is_some_and(|t| t.strict);
            let n_extra = n_atoms + phase_rows.len();
            let r = self.farkas_strict(st, y, n_extra, &mut row, &strict);
            self.disjuncts[*d] = atoms;
            r.map_err(|r| (format!("leaf, disjunct {d}"), r))?;
        }
        Ok(())
    }

    /// The phases of every ReLU layer up to `k` (1 active, 0 inactive; all decided).
    fn pattern(&self, st: &State) -> Vec<Vec<u8>> {
        let code = |p: &Phase| u8::from(*p == Phase::Active);
        let mut out: Vec<Vec<u8>> = st
            .past
            .iter()
            .map(|(_, ph)| ph.iter().map(code).collect())
            .collect();
        if self.net.layers[st.k].relu {
            out.push(st.phase.iter().map(code).collect());
        }
        out
    }

    fn exclude(&mut self, st: &mut State, e: &Exclude) -> Result<(), String> {
        self.counts.excludes += 1;
        let d = e.disjunct;
        if !st.live.get(d).copied().unwrap_or(false) {
            return Err(format!("disjunct {d} is not live (or does not exist)"));
        }
        let interval = e.bounds == BoundsMethod::IntervalNext;
        let given = match &e.next_relax {
            Some(_) if interval => return Err("next_relax needs the backsub method".into()),
            Some(r) => Some(next_relax(r)?),
            None => None,
        };
        // Bounds with a given relaxation are the exclusion's own (never cached).
        let slot = usize::from(e.bounds == BoundsMethod::Backsub);
        let forms = match (&self.forms, self.float_tier) {
            (Some((z, f)), true) if Rc::ptr_eq(z, &st.z) => f.clone(),
            (_, true) => {
                let f = FloatForms::new(&st.z).map(Rc::new);
                self.forms = Some((st.z.clone(), f.clone()));
                f
            }
            (_, false) => None,
        };
        let view = View {
            net: self.net,
            bx: &st.bx,
            k: st.k,
            z: &st.z,
            phase: &st.phase,
            forms,
        };
        // The float tier first (rule 6), then, if its bounds do not prove the exclusion, the
        // exact rules; the cache keeps whichever bounds proved the last one.
        let g = given.as_deref();
        let mut bounds = match (&st.cache[slot], g) {
            (Some(b), None) => b.clone(),
            _ => Rc::new(view.bounds(interval, self.float_tier, g)?),
        };
        let mut r = self.excluded_by(st, &view, &bounds, d, &e.by);
        if r.is_err() && bounds.fast() {
            self.counts.exact_excludes += 1;
            bounds = Rc::new(view.bounds(interval, false, g)?);
            r = self.excluded_by(st, &view, &bounds, d, &e.by);
        }
        r?;
        if g.is_none() {
            st.cache[slot] = Some(bounds);
        }
        st.live[d] = false;
        Ok(())
    }

    /// Whether `by` excludes disjunct `d` with the relaxation's `bounds`.
    fn excluded_by(
        &mut self,
        st: &State,
        view: &View,
        bounds: &Bounds,
        d: usize,
        by: &By,
    ) -> Result<(), String> {
        let atoms = std::mem::take(&mut self.disjuncts[d]);
        let (last, n_y) = (self.net.layers.len() - 1, self.net.outputs());
        let mut ell = |a: usize| -> Result<QForm, String> {
            let atom = atoms
                .get(a)
                .ok_or_else(|| format!("disjunct {d} has {} atoms", atoms.len()))?;
            let (c, den) = scaled_y(atom, n_y);
            let lower = match view.lower_fast(bounds, last, &c) {
                Some(f) => f,
                None => view.lower(bounds, last, c, Dyadic::zero())?,
            };
            Ok(with_x(atom, lower, &den))
        };
        let r = match by {
            By::Row(r) => ell(*r).and_then(|l| match st.bx.min_q(&l) {
                m if m.is_positive() => Ok(()),
                m => Err(format!(
                    "min over the box of the lower bound of atom {r} is {}, must be > 0",
                    shown(&m)
                )),
            }),
            By::Y(y) => self.farkas(st, y, atoms.len(), &mut ell),
        };
        self.disjuncts[d] = atoms;
        r
    }
}

/// An exclusion's `next_relax`: strictly increasing neurons, each `[l, u]` with `l < 0 < u`,
/// read exactly and rounded outward to `f64` (a wider interval is as valid).
fn next_relax(r: &[(usize, String, String)]) -> Result<Vec<(usize, Dyadic, Dyadic)>, String> {
    let mut out: Vec<(usize, Dyadic, Dyadic)> = Vec::with_capacity(r.len());
    for (j, l, u) in r {
        if out.last().is_some_and(|p| p.0 >= *j) {
            return Err(format!("next_relax: neuron {j} is not in increasing order"));
        }
        let f = |t: &str, dir| {
            let rounded = match number::parse(t)? {
                Num::D(d) => number::round_dyadic(&d, dir),
                Num::Q(q) => number::round_rational(&q, dir),
            };
            rounded.ok_or_else(|| format!("next_relax: {t} is beyond the f64 range"))
        };
        let (l, u) = (f(l, number::Dir::Down)?, f(u, number::Dir::Up)?);
        if !(l.is_negative() && u.is_positive()) {
            return Err(format!(
                "next_relax: neuron {j}'s [l, u] does not contain 0 inside"
            ));
        }
        out.push((*j, l, u));
    }
    Ok(out)
}

fn unreachable() -> Result<QForm, String> {
    Err("multiplier index out of range".into())
}

fn describe(step: &Step, k: usize) -> String {
    match step {
        Step::Fix(f) => {
            format!("fix neuron {} of layer {k} {:?}", f.neuron, f.phase).to_lowercase()
        }
        Step::SplitOne(s) => format!("split_one neuron {} of layer {k}", s.neuron),
        Step::InputSplitOne(s) => format!("input_split_one X_{}", s.input),
        Step::Next(_) => format!("next from layer {k}"),
        Step::Exclude(e) => format!("exclude disjunct {}", e.disjunct),
    }
}

/// `Σ c X_i + k` of an atom (its `y` part left out).
pub(crate) fn x_form(a: &Atom, n: usize) -> QForm {
    let mut c = vec![BigRational::zero(); n];
    for (i, v) in &a.x {
        c[*i] = v.clone();
    }
    Form { c, k: a.k.clone() }
}

/// The atom's `y` coefficients times their common denominator `D`, as dyadics, and `D`.
fn scaled_y(a: &Atom, n_y: usize) -> (Vec<Dyadic>, BigInt) {
    let den = a.y.iter().fold(BigInt::one(), |d, (_, q)| d.lcm(q.denom()));
    let mut c = vec![Dyadic::zero(); n_y];
    for (j, q) in &a.y {
        c[*j] = Dyadic::int(q.numer() * (&den / q.denom()));
    }
    (c, den)
}

/// `Σ c X_i + k + f(x) / D`: an atom with its `y` part replaced by `f / D` (affine in `x`).
fn with_x(a: &Atom, f: DForm, den: &BigInt) -> QForm {
    let mut r = x_form(a, f.c.len());
    let den = BigRational::from_integer(den.clone());
    let f = f.to_rational();
    for (s, c) in r.c.iter_mut().zip(f.c) {
        *s += c / &den;
    }
    r.k += f.k / den;
    r
}
