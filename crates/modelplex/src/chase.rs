//! The ModelPlex chase: `<α>P` rewritten outside-in into a first-order formula that implies it.
//!
//! Axioms used (KeYmaera X names), each an equivalence except the two marked approximations, which
//! are implications in the direction soundness needs (result → `<α>P`):
//!
//! | program        | rewrite                                                   |
//! |----------------|-----------------------------------------------------------|
//! | `x:=e`         | `P(e)` (capture-avoiding substitution, "<:=> assign")     |
//! | `x:=*`         | `\exists x P` with a fresh `x` ("<:*> assign nondet")     |
//! | `?Q`           | `Q & P` ("<?> test")                                      |
//! | `a++b`         | `<a>P \| <b>P` ("<++> choice")                            |
//! | `a;b`          | `<a><b>P` ("<;> compose")                                 |
//! | `if(Q) a else b` | `Q & <a>P \| !Q & <b>P`                                 |
//! | `a*`           | `<a>P` — approximation "<*> approx": `<a>P -> <a*>P`      |
//! | ODE, controller monitor | `Q & P` — approximation "DX differential skip"   |
//! | ODE, model monitor | the solution, see [`crate::ode`]                       |

use crate::fol::{self, Fresh};
use crate::ode;
use crate::MonitorError;
use logic::ast::{Formula, Program, Term};
use std::collections::BTreeMap;

/// Which part of the loop body a monitor checks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Plant {
    /// Controller monitor: the plant runs for duration 0 (differential skip).
    Skip,
    /// Model monitor: the plant is solved.
    Solve,
}

pub fn diamond(
    prog: &Program,
    post: Formula,
    plant: Plant,
    fresh: &mut Fresh,
) -> Result<Formula, MonitorError> {
    Ok(match prog {
        Program::Assign(x, e) => {
            let mut s = BTreeMap::new();
            s.insert(x.clone(), e.clone());
            fol::subst_formula(&post, &s, fresh)
        }
        Program::AssignAny(x) => {
            let nx = fresh.name(x);
            let mut s = BTreeMap::new();
            s.insert(x.clone(), Term::Var(nx.clone()));
            Formula::Exists(vec![nx], Box::new(fol::subst_formula(&post, &s, fresh)))
        }
        Program::Test(q) => and(q.clone(), post),
        Program::Choice(a, b) => {
            let l = diamond(a, post.clone(), plant, fresh)?;
            let r = diamond(b, post, plant, fresh)?;
            Formula::Or(Box::new(l), Box::new(r))
        }
        Program::Seq(a, b) => {
            let inner = diamond(b, post, plant, fresh)?;
            diamond(a, inner, plant, fresh)?
        }
        Program::If(q, a, b) => {
            let then = and(q.clone(), diamond(a, post.clone(), plant, fresh)?);
            let other = match b {
                Some(b) => diamond(b, post, plant, fresh)?,
                None => post,
            };
            let els = and(Formula::Not(Box::new(q.clone())), other);
            Formula::Or(Box::new(then), Box::new(els))
        }
        Program::Loop(body, _) => diamond(body, post, plant, fresh)?,
        Program::Ode(sys) => match plant {
            Plant::Skip => match &sys.domain {
                Some(q) => and(q.clone(), post),
                None => post,
            },
            Plant::Solve => ode::solved_diamond(sys, post, fresh)?,
        },
        Program::Const(name) => {
            return Err(MonitorError::Unexpanded(name.clone()));
        }
    })
}

fn and(a: Formula, b: Formula) -> Formula {
    Formula::And(Box::new(a), Box::new(b))
}
