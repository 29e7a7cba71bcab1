//! VNN-LIB 1.0 reader: `(declare-const X_i Real)`, `(declare-const Y_j Real)`, `(assert F)`
//! with `F` built from `and`, `or`, `not`, `true`, `false` and comparisons `<= >= < > =`
//! (chains allowed) of linear terms (`+`, `-`, `*` and `/` by constants, decimals, names), the
//! same language as the verifier's reader. The result is the DNF of the conjoined assertions:
//! conjunctions of atoms `e <= 0` / `e < 0` (`not` is pushed into the atoms).

use crate::atom::Atom;
use crate::number::parse_decimal;
use num_rational::BigRational;
use num_traits::{One, Zero};
use std::collections::{BTreeMap, HashMap};

/// Parentheses nest at most this deep: the readers below recurse over the nesting, and must
/// not overflow even a 2 MiB thread stack in a debug build (VNN-COMP files nest a few levels).
pub const MAX_NESTING: usize = 256;
/// The DNF has at most this many conjunctions.
pub const MAX_DNF: usize = 100_000;
/// ... and at most this many atoms in all.
pub const MAX_ATOMS: usize = 10_000_000;

#[derive(Debug)]
pub struct Spec {
    pub inputs: usize,
    pub outputs: usize,
    pub dnf: Vec<Vec<Atom>>,
}

type Pos = (usize, usize);

enum Sexp {
    Sym(String, Pos),
    List(Vec<Sexp>, Pos),
}

impl Sexp {
    fn pos(&self) -> Pos {
        match self {
            Sexp::Sym(_, p) | Sexp::List(_, p) => *p,
        }
    }
}

fn err<T>(p: Pos, msg: impl std::fmt::Display) -> Result<T, String> {
    Err(format!("line {}, column {}: {msg}", p.0, p.1))
}

fn sexps(src: &str) -> Result<Vec<Sexp>, String> {
    let mut stack: Vec<(Vec<Sexp>, Pos)> = vec![(Vec::new(), (0, 0))];
    let (mut line, mut col, mut comment) = (1, 0, false);
    let mut sym: Option<(String, Pos)> = None;
    for c in src.chars().chain([' ']) {
        col += 1;
        if comment || c == '\n' {
            (comment, line, col) = (comment && c != '\n', line + (c == '\n') as usize, 0);
            if comment {
                continue;
            }
        }
        if c.is_whitespace() || matches!(c, '(' | ')' | ';') {
            if let Some((s, p)) = sym.take() {
                stack.last_mut().ok_or("")?.0.push(Sexp::Sym(s, p));
            }
        }
        match c {
            ';' => comment = true,
            '(' if stack.len() > MAX_NESTING => return err((line, col), "nested too deeply"),
            '(' => stack.push((Vec::new(), (line, col))),
            ')' => {
                if stack.len() < 2 {
                    return err((line, col), "unbalanced `)`");
                }
                let (items, p) = stack.pop().ok_or("")?;
                stack.last_mut().ok_or("")?.0.push(Sexp::List(items, p));
            }
            c if c.is_whitespace() => {}
            c => match &mut sym {
                Some((s, _)) => s.push(c),
                None => sym = Some((c.to_string(), (line, col))),
            },
        }
    }
    match stack.pop() {
        Some((items, _)) if stack.is_empty() => Ok(items),
        Some((_, p)) => err(p, "unclosed `(`"),
        None => Ok(Vec::new()),
    }
}

