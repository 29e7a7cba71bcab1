//! Classic textbook models (written here): they prove; broken variants do not.
use prover::{prove_entry, ProveOptions, Status};

const STOPPING_CAR: &str = r#"
ArchiveEntry "Stopping car"
  ProgramVariables Real x; Real v; Real a; Real t; End.
  Definitions Real A; Real B; Real S; Real ep; End.
  Problem
    A > 0 & B > 0 & ep > 0 & v >= 0 & x + v^2/(2*B) <= S
    -> [{ { ?x + v^2/(2*B) + (A/B+1)*(A/2*ep^2 + ep*v) <= S; a := A; ++ a := -B; }
          t := 0;
          {x' = v, v' = a, t' = 1 & v >= 0 & t <= ep}
        }*@invariant(v >= 0 & x + v^2/(2*B) <= S)] x <= S
  End.
End.

ArchiveEntry "Stopping car, guard without the reaction term"
  ProgramVariables Real x; Real v; Real a; Real t; End.
  Definitions Real A; Real B; Real S; Real ep; End.
  Problem
    A > 0 & B > 0 & ep > 0 & v >= 0 & x + v^2/(2*B) <= S
    -> [{ { ?x + v^2/(2*B) <= S; a := A; ++ a := -B; }
          t := 0;
          {x' = v, v' = a, t' = 1 & v >= 0 & t <= ep}
        }*@invariant(v >= 0 & x + v^2/(2*B) <= S)] x <= S
  End.
End.

ArchiveEntry "ACC follower"
  ProgramVariables Real xf; Real vf; Real af; Real xl; Real vl; Real al; Real t; End.
  Definitions Real A; Real B; Real ep; End.
  Problem
    A > 0 & B > 0 & ep > 0 & vf >= 0 & vl >= 0 & xf < xl & xf + vf^2/(2*B) < xl + vl^2/(2*B)
    -> [{ al := *; ?(-B <= al & al <= A);
          { ?xf + vf^2/(2*B) + (A/B+1)*(A/2*ep^2 + ep*vf) < xl + vl^2/(2*B); af := A;
            ++ af := -B; }
          t := 0;
          {xf' = vf, vf' = af, xl' = vl, vl' = al, t' = 1 & vf >= 0 & vl >= 0 & t <= ep}
        }*@invariant(vf >= 0 & vl >= 0 & xf < xl & xf + vf^2/(2*B) < xl + vl^2/(2*B))] xf < xl
  End.
End.

ArchiveEntry "ACC follower, any acceleration up to A"
  ProgramVariables Real xf; Real vf; Real af; Real xl; Real vl; Real al; Real t; End.
  Definitions Real A; Real B; Real ep; End.
  Problem
    A > 0 & B > 0 & ep > 0 & vf >= 0 & vl >= 0 & xf < xl & xf + vf^2/(2*B) < xl + vl^2/(2*B)
    -> [{ al := *; ?(-B <= al & al <= A);
          { ?xf + vf^2/(2*B) + (A/B+1)*(A/2*ep^2 + ep*vf) < xl + vl^2/(2*B); af := *; ?(-B <= af & af <= A);
            ++ af := -B; }
          t := 0;
          {xf' = vf, vf' = af, xl' = vl, vl' = al, t' = 1 & vf >= 0 & vl >= 0 & t <= ep}
        }*@invariant(vf >= 0 & vl >= 0 & xf < xl & xf + vf^2/(2*B) < xl + vl^2/(2*B))] xf < xl
  End.
End.

ArchiveEntry "Exponential decay by a differential invariant"
  ProgramVariables Real x; End.
  Problem
    x > 0 -> [{x' = -x}] x > 0
  End.
End.

ArchiveEntry "Rotation by differential invariants"
  ProgramVariables Real x; Real y; End.
  Problem
    x^2 + y^2 = 1 -> [{x' = -y, y' = x}@invariant(x^2 + y^2 = 1)] x <= 1
  End.
End.
"#;

fn status(name: &str) -> Status {
    let a = logic::parse_archive("textbook.kyx", STOPPING_CAR).expect("parses");
    let e = a.entries.iter().find(|e| e.name == name).expect("entry");
    let r = prove_entry(e, &ProveOptions::default()).unwrap();
    eprintln!(
        "{name}: {:?} in {:.2}s ({} goals)",
        r.status, r.time_s, r.goals
    );
    if let Some(f) = &r.failure {
        eprintln!("{}", prover::entry::describe_failure(f));
    }
    r.status
}

#[test]
fn stopping_car_proves() {
    assert_eq!(status("Stopping car"), Status::Proved);
}

#[test]
fn stopping_car_without_reaction_term_fails() {
    assert_eq!(
        status("Stopping car, guard without the reaction term"),
        Status::NotProved
    );
}

#[test]
fn acc_follower_proves() {
    assert_eq!(status("ACC follower"), Status::Proved);
}

/// With any acceleration in [-B, A] (not just A) the stopping-distance VC as one goal is beyond
/// Z3's nlsat within 30 s; the prover chains it through the guard (follower's stopping point at
/// τ ≤ the guard's bound, leader's ≥ its value before the flow), and each part is easy.
#[test]
fn acc_follower_any_acceleration_proves() {
    assert_eq!(
        status("ACC follower, any acceleration up to A"),
        Status::Proved
    );
}

#[test]
fn non_polynomial_ode_without_invariant_is_not_proved() {
    // x' = -x has no polynomial solution and no invariant is given.
    assert_ne!(
        status("Exponential decay by a differential invariant"),
        Status::Proved
    );
}

#[test]
fn rotation_by_differential_invariant() {
    assert_eq!(
        status("Rotation by differential invariants"),
        Status::Proved
    );
}
