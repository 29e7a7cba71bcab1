//! Proof certificates of `unsat` verdicts (format: `docs/certificate.md`), written from the
//! decisions the search records: the split tree, the multipliers that proved each phase fix,
//! exclusion and leaf, and the layer steps. Checked by the independent `dlguard-certcheck`.
//!
//! Not for: checking anything. The writer does no exact arithmetic (so that writing costs little);
//! every claim here is re-derived by the checker from the network and the specification, and a
//! recorded multiplier vector that does not prove its step makes the certificate invalid, never
//! a wrong verdict.
//!
//! Where floating point enters: the recorded multipliers are the LP's `f64` values, written as
//! their exact dyadic values (`MpE`), and input split points are the search's `f64` midpoints.
//! The search already checked each of them exactly against its own float rows, which contain
//! the exact ones (see the engine's module comment), so they prove the checker's exact rows too.

use crate::query::InputGroup;
use crate::spec::{LinearAtom, Rel, Var};
use serde::Serialize;

/// A sparse vector of positive multipliers: `(row index, exact value)`, increasing indices.
pub type Sparse = Vec<(usize, String)>;

/// The positive entries of a multiplier vector (float noise below zero is dropped, which keeps
/// a valid certificate valid: any non-negative vector is a multiplier vector).
pub fn sparse(y: &[f64]) -> Sparse {
    y.iter()
        .enumerate()
        .filter(|(_, &v)| v > 0.0 && v.is_finite())
        .map(|(i, &v)| (i, dyadic_text(v)))
        .collect()
}

/// The exact value of a finite `f64` as `MpE` (`M * 2^E`).
pub fn dyadic_text(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return "0".into();
    }
    let bits = x.to_bits();
    let exp_bits = ((bits >> 52) & 0x7ff) as i64;
    let frac = bits & ((1u64 << 52) - 1);
    let (mut m, mut e) = if exp_bits == 0 {
        (frac, -1074)
    } else {
        (frac | (1u64 << 52), exp_bits - 1075)
    };
    let tz = m.trailing_zeros();
    m >>= tz;
    e += i64::from(tz);
    let sign = if x < 0.0 { "-" } else { "" };
    format!("{sign}{m}p{e}")
}

#[derive(Clone, Copy, Debug, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    Active,
    Inactive,
}

#[derive(Clone, Copy, Debug, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Half {
    Low,
    High,
}

/// Which layer bounds an exclusion's relaxation uses (see the format's relaxation section).
#[derive(Clone, Copy, Debug, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum BoundsMethod {
    /// Interval bounds for the layer after the star's, back-substitution beyond.
    IntervalNext,
    /// Back-substitution for every layer.
    Backsub,
    /// Back-substitution, the layer after the star's from the search's cached relaxation of
    /// the star's layer (written as `backsub` with the exclusion's `next_relax`).
    #[serde(rename = "backsub")]
    Cached,
}

/// The unstable neurons of a star's layer as the cached next-layer bounds relaxed them:
/// `(neuron, l, u)`, the `[l, u]` of each one's triangle (exact text).
pub type NextRelax = std::sync::Arc<Vec<(usize, String, String)>>;

/// How an exclusion is proved: one row's lower bound is positive, or a Farkas vector.
#[derive(Clone, Debug, Serialize, PartialEq)]
#[serde(rename_all = "snake_case")]
pub enum ExcludedBy {
    Row(usize),
    Y(Sparse),
}

/// One recorded decision of a star.
#[derive(Clone, Debug, Serialize, PartialEq)]
#[serde(rename_all = "snake_case")]
pub enum Step {
    Fix {
        neuron: usize,
        phase: Phase,
        y: Sparse,
    },
    SplitOne {
        neuron: usize,
        kept: Phase,
        other: Box<Node>,
    },
    InputSplitOne {
        input: usize,
        at: String,
        kept: Half,
        other: Box<Node>,
    },
    Next {},
    Exclude {
        disjunct: usize,
        bounds: BoundsMethod,
        by: ExcludedBy,
        /// With [`BoundsMethod::Cached`]: the relaxation the next layer's bounds were built with.
        #[serde(skip_serializing_if = "Option::is_none")]
        next_relax: Option<NextRelax>,
    },
}

/// How a node's subtree ends.
#[derive(Clone, Debug, Serialize, PartialEq)]
#[serde(rename_all = "snake_case")]
pub enum End {
    Leaf(Vec<(usize, Sparse)>),
    Empty(Sparse),
    Split {
        neuron: usize,
        active: Box<Node>,
        inactive: Box<Node>,
    },
    InputSplit {
        input: usize,
        at: String,
        low: Box<Node>,
        high: Box<Node>,
    },
    Excluded,
    /// An all-regions run's leaf with reported regions: the live disjuncts refuted by a Farkas
    /// vector (as in [`End::Leaf`]) and those left open (their regions were reported).
    Regions {
        refuted: Vec<(usize, Sparse)>,
        open: Vec<usize>,
    },
    /// Not a certificate end: the search stopped here (timeout, or a counterexample elsewhere).
    /// A tree with an open end is never written.
    #[serde(skip)]
    Open,
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Node {
    pub steps: Vec<Step>,
    pub end: End,
}

impl Node {
    pub fn new(steps: Vec<Step>, end: End) -> Node {
        Node { steps, end }
    }

