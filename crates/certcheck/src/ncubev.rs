//! The checker's own reader of NCubeV polynomial properties (formula, `fixed` and `mapping`
//! files; `../shared/research/ncubev.md` §3), for certificates of polynomial specifications:
//! the unsafe set `!(formula)` in negation normal form over exact polynomial atoms
//! `p <= 0` / `p < 0` in the network's inputs `X_i` and outputs `Y_j`.
//!
//! Independent of dlguard's reader (`logic::ncubev`), and smaller: no diagnostics beyond a
//! message, no `isMax`, integer exponents only, division only by a constant. Precedence, lowest
//! first: `->` (right-nested), `|`, `&`, prefix `!`, comparisons; terms `+ -`, `* /` (left),
//! unary `-`, `^` (an integer exponent). A `(` in formula position opens a term if a comparison
//! follows its matching `)`, else a formula.

use num_rational::BigRational;
use num_traits::{One, Signed, Zero};
use std::collections::{BTreeMap, HashMap, HashSet};

/// A monomial: `(variable, exponent)` pairs, variables strictly increasing (inputs `0..n`,
/// outputs `n..n+m`), exponents positive.
pub type Mono = Vec<(usize, u32)>;

/// An exact polynomial: monomial → non-zero coefficient.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Poly(pub BTreeMap<Mono, BigRational>);

impl Poly {
    pub fn constant(c: BigRational) -> Poly {
        let mut p = Poly::default();
        if !c.is_zero() {
            p.0.insert(Vec::new(), c);
        }
        p
    }

    pub fn var(v: usize) -> Poly {
        Poly(BTreeMap::from([(vec![(v, 1)], BigRational::one())]))
    }

    fn add_term(&mut self, m: Mono, c: BigRational) {
        let e = self.0.entry(m.clone()).or_insert_with(BigRational::zero);
        *e += c;
        if e.is_zero() {
            self.0.remove(&m);
        }
    }

    pub fn add(&self, o: &Poly) -> Poly {
        let mut r = self.clone();
        for (m, c) in &o.0 {
            r.add_term(m.clone(), c.clone());
        }
        r
    }

    pub fn neg(&self) -> Poly {
        Poly(self.0.iter().map(|(m, c)| (m.clone(), -c)).collect())
    }

    pub fn mul(&self, o: &Poly) -> Poly {
        let mut r = Poly::default();
        for (m1, c1) in &self.0 {
            for (m2, c2) in &o.0 {
                let mut m: BTreeMap<usize, u32> = m1.iter().copied().collect();
                for (v, e) in m2 {
                    *m.entry(*v).or_insert(0) += e;
                }
                r.add_term(m.into_iter().collect(), c1 * c2);
            }
        }
        r
    }

    /// The constant, if the polynomial is one.
    pub fn as_constant(&self) -> Option<BigRational> {
        match self.0.len() {
            0 => Some(BigRational::zero()),
            1 => self.0.get(&Vec::new()).cloned(),
            _ => None,
        }
    }

    /// The value at `z` (inputs then outputs).
    pub fn eval(&self, z: &[BigRational]) -> BigRational {
        let mut s = BigRational::zero();
        for (m, c) in &self.0 {
            let mut t = c.clone();
            for (v, e) in m {
                for _ in 0..*e {
                    t *= &z[*v];
                }
            }
            s += t;
        }
        s
    }
}

/// `poly <= 0`, or `< 0` when `strict`.
#[derive(Clone, Debug, PartialEq)]
pub struct PolyAtom {
    pub poly: Poly,
    pub strict: bool,
}

impl PolyAtom {
    /// The negation: `!(p <= 0)` is `-p < 0`, `!(p < 0)` is `-p <= 0`.
    pub fn negated(&self) -> PolyAtom {
        PolyAtom {
            poly: self.poly.neg(),
            strict: !self.strict,
        }
    }

    pub fn holds(&self, z: &[BigRational]) -> bool {
        let v = self.poly.eval(z);
        match self.strict {
            true => v.is_negative(),
            false => !v.is_positive(),
        }
    }
}

/// A formula in negation normal form.
#[derive(Clone, Debug, PartialEq)]
pub enum Nnf {
    Atom(PolyAtom),
    And(Vec<Nnf>),
    Or(Vec<Nnf>),
}

