//! (1) Every generated function of both specs against the IR interpreter of the same derived
//! model, to 1e-12 relative (same maths, no code generation on the reference path).

use crate::common;

use common::{check, flebot2, planar2, state, Ctx, Region};
use flebot_codegen::interp::var_values_with;
use flebot_codegen::Interpreter;
use flebot_models::flebot2_folded as gm;
use flebot_runtime::{ControlInput, ControlOutput};
use nalgebra::{SMatrix, SVector};
use proptest::test_runner::TestCaseError;
use std::collections::HashMap;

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
fn flebot2_chain_generated_equals_interpreter() {
    compare(
        common::flebot2_chain(),
        common::flebot2_region(),
        "flebot2_chain",
    );
}

#[test]
fn arm3_flex_generated_equals_interpreter() {
    compare(common::arm3_flex(), common::arm3_flex_region(), "arm3_flex");
}

#[test]
fn arm6_generated_equals_interpreter() {
    compare(common::arm6(), common::arm6_region(), "arm6");
}

#[test]
fn ur5_flex_generated_equals_interpreter() {
    compare(common::ur5_flex(), common::ur5_flex_region(), "ur5_flex");
}

#[test]
fn planar2_generated_equals_interpreter() {
    compare(planar2(), common::planar2_region(), "planar2");
}

/// The arguments of `forward_dynamics` and `control_tick` beyond the state.
struct Args {
    f_theta: SVector<f64, 3>,
    f_e: SVector<f64, 4>,
    shift_theta: SVector<f64, 3>,
    shift_e: SVector<f64, 4>,
    x: ControlInput<3, 4>,
}

/// Random, non-zero arguments, cycling through the drawn values `a`.
fn draw_args(a: &[f64]) -> Args {
    let mut k = 0;
    let mut next = |scale: f64| {
        k += 1;
        scale * a[k % a.len()]
    };
    Args {
        f_theta: SVector::from_fn(|_, _| next(10.0)),
        f_e: SVector::from_fn(|_, _| next(1.0)),
        shift_theta: SVector::from_fn(|_, _| next(0.1).abs()),
        shift_e: SVector::from_fn(|_, _| next(0.01).abs()),
        x: ControlInput::<3, 4> {
            p_d: SVector::from_fn(|_, _| 0.5 + next(0.1)),
            p_dot_d: SVector::from_fn(|_, _| next(0.5)),
            p_ddot_d: SVector::from_fn(|_, _| next(2.0)),
            z: SVector::from_fn(|_, _| next(0.05)),
            chi1: SVector::from_fn(|_, _| next(1e-3)),
            kp: SMatrix::from_fn(|_, _| next(8.0)),
            ki: SMatrix::from_fn(|_, _| next(16.0)),
            omega: SVector::from_fn(|_, _| 1.0 + next(0.5).abs()),
            c1: SVector::from_fn(|_, _| 1e3 * next(1.0).abs()),
            c2: SVector::from_fn(|_, _| 1e2 * next(1.0).abs()),
            kappa: 1.0 + next(0.5).abs(),
            ts: 0.01 * (1.0 + next(0.5).abs()),
            eq18: next(1.0),
            commanded: next(1.0),
        },
    }
}

/// The same values by access expression, as the IR names them (`v[i]`, `m[(r, c)]`).
fn by_access(a: &Args) -> HashMap<String, f64> {
    let mut args: HashMap<String, f64> = HashMap::new();
    let x = &a.x;
    for (name, m, rows) in [
        ("f_theta", a.f_theta.as_slice(), 3),
        ("f_e", a.f_e.as_slice(), 4),
        ("shift_theta", a.shift_theta.as_slice(), 3),
        ("shift_e", a.shift_e.as_slice(), 4),
        ("x.p_d", x.p_d.as_slice(), 3),
        ("x.p_dot_d", x.p_dot_d.as_slice(), 3),
        ("x.p_ddot_d", x.p_ddot_d.as_slice(), 3),
        ("x.z", x.z.as_slice(), 3),
        ("x.chi1", x.chi1.as_slice(), 4),
        ("x.kp", x.kp.as_slice(), 3),
        ("x.ki", x.ki.as_slice(), 3),
        ("x.omega", x.omega.as_slice(), 3),
        ("x.c1", x.c1.as_slice(), 4),
        ("x.c2", x.c2.as_slice(), 4),
    ] {
        for (i, v) in m.iter().enumerate() {
            let (r, col) = (i % rows, i / rows);
            let access = if m.len() == rows {
                format!("{name}[{r}]")
            } else {
                format!("{name}[({r}, {col})]")
            };
            args.insert(access, *v);
        }
    }
    for (n, v) in [
        ("x.kappa", x.kappa),
        ("x.ts", x.ts),
        ("x.eq18", x.eq18),
        ("x.commanded", x.commanded),
    ] {
        args.insert(n.to_string(), v);
    }
    args
}

