//! Export of a controller monitor as a network verification property `invariant -> exported`,
//! over the variables the network observes and its outputs only.
//!
//! A ModelPlex controller monitor `M` speaks about the prior state (some of which the network
//! never sees, e.g. `af`, `t0`) and about every post-state variable of the controller, including
//! those that the software around the network chooses (e.g. `afpost` from the argmax action,
//! `t0post = t`). The *context* `C` describes that software as a conjunction of
//! * unconditional equations `v = e` for a chosen post variable `v`,
//! * guarded choices `g -> c` where the guard `g` mentions no chosen variable and the choice `c`
//!   pins the chosen variables (`v = e`) or bounds them (an interval),
//! * facts (everything else, e.g. `xf + L <= xl`, the constant assumptions).
//!
//! Per guard `g_i`, the chosen variables are replaced by the terms the choice pins (the one-point
//! rule), the result is simplified under `facts & invariant & g_i & c_i` (atoms the hypotheses
//! decide become `true`/`false`), and a chosen variable that only has an interval left is removed
//! by proving the branch valid for every value in the interval. The exported monitor is
//! `E = g_1 & M_1 | ... | g_k & M_k`; its free variables must be among the invariant's variables
//! and the outputs, otherwise the export is refused.
//!
//! This construction is only a heuristic; what makes the export sound are two side conditions
//! proved by the arithmetic oracle:
//! * (a) `A & C -> I`: every state of the model's assumptions `A` (e.g. `ctxtConst & invBack`)
//!   that satisfies the context is a state of the simplified invariant `I`;
//! * (b) `C & I & E -> M`: where the invariant holds, the exported monitor implies the original
//!   monitor for *every* choice the context allows.
//!
//! So if the network satisfies `I -> E` (on every observation within the input bounds given to
//! the verifier), then in every state of `A & C` whose observation lies within those bounds, the
//! derived monitor accepts the network's choice: by (a) the state satisfies `I`, so `E` holds of
//! the network's outputs, so `M` holds by (b). The context and the input bounds are assumptions
//! about the software and sensors around the network; they are stated in the exported property
//! and in the report, not proved.

use crate::cases::{CaseProver, CaseVerdict};
use crate::fol::{self, Fresh};
use crate::onepoint::{flatten_and, rebuild_and};
use crate::simplify::{map_atoms, simplify};
use logic::ast::{CmpOp, Formula, Term};
use smt::{ArithOracle, QueryOptions};
use std::collections::{BTreeMap, BTreeSet};
use std::time::Instant;

/// What the export needs, all with definitions expanded.
pub struct ExportInput<'a> {
    /// The controller monitor `M` (prior state and post variables).
    pub monitor: &'a Formula,
    /// The post variables of the monitor (`xpost` for each monitored `x`).
    pub post_vars: &'a [String],
    /// The context `C`.
    pub context: &'a Formula,
    /// The assumptions `A` of the model the monitor is used in (e.g. `ctxtConst & invBack`).
    pub model_assumptions: &'a Formula,
    /// The simplified invariant `I` over the observed variables.
    pub invariant: &'a Formula,
}

/// How one guarded branch of the context was eliminated.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Branch {
    pub guard: String,
    /// `v := e` substitutions from the choice (one-point rule).
    pub pinned: Vec<String>,
    /// Chosen variables with only an interval: the branch was proved for every value.
    pub proved_for_every_value: Vec<String>,
    /// The branch's exported monitor `M_i`.
    pub monitor: String,
    /// `M_i` is `false`: the monitor rejects the context's choice in every invariant state.
    pub dead: bool,
}

