//! The relaxation against the exact network: on random networks, boxes and decided phases, the
//! lower bound `ℓ(x)` of `a · N(x)` never exceeds it, and every layer's bounds contain its
//! pre-activations, at sampled points where the phases hold; for the exact rules and for the
//! float tier (with weights short enough for exact `f64` forms and long enough to need the
//! rounding radius).

mod common;

use certcheck::affine::{DForm, InBox};
use certcheck::number::Dyadic;
use certcheck::onnx::{self, Layer, Network};
use certcheck::relax::{Phase, View};
use common::Rng;
use num_rational::BigRational;

fn dy(r: &mut Rng, bits: u32) -> Dyadic {
    // A random f32-like value in about [-2, 2].
    let m = (r.next() >> (64 - bits)) as i64 - (1i64 << (bits - 1));
    Dyadic::new(m.into(), -(bits as i64) + 2)
}

fn random_net(r: &mut Rng, sizes: &[usize], bits: u32) -> Network {
    let layers = sizes
        .windows(2)
        .enumerate()
        .map(|(t, w)| {
            let (inp, out) = (w[0], w[1]);
            let w: Vec<Vec<Dyadic>> = (0..out)
                .map(|_| (0..inp).map(|_| dy(r, bits)).collect())
                .collect();
            let wt = (0..inp)
                .map(|i| w.iter().map(|row| row[i].clone()).collect())
                .collect();
            let mut l = Layer {
                w,
                wt,
                b: (0..out).map(|_| dy(r, 10)).collect(),
                relu: t + 2 < sizes.len(),
                wf: Vec::new(),
                bf: Vec::new(),
                colmax: Vec::new(),
            };
            l.set_floats();
            l
        })
        .collect();
    Network {
        inputs: sizes[0],
        layers,
    }
}

fn affine(w: &[Dyadic], b: &Dyadic, h: &[Dyadic]) -> Dyadic {
    certcheck::number::sum(w.iter().zip(h).map(|(w, h)| w.mul(h)).chain([b.clone()]))
}

/// Pre-activations of every layer at `x`.
fn eval(net: &Network, x: &[Dyadic]) -> Vec<Vec<Dyadic>> {
    let mut h = x.to_vec();
    let mut zs = Vec::new();
    for l in &net.layers {
        let z: Vec<Dyadic> =
            l.w.iter()
                .zip(&l.b)
                .map(|(w, b)| affine(w, b, &h))
                .collect();
        h = z
            .iter()
            .map(|v| {
                if l.relu && v.is_negative() {
                    Dyadic::zero()
                } else {
                    v.clone()
                }
            })
            .collect();
        zs.push(z);
    }
    zs
}

fn at(f: &DForm, x: &[Dyadic]) -> Dyadic {
    affine(&f.c, &f.k, x)
}