/// Generated `have` against the interpreter's program `name` at `vars`, to the bit.
fn same_bits<E: std::fmt::Debug>(
    ip: &Interpreter,
    name: &str,
    vars: &[f64],
    generated: Result<Vec<f64>, E>,
) -> Result<(), TestCaseError> {
    let got = ip.program(name).expect("program").eval::<f64>(vars);
    match (generated, got) {
        (Ok(have), Ok(v)) => {
            let want: Vec<f64> = v.iter().flat_map(|o| o.data.clone()).collect();
            proptest::prop_assert_eq!(have, want, "{}", name);
            Ok(())
        }
        (r, g) => Err(TestCaseError::fail(format!(
            "{name}: {r:?} vs {:?}",
            g.err()
        ))),
    }
}

/// The functions with other arguments (forces, shifts, the tick's reference, state and
/// coefficients) read each argument entry where the interpreter's `VarKind::Arg` says
/// (`var_values_with`, by access expression): generated and interpreted agree to the bit at
/// random, non-zero arguments.
#[test]
fn flebot2_arguments_are_read_where_the_ir_says() {
    let spec = flebot::specs::flebot2();
    let model = flebot_codegen::derive(&spec, &Default::default()).expect("derives");
    let ip = Interpreter::new(&model);
    check(
        "flebot2 arguments",
        (
            state(&common::flebot2_region()),
            proptest::collection::vec(-1.0..1.0f64, 64),
        ),
        |_w, (s, a)| {
            let th = SVector::<f64, 3>::from_column_slice(&s.theta);
            let e = SVector::<f64, 4>::from_column_slice(&s.e);
            let td = SVector::<f64, 3>::from_column_slice(&s.theta_dot);
            let ed = SVector::<f64, 4>::from_column_slice(&s.e_dot);
            let args = draw_args(&a);
            let access = by_access(&args);
            let vars = var_values_with(
                &model,
                &s.theta,
                &s.e,
                &s.theta_dot,
                &s.e_dot,
                &|_| None,
                &|acc| access.get(acc).copied(),
            );
            let m = gm::Model::default();
            let (mut a1, mut b1) = (SVector::<f64, 3>::zeros(), SVector::<f64, 4>::zeros());
            let r = m.forward_dynamics(
                &th,
                &e,
                &td,
                &ed,
                &args.f_theta,
                &args.f_e,
                &args.shift_theta,
                &args.shift_e,
                &mut a1,
                &mut b1,
            );
            let have = r.map(|()| a1.iter().chain(b1.iter()).copied().collect());
            same_bits(&ip, "forward_dynamics", &vars, have)?;
            let mut o = ControlOutput::<3, 4>::default();
            let r = flebot_runtime::ControlModel::control_tick(&m, &th, &e, &td, &args.x, &mut o)
                .expect("generated");
            let have = r.map(|()| {
                let mut have: Vec<f64> = Vec::new();
                for vv in [&o.v_refg, &o.v_reff, &o.err] {
                    have.extend(vv.iter());
                }
                have.extend(o.chi2.iter());
                have.extend(o.e_bar.iter());
                have.push(o.sigma);
                for vv in [&o.vz_held, &o.vz_step, &o.vchi_held, &o.vchi_step] {
                    have.extend(vv.iter());
                }
                have
            });
            same_bits(&ip, "control_tick", &vars, have)
        },
    );
}