impl Nnf {
    pub fn holds(&self, z: &[BigRational]) -> bool {
        match self {
            Nnf::Atom(a) => a.holds(z),
            Nnf::And(v) => v.iter().all(|f| f.holds(z)),
            Nnf::Or(v) => v.iter().any(|f| f.holds(z)),
        }
    }
}

/// A property: its unsafe set `!(formula)` over `inputs` inputs and `outputs` outputs.
#[derive(Clone, Debug)]
pub struct PolySpec {
    pub inputs: usize,
    pub outputs: usize,
    pub unsafe_set: Nnf,
}

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Num(BigRational),
    Ident(String),
    Str(String),
    Op(&'static str),
}

const OPS: [&str; 20] = [
    "->", "=>", "<=", ">=", "!=", "<", ">", "=", "&", "|", "!", "+", "-", "*", "/", "^", "(", ")",
    ",", ";",
];

fn lex(src: &str) -> Result<Vec<Tok>, String> {
    let b = src.as_bytes();
    let mut i = 0;
    let mut out = Vec::new();
    while i < b.len() {
        let c = b[i];
        if c.is_ascii_whitespace() {
            i += 1;
        } else if c == b'#' {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if c == b'"' {
            let end = src[i + 1..]
                .find('"')
                .ok_or_else(|| format!("unterminated string at byte {i}"))?;
            out.push(Tok::Str(src[i + 1..i + 1 + end].to_string()));
            i += end + 2;
        } else if c.is_ascii_digit() || (c == b'.' && b.get(i + 1).is_some_and(u8::is_ascii_digit))
        {
            let start = i;
            while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.') {
                i += 1;
            }
            if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
                let mut j = i + 1;
                if j < b.len() && (b[j] == b'+' || b[j] == b'-') {
                    j += 1;
                }
                if j < b.len() && b[j].is_ascii_digit() {
                    i = j;
                    while i < b.len() && b[i].is_ascii_digit() {
                        i += 1;
                    }
                }
            }
            let text = &src[start..i];
            let q = crate::number::parse_decimal(text)
                .ok_or_else(|| format!("bad number `{text}` at byte {start}"))?;
            out.push(Tok::Num(q));
        } else if c.is_ascii_alphabetic() || c == b'_' {
            let start = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                i += 1;
            }
            out.push(Tok::Ident(src[start..i].to_string()));
        } else if let Some(op) = OPS.iter().find(|op| src[i..].starts_with(**op)) {
            out.push(Tok::Op(op));
            i += op.len();
        } else {
            return Err(format!("unexpected character {:?} at byte {i}", c as char));
        }
    }
    Ok(out)
}

#[derive(Clone, Debug)]
enum Term {
    Num(BigRational),
    Var(String),
    Bin(&'static str, Box<Term>, Box<Term>),
    Neg(Box<Term>),
    Pow(Box<Term>, u32),
}

#[derive(Clone, Debug)]
enum Form {
    Cmp(&'static str, Term, Term),
    Not(Box<Form>),
    And(Vec<Form>),
    Or(Vec<Form>),
    Imp(Box<Form>, Box<Form>),
}

/// Nesting depth limit (parenthesised terms and formulas together).
const MAX_DEPTH: usize = 200;

struct Parser {
    toks: Vec<Tok>,
    pos: usize,
    depth: usize,
    /// Positions of `(` not followed by a parenthesised formula (so each is tried once, and
    /// nested parentheses cannot make the backtracking exponential).
    not_formula: HashSet<usize>,
}

type R<T> = Result<T, String>;

impl Parser {
    fn peek(&self) -> Option<&Tok> {
        self.toks.get(self.pos)
    }

    fn is_op(&self, op: &str) -> bool {
        matches!(self.peek(), Some(Tok::Op(o)) if *o == op)
    }

    fn eat(&mut self, op: &str) -> bool {
        let yes = self.is_op(op);
        self.pos += usize::from(yes);
        yes
    }

    fn expect(&mut self, op: &str) -> R<()> {
        match self.eat(op) {
            true => Ok(()),
            false => Err(format!("expected `{op}` at token {}", self.pos)),
        }
    }

    fn enter(&mut self) -> R<()> {
        self.depth += 1;
        match self.depth > MAX_DEPTH {
            true => Err(format!("nested deeper than {MAX_DEPTH}")),
            false => Ok(()),
        }
    }

    fn formula(&mut self) -> R<Form> {
        self.enter()?;
        let lhs = self.disjunction()?;
        let f = match self.eat("->") {
            true => Form::Imp(Box::new(lhs), Box::new(self.formula()?)),
            false => lhs,
        };
        self.depth -= 1;
        Ok(f)
    }