#[test]
fn relaxations_are_below_the_network() {
    let mut r = Rng(11);
    let (mut checked, mut fast_runs) = (0, 0);
    for case in 0..80 {
        let bits = if case % 2 == 0 { 12 } else { 40 };
        let net = random_net(&mut r, &[3, 6, 5, 4, 2], bits);
        let center: Vec<Dyadic> = (0..3).map(|_| dy(&mut r, 8)).collect();
        let radius = Dyadic::new(1.into(), -(1 + (case % 4) as i64));
        let lo: Vec<Dyadic> = center.iter().map(|c| c.sub(&radius)).collect();
        let hi: Vec<Dyadic> = center.iter().map(|c| c.add(&radius)).collect();
        let rat = |v: &[Dyadic]| {
            v.iter()
                .map(Dyadic::to_rational)
                .collect::<Vec<BigRational>>()
        };
        let bx = InBox::new(&rat(&lo), &rat(&hi));
        // The current layer k, with layer 0..k phases taken from the center.
        let k = case % 3;
        let zc = eval(&net, &center);
        let mut z: Vec<DForm> = net.layers[0].forms();
        for t in 1..=k {
            let active: Vec<bool> = zc[t - 1].iter().map(|v| !v.is_negative()).collect();
            let l = &net.layers[t];
            z =
                l.w.iter()
                    .zip(&l.b)
                    .map(|(w, b)| {
                        let a: Vec<Dyadic> = w
                            .iter()
                            .zip(&active)
                            .map(|(w, on)| if *on { w.clone() } else { Dyadic::zero() })
                            .collect();
                        let mut f = DForm::combine(&a, &z, 3);
                        f.k = f.k.add(b);
                        f
                    })
                    .collect();
        }
        let phase: Vec<Phase> = zc[k]
            .iter()
            .map(|v| match r.below(3) {
                0 => Phase::Undecided,
                _ if v.is_negative() => Phase::Inactive,
                _ => Phase::Active,
            })
            .collect();
        let view = View {
            net: &net,
            bx: &bx,
            k,
            z: &z,
            phase: &phase,
            forms: None,
        };
        let a: Vec<Dyadic> = (0..2).map(|_| dy(&mut r, 6)).collect();
        for (interval, fast) in [(false, false), (true, false), (false, true), (true, true)] {
            let bounds = view.bounds(interval, fast, None).unwrap();
            fast_runs += usize::from(bounds.fast());
            let last = net.layers.len() - 1;
            let ell = match fast {
                true => view.lower_fast(&bounds, last, &a).unwrap(),
                false => view
                    .lower(&bounds, last, a.clone(), Dyadic::zero())
                    .unwrap(),
            };
            for _ in 0..200 {
                let x: Vec<Dyadic> = (0..3)
                    .map(|i| {
                        let t = Dyadic::new((r.below(1 << 16) as i64).into(), -16);
                        lo[i].add(&t.mul(&hi[i].sub(&lo[i])))
                    })
                    .collect();
                let zx = eval(&net, &x);
                // The point belongs to the node when its earlier patterns and decided phases agree.
                let same = (0..k).all(|t| {
                    zx[t]
                        .iter()
                        .zip(&zc[t])
                        .all(|(a, b)| a.is_negative() == b.is_negative())
                });
                let decided = zx[k].iter().zip(&phase).all(|(v, p)| match p {
                    Phase::Active => !v.is_negative(),
                    Phase::Inactive => !v.is_positive(),
                    Phase::Undecided => true,
                });
                if !(same && decided) {
                    continue;
                }
                let y = zx.last().unwrap();
                let value = certcheck::number::dot(a.iter().zip(y));
                assert!(
                    at(&ell, &x).cmp_to(&value).is_le(),
                    "case {case} (fast {fast}): ℓ above a·N(x)"
                );
                for (t, z) in zx.iter().enumerate().skip(k) {
                    let Some((l, u)) = bounds.layer(t) else {
                        continue;
                    };
                    for (j, v) in z.iter().enumerate() {
                        if t == k && phase[j] == Phase::Inactive {
                            continue; // g_j = 0 there
                        }
                        assert!(
                            l[j].cmp_to(v).is_le() && v.cmp_to(&u[j]).is_le(),
                            "case {case} (fast {fast}): z[{t}][{j}] outside its bounds"
                        );
                    }
                }
                checked += 1;
            }
        }
    }
    assert!(
        fast_runs >= 150,
        "the float tier ran {fast_runs} times of 160"
    );
    assert!(checked > 10_000, "{checked}");
}

/// The largest RL benchmark network (8-256-256-8), or `None` with a `SKIP:` line.
fn dubinsrejoin() -> Option<onnx::Network> {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/vnncomp/rl_benchmarks/onnx/dubinsrejoin.onnx");
    let Ok(bytes) = std::fs::read(&p) else {
        println!("SKIP: {} is absent", p.display());
        return None;
    };
    Some(onnx::read(&bytes).unwrap())
}

/// Profiling aid: the relaxation on the largest RL benchmark network (8-256-256-8).
#[test]
#[ignore = "probe: timing only"]
fn probe_relaxation_on_dubinsrejoin() {
    let Some(net) = dubinsrejoin() else { return };
    let q = |s: &str| s.parse::<BigRational>().unwrap();
    let bx = InBox::new(&vec![q("-1/10"); 8], &vec![q("1/10"); 8]);
    let z: Vec<DForm> = net.layers[0].forms();
    let phase = vec![Phase::Undecided; 256];
    let view = View {
        net: &net,
        bx: &bx,
        k: 0,
        z: &z,
        phase: &phase,
        forms: None,
    };
    for interval in [true, false] {
        let t0 = std::time::Instant::now();
        let b = view.bounds(interval, true, None).unwrap();
        let t1 = t0.elapsed();
        let a: Vec<Dyadic> = (0..8)
            .map(|j| Dyadic::int(if j == 0 { 1 } else { -1 }))
            .collect();
        let _ = view.lower(&b, 2, a, Dyadic::zero()).unwrap();
        println!(
            "interval_next={interval}: bounds {t1:?}, one atom {:?}",
            t0.elapsed() - t1
        );
    }
}

/// Profiling aid: one `next` (256 × 256 × 9 products) on dubinsrejoin.
#[test]
#[ignore = "probe: timing only"]
fn probe_next_on_dubinsrejoin() {
    let Some(net) = dubinsrejoin() else { return };
    let z: Vec<DForm> = net.layers[0].forms();
    let t0 = std::time::Instant::now();
    let z1: Vec<DForm> = net.layers[1]
        .w
        .iter()
        .map(|w| DForm::combine(w, &z, 8))
        .collect();
    println!("next 0 -> 1: {:?}", t0.elapsed());
    let t0 = std::time::Instant::now();
    let _z2: Vec<DForm> = net.layers[2]
        .w
        .iter()
        .map(|w| DForm::combine(w, &z1, 8))
        .collect();
    let bits: Vec<u64> = z1[0].c.iter().map(|d| d.mantissa().bits()).collect();
    println!("next 1 -> 2: {:?}; z1 mantissa bits {bits:?}", t0.elapsed());
}