/// Reads a VNN-LIB file into its DNF.
pub fn read(src: &str) -> Result<Spec, String> {
    let mut vars: HashMap<String, (bool, usize)> = HashMap::new();
    let mut dnf: Vec<Vec<Atom>> = vec![Vec::new()];
    for cmd in sexps(src)? {
        let Sexp::List(items, p) = &cmd else {
            return err(cmd.pos(), "expected a command `( ... )`");
        };
        match items.as_slice() {
            [Sexp::Sym(h, _), Sexp::Sym(name, np), Sexp::Sym(sort, _)] if h == "declare-const" => {
                if sort != "Real" {
                    return err(*p, "only `Real` constants are supported");
                }
                let parse = |pre: &str| name.strip_prefix(pre)?.parse::<usize>().ok();
                let var = match (parse("X_"), parse("Y_")) {
                    (Some(i), _) => (false, i),
                    (_, Some(j)) => (true, j),
                    _ => return err(*np, format!("variable `{name}` is not X_i or Y_j")),
                };
                if vars.insert(name.clone(), var).is_some() {
                    return err(*np, format!("`{name}` is declared twice"));
                }
            }
            [Sexp::Sym(h, _), f] if h == "assert" => {
                dnf = product(dnf, formula(&vars, f, true)?, f.pos())?;
            }
            [Sexp::Sym(h, _), ..]
                if ["vnnlib-version", "set-info", "set-logic"].contains(&h.as_str()) => {}
            _ => {
                return err(
                    *p,
                    "unsupported command (VNN-LIB 1.0: declare-const, assert)",
                )
            }
        }
    }
    let count = |y: bool| {
        let n = vars.values().filter(|v| v.0 == y).count();
        match (0..n).all(|i| vars.values().any(|v| *v == (y, i))) {
            true => Ok(n),
            false => Err(format!(
                "the {} variables are not numbered 0..{n}",
                if y { "Y" } else { "X" }
            )),
        }
    };
    Ok(Spec {
        inputs: count(false)?,
        outputs: count(true)?,
        dnf,
    })
}

fn product(a: Vec<Vec<Atom>>, b: Vec<Vec<Atom>>, p: Pos) -> Result<Vec<Vec<Atom>>, String> {
    let atoms = |v: &[Vec<Atom>]| v.iter().map(Vec::len).sum::<usize>();
    let total =
        (atoms(&a).saturating_mul(b.len())).saturating_add(atoms(&b).saturating_mul(a.len()));
    if a.len().saturating_mul(b.len()) > MAX_DNF || total > MAX_ATOMS {
        return err(
            p,
            format!("the DNF exceeds {MAX_DNF} conjunctions or {MAX_ATOMS} atoms"),
        );
    }
    Ok(a.iter()
        .flat_map(|x| b.iter().map(move |y| x.iter().chain(y).cloned().collect()))
        .collect())
}

type Vars = HashMap<String, (bool, usize)>;

/// The DNF of `f` (of its negation when `!pos`).
fn formula(vars: &Vars, f: &Sexp, pos: bool) -> Result<Vec<Vec<Atom>>, String> {
    let items = match f {
        Sexp::Sym(s, _) if s == "true" || s == "false" => {
            return Ok(if (s == "true") == pos {
                vec![Vec::new()]
            } else {
                Vec::new()
            });
        }
        Sexp::Sym(_, p) => return err(*p, "expected a formula"),
        Sexp::List(items, _) => items,
    };
    let (head, args) = match items.split_first() {
        Some((Sexp::Sym(h, _), args)) => (h.as_str(), args),
        _ => return err(f.pos(), "expected an operator"),
    };
    let subs = |pos: bool| args.iter().map(move |a| formula(vars, a, pos));
    match (head, pos) {
        ("and", true) | ("or", false) => {
            subs(pos).try_fold(vec![Vec::new()], |acc, d| product(acc, d?, f.pos()))
        }
        ("or", true) | ("and", false) => subs(pos).try_fold(Vec::new(), |mut acc, d| {
            acc.extend(d?);
            match acc.len() > MAX_DNF {
                true => err(f.pos(), format!("the DNF exceeds {MAX_DNF} conjunctions")),
                false => Ok(acc),
            }
        }),
        ("not", _) if args.len() == 1 => formula(vars, &args[0], !pos),
        ("<=" | ">=" | "<" | ">" | "=", _) if args.len() >= 2 => {
            let terms: Vec<Lin> = args
                .iter()
                .map(|a| term(vars, a))
                .collect::<Result<_, _>>()?;
            let mut atoms = Vec::new();
            for w in terms.windows(2) {
                let d = w[0].plus(&w[1], -1); // left - right
                match head {
                    "<=" => atoms.push(d.atom(false)),
                    "<" => atoms.push(d.atom(true)),
                    ">=" => atoms.push(d.neg().atom(false)),
                    ">" => atoms.push(d.neg().atom(true)),
                    _ => atoms.extend([d.neg().atom(false), d.atom(false)]),
                }
            }
            Ok(if pos {
                vec![atoms]
            } else {
                // not (a and b) = (not a) or (not b); not (e <= 0) = -e < 0.
                atoms.iter().map(|a| vec![a.negated()]).collect()
            })
        }
        _ => err(
            f.pos(),
            format!("unsupported formula `{head}` with {} arguments", args.len()),
        ),
    }
}