    fn disjunction(&mut self) -> R<Form> {
        let mut v = vec![self.conjunction()?];
        while self.eat("|") {
            v.push(self.conjunction()?);
        }
        Ok(if v.len() == 1 {
            v.remove(0)
        } else {
            Form::Or(v)
        })
    }

    fn conjunction(&mut self) -> R<Form> {
        let mut v = vec![self.negation()?];
        while self.eat("&") {
            v.push(self.negation()?);
        }
        Ok(if v.len() == 1 {
            v.remove(0)
        } else {
            Form::And(v)
        })
    }

    fn negation(&mut self) -> R<Form> {
        if self.eat("!") {
            self.enter()?;
            let f = Form::Not(Box::new(self.negation()?));
            self.depth -= 1;
            return Ok(f);
        }
        if self.is_op("(") && !self.not_formula.contains(&self.pos) {
            // A parenthesised formula, unless the parenthesis is a term's (then a comparison
            // operator or an arithmetic operator follows it).
            let (save, depth) = (self.pos, self.depth);
            self.pos += 1;
            if let Ok(f) = self.formula() {
                if self.eat(")") && !self.term_continues() {
                    return Ok(f);
                }
            }
            self.not_formula.insert(save);
            (self.pos, self.depth) = (save, depth);
        }
        self.atom()
    }

    fn term_continues(&self) -> bool {
        ["<", "<=", ">", ">=", "=", "!=", "+", "-", "*", "/", "^"]
            .iter()
            .any(|op| self.is_op(op))
    }

    fn atom(&mut self) -> R<Form> {
        if matches!(self.peek(), Some(Tok::Ident(n)) if n == "isMax") {
            return Err("isMax is not supported".into());
        }
        let lhs = self.sum()?;
        let op = match self.peek() {
            Some(Tok::Op(o)) if ["<", "<=", ">", ">=", "=", "!="].contains(o) => *o,
            _ => return Err(format!("expected a comparison at token {}", self.pos)),
        };
        self.pos += 1;
        Ok(Form::Cmp(op, lhs, self.sum()?))
    }

    fn sum(&mut self) -> R<Term> {
        let mut t = self.product()?;
        loop {
            let op = if self.eat("+") {
                "+"
            } else if self.eat("-") {
                "-"
            } else {
                return Ok(t);
            };
            t = Term::Bin(op, Box::new(t), Box::new(self.product()?));
        }
    }

    fn product(&mut self) -> R<Term> {
        let mut t = self.unary()?;
        loop {
            let op = if self.eat("*") {
                "*"
            } else if self.eat("/") {
                "/"
            } else {
                return Ok(t);
            };
            t = Term::Bin(op, Box::new(t), Box::new(self.unary()?));
        }
    }

    fn unary(&mut self) -> R<Term> {
        if self.eat("-") {
            self.enter()?;
            let t = Term::Neg(Box::new(self.unary()?));
            self.depth -= 1;
            return Ok(t);
        }
        let base = self.primary()?;
        if !self.eat("^") {
            return Ok(base);
        }
        // An integer exponent, bare or in parentheses.
        let paren = self.eat("(");
        let e = match self.toks.get(self.pos) {
            Some(Tok::Num(q)) if q.is_integer() && !q.is_negative() => q.to_integer(),
            _ => {
                return Err(format!(
                    "only integer exponents are supported (token {})",
                    self.pos
                ))
            }
        };
        self.pos += 1;
        if paren && !self.eat(")") {
            return Err(format!(
                "only integer exponents are supported (token {})",
                self.pos
            ));
        }
        let e = u32::try_from(e)
            .ok()
            .filter(|e| *e <= 64)
            .ok_or("exponent above 64")?;
        Ok(Term::Pow(Box::new(base), e))
    }

