//! (1) Every generated function of both specs against the IR interpreter of the same derived
//! model, to 1e-12 relative (same maths, no code generation on the reference path).

mod common;

use common::{check, flebot2, planar2, state, Ctx, Region};
use proptest::test_runner::TestCaseError;

const TOL: f64 = 1e-12;

/// The generated functions, the interpreter's programs and the functions this test calls are
/// the same set: a new generated function makes this test fail until it is covered.
fn same_functions(c: &Ctx, r: &Region) {
    let s = common::grid(r, 2).remove(0);
    let mut gen: Vec<String> = c.generated(&s).keys().cloned().collect();
    let mut interp: Vec<String> = c.interp.programs.iter().map(|p| p.name.clone()).collect();
    let mut listed: Vec<String> = c.generated_names.iter().map(|s| s.to_string()).collect();
    gen.sort();
    interp.sort();
    listed.sort();
    assert_eq!(
        gen, interp,
        "{}: tested functions vs interpreter programs",
        c.spec.name
    );
    assert_eq!(
        gen, listed,
        "{}: tested functions vs OP_COUNTS",
        c.spec.name
    );
}

fn compare(c: &'static Ctx, r: Region, test: &str) {
    same_functions(c, &r);
    check(test, state(&r), |w, s| {
        let gen = c.generated(&s);
        let int = c.interpreted(&s);
        for (func, g) in &gen {
            let i = &int[func];
            let (g, i) = match (g, i) {
                (Ok(g), Ok(i)) => (g, i),
                (Err(a), Err(b)) if a == b => {
                    return Err(TestCaseError::fail(format!(
                        "{func} is singular in the working region: {a}"
                    )))
                }
                _ => {
                    return Err(TestCaseError::fail(format!(
                        "{func}: generated {g:?} but interpreted {i:?}"
                    )))
                }
            };
            let gk: Vec<_> = g.keys().collect();
            let ik: Vec<_> = i.keys().collect();
            if gk != ik {
                return Err(TestCaseError::fail(format!(
                    "{func}: outputs {gk:?} vs {ik:?}"
                )));
            }
            for (out, gm) in g {
                w.close(&format!("{func}.{out}"), gm, &i[out], TOL)?;
            }
        }
        Ok(())
    });
}

#[test]
fn flebot2_generated_equals_interpreter() {
    compare(flebot2(), common::flebot2_region(), "flebot2");
}

#[test]
fn planar2_generated_equals_interpreter() {
    compare(planar2(), common::planar2_region(), "planar2");
}