/// A proved side condition.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SideCondition {
    pub name: String,
    pub statement: String,
    pub cases: usize,
    pub time_s: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ExportedSpec {
    /// The exported monitor `E` over the invariant's variables and the outputs.
    pub monitor: Formula,
    /// Post variables chosen by the context (eliminated).
    pub eliminated: Vec<String>,
    /// Post variables left in `E` (the network's outputs).
    pub outputs: Vec<String>,
    /// Unconditional `v := e` substitutions.
    pub equations: Vec<String>,
    pub branches: Vec<Branch>,
    pub side_conditions: Vec<SideCondition>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExportError {
    /// The context is not of the supported shape.
    #[error("context: {0}")]
    Context(String),
    /// The construction left variables the network does not observe.
    #[error("{0}")]
    Unobserved(String),
    /// A side condition was refuted or could not be proved.
    #[error("side condition {name} not proved: {reason}")]
    NotProved { name: String, reason: String },
}

fn print(f: &Formula) -> String {
    logic::printer::print_formula(f)
}

fn and(a: Formula, b: Formula) -> Formula {
    Formula::And(Box::new(a), Box::new(b))
}

/// A guarded choice `g -> c` of the context.
struct Choice {
    guard: Formula,
    choice: Formula,
}

struct Context {
    /// The post variables the context chooses (see [`chosen_vars`]).
    chosen: BTreeSet<String>,
    equations: BTreeMap<String, Term>,
    choices: Vec<Choice>,
    facts: Vec<Formula>,
}

/// `v = e` (either side) with `v` in `chosen` and no chosen variable in `e`.
fn equation(f: &Formula, chosen: &BTreeSet<String>) -> Option<(String, Term)> {
    let Formula::Cmp(CmpOp::Eq, l, r) = f else {
        return None;
    };
    for (a, b) in [(l, r), (r, l)] {
        if let Term::Var(v) = a {
            let mut vars = BTreeSet::new();
            fol::term_vars(b, &mut vars);
            if chosen.contains(v) && vars.is_disjoint(chosen) {
                return Some((v.clone(), b.clone()));
            }
        }
    }
    None
}

/// The post variables the context chooses: those in the consequent of a guarded conjunct or on
/// one side of an unconditional equation, and in no guard.
fn chosen_vars(conjuncts: &[Formula], post: &BTreeSet<String>) -> BTreeSet<String> {
    let mut chosen = BTreeSet::new();
    let mut in_guards = BTreeSet::new();
    for c in conjuncts {
        match c {
            Formula::Imply(g, body) => {
                in_guards.extend(fol::free_vars(g).intersection(post).cloned());
                chosen.extend(fol::free_vars(body).intersection(post).cloned());
            }
            Formula::Cmp(CmpOp::Eq, l, r) => {
                for t in [l, r] {
                    if let Term::Var(v) = t {
                        if post.contains(v) {
                            chosen.insert(v.clone());
                        }
                    }
                }
            }
            _ => {}
        }
    }
    chosen.difference(&in_guards).cloned().collect()
}

fn analyse_context(context: &Formula, post: &BTreeSet<String>) -> Result<Context, ExportError> {
    let mut conjuncts = Vec::new();
    flatten_and(context.clone(), &mut conjuncts);
    let chosen = chosen_vars(&conjuncts, post);
    let mut ctx = Context {
        chosen: chosen.clone(),
        equations: BTreeMap::new(),
        choices: Vec::new(),
        facts: Vec::new(),
    };
    for c in conjuncts {
        let mentions: BTreeSet<String> =
            fol::free_vars(&c).intersection(&chosen).cloned().collect();
        if mentions.is_empty() {
            ctx.facts.push(c);
            continue;
        }
        if let Some((v, e)) = equation(&c, &chosen) {
            if ctx.equations.insert(v.clone(), e).is_some() {
                return Err(ExportError::Context(format!(
                    "two unconditional equations for `{v}`"
                )));
            }
            continue;
        }
        match c {
            Formula::Imply(g, body) => ctx.choices.push(Choice {
                guard: *g,
                choice: *body,
            }),
            other => {
                return Err(ExportError::Context(format!(
                    "`{}` constrains the chosen variables {} but is neither an equation `v = e` nor a guarded choice `guard -> choice`",
                    print(&other),
                    mentions.into_iter().collect::<Vec<_>>().join(", ")
                )))
            }
        }
    }
    for (v, e) in &ctx.equations {
        let mut vars = BTreeSet::new();
        fol::term_vars(e, &mut vars);
        if vars.contains(v) {
            return Err(ExportError::Context(format!("`{v}` is defined by itself")));
        }
    }
    Ok(ctx)
}

fn ground(t: &Term) -> bool {
    let mut vs = BTreeSet::new();
    fol::term_vars(t, &mut vs);
    vs.is_empty()
}

/// Syntactically affine in the variables (numbers may be combined arbitrarily).
fn linear_term(t: &Term) -> bool {
    match t {
        Term::Number(_) | Term::Var(_) => true,
        Term::FuncApp(_, args) => args.is_empty(),
        Term::Neg(a) => linear_term(a),
        Term::Add(a, b) | Term::Sub(a, b) => linear_term(a) && linear_term(b),
        Term::Mul(a, b) => (ground(a) && linear_term(b)) || (linear_term(a) && ground(b)),
        Term::Div(a, b) => linear_term(a) && ground(b),
        Term::Pow(a, _) => ground(t) || (ground(a)),
        _ => false,
    }
}

fn linear_formula(f: &Formula) -> bool {
    match f {
        Formula::True | Formula::False => true,
        Formula::Cmp(_, a, b) => linear_term(a) && linear_term(b),
        Formula::Not(a) => linear_formula(a),
        Formula::And(a, b) | Formula::Or(a, b) | Formula::Imply(a, b) | Formula::Equiv(a, b) => {
            linear_formula(a) && linear_formula(b)
        }
        _ => false,
    }
}

/// Replaces every atom that `hyp` decides by its truth value (an equivalence under `hyp`), like
/// [`crate::simplify::simplify_under`] but in two stages with a cache, because the monitor repeats
/// the same atoms many times and most branches die on linear facts alone: first the linear
/// atoms under the linear conjuncts of `hyp` (dropping hypotheses only makes fewer atoms
/// decided, never a wrong decision), then, after the dead branches are gone, every remaining
/// atom under all of `hyp`.
fn simplify_staged(
    f: Formula,
    hyp: &Formula,
    oracle: &dyn ArithOracle,
    opts: &QueryOptions,
) -> Formula {
    let mut parts = Vec::new();
    flatten_and(hyp.clone(), &mut parts);
    let linear_hyp = rebuild_and(parts.into_iter().filter(linear_formula).collect());
    let stage = |f: Formula, hyp: &Formula, only_linear: bool| -> Formula {
        let cache: std::cell::RefCell<std::collections::HashMap<Formula, Option<bool>>> =
            Default::default();
        let decide = |atom: &Formula| -> Option<bool> {
            if only_linear && !linear_formula(atom) {
                return None;
            }
            if let Some(v) = cache.borrow().get(atom) {
                return *v;
            }
            let valid = |g: Formula| {
                matches!(
                    oracle.valid(&Formula::Imply(Box::new(hyp.clone()), Box::new(g)), opts),
                    Ok(smt::Validity::Valid)
                )
            };
            let v = if valid(atom.clone()) {
                Some(true)
            } else if valid(Formula::Not(Box::new(atom.clone()))) {
                Some(false)
            } else {
                None
            };
            cache.borrow_mut().insert(atom.clone(), v);
            v
        };
        simplify(map_atoms(f, &decide))
    };
    let f = stage(simplify(f), &linear_hyp, true);
    stage(f, hyp, false)
}

/// Proves `hyps -> goal`, as a named side condition (or a refusal).
fn prove(
    name: &str,
    hyps: Vec<Formula>,
    goal: Formula,
    oracle: &dyn ArithOracle,
    opts: &QueryOptions,
) -> Result<SideCondition, ExportError> {
    let statement = format!(
        "{} -> {}",
        hyps.iter().map(print).collect::<Vec<_>>().join(" & "),
        print(&goal)
    );
    let t = Instant::now();
    let mut prover = CaseProver::new(oracle, opts.clone());
    match prover.prove(hyps, goal) {
        CaseVerdict::Valid { leaves } => Ok(SideCondition {
            name: name.to_string(),
            statement,
            cases: leaves,
            time_s: t.elapsed().as_secs_f64(),
        }),
        CaseVerdict::Invalid(cex) => Err(ExportError::NotProved {
            name: name.to_string(),
            reason: format!(
                "refuted at {}",
                cex.values
                    .iter()
                    .map(|(k, v)| format!("{k} = {v}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        }),
        CaseVerdict::Unknown(r) => Err(ExportError::NotProved {
            name: name.to_string(),
            reason: format!("unknown ({r})"),
        }),
    }
}

/// Side condition (b) for a given exported monitor: `C & I & E -> M`.
pub fn check_sufficient(
    input: &ExportInput,
    exported: &Formula,
    oracle: &dyn ArithOracle,
    opts: &QueryOptions,
) -> Result<SideCondition, ExportError> {
    prove(
        "(b) context & invariant & exported -> monitor",
        vec![
            input.context.clone(),
            input.invariant.clone(),
            exported.clone(),
        ],
        input.monitor.clone(),
        oracle,
        opts,
    )
}

/// Side condition (a): `A & C -> I`.
pub fn check_invariant_covers(
    input: &ExportInput,
    oracle: &dyn ArithOracle,
    opts: &QueryOptions,
) -> Result<SideCondition, ExportError> {
    prove(
        "(a) model assumptions & context -> invariant",
        vec![input.model_assumptions.clone(), input.context.clone()],
        input.invariant.clone(),
        oracle,
        opts,
    )
}

/// Builds the exported monitor and proves both side conditions; refuses (an error) otherwise.
pub fn export(
    input: &ExportInput,
    oracle: &dyn ArithOracle,
    opts: &QueryOptions,
) -> Result<ExportedSpec, ExportError> {
    let post: BTreeSet<String> = input.post_vars.iter().cloned().collect();
    let ctx = analyse_context(input.context, &post)?;
    let chosen = ctx.chosen.clone();
    let outputs: Vec<String> = input
        .post_vars
        .iter()
        .filter(|v| !chosen.contains(*v))
        .cloned()
        .collect();
    let mut observed = fol::free_vars(input.invariant);
    observed.extend(outputs.iter().cloned());

    let mut names = fol::all_names(input.monitor);
    names.extend(fol::all_names(input.context));
    let mut fresh = Fresh::avoiding(names);
    let base = fol::subst_formula(input.monitor, &ctx.equations, &mut fresh);
    let facts = rebuild_and(ctx.facts.clone());

    let mut disjuncts = Vec::new();
    let mut branches = Vec::new();
    for Choice { guard, choice } in &ctx.choices {
        let choice = fol::subst_formula(choice, &ctx.equations, &mut fresh);
        let mut parts = Vec::new();
        flatten_and(choice.clone(), &mut parts);
        let pins: BTreeMap<String, Term> =
            parts.iter().filter_map(|p| equation(p, &chosen)).collect();
        let hyp = rebuild_and(vec![
            facts.clone(),
            input.invariant.clone(),
            guard.clone(),
            choice.clone(),
        ]);
        let pinned = fol::subst_formula(&base, &pins, &mut fresh);
        let mut branch = simplify_staged(pinned.clone(), &hyp, oracle, opts);
        let left: Vec<String> = fol::free_vars(&branch)
            .intersection(&chosen)
            .cloned()
            .collect();
        if !left.is_empty() {
            // Only an interval constrains these: the branch must hold for every value in it.
            prove(
                &format!("branch `{}` for every {}", print(guard), left.join(", ")),
                vec![hyp.clone()],
                pinned,
                oracle,
                opts,
            )
            .map_err(|e| {
                ExportError::Unobserved(format!(
                    "under the guard `{}` the context leaves {} free and the monitor is not proved for every allowed value ({e}); quantifier elimination is not attempted",
                    print(guard),
                    left.join(", ")
                ))
            })?;
            branch = Formula::True;
        }
        let unobserved: Vec<String> = fol::free_vars(&branch)
            .difference(&observed)
            .cloned()
            .collect();
        if !unobserved.is_empty() {
            return Err(ExportError::Unobserved(format!(
                "under the guard `{}` the exported monitor still mentions {} (not observed by the network: neither in the invariant nor an output): {}",
                print(guard),
                unobserved.join(", "),
                print(&branch)
            )));
        }
        branches.push(Branch {
            guard: print(guard),
            pinned: pins
                .iter()
                .map(|(v, e)| format!("{v} := {}", logic::printer::print_term(e)))
                .collect(),
            proved_for_every_value: left,
            monitor: print(&branch),
            dead: branch == Formula::False,
        });
        disjuncts.push(and(guard.clone(), branch));
    }
    let unobserved: Vec<String> = disjuncts
        .iter()
        .flat_map(fol::free_vars)
        .filter(|v| !observed.contains(v))
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    if !unobserved.is_empty() {
        return Err(ExportError::Unobserved(format!(
            "the guards of the context mention {} (not observed by the network)",
            unobserved.join(", ")
        )));
    }
    let monitor = simplify(
        disjuncts
            .into_iter()
            .reduce(|a, b| Formula::Or(Box::new(a), Box::new(b)))
            .unwrap_or(Formula::False),
    );
    let a = check_invariant_covers(input, oracle, opts)?;
    let b = check_sufficient(input, &monitor, oracle, opts)?;
    Ok(ExportedSpec {
        monitor,
        eliminated: chosen.into_iter().collect(),
        outputs,
        equations: ctx
            .equations
            .iter()
            .map(|(v, e)| format!("{v} := {}", logic::printer::print_term(e)))
            .collect(),
        branches,
        side_conditions: vec![a, b],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(s: &str) -> Formula {
        logic::parse_formula(s).unwrap()
    }

    #[test]
    fn context_shapes_are_classified() {
        let post: BTreeSet<String> = ["apost", "ypost", "tpost"].map(String::from).into();
        let ctx = analyse_context(
            &f("(ypost > 0 -> apost = 1) & (ypost <= 0 -> -2 <= apost & apost <= -1) & tpost = t & x > 0"),
            &post,
        )
        .unwrap();
        assert_eq!(ctx.choices.len(), 2);
        assert_eq!(ctx.facts, vec![f("x > 0")]);
        assert_eq!(ctx.equations.get("tpost"), Some(&Term::var("t")));
        // A chosen variable constrained outside an equation or a guard is refused.
        assert!(analyse_context(&f("(ypost > 0 -> apost = 1) & apost <= 3"), &post).is_err());
    }

    #[test]
    fn toy_export_is_proved_and_wrong_exports_are_refuted() {
        // Controller: brake (a in [-2,-1]) always allowed, accelerate (a = 1) only with room x > 1.
        let monitor = f("-2 <= apost & apost <= -1 | apost = 1 & x > 1");
        let post = ["apost".to_string(), "ypost".to_string()];
        let context = f("(ypost <= 0 -> -2 <= apost & apost <= -1) & (ypost > 0 -> apost = 1)");
        let assumptions = f("x >= 0 & z = x");
        let invariant = f("x >= 0");
        let input = ExportInput {
            monitor: &monitor,
            post_vars: &post,
            context: &context,
            model_assumptions: &assumptions,
            invariant: &invariant,
        };
        let oracle = smt::Z3Oracle::shared_context();
        let opts = QueryOptions::default();
        let out = export(&input, &oracle, &opts).unwrap();
        assert_eq!(out.outputs, vec!["ypost".to_string()]);
        assert_eq!(out.eliminated, vec!["apost".to_string()]);
        assert_eq!(out.side_conditions.len(), 2);
        // E must be equivalent to `ypost <= 0 | ypost > 0 & x > 1` under the invariant.
        let expected = f("ypost <= 0 | ypost > 0 & x > 1");
        let mut prover = CaseProver::new(&oracle, opts.clone());
        let eq = Formula::Equiv(Box::new(out.monitor.clone()), Box::new(expected));
        assert!(matches!(
            prover.prove(vec![invariant.clone()], eq),
            CaseVerdict::Valid { .. }
        ));
        // Side condition (b) refutes an exported monitor that allows accelerating without room.
        assert!(check_sufficient(&input, &f("true"), &oracle, &opts).is_err());
        // Side condition (a) refutes an invariant stronger than the model assumptions give.
        let strong = f("x >= 1");
        let bad = ExportInput {
            invariant: &strong,
            ..input
        };
        assert!(matches!(
            check_invariant_covers(&bad, &oracle, &opts),
            Err(ExportError::NotProved { .. })
        ));
    }

    #[test]
    fn interval_choices_are_proved_for_every_value_or_refused() {
        let post = ["apost".to_string(), "ypost".to_string()];
        let context = f("ypost > 0 -> -2 <= apost & apost <= -1");
        let t = f("x >= 0");
        let invariant = f("x >= 0");
        let oracle = smt::Z3Oracle::shared_context();
        let opts = QueryOptions::default();
        // Neither atom is decided on the interval, their disjunction holds for every value.
        let monitor = f("apost*3 <= -4 | apost*3 >= -4");
        let input = ExportInput {
            monitor: &monitor,
            post_vars: &post,
            context: &context,
            model_assumptions: &t,
            invariant: &invariant,
        };
        let out = export(&input, &oracle, &opts).unwrap();
        assert_eq!(out.branches[0].proved_for_every_value, vec!["apost"]);
        assert_eq!(out.branches[0].monitor, "true");
        // Only part of the interval is accepted: no quantifier-free export without QE.
        let monitor = f("apost*3 <= -4");
        let input = ExportInput {
            monitor: &monitor,
            ..input
        };
        let err = export(&input, &oracle, &opts).unwrap_err();
        assert!(
            matches!(&err, ExportError::Unobserved(m) if m.contains("apost")),
            "{err}"
        );
    }

    fn atom() -> impl proptest::strategy::Strategy<Value = Formula> {
        use proptest::prelude::*;
        let ops = prop_oneof![
            Just(CmpOp::Lt),
            Just(CmpOp::Le),
            Just(CmpOp::Eq),
            Just(CmpOp::Ge),
            Just(CmpOp::Gt)
        ];
        (-2i64..3, -2i64..3, -3i64..4, any::<bool>(), ops).prop_map(|(a, b, c, square, op)| {
            let x = if square { "x*x" } else { "x" };
            let text = format!("{a}*{x} + {b}*y + {c} {} 0", op.symbol());
            f(&text)
        })
    }

    fn formula() -> impl proptest::strategy::Strategy<Value = Formula> {
        use proptest::prelude::*;
        atom().prop_recursive(3, 12, 2, |inner| {
            prop_oneof![
                (inner.clone(), inner.clone())
                    .prop_map(|(a, b)| Formula::And(Box::new(a), Box::new(b))),
                (inner.clone(), inner.clone())
                    .prop_map(|(a, b)| Formula::Or(Box::new(a), Box::new(b))),
                inner.prop_map(|a| Formula::Not(Box::new(a))),
            ]
        })
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]
        /// The staged simplification is an equivalence under its hypothesis: differential test
        /// against exact evaluation on a grid of points that satisfy the hypothesis.
        #[test]
        fn staged_simplification_is_equivalent_under_the_hypothesis(g in formula()) {
            let hyp = f("x >= 0 & y <= x & x*x <= 4");
            let oracle = smt::Z3Oracle::shared_context();
            let s = simplify_staged(g.clone(), &hyp, &oracle, &QueryOptions::default());
            for i in -8..=8 {
                for j in -8..=8 {
                    let env: BTreeMap<String, logic::Rational> = [
                        ("x".to_string(), logic::Rational::new(i.into(), 4.into())),
                        ("y".to_string(), logic::Rational::new(j.into(), 4.into())),
                    ]
                    .into();
                    if logic::eval::eval_formula_exact(&hyp, &env) != Ok(true) {
                        continue;
                    }
                    proptest::prop_assert_eq!(
                        logic::eval::eval_formula_exact(&g, &env),
                        logic::eval::eval_formula_exact(&s, &env),
                        "{} vs {} at {:?}", print(&g), print(&s), env
                    );
                }
            }
        }
    }

    #[test]
    fn unobserved_prior_state_is_refused() {
        // The monitor needs the prior value `b`, which the invariant does not mention.
        let monitor = f("apost = 1 & b > 0");
        let post = ["apost".to_string(), "ypost".to_string()];
        let context = f("ypost > 0 -> apost = 1");
        let t = f("true");
        let invariant = f("x >= 0");
        let input = ExportInput {
            monitor: &monitor,
            post_vars: &post,
            context: &context,
            model_assumptions: &t,
            invariant: &invariant,
        };
        let oracle = smt::Z3Oracle::shared_context();
        let err = export(&input, &oracle, &QueryOptions::default()).unwrap_err();
        assert!(
            matches!(&err, ExportError::Unobserved(m) if m.contains('b')),
            "{err}"
        );
    }
}