    /// The node's child nodes: the `other` sides of its one-sided splits, then its end's.
    fn children(&self) -> impl Iterator<Item = &Node> {
        let others = self.steps.iter().filter_map(|s| match s {
            Step::SplitOne { other, .. } | Step::InputSplitOne { other, .. } => Some(&**other),
            _ => None,
        });
        let ends: Vec<&Node> = match &self.end {
            End::Split {
                active, inactive, ..
            } => vec![active, inactive],
            End::InputSplit { low, high, .. } => vec![low, high],
            _ => Vec::new(),
        };
        others.chain(ends)
    }

    /// Whether the subtree is closed everywhere (no [`End::Open`]).
    pub fn complete(&self) -> bool {
        !matches!(self.end, End::Open) && self.children().all(Node::complete)
    }

    /// Counts of (nodes, leaves) in the subtree.
    pub fn size(&self) -> (usize, usize) {
        let own = (1, usize::from(matches!(self.end, End::Leaf(_))));
        self.children()
            .map(Node::size)
            .fold(own, |(n, l), (a, b)| (n + a, l + b))
    }

    /// The open (reported) disjunct regions in the subtree.
    pub fn open_regions(&self) -> usize {
        let own = match &self.end {
            End::Regions { open, .. } => open.len(),
            _ => 0,
        };
        own + self.children().map(Node::open_regions).sum::<usize>()
    }
}

/// An atom `Σ c X_i + Σ d Y_j + k <= 0` (`< 0` when strict), numbers as exact text.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Atom {
    pub x: Vec<(usize, String)>,
    pub y: Vec<(usize, String)>,
    pub k: String,
    pub strict: bool,
}

impl Atom {
    pub fn of(a: &LinearAtom) -> Atom {
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for (v, c) in &a.expr.terms {
            if num_traits::Zero::is_zero(c) {
                continue;
            }
            match v {
                Var::Input(i) => x.push((*i, logic::decimal::exact_text(c))),
                Var::Output(j) => y.push((*j, logic::decimal::exact_text(c))),
            }
        }
        Atom {
            x,
            y,
            k: logic::decimal::exact_text(&a.expr.constant),
            strict: a.rel == Rel::Lt,
        }
    }
}

/// One input group: its input atoms, its disjuncts' output atoms and the proof tree.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Group {
    pub input: Vec<Atom>,
    pub disjuncts: Vec<Vec<Atom>>,
    pub root: Node,
}

