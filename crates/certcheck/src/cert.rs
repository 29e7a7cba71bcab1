//! The certificate file as docs/certificate.md lays it out: a one-line JSON header and a JSON
//! body of exactly `header.body.bytes` bytes, read with serde into the types below (every
//! object rejects unknown fields), plus the FNV-1a hash the header records.

use crate::atom::Atom;
use crate::number::parse_rational;
use num_rational::BigRational;
use num_traits::Zero;
use serde::Deserialize;

/// Certificate bodies nest at most this deep (arrays and objects; a tree node is about four).
pub const MAX_DEPTH: usize = 100_000;

/// FNV-1a, 64 bits.
pub fn fnv64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct Header {
    pub format: String,
    pub version: u64,
    pub verdict: String,
    pub network: NetworkHeader,
    pub spec: Hash,
    pub body: BodyHeader,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct NetworkHeader {
    pub inputs: usize,
    pub layers: Vec<(usize, bool)>,
    pub fnv64: String,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct Hash {
    pub fnv64: String,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct BodyHeader {
    pub bytes: u64,
    pub fnv64: String,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct Body {
    pub groups: Vec<Group>,
    /// The cover tree of a polynomial specification (`None` for VNN-LIB).
    #[serde(default)]
    pub cover: Option<Cover>,
}

/// How the groups cover a polynomial specification's unsafe set ([`crate::poly`]).
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct Cover {
    /// `[lo, hi]` per input, each implied by a top-level literal of the unsafe set.
    #[serde(rename = "box")]
    pub bx: Vec<(String, String)>,
    pub root: CNode,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct CNode {
    pub steps: Vec<CStep>,
    pub end: CEnd,
}

#[derive(Deserialize, Debug)]
#[serde(rename_all = "snake_case")]
pub enum CStep {
    Derive(Derive),
    Relax(Relax),
}

/// A fact implied by the facts so far: `min over B of (-row + Σ y_i f_i) >= 0`.
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct Derive {
    pub row: JAtom,
    pub y: Sparse,
}

/// A fact implied by a known literal `p ⋈ 0`: `p - row = Σ λ f_a f_b + Σ λ s^2 + c`, `c >= 0`.
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct Relax {
    pub lit: usize,
    pub row: JAtom,
    #[serde(default)]
    pub products: Vec<(String, Factor, Factor)>,
    #[serde(default)]
    pub squares: Vec<(String, JAtom)>,
}

/// A non-positive affine form: fact `f` (`["f", j]`) or a box bound (`["lo", i]`: `lo_i - x_i`,
/// `["hi", i]`: `x_i - hi_i`).
pub type Factor = (FactorKind, usize);

#[derive(Deserialize, Debug, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FactorKind {
    F,
    Lo,
    Hi,
}

#[derive(Deserialize, Debug)]
#[serde(rename_all = "snake_case")]
pub enum CEnd {
    Case(Case),
    Empty(Sparse),
    False,
    Group(usize),
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct Case {
    pub atom: JPoly,
    pub pos: Box<CNode>,
    pub neg: Box<CNode>,
}

/// `Σ c m <= 0` (`< 0` when strict): monomials as `[[variable, exponent], ...]` (inputs
/// `0..n`, outputs `n..n+m`).
#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct JPoly {
    pub terms: Vec<(Vec<(usize, u32)>, String)>,
    pub strict: bool,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct Group {
    pub input: Vec<JAtom>,
    pub disjuncts: Vec<Vec<JAtom>>,
    pub root: Node,
}

/// `[[index, number], ...]`.
pub type Sparse = Vec<(usize, String)>;

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct JAtom {
    pub x: Sparse,
    pub y: Sparse,
    pub k: String,
    pub strict: bool,
}

impl JAtom {
    /// The atom, after checking that its indices increase and are in range and that no
    /// coefficient is zero.
    pub fn read(&self, n_x: usize, n_y: usize) -> Result<Atom, String> {
        let list = |v: &Sparse, n: usize, var: &str| {
            let mut out: Vec<(usize, BigRational)> = Vec::new();
            for (i, c) in v {
                if *i >= n || out.last().is_some_and(|(j, _)| j >= i) {
                    return Err(format!("{var} index {i} is out of range or not increasing"));
                }
                match parse_rational(c)? {
                    c if c.is_zero() => return Err(format!("{var}_{i} has a zero coefficient")),
                    c => out.push((*i, c)),
                }
            }
            Ok(out)
        };
        Ok(Atom {
            x: list(&self.x, n_x, "X")?,
            y: list(&self.y, n_y, "Y")?,
            k: parse_rational(&self.k)?,
            strict: self.strict,
        })
    }
}

/// A group's atoms: its input atoms (over `X` only) and its disjuncts.
pub type GroupAtoms = (Vec<Atom>, Vec<Vec<Atom>>);

impl Group {
    /// Reads the group's atoms; an error names the atom (`input[1]`, `disjuncts[0][2]`).
    pub fn atoms(&self, n_x: usize, n_y: usize) -> Result<GroupAtoms, (String, String)> {
        let input = self.input.iter().enumerate();
        let input = input.map(|(i, a)| a.read(n_x, 0).map_err(|e| (format!("input[{i}]"), e)));
        let mut disjuncts = Vec::new();
        for (d, atoms) in self.disjuncts.iter().enumerate() {
            let atoms = atoms.iter().enumerate();
            let read = atoms.map(|(i, a)| {
                a.read(n_x, n_y)
                    .map_err(|e| (format!("disjuncts[{d}][{i}]"), e))
            });
            disjuncts.push(read.collect::<Result<_, _>>()?);
        }
        Ok((input.collect::<Result<_, _>>()?, disjuncts))
    }
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct Node {
    pub steps: Vec<Step>,
    pub end: End,
}

#[derive(Deserialize, Debug, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum PhaseName {
    Active,
    Inactive,
}

#[derive(Deserialize, Debug, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Half {
    Low,
    High,
}

#[derive(Deserialize, Debug, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum BoundsMethod {
    IntervalNext,
    Backsub,
}

#[derive(Deserialize, Debug)]
#[serde(rename_all = "snake_case")]
pub enum Step {
    Fix(Fix),
    SplitOne(SplitOne),
    InputSplitOne(InputSplitOne),
    Next(NoFields),
    Exclude(Exclude),
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct NoFields {}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct Fix {
    pub neuron: usize,
    pub phase: PhaseName,
    pub y: Sparse,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct SplitOne {
    pub neuron: usize,
    pub kept: PhaseName,
    pub other: Box<Node>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct InputSplitOne {
    pub input: usize,
    pub at: String,
    pub kept: Half,
    pub other: Box<Node>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct Exclude {
    pub disjunct: usize,
    pub bounds: BoundsMethod,
    pub by: By,
    /// With `backsub`: `(neuron, l, u)` of layer `k`, the relaxation layer `k + 1`'s bounds
    /// are built with (docs/certificate.md, rule 4).
    #[serde(default)]
    pub next_relax: Option<Vec<(usize, String, String)>>,
}

#[derive(Deserialize, Debug)]
#[serde(rename_all = "snake_case")]
pub enum By {
    Row(usize),
    Y(Sparse),
}

#[derive(Deserialize, Debug)]
#[serde(rename_all = "snake_case")]
pub enum End {
    Leaf(Vec<(usize, Sparse)>),
    Empty(Sparse),
    Split(Split),
    InputSplit(InputSplit),
    Excluded,
    Regions(Regions),
}

/// An all-regions leaf: the live disjuncts refuted (as `leaf` entries) and those left open.
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct Regions {
    pub refuted: Vec<(usize, Sparse)>,
    pub open: Vec<usize>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct Split {
    pub neuron: usize,
    pub active: Box<Node>,
    pub inactive: Box<Node>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct InputSplit {
    pub input: usize,
    pub at: String,
    pub low: Box<Node>,
    pub high: Box<Node>,
}

/// Splits the file into its header and body and checks the header's own claims: format,
/// version, verdict, the body's length and hash, and the hashes of the two input files.
pub fn open<'a>(cert: &'a [u8], onnx: &[u8], vnnlib: &[u8]) -> Result<(Header, &'a [u8]), String> {
    let nl = cert
        .iter()
        .position(|b| *b == b'\n')
        .ok_or("no header line")?;
    let (head, body) = (&cert[..nl], &cert[nl + 1..]);
    let h: Header = serde_json::from_slice(head).map_err(|e| format!("header: {e}"))?;
    let ensure = |ok: bool, msg: String| if ok { Ok(()) } else { Err(msg) };
    let (f, v, verdict) = (&h.format, h.version, &h.verdict);
    ensure(
        f == "dlguard-certificate",
        format!("header: format is `{f}`, not `dlguard-certificate`"),
    )?;
    ensure(
        v == 1,
        format!("header: version {v} (this checker reads version 1)"),
    )?;
    ensure(
        verdict == "unsat" || verdict == "regions",
        format!("header: verdict `{verdict}` (`unsat` or `regions` are certified)"),
    )?;
    let (n, want) = (body.len() as u64, h.body.bytes);
    ensure(
        n >= want,
        format!("the body has {n} bytes, the header says {want}"),
    )?;
    ensure(
        n <= want,
        format!("{} trailing bytes after the body", n.saturating_sub(want)),
    )?;
    for (what, got, claimed) in [
        ("the network file", onnx, &h.network.fnv64),
        ("the VNN-LIB file", vnnlib, &h.spec.fnv64),
        ("the body", body, &h.body.fnv64),
    ] {
        let hash = format!("{:016x}", fnv64(got));
        ensure(
            &hash == claimed,
            format!("fnv64 of {what} is {hash}, the header says {claimed}"),
        )?;
    }
    Ok((h, body))
}

/// The deepest nesting of arrays and objects in a JSON text (strings skipped).
pub fn depth(json: &[u8]) -> usize {
    let (mut d, mut max, mut in_str, mut esc) = (0usize, 0usize, false, false);
    for &b in json {
        if in_str {
            (in_str, esc) = (esc || b != b'"', !esc && b == b'\\');
        } else {
            match b {
                b'"' => in_str = true,
                b'[' | b'{' => {
                    d += 1;
                    max = max.max(d);
                }
                b']' | b'}' => d = d.saturating_sub(1),
                _ => {}
            }
        }
    }
    max
}

/// Parses the body. The nesting must be bounded by the caller ([`depth`]) and the stack sized
/// for it: serde recurses once per level.
pub fn body(json: &[u8]) -> Result<Body, String> {
    let mut de = serde_json::Deserializer::from_slice(json);
    de.disable_recursion_limit();
    let b = Body::deserialize(&mut de).map_err(|e| format!("body: {e}"))?;
    de.end().map_err(|e| format!("body: {e}"))?;
    Ok(b)
}
