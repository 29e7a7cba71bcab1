//! KeYmaera X's built-in library `kyx.math`: the definitions that `import kyx.math.abs;`,
//! `import kyx.math.{min,max};` and `import kyx.math.*;` bring into a `Definitions` block.
//!
//! The definitions are the library's facts (what each symbol means), written here in `.kyx`
//! syntax and parsed once: square root and division as interpreted functions, `abs`, `min`,
//! `max` by their case definitions, `exp`, `sin`, `cos`, `tanh`, `arcsin`, `arctan` as implicit
//! (ODE-characterised) functions, `e`, `pi` and `tan` by interpretations over those.
//!
//! Legacy (KeYmaera X 4) archives use `abs`, `min` and `max` without declaring them: they were
//! built in. The legacy reader imports them where an entry uses them undeclared
//! ([`LEGACY_BUILTINS`]).
//!
//! What the rest of dlguard may *decide* about these symbols is [`crate::symbols::Interpreted`];
//! this module only says what they are.

use super::Definition;
use std::sync::OnceLock;

/// The package name, as written in `import` statements.
pub const PACKAGE: &str = "kyx.math";

/// The functions KeYmaera X 4 had built in.
pub const LEGACY_BUILTINS: [&str; 3] = ["abs", "min", "max"];

/// The library's definitions in `.kyx` syntax (one per line, in the library's order).
const KYX_MATH: &str = r#"
  Real sqrt<< x>=0 & ._0^2 = x >>(Real x);
  Real div<< y!=0 & x=y*._0 >>(Real x, Real y);
  Real abs<< (x < 0 & ._0 = -(x)) | (x >= 0 & ._0 = x) >>(Real x);
  Real max<< (x < y & ._0 = y) | (x >= y & ._0 = x) >>(Real x, Real y);
  Real min<< (x < y & ._0 = x) | (x >= y & ._0 = y) >>(Real x, Real y);
  implicit Real exp(Real t) = {{exp:=1;}; {exp'=exp}};
  Real e<< ._0 = exp(1) >>;
  implicit Real sin(Real t), cos(Real t) = {{sin:=0; cos:=1; t:=0;}; {sin'=cos, cos'=-sin, t'=1}};
  Real pi<< ._0 > 0 & sin(._0)=0 & \forall x_ (0 < x_ & x_ < ._0 -> sin(x_) > 0) >>;
  Real tan<< ._0=sin(x)/cos(x) >>(Real x);
  implicit Real tanh(Real t) = {{tanh:=0;}; {tanh'=1-tanh^2}};
  implicit Real arcsin(Real t) = {{arcsin:=0; t:=0;}; {arcsin'=1/sqrt(1-t^2), t'=1}};
  implicit Real arctan(Real t) = {{arctan:=0; t:=0;}; {arctan'=1/(1+t^2), t'=1}};
"#;

/// Every definition of `kyx.math`, marked imported, in the library's order.
pub fn kyx_math() -> &'static [Definition] {
    static DEFS: OnceLock<Vec<Definition>> = OnceLock::new();
    DEFS.get_or_init(|| {
        super::declarations::parse_definitions("<kyx.math>", KYX_MATH)
            .unwrap_or_else(|d| panic!("the built-in kyx.math library does not parse: {d}"))
            .into_iter()
            .map(|mut d| {
                d.imported = true;
                d.span = Default::default();
                d
            })
            .collect()
    })
}

/// The library's definition of `name`, if it has one.
pub fn lookup(name: &str) -> Option<&'static Definition> {
    kyx_math().iter().find(|d| d.name == name)
}

/// `d`'s dependencies in the library (the library symbols its interpretation or body uses,
/// transitively), then `d` itself.
pub fn with_dependencies(d: &'static Definition) -> Vec<&'static Definition> {
    use crate::symbols::formula_symbols;
    let mut out: Vec<&'static Definition> = Vec::new();
    fn visit(d: &'static Definition, out: &mut Vec<&'static Definition>) {
        if out.iter().any(|o| o.name == d.name) {
            return;
        }
        let mut syms = std::collections::BTreeSet::new();
        if let Some(i) = &d.interpretation {
            formula_symbols(i, &mut syms);
        }
        d.body_symbols(&mut syms);
        // Mark before visiting the dependencies (sin and cos are defined together).
        out.push(d);
        for s in syms {
            if let crate::symbols::Symbol::Func(n, _) = s {
                if let Some(dep) = lookup(&n) {
                    visit(dep, out);
                }
            }
        }
    }
    visit(d, &mut out);
    // Dependencies first, in the order found; `d` was pushed first.
    out.rotate_left(1);
    out
}

/// Is `d` the library's definition of its name (same sort, parameters, interpretation and
/// body)? A user's own `Real abs<< ... >>(Real x);` with the library's exact text counts as the
/// library's; any other definition of the name does not.
pub fn is_library_definition(d: &Definition) -> bool {
    lookup(&d.name).is_some_and(|l| {
        l.sort == d.sort
            && l.params == d.params
            && l.interpretation == d.interpretation
            && l.body == d.body
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_library_has_every_symbol_of_kyx_math_once() {
        let names: Vec<&str> = kyx_math().iter().map(|d| d.name.as_str()).collect();
        for n in [
            "sqrt", "div", "abs", "max", "min", "exp", "e", "sin", "cos", "pi", "tan", "tanh",
            "arcsin", "arctan",
        ] {
            assert_eq!(names.iter().filter(|m| **m == n).count(), 1, "{n}");
        }
        assert!(kyx_math().iter().all(|d| d.imported));
    }

    #[test]
    fn a_changed_interpretation_is_not_the_library() {
        let mut d = lookup("abs").unwrap().clone();
        assert!(is_library_definition(&d));
        d.imported = false;
        assert!(is_library_definition(&d), "the flag is not the meaning");
        let other = crate::parse_formula("._0 = x").unwrap();
        d.interpretation = Some(other);
        assert!(!is_library_definition(&d));
    }
}
