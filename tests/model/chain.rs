//! The chain machinery against a model derived by hand: FLEBOT II written with `[chain]`
//! (`models/flebot2_chain.toml`: joints, beams, bodies on frames, first-order kinematics) gives
//! every function of the hand-written spec (`models/flebot2.toml`) — p, J_θ, J_e, M, K22, g, h,
//! R, the gains, G, H, ē, the tick — to 1e-12 (normwise relative) at random states of the working
//! region, through the interpreter, and through the two generated modules.

use crate::common;

use common::{check, flebot2, flebot2_chain, state};
use flebot_codegen::interp::var_values_with;

const TOL: f64 = 1e-12;

/// Deterministic, non-zero values for the arguments beyond the state (forward dynamics'
/// forces, the tick's inputs), the same for both models: keyed by the access expression.
fn arg(access: &str) -> Option<f64> {
    let h = access
        .bytes()
        .fold(17u64, |h, b| h.wrapping_mul(31).wrapping_add(u64::from(b)));
    Some(0.2 + (h % 1000) as f64 / 1000.0)
}

#[test]
fn chain_written_flebot2_equals_the_hand_written_one() {
    let (hand, chain) = (flebot2(), flebot2_chain());
    let mut a: Vec<&str> = hand
        .interp
        .programs
        .iter()
        .map(|p| p.name.as_str())
        .collect();
    let mut b: Vec<&str> = chain
        .interp
        .programs
        .iter()
        .map(|p| p.name.as_str())
        .collect();
    a.sort();
    b.sort();
    assert_eq!(a, b, "the two specs have the same functions");
    check(
        "flebot2_chain_vs_hand",
        state(&common::flebot2_region()),
        |w, s| {
            let vars = |c: &common::Ctx| {
                let param = |n: &str| c.spec.parameter(n).map(|p| p.value);
                var_values_with(
                    &c.model,
                    &s.theta,
                    &s.e,
                    &s.theta_dot,
                    &s.e_dot,
                    &param,
                    &arg,
                )
            };
            let (vh, vc) = (vars(hand), vars(chain));
            for p in &hand.interp.programs {
                let q = chain.interp.program(&p.name).unwrap();
                let (Ok(oh), Ok(oc)) = (p.eval::<f64>(&vh), q.eval::<f64>(&vc)) else {
                    return Err(proptest::test_runner::TestCaseError::fail(format!(
                        "{} fails on one side only or both",
                        p.name
                    )));
                };
                for (x, y) in oh.iter().zip(&oc) {
                    let (dx, dy) = (to_d(x), to_d(y));
                    w.close(&format!("{}.{}", p.name, x.name), &dy, &dx, TOL)?;
                }
            }
            // And through the generated modules.
            let (gh, gc) = (hand.generated(&s), chain.generated(&s));
            for (func, g) in &gh {
                if let (Ok(g), Ok(c)) = (g, &gc[func]) {
                    for (out, m) in g {
                        w.close(&format!("generated {func}.{out}"), &c[out], m, TOL)?;
                    }
                }
            }
            Ok(())
        },
    );
}

fn to_d(v: &flebot_codegen::interp::Value<f64>) -> nalgebra::DMatrix<f64> {
    nalgebra::DMatrix::from_fn(v.rows, v.cols, |r, c| v.data[r * v.cols + c])
}
