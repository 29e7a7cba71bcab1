//! The rigorous float test `relax::negative_on_box` against the exact range: it may say "not
//! shown" for a negative form, never "negative" for one that reaches 0 on the box. The cases
//! are built to cancel: the exact supremum is set to a tiny value of either sign, far below
//! the float rounding of the terms.

use nnv::poly::relax::{float_bounds, linear_range, negative_on_box, RInterval};
use nnv::spec::{LinearExpr, Var};
use nnv::Rational;
use num_traits::{Signed, Zero};
use proptest::prelude::*;

fn q(n: i64, d: i64) -> Rational {
    Rational::new(n.into(), d.into())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn never_claims_a_form_that_reaches_zero(
        coefs in prop::collection::vec((-1_000_000i64..1_000_000, 1i64..1000), 1..12),
        bounds in prop::collection::vec((-1000i64..1000, 0i64..1000, 1i64..97), 12),
        offset in -4i64..4,
        scale_exp in 0u32..80,
    ) {
        let x: Vec<RInterval> = bounds
            .iter()
            .map(|&(lo, w, d)| RInterval::new(q(lo, d), q(lo + w, d)))
            .collect();
        let mut e = LinearExpr::default();
        for (i, &(n, d)) in coefs.iter().enumerate() {
            if n != 0 {
                e.terms.insert(Var::Input(i), q(n, d));
            }
        }
        // Choose the constant so that the exact supremum is `offset * 2^-scale_exp`.
        let sup = linear_range(&e, &x).unwrap().hi;
        let target = Rational::from_integer(offset.into())
            / num_traits::pow::pow(Rational::from_integer(2.into()), scale_exp as usize);
        e.constant = target.clone() - sup;
        let exact = linear_range(&e, &x).unwrap().hi;
        prop_assert_eq!(&exact, &target);
        let claimed = negative_on_box(&e, &float_bounds(&x));
        if claimed {
            prop_assert!(exact.is_negative(), "claimed negative, exact sup {exact}");
        }
        // Clearly negative forms are shown (the test is useful, not only safe).
        if offset < 0 && scale_exp == 0 && exact.abs() > Rational::zero() {
            let big = -(x.iter().map(|r| r.hi.abs() + r.lo.abs()).sum::<Rational>()
                * coefs.iter().map(|&(n, d)| q(n.abs(), d)).sum::<Rational>())
                - Rational::from_integer(1.into());
            let mut far = e.clone();
            far.constant += big;
            prop_assert!(negative_on_box(&far, &float_bounds(&x)));
        }
    }
}
