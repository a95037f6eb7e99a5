//! The error of the `micromath` build's bonus against an f64 reference.
//!
//! Run with `cargo test -p cb-core --features micromath --test micromath_error`.
//! Only `exp` comes from micromath (see `src/math.rs` for why `ln` does not).
//! Measured over mu in [-8, 8] and pre-activation in [-30, 30] (step 0.1):
//! softplus within 2.4e-3 relative, each KL term within 9.6e-4 x max(1, |KL|)
//! nats (2.3e-3 nats at most). The bound asserted is 2.5e-3 for both.
#![cfg(feature = "micromath")]

use cb_core::bonus::{kl_term, softplus};

fn kl_ref(mu: f64, a: f64) -> f64 {
    let s = a.exp().ln_1p();
    let ln_s = if a < -30.0 { a } else { s.ln() };
    0.5 * (mu * mu + s * s - 2.0 * ln_s - 1.0)
}

#[test]
fn micromath_bonus_error_is_within_the_stated_bound() {
    let (mut worst_sp, mut worst_kl_rel, mut worst_kl_abs) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..=600 {
        let a = -30.0 + f64::from(i) * 0.1;
        let sp_ref = a.exp().ln_1p();
        let sp = f64::from(softplus(a as f32));
        let rel = (sp - sp_ref).abs() / sp_ref;
        worst_sp = worst_sp.max(rel);
        assert!(rel < 2.5e-3, "softplus({a}) = {sp} vs {sp_ref}");
        for j in 0..=32 {
            let mu = -8.0 + f64::from(j) * 0.5;
            let want = kl_ref(mu, a);
            let got = f64::from(kl_term(mu as f32, a as f32));
            let abs = (got - want).abs();
            worst_kl_abs = worst_kl_abs.max(abs);
            worst_kl_rel = worst_kl_rel.max(abs / want.abs().max(1.0));
            assert!(
                abs <= 2.5e-3 * want.abs().max(1.0),
                "kl_term({mu}, {a}) = {got} vs {want}"
            );
        }
    }
    println!(
        "micromath: worst softplus rel {worst_sp:.2e}; worst KL term abs {worst_kl_abs:.2e} nats, abs / max(1, |KL|) {worst_kl_rel:.2e}"
    );
}