    fn primary(&mut self) -> R<Term> {
        match self.toks.get(self.pos).cloned() {
            Some(Tok::Num(q)) => {
                self.pos += 1;
                Ok(Term::Num(q))
            }
            Some(Tok::Ident(n)) => {
                self.pos += 1;
                Ok(Term::Var(n))
            }
            Some(Tok::Op("(")) => {
                self.pos += 1;
                self.enter()?;
                let t = self.sum()?;
                self.depth -= 1;
                self.expect(")")?;
                Ok(t)
            }
            _ => Err(format!("expected a term at token {}", self.pos)),
        }
    }
}

fn parser(src: &str) -> R<Parser> {
    Ok(Parser {
        toks: lex(src)?,
        pos: 0,
        depth: 0,
        not_formula: HashSet::new(),
    })
}

/// Names to polynomials: mapped variables, and `fixed` definitions resolved on demand.
struct Env {
    mapped: HashMap<String, usize>,
    fixed: HashMap<String, Term>,
    done: HashMap<String, Poly>,
}

impl Env {
    fn name(&mut self, n: &str, depth: usize) -> R<Poly> {
        if let Some(v) = self.mapped.get(n) {
            return Ok(Poly::var(*v));
        }
        if let Some(p) = self.done.get(n) {
            return Ok(p.clone());
        }
        let Some(t) = self.fixed.get(n).cloned() else {
            return Err(format!("`{n}` is neither mapped nor fixed"));
        };
        if depth > 50 {
            return Err(format!("the definition of `{n}` is circular or too deep"));
        }
        let p = self.poly(&t, depth + 1)?;
        self.done.insert(n.to_string(), p.clone());
        Ok(p)
    }

    fn poly(&mut self, t: &Term, depth: usize) -> R<Poly> {
        Ok(match t {
            Term::Num(q) => Poly::constant(q.clone()),
            Term::Var(n) => self.name(n, depth)?,
            Term::Neg(a) => self.poly(a, depth)?.neg(),
            Term::Pow(a, e) => {
                let a = self.poly(a, depth)?;
                let mut r = Poly::constant(BigRational::one());
                for _ in 0..*e {
                    r = r.mul(&a);
                }
                r
            }
            Term::Bin(op, a, b) => {
                let (a, b) = (self.poly(a, depth)?, self.poly(b, depth)?);
                match *op {
                    "+" => a.add(&b),
                    "-" => a.add(&b.neg()),
                    "*" => a.mul(&b),
                    _ => {
                        let c = b
                            .as_constant()
                            .filter(|c| !c.is_zero())
                            .ok_or("division by a non-constant or zero term")?;
                        a.mul(&Poly::constant(c.recip()))
                    }
                }
            }
        })
    }

