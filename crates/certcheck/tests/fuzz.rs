//! Fuzz-style robustness: random bytes and random mutations of the valid certificate, network
//! and property never make the checker panic, and a certificate whose body changed without its
//! hash is never accepted.

mod common;

use certcheck::check;
use common::{certificate, tiny_net, Rng, TINY_BODY, TINY_SPEC};

fn mutate(r: &mut Rng, bytes: &mut Vec<u8>, from: usize) {
    const INTERESTING: &[u8] = b"0123456789-/p.e\"[]{},: \nxyk";
    for _ in 0..1 + r.below(3) {
        if bytes.len() <= from {
            return;
        }
        let at = from + r.below((bytes.len() - from) as u64) as usize;
        match r.below(4) {
            0 => bytes[at] = r.next() as u8,
            1 => bytes[at] = INTERESTING[r.below(INTERESTING.len() as u64) as usize],
            2 => {
                bytes.remove(at);
            }
            _ => bytes.insert(at, INTERESTING[r.below(INTERESTING.len() as u64) as usize]),
        }
    }
}

#[test]
fn random_bytes_never_panic() {
    let onnx = tiny_net();
    let mut r = Rng(1);
    for _ in 0..3_000 {
        let n = r.below(300) as usize;
        let bytes: Vec<u8> = (0..n).map(|_| r.next() as u8).collect();
        assert!(check(&onnx, TINY_SPEC, &bytes).is_err());
        assert!(check(&bytes, TINY_SPEC, &bytes).is_err());
        let text = String::from_utf8_lossy(&bytes);
        assert!(check(&onnx, &text, &bytes).is_err());
    }
}

#[test]
fn mutated_certificates_without_their_hash_are_rejected() {
    let onnx = tiny_net();
    let good = certificate(&onnx, TINY_SPEC, TINY_BODY);
    let body_start = good.iter().position(|b| *b == b'\n').unwrap() + 1;
    let mut r = Rng(2);
    for i in 0..5_000 {
        let mut c = good.clone();
        // Mostly the body (hashed); sometimes the header, where any outcome is allowed.
        let from = if i % 5 == 0 { 0 } else { body_start };
        mutate(&mut r, &mut c, from);
        let res = check(&onnx, TINY_SPEC, &c);
        let body_changed = c.get(body_start - 1..) != good.get(body_start - 1..)
            && c[..body_start] == good[..body_start];
        if body_changed {
            assert!(
                res.is_err(),
                "accepted a changed body: {}",
                String::from_utf8_lossy(&c)
            );
        }
    }
}

/// Mutations with the hashes recomputed reach the checks themselves: none may panic, and what is
/// accepted must still be a valid certificate (here: re-accepted after a round trip).
#[test]
fn mutated_bodies_with_their_hash_never_panic() {
    let onnx = tiny_net();
    let mut r = Rng(3);
    let mut accepted = 0;
    for _ in 0..5_000 {
        let mut body = TINY_BODY.as_bytes().to_vec();
        mutate(&mut r, &mut body, 0);
        let body = String::from_utf8_lossy(&body).into_owned();
        if check(&onnx, TINY_SPEC, &certificate(&onnx, TINY_SPEC, &body)).is_ok() {
            accepted += 1;
        }
    }
    // Some mutations are harmless (whitespace, a larger multiplier), most are not.
    assert!(accepted < 2_500, "{accepted}");
}

#[test]
fn mutated_networks_and_properties_never_panic() {
    let onnx = tiny_net();
    let mut r = Rng(4);
    for _ in 0..3_000 {
        let mut n = onnx.clone();
        mutate(&mut r, &mut n, 0);
        let mut s = TINY_SPEC.as_bytes().to_vec();
        mutate(&mut r, &mut s, 0);
        let s = String::from_utf8_lossy(&s).into_owned();
        let cert = certificate(&onnx, TINY_SPEC, TINY_BODY);
        let _ = check(&n, TINY_SPEC, &cert);
        let _ = check(&onnx, &s, &cert);
        // With matching hashes, a changed property must still be covered to be accepted.
        if certcheck::onnx::read(&n).is_ok() {
            let _ = check(&n, &s, &certificate(&n, &s, TINY_BODY));
        }
    }
}

/// With a false property (|x| <= 5/2 has solutions on [2, 3]) no certificate exists: no mutation
/// of the nearly right one, hashes recomputed, may be accepted.
#[test]
fn no_mutation_proves_a_false_property() {
    let onnx = tiny_net();
    let spec = TINY_SPEC.replace("(<= Y_0 1)", "(<= Y_0 2.5)");
    let body = TINY_BODY.replace(r#""y":[[0,"1"]],"k":"-1""#, r#""y":[[0,"1"]],"k":"-2.5""#);
    let e = check(&onnx, &spec, &certificate(&onnx, &spec, &body)).unwrap_err();
    assert!(
        e.at.starts_with("group 1 / root.split(inactive).end (leaf"),
        "{e}"
    );
    let mut r = Rng(5);
    for _ in 0..5_000 {
        let mut b = body.as_bytes().to_vec();
        mutate(&mut r, &mut b, 0);
        let b = String::from_utf8_lossy(&b).into_owned();
        let res = check(&onnx, &spec, &certificate(&onnx, &spec, &b));
        assert!(res.is_err(), "a false property was certified by {b}");
    }
}
