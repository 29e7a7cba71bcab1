use smt::{ArithOracle, QueryOptions, Z3Oracle};
use std::time::{Duration, Instant};
fn main() {
    let src = std::fs::read_to_string(std::env::args().nth(1).unwrap()).unwrap();
    let dump = std::env::args().nth(2);
    for (i, chunk) in src.split("\n\n").enumerate() {
        if chunk.trim().is_empty() {
            continue;
        }
        let f = logic::parse_formula(chunk.trim()).unwrap();
        if let Some(d) = &dump {
            let (s, _) = smt::to_smtlib_assertion(&logic::Formula::Not(Box::new(f))).unwrap();
            std::fs::write(
                format!("{d}{i}.smt2"),
                format!("(set-logic QF_NRA)\n{s}(check-sat)\n"),
            )
            .unwrap();
            continue;
        }
        let t = Instant::now();
        let r = Z3Oracle::new()
            .valid(
                &f,
                &QueryOptions {
                    timeout: Some(Duration::from_secs(20)),
                },
            )
            .unwrap();
        println!(
            "{i}: {:?} {:.2}s",
            match r {
                smt::Validity::Valid => "valid".to_string(),
                smt::Validity::Invalid(c) => format!("invalid {:?}", c.values),
                smt::Validity::Unknown(u) => u,
            },
            t.elapsed().as_secs_f64()
        );
    }
}
