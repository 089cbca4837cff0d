//! The generated module computes exactly what flebot's IR interpreter computes from the
//! same spec: every function, every output entry, bit for bit, at random states. A check
//! worth keeping in your own crate: `cargo test`.

use flebot_codegen::interp::var_values;
use flebot_codegen::Interpreter;
use flebot_runtime::nalgebra::{SMatrix, SVector};
use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};

mod arm {
    flebot_runtime::include_model!("twoflex");
}
use arm::{N_F as NF, N_R as NR};

fn zeros<const R: usize, const C: usize>() -> SMatrix<f64, R, C> {
    SMatrix::zeros()
}

fn check_one(ip: &Interpreter, vars: &[f64], name: &str, ok: bool, gen: &[Vec<f64>]) {
    let prog = ip
        .program(name)
        .unwrap_or_else(|| panic!("no program {name}"));
    match prog.eval::<f64>(vars) {
        Err(_) => assert!(
            !ok,
            "{name}: the interpreter fails and the generated code does not"
        ),
        Ok(vals) if ok => {
            assert_eq!(vals.len(), gen.len(), "{name}: outputs");
            for (v, g) in vals.iter().zip(gen) {
                // nalgebra stores column-major, the interpreter row-major.
                for c in 0..v.cols {
                    for r in 0..v.rows {
                        let (a, b) = (v.at(r, c), g[c * v.rows + r]);
                        assert_eq!(
                            a.to_bits(),
                            b.to_bits(),
                            "{name}.{}({r},{c}): {a:e} vs {b:e}",
                            v.name
                        );
                    }
                }
            }
        }
        Ok(_) => {}
    }
}

/// Fallible generated functions return `Result`; this turns both kinds into a success flag.
trait Outcome {
    fn succeeded(self) -> bool;
}
impl Outcome for () {
    fn succeeded(self) -> bool {
        true
    }
}
impl<E> Outcome for Result<(), E> {
    fn succeeded(self) -> bool {
        self.is_ok()
    }
}

macro_rules! check_fn {
    ($ip:expr, $vars:expr, $seen:expr, $f:ident ($($arg:expr),*) => $($o:ident),+) => {{
        let mut outs = ($({ let $o = zeros(); $o },)+);
        let ($($o,)+) = &mut outs;
        let ok = Outcome::succeeded(arm::Model::default().$f($($arg,)* $($o),+));
        let gen: Vec<Vec<f64>> = vec![$($o.as_slice().to_vec()),+];
        check_one($ip, $vars, stringify!($f), ok, &gen);
        $seen.push(stringify!($f));
    }};
}

#[test]
fn generated_equals_interpreter() {
    let spec = flebot_model_spec::load_file(concat!(env!("CARGO_MANIFEST_DIR"), "/arm.toml"))
        .unwrap_or_else(|e| panic!("{e}"));
    let model = flebot_codegen::derive(&spec, &Default::default()).unwrap();
    let ip = Interpreter::new(&model);
    let mut rng = SmallRng::seed_from_u64(7);
    for _ in 0..500 {
        let th = SVector::<f64, NR>::from_fn(|_, _| rng.random_range(-3.0..3.0));
        let e = SVector::<f64, NF>::from_fn(|_, _| rng.random_range(-0.02..0.02));
        let thd = SVector::<f64, NR>::from_fn(|_, _| rng.random_range(-3.0..3.0));
        let ed = SVector::<f64, NF>::from_fn(|_, _| rng.random_range(-0.5..0.5));
        let vars = &var_values(
            &model,
            th.as_slice(),
            e.as_slice(),
            thd.as_slice(),
            ed.as_slice(),
            &|_| None,
        );
        let (th, e, thd, ed) = (&th, &e, &thd, &ed);
        let mut seen = Vec::new();
        check_fn!(&ip, vars, seen, tip_position(th, e) => p);
        check_fn!(&ip, vars, seen, jacobians(th, e) => j_theta, j_e);
        check_fn!(&ip, vars, seen, mass_matrix(th, e) => m11, m12, m21, m22);
        check_fn!(&ip, vars, seen, stiffness(th, e) => k22, k22_tilde);
        check_fn!(&ip, vars, seen, gravity(th, e) => g1, g2);
        check_fn!(&ip, vars, seen, coriolis(th, e, thd, ed) => h1, h2);
        check_fn!(&ip, vars, seen, elastic_force(th, e) => u1, u2);
        check_fn!(&ip, vars, seen, potential(th, e) => u, v_g);
        check_fn!(&ip, vars, seen, body_positions(th, e) => r);
        check_fn!(&ip, vars, seen, m21_pinv(th) => m21_pinv);
        check_fn!(&ip, vars, seen, r_matrix(th) => r);
        check_fn!(&ip, vars, seen, gains(th) => k1, k2);
        check_fn!(&ip, vars, seen, gains_paper(th) => k1, k2);
        check_fn!(&ip, vars, seen, fast_subsystem(th) => g, h);
        check_fn!(&ip, vars, seen, fast_subsystem_paper(th) => g, h);
        check_fn!(&ip, vars, seen, e_bar_gravity(th) => e_bar);
        check_fn!(&ip, vars, seen, control_terms(th, e, thd) =>
            p, j_theta, m21_pinv, k1, k1_paper, k2, m21_0, m22_0, k22_0, g2_0, h2_0, jdot_theta_dot);
        // The other arguments are 0, as `var_values` gives them to the interpreter.
        let (zr, zf) = (th * 0.0, e * 0.0);
        check_fn!(&ip, vars, seen, forward_dynamics(th, e, thd, ed, &zr, &zf, &zr, &zf) =>
            theta_ddot, e_ddot);
        let x = flebot_runtime::ControlInput { kappa: 0.0, ts: 0.0, eq18: 0.0, commanded: 0.0, ..Default::default() };
        check_fn!(&ip, vars, seen, control_tick(th, e, thd, &x) =>
            v_refg, v_reff, err, chi2, e_bar, sigma, vz_held, vz_step, vchi_held, vchi_step);
        check_fn!(&ip, vars, seen, control_tick_spec(th, e, thd, &x) =>
            v_refg, v_reff, err, chi2, e_bar, sigma, vz_held, vz_step, vchi_held, vchi_step);
        // Every generated function was compared.
        let mut all: Vec<&str> = arm::OP_COUNTS.iter().map(|(n, _)| *n).collect();
        all.sort_unstable();
        seen.sort_unstable();
        assert_eq!(seen, all);
    }
}
