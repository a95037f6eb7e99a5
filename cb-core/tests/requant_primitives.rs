//! TFLM's requantisation primitives against straightforward i128 reference
//! implementations of their rounding rules, on random inputs and on the
//! saturating and tie corner cases.

use cb_core::blob::Requant;
use cb_core::quant::fixed::{
    multiply_by_quantized_multiplier, quantize_multiplier, requant_value, rounding_divide_by_pot,
    saturating_rounding_doubling_high_mul,
};
use rand::{Rng, SeedableRng, rngs::StdRng};

/// `a * b / 2^31`: positive ties up, negative ties towards zero (gemmlowp's
/// nudge), `i32::MAX` for the single overflowing product.
fn srdhm_ref(a: i32, b: i32) -> i32 {
    let ab = i128::from(a) * i128::from(b);
    let mag = ab.unsigned_abs();
    let (q, rem) = (mag >> 31, mag & ((1 << 31) - 1));
    let half = 1u128 << 30;
    let r = if ab >= 0 {
        (q + u128::from(rem >= half)) as i128
    } else {
        -((q + u128::from(rem > half)) as i128)
    };
    i32::try_from(r).unwrap_or(i32::MAX)
}

/// `x / 2^e` rounded half away from zero.
fn rdbpot_ref(x: i32, e: i32) -> i32 {
    if e == 0 {
        return x;
    }
    let mag = i64::from(x).unsigned_abs();
    let r = ((mag + (1 << (e - 1))) >> e) as i64;
    (if x < 0 { -r } else { r }) as i32
}

const CORNERS: [i32; 10] = [
    i32::MIN,
    i32::MIN + 1,
    -(1 << 30),
    -3,
    -1,
    0,
    1,
    3,
    1 << 30,
    i32::MAX,
];

fn inputs(rng: &mut StdRng, n: usize) -> Vec<i32> {
    let mut v: Vec<i32> = CORNERS.to_vec();
    v.extend((0..n).map(|i| match i % 3 {
        0 => rng.random(),
        1 => rng.random_range(-1000..1000),
        _ => rng.random_range(-(1 << 20)..(1 << 20)),
    }));
    v
}

#[test]
fn srdhm_matches_the_reference() {
    let mut rng = StdRng::seed_from_u64(1);
    let xs = inputs(&mut rng, 3000);
    let ms = inputs(&mut rng, 300);
    for &a in &xs {
        for &b in &ms {
            assert_eq!(
                saturating_rounding_doubling_high_mul(a, b),
                srdhm_ref(a, b),
                "{a} * {b}"
            );
        }
    }
    assert_eq!(
        saturating_rounding_doubling_high_mul(i32::MIN, i32::MIN),
        i32::MAX
    );
    assert_eq!(
        saturating_rounding_doubling_high_mul(i32::MIN, i32::MAX),
        -i32::MAX
    );
}

#[test]
fn rounding_divide_matches_the_reference() {
    let mut rng = StdRng::seed_from_u64(2);
    for x in inputs(&mut rng, 20_000) {
        for e in 0..=31 {
            assert_eq!(
                rounding_divide_by_pot(x, e),
                rdbpot_ref(x, e),
                "{x} / 2^{e}"
            );
        }
    }
    // Ties: away from zero.
    assert_eq!(rounding_divide_by_pot(6, 2), 2);
    assert_eq!(rounding_divide_by_pot(-6, 2), -2);
    assert_eq!(rounding_divide_by_pot(-10, 2), -3);
}

#[test]
fn multiplier_round_trip_and_requantisation_accuracy() {
    let mut rng = StdRng::seed_from_u64(3);
    for _ in 0..20_000 {
        let m = 10f64.powf(rng.random_range(-8.0..3.0));
        let r = quantize_multiplier(m).unwrap();
        assert!((1 << 30..=i32::MAX).contains(&r.multiplier), "{m}: {r:?}");
        assert!(
            (requant_value(r) - m).abs() <= m * 2f64.powi(-30),
            "{m}: {r:?}"
        );
        // The double-rounded product is within one unit of the real one and
        // equals the composition of the two reference roundings.
        let x: i32 = rng.random_range(-(1 << 22)..(1 << 22));
        let got = multiply_by_quantized_multiplier(x, r);
        let real = f64::from(x) * requant_value(r);
        if real.abs() < 1e9 {
            assert!(
                (f64::from(got) - real).abs() <= 1.0,
                "{x} * {m}: {got} vs {real}"
            );
        }
        let left = r.shift.max(0);
        let want = rdbpot_ref(
            srdhm_ref(x.saturating_mul(1 << left), r.multiplier),
            (-r.shift).max(0),
        );
        assert_eq!(got, want, "{x} * {r:?}");
    }
    // The rounding edge of QuantizeMultiplier: q rounds up to 2^31.
    let r = quantize_multiplier(1.0 - 1e-12).unwrap();
    assert_eq!(
        r,
        Requant {
            multiplier: 1 << 30,
            shift: 1
        }
    );
    // Saturation: the left shift of a huge product clamps (where TFLM's
    // 32-bit shift would overflow) instead of wrapping, so the sign survives.
    let big = quantize_multiplier(1.0e9).unwrap();
    assert!(multiply_by_quantized_multiplier(i32::MAX, big) > 1 << 30);
    assert!(multiply_by_quantized_multiplier(i32::MIN, big) < -(1 << 30));
}