    /// The NNF of `f` (`neg`: of its negation).
    fn nnf(&mut self, f: &Form, neg: bool) -> R<Nnf> {
        Ok(match f {
            Form::Not(g) => self.nnf(g, !neg)?,
            Form::And(v) | Form::Or(v) => {
                let parts = v.iter().map(|g| self.nnf(g, neg)).collect::<R<Vec<_>>>()?;
                match matches!(f, Form::And(_)) != neg {
                    true => Nnf::And(parts),
                    false => Nnf::Or(parts),
                }
            }
            // a -> b is !a | b.
            Form::Imp(a, b) => {
                let (a, b) = (self.nnf(a, !neg)?, self.nnf(b, neg)?);
                match neg {
                    false => Nnf::Or(vec![a, b]),
                    true => Nnf::And(vec![a, b]),
                }
            }
            Form::Cmp(op, l, r) => {
                let (l, r) = (self.poly(l, 0)?, self.poly(r, 0)?);
                let (lr, rl) = (l.add(&r.neg()), r.add(&l.neg()));
                let atom = |poly: &Poly, strict| {
                    Nnf::Atom(PolyAtom {
                        poly: poly.clone(),
                        strict,
                    })
                };
                let positive = match *op {
                    "<" => atom(&lr, true),
                    "<=" => atom(&lr, false),
                    ">" => atom(&rl, true),
                    ">=" => atom(&rl, false),
                    "=" => Nnf::And(vec![atom(&lr, false), atom(&rl, false)]),
                    _ => Nnf::Or(vec![atom(&lr, true), atom(&rl, true)]),
                };
                match neg {
                    false => positive,
                    true => negate(&positive),
                }
            }
        })
    }
}

fn negate(f: &Nnf) -> Nnf {
    match f {
        Nnf::Atom(a) => Nnf::Atom(a.negated()),
        Nnf::And(v) => Nnf::Or(v.iter().map(negate).collect()),
        Nnf::Or(v) => Nnf::And(v.iter().map(negate).collect()),
    }
}

/// `"name" => value, ...` with `value` a number, a quoted term, or `(Input|Output, k)`.
fn pairs(src: &str, what: &str) -> R<Vec<(String, Vec<Tok>)>> {
    let toks = lex(src).map_err(|e| format!("{what}: {e}"))?;
    let mut out = Vec::new();
    let mut i = 0;
    while i < toks.len() {
        let Tok::Str(name) = &toks[i] else {
            return Err(format!(
                "{what}: expected a quoted name at entry {}",
                out.len() + 1
            ));
        };
        if toks.get(i + 1) != Some(&Tok::Op("=>")) {
            return Err(format!("{what}: expected `=>` after \"{name}\""));
        }
        let mut j = i + 2;
        let mut depth = 0usize;
        while j < toks.len() && !(depth == 0 && matches!(toks[j], Tok::Op(","))) {
            match toks[j] {
                Tok::Op("(") => depth += 1,
                Tok::Op(")") => depth = depth.saturating_sub(1),
                _ => {}
            }
            j += 1;
        }
        out.push((name.clone(), toks[i + 2..j].to_vec()));
        i = j + 1;
    }
    Ok(out)
}

/// Reads a property from its three files' texts.
pub fn read(formula: &str, fixed: &str, mapping: &str) -> Result<PolySpec, String> {
    let (mut inputs, mut outputs) = (BTreeMap::new(), BTreeMap::new());
    for (name, v) in pairs(mapping, "mapping")? {
        let (role, k) = match v.as_slice() {
            [Tok::Op("("), Tok::Ident(r), Tok::Op(","), Tok::Num(k), Tok::Op(")")] => (r, k),
            _ => {
                return Err(format!(
                    "mapping: \"{name}\" is not `(Input, k)` or `(Output, k)`"
                ))
            }
        };
        let k = (k.is_integer() && k.is_positive())
            .then(|| k.to_integer())
            .and_then(|k| usize::try_from(k).ok())
            .ok_or_else(|| format!("mapping: \"{name}\": bad index"))?;
        let side = match role.as_str() {
            "Input" => &mut inputs,
            "Output" => &mut outputs,
            _ => {
                return Err(format!(
                    "mapping: \"{name}\": `{role}` is not Input or Output"
                ))
            }
        };
        if side.insert(k, name.clone()).is_some() {
            return Err(format!("mapping: {role} {k} is mapped twice"));
        }
    }
    let dense = |m: &BTreeMap<usize, String>, role: &str| -> R<usize> {
        match m.keys().copied().eq(1..=m.len()) {
            true => Ok(m.len()),
            false => Err(format!(
                "mapping: the {role} indices are not 1..{}",
                m.len()
            )),
        }
    };
    let (n, n_out) = (dense(&inputs, "Input")?, dense(&outputs, "Output")?);
    let mut mapped = HashMap::new();
    for (k, name) in &inputs {
        mapped.insert(name.clone(), k - 1);
    }
    for (k, name) in &outputs {
        if mapped.insert(name.clone(), n + k - 1).is_some() {
            return Err(format!(
                "mapping: \"{name}\" is both an input and an output"
            ));
        }
    }
    let mut defs = HashMap::new();
    for (name, v) in pairs(fixed, "fixed")? {
        let term = match v.as_slice() {
            [Tok::Num(q)] => Term::Num(q.clone()),
            [Tok::Op("-"), Tok::Num(q)] => Term::Num(-q.clone()),
            [Tok::Str(s)] => {
                let mut p = parser(s).map_err(|e| format!("fixed: \"{name}\": {e}"))?;
                let t = p.sum().map_err(|e| format!("fixed: \"{name}\": {e}"))?;
                if p.pos != p.toks.len() {
                    return Err(format!("fixed: \"{name}\": trailing input in its term"));
                }
                t
            }
            _ => {
                return Err(format!(
                    "fixed: \"{name}\" is not a number or a quoted term"
                ))
            }
        };
        if mapped.contains_key(&name) || defs.insert(name.clone(), term).is_some() {
            return Err(format!("fixed: \"{name}\" is defined twice or also mapped"));
        }
    }
    let mut p = parser(formula).map_err(|e| format!("formula: {e}"))?;
    let f = p.formula().map_err(|e| format!("formula: {e}"))?;
    if p.pos != p.toks.len() {
        return Err(format!("formula: trailing input at token {}", p.pos));
    }
    let mut env = Env {
        mapped,
        fixed: defs,
        done: HashMap::new(),
    };
    let unsafe_set = env.nnf(&f, true).map_err(|e| format!("formula: {e}"))?;
    Ok(PolySpec {
        inputs: n,
        outputs: n_out,
        unsafe_set,
    })
}