impl Group {
    pub fn of(g: &InputGroup, root: Node) -> Group {
        Group {
            input: g.input_atoms.iter().map(Atom::of).collect(),
            disjuncts: g
                .disjuncts
                .iter()
                .map(|d| d.atoms.iter().map(Atom::of).collect())
                .collect(),
            root,
        }
    }
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Body {
    pub groups: Vec<Group>,
    /// For a polynomial specification: how the groups cover its unsafe set.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cover: Option<Cover>,
}

/// The cover tree of a polynomial property with its root box (docs/certificate.md,
/// "Polynomial specifications"; written by `poly::certificate`).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Cover {
    #[serde(rename = "box")]
    pub bx: Vec<(String, String)>,
    pub root: CNode,
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CNode {
    pub steps: Vec<CStep>,
    pub end: CEnd,
}

/// A factor of a product: a fact (`"f"`, its index).
pub type Factor = (&'static str, usize);

#[derive(Clone, Debug, Serialize, PartialEq)]
#[serde(rename_all = "snake_case")]
pub enum CStep {
    Derive {
        row: Atom,
        y: Sparse,
    },
    Relax {
        lit: usize,
        row: Atom,
        products: Vec<(String, Factor, Factor)>,
        squares: Vec<(String, Atom)>,
    },
}

#[derive(Clone, Debug, Serialize, PartialEq)]
#[serde(rename_all = "snake_case")]
pub enum CEnd {
    Case {
        atom: JPoly,
        pos: Box<CNode>,
        neg: Box<CNode>,
    },
    Empty(Sparse),
    False,
    Group(usize),
}

/// A polynomial atom as the format writes it.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct JPoly {
    pub terms: Vec<(Vec<(usize, u32)>, String)>,
    pub strict: bool,
}

/// FNV-1a, 64 bits (the format's file hashes; they catch mismatched or damaged files only).
pub fn fnv64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// [`fnv64`] as the format writes it: 16 lower-case hex digits.
pub fn fnv64_hex(bytes: &[u8]) -> String {
    format!("{:016x}", fnv64(bytes))
}

/// The certificate file: the header line, then the body. `layers`: per affine layer, its
/// outputs and whether a ReLU follows.
pub fn write(
    body: &Body,
    net_inputs: usize,
    layers: &[(usize, bool)],
    onnx: &[u8],
    spec: &[u8],
) -> Result<Vec<u8>, String> {
    write_part(body, net_inputs, layers, (onnx, spec), None)
}

/// A sharded run's part of a certificate (`crate::shard`): which shard, of how many input
/// groups, and the run's fingerprint. Written into the header as `"shard"`, a field the checker
/// does not know, so that the part (which holds the proof trees of its own groups only) is never
/// accepted as a proof of the whole property; `dlguard merge` splices the parts into the whole
/// run's certificate.
#[derive(Clone, Debug)]
pub struct PartHeader {
    pub shard: crate::shard::Shard,
    pub items: usize,
    pub fingerprint: String,
}

/// [`write`], with the header of a shard's part when `part` is given.
pub fn write_part(
    body: &Body,
    net_inputs: usize,
    layers: &[(usize, bool)],
    (onnx, spec): (&[u8], &[u8]),
    part: Option<&PartHeader>,
) -> Result<Vec<u8>, String> {
    if let Some(i) = body.groups.iter().position(|g| !g.root.complete()) {
        return Err(format!(
            "the proof tree of input group {i} is incomplete (the search stopped early)"
        ));
    }
    let text = serde_json::to_vec(body).map_err(|e| e.to_string())?;
    // With open regions the claim is that every counterexample lies in one of them.
    let regions: usize = body.groups.iter().map(|g| g.root.open_regions()).sum();
    let header = serde_json::json!({
        "format": "dlguard-certificate",
        "version": 1,
        "verdict": if regions > 0 { "regions" } else { "unsat" },
        "network": {
            "inputs": net_inputs,
            "layers": layers,
            "fnv64": fnv64_hex(onnx),
        },
        "spec": {"fnv64": fnv64_hex(spec)},
        "body": {"bytes": text.len(), "fnv64": fnv64_hex(&text)},
    });
    let mut header = header;
    if let Some(p) = part {
        header["shard"] = serde_json::json!({
            "index": p.shard.index,
            "count": p.shard.count,
            "items": p.items,
            "fingerprint": p.fingerprint,
        });
    }
    let mut out = serde_json::to_vec(&header).map_err(|e| e.to_string())?;
    out.push(b'\n');
    out.extend(text);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(t: &str) -> f64 {
        let (m, e) = t.split_once('p').expect("p form");
        let m: i64 = m.parse().expect("mantissa");
        let e: i32 = e.parse().expect("exponent");
        m as f64 * 2f64.powi(e)
    }

    #[test]
    fn dyadic_text_is_the_exact_value() {
        for &x in &[
            0.75,
            -3.0,
            0.1,
            1e-300,
            5e-324,
            1.5e300,
            -2.0f64.powi(-1074) * 3.0,
        ] {
            let t = dyadic_text(x);
            // `m * 2^e` with at most 53 bits of m is exact in f64 (powi of 2 is exact in range).
            let (m, e) = t.split_once('p').unwrap();
            let m: i64 = m.parse().unwrap();
            assert!(m % 2 != 0, "{t}: mantissa not reduced");
            if e.parse::<i32>().unwrap() > -1000 {
                assert_eq!(parse(&t), x, "{t}");
            }
        }
        assert_eq!(dyadic_text(0.75), "3p-2");
        assert_eq!(dyadic_text(-8.0), "-1p3");
        assert_eq!(
            sparse(&[0.0, 0.5, -1e-18, 2.0]),
            vec![(1, "1p-1".into()), (3, "1p1".into())]
        );
    }

    #[test]
    fn fnv64_matches_the_reference_values() {
        assert_eq!(fnv64(b""), 0xcbf29ce484222325);
        assert_eq!(fnv64(b"a"), 0xaf63dc4c8601ec8c);
    }

    #[test]
    fn an_open_tree_is_not_written() {
        let open = Node::new(vec![], End::Open);
        let closed = Node::new(vec![], End::Excluded);
        let split = |a: Node, b: Node| {
            Node::new(
                vec![Step::Next {}],
                End::Split {
                    neuron: 0,
                    active: Box::new(a),
                    inactive: Box::new(b),
                },
            )
        };
        assert!(split(closed.clone(), closed.clone()).complete());
        assert!(!split(closed.clone(), open.clone()).complete());
        let body = Body {
            groups: vec![Group {
                input: vec![],
                disjuncts: vec![],
                root: split(open, closed),
            }],
            cover: None,
        };
        assert!(write(&body, 1, &[(1, false)], b"", b"").is_err());
    }
}