/// A linear term: coefficients by `(is_output, index)` and a constant.
#[derive(Clone, Default)]
struct Lin {
    c: BTreeMap<(bool, usize), BigRational>,
    k: BigRational,
}

impl Lin {
    fn plus(&self, o: &Lin, sign: i32) -> Lin {
        let s = BigRational::from_integer(sign.into());
        let mut r = self.clone();
        for (v, c) in &o.c {
            let e = r.c.entry(*v).or_insert_with(BigRational::zero);
            *e += c * &s;
            if e.is_zero() {
                r.c.remove(v);
            }
        }
        r.k += &o.k * &s;
        r
    }

    fn scale(&self, q: &BigRational) -> Lin {
        if q.is_zero() {
            return Lin::default();
        }
        Lin {
            c: self.c.iter().map(|(v, c)| (*v, c * q)).collect(),
            k: &self.k * q,
        }
    }

    fn neg(&self) -> Lin {
        self.scale(&-BigRational::one())
    }

    fn constant(&self) -> Option<&BigRational> {
        self.c.is_empty().then_some(&self.k)
    }

    fn atom(&self, strict: bool) -> Atom {
        let pick = |y: bool| {
            self.c
                .iter()
                .filter(|(v, _)| v.0 == y)
                .map(|(v, c)| (v.1, c.clone()))
                .collect()
        };
        Atom {
            x: pick(false),
            y: pick(true),
            k: self.k.clone(),
            strict,
        }
    }
}

fn term(vars: &Vars, t: &Sexp) -> Result<Lin, String> {
    let items = match t {
        Sexp::Sym(s, p) => {
            let mut l = Lin::default();
            if let Some(v) = vars.get(s) {
                l.c.insert(*v, BigRational::one());
            } else {
                l.k = match parse_decimal(s) {
                    Some(q) => q,
                    None => return err(*p, format!("unknown name or malformed number `{s}`")),
                };
            }
            return Ok(l);
        }
        Sexp::List(items, _) => items,
    };
    let (head, args) = match items.split_first() {
        Some((Sexp::Sym(h, _), args)) => (h.as_str(), args),
        _ => return err(t.pos(), "expected an arithmetic operator"),
    };
    let args: Vec<Lin> = args
        .iter()
        .map(|a| term(vars, a))
        .collect::<Result<_, _>>()?;
    match (head, args.as_slice()) {
        ("+", _) => Ok(args.iter().fold(Lin::default(), |a, b| a.plus(b, 1))),
        ("-", [a]) => Ok(a.neg()),
        ("-", [a, rest @ ..]) => Ok(rest.iter().fold(a.clone(), |a, b| a.plus(b, -1))),
        ("*", _) => {
            let mut acc = Lin {
                k: BigRational::one(),
                ..Lin::default()
            };
            for b in &args {
                acc = match (acc.constant(), b.constant()) {
                    (_, Some(q)) => acc.scale(q),
                    (Some(q), None) => b.scale(q),
                    _ => return err(t.pos(), "a product of two non-constant terms is not linear"),
                };
            }
            Ok(acc)
        }
        ("/", [a, b]) => match b.constant() {
            Some(q) if !q.is_zero() => Ok(a.scale(&q.recip())),
            _ => err(t.pos(), "division by zero or by a non-constant term"),
        },
        _ => err(
            t.pos(),
            format!("unsupported term `{head}` with {} arguments", args.len()),
        ),
    }
}
