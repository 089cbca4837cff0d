//! The no_std (libm) path of the generated code agrees with the std path to 1e-12 relative
//! (normwise per output: see [`Stats::cmp`]).
//!
//! The generated modules call `rt::math`: `flebot_runtime::math` is `std`'s functions with the
//! runtime's `std` feature and `libm`'s without it. `flebot_models::libm` (the `libm-twins`
//! feature) holds FLEBOT II and the planar arm generated a second time naming a runtime path
//! whose `math` is libm's (`crate::libm::runtime`), so that one std build has both paths of
//! the same generated code. This test compares every generated function of both against the
//! IR interpreter (which runs on `std`'s f64 functions): the std modules within 1e-12 (the
//! planar arm's, whose parameters are all folded as the interpreter's, bit for bit; as
//! `tests/model/generated_vs_interpreter.rs` at the root asserts for the folded modules) and
//! the libm twins within 1e-12. It runs in the workspace's tests (`cargo test --workspace` turns the feature on), or:
//!
//!     cargo test -p flebot-models --features libm-twins --test libm_matches_std
//!
//! That the runtime and flebot-models compile without `std` at all is checked by the
//! firmware's build (`examples/firmware/ci.sh`, for thumbv7em-none-eabihf).

use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};
use std::collections::BTreeSet;

use flebot_codegen::interp::var_values;
use flebot_codegen::Interpreter;
use nalgebra::SMatrix;

const TOL: f64 = 1e-12;
const CASES: usize = 500;

fn zeros<const R: usize, const C: usize>() -> SMatrix<f64, R, C> {
    SMatrix::zeros()
}

#[derive(Default)]
struct Stats {
    compared: usize,
    differing: usize,
    max_rel: f64,
    failures: Vec<String>,
    called: BTreeSet<&'static str>,
}

impl Stats {
    /// Compare one output. The criterion is normwise: |std - libm| <= TOL * max(|std|,
    /// |libm|, scale), where scale is the largest magnitude in that output. Entrywise relative
    /// error is meaningless for entries that are rounding noise around an exact zero (M21+
    /// has entries of 1e-18 beside entries of 1), where any two roundings disagree entirely.
    fn cmp(&mut self, f: &'static str, out: &str, case: usize, std: &[f64], libm: &[f64]) {
        self.called.insert(f);
        assert_eq!(std.len(), libm.len());
        let scale = std.iter().chain(libm).fold(0.0f64, |m, x| m.max(x.abs()));
        for (k, (&a, &b)) in std.iter().zip(libm).enumerate() {
            self.compared += 1;
            if a.to_bits() == b.to_bits() {
                continue;
            }
            self.differing += 1;
            let rel = (a - b).abs() / a.abs().max(b.abs()).max(scale);
            if rel.is_nan() || rel > TOL {
                self.failures.push(format!(
                    "{f}.{out}[{k}] case {case}: std {a:e}, libm {b:e} (relative to the output's largest entry {scale:e}: {rel:e})"
                ));
            }
            if rel > self.max_rel {
                self.max_rel = rel;
            }
        }
    }
    fn ok(&mut self, f: &'static str, case: usize, std: bool, libm: bool) {
        self.called.insert(f);
        if std != libm {
            self.failures.push(format!(
                "{f} case {case}: std is_ok = {std}, libm is_ok = {libm}"
            ));
        }
    }
}

/// Run `f` through the interpreter (the std reference; outputs made column-major like
/// nalgebra's storage) and through the generated module into fresh outputs.
macro_rules! both {
    ($ip:ident, $vars:expr, $lm:ident, $f:ident ($($arg:expr),*) => $($o:ident),+) => {{
        let prog = $ip.program(stringify!($f)).expect("the interpreter has every function");
        let (ra, sa) = match prog.eval::<f64>($vars) {
            Ok(vals) => (
                Ok(()),
                vals.iter()
                    .map(|v| (0..v.cols).flat_map(|c| (0..v.rows).map(move |r| (r, c))).map(|(r, c)| v.at(r, c)).collect::<Vec<f64>>())
                    .collect::<Vec<_>>(),
            ),
            Err(_) => (Err(()), Vec::new()),
        };
        let mut b = ($({ let $o = zeros(); $o },)+);
        let ($($o,)+) = &mut b;
        let rb = $lm::Model::default().$f($($arg,)* $($o),+);
        let sb = [$($o.as_slice().to_vec()),+];
        let names = [$(stringify!($o)),+];
        (ra, rb, sa, sb, names)
    }};
}

macro_rules! infallible {
    ($st:ident, $ip:ident, $vars:expr, $lm:ident, $case:expr, $f:ident ($($arg:expr),*) => $($o:ident),+) => {{
        let (ra, (), sa, sb, names) = both!($ip, $vars, $lm, $f($($arg),*) => $($o),+);
        $st.ok(stringify!($f), $case, ra.is_ok(), true);
        if ra.is_ok() {
            for i in 0..names.len() {
                $st.cmp(stringify!($f), names[i], $case, &sa[i], &sb[i]);
            }
        }
    }};
}

macro_rules! fallible {
    ($st:ident, $ip:ident, $vars:expr, $lm:ident, $case:expr, $f:ident ($($arg:expr),*) => $($o:ident),+) => {{
        let (ra, rb, sa, sb, names) = both!($ip, $vars, $lm, $f($($arg),*) => $($o),+);
        $st.ok(stringify!($f), $case, ra.is_ok(), rb.is_ok());
        if ra.is_ok() && rb.is_ok() {
            for i in 0..names.len() {
                $st.cmp(stringify!($f), names[i], $case, &sa[i], &sb[i]);
            }
        }
    }};
}

macro_rules! compare {
    ($name:literal, $l:path, $toml:expr) => {{
        use $l as lm;
        use lm as sm;
        const NR: usize = sm::N_R;
        const NF: usize = sm::N_F;
        let spec = flebot_model_spec::load($name, $toml).unwrap();
        let model = flebot_codegen::derive(&spec, &Default::default()).unwrap();
        let ip = Interpreter::new(&model);
        let mut st = Stats::default();
        let mut rng = SmallRng::seed_from_u64(0x0123_4567_89AB_CDEF);
        for case in 0..CASES {
            let th = nalgebra::SVector::<f64, NR>::from_fn(|_, _| rng.random_range(-3.2..3.2));
            let e = nalgebra::SVector::<f64, NF>::from_fn(|_, _| rng.random_range(-0.02..0.02));
            let thd = nalgebra::SVector::<f64, NR>::from_fn(|_, _| rng.random_range(-3.0..3.0));
            let ed = nalgebra::SVector::<f64, NF>::from_fn(|_, _| rng.random_range(-0.5..0.5));
            let vars = &var_values(&model, th.as_slice(), e.as_slice(), thd.as_slice(), ed.as_slice(), &|_| None);
            let (th, e, thd, ed) = (&th, &e, &thd, &ed);
            infallible!(st, ip, vars, lm, case, tip_position(th, e) => p);
            infallible!(st, ip, vars, lm, case, jacobians(th, e) => j_theta, j_e);
            infallible!(st, ip, vars, lm, case, mass_matrix(th, e) => m11, m12, m21, m22);
            infallible!(st, ip, vars, lm, case, stiffness(th, e) => k22, k22_tilde);
            infallible!(st, ip, vars, lm, case, gravity(th, e) => g1, g2);
            infallible!(st, ip, vars, lm, case, coriolis(th, e, thd, ed) => h1, h2);
            infallible!(st, ip, vars, lm, case, elastic_force(th, e) => u1, u2);
            infallible!(st, ip, vars, lm, case, potential(th, e) => u, v_g);
            infallible!(st, ip, vars, lm, case, body_positions(th, e) => r);
            fallible!(st, ip, vars, lm, case, m21_pinv(th) => m21_pinv);
            fallible!(st, ip, vars, lm, case, r_matrix(th) => r);
            infallible!(st, ip, vars, lm, case, gains(th) => k1, k2);
            infallible!(st, ip, vars, lm, case, gains_paper(th) => k1, k2);
            fallible!(st, ip, vars, lm, case, fast_subsystem(th) => g, h);
            fallible!(st, ip, vars, lm, case, fast_subsystem_paper(th) => g, h);
            fallible!(st, ip, vars, lm, case, e_bar_gravity(th) => e_bar);
            fallible!(st, ip, vars, lm, case, control_terms(th, e, thd) =>
                p, j_theta, m21_pinv, k1, k1_paper, k2, m21_0, m22_0, k22_0, g2_0, h2_0,
                jdot_theta_dot);
            // The other arguments are 0, as `var_values` gives them to the interpreter.
            let (zr, zf) = (nalgebra::SVector::<f64, NR>::zeros(), nalgebra::SVector::<f64, NF>::zeros());
            fallible!(st, ip, vars, lm, case, forward_dynamics(th, e, thd, ed, &zr, &zf, &zr, &zf) =>
                theta_ddot, e_ddot);
            let x = flebot_runtime::ControlInput { kappa: 0.0, ts: 0.0, eq18: 0.0, commanded: 0.0, ..Default::default() };
            fallible!(st, ip, vars, lm, case, control_tick(th, e, thd, &x) =>
                v_refg, v_reff, err, chi2, e_bar, sigma, vz_held, vz_step, vchi_held, vchi_step);
            fallible!(st, ip, vars, lm, case, control_tick_spec(th, e, thd, &x) =>
                v_refg, v_reff, err, chi2, e_bar, sigma, vz_held, vz_step, vchi_held, vchi_step);
        }
        // `set_params` (the once-per-parameter-set work) has no outputs to compare here:
        // `runtime_params.rs` compares modules with and without run-time parameters.
        let generated: BTreeSet<&str> = sm::OP_COUNTS
            .iter()
            .map(|(n, _)| *n)
            .filter(|n| *n != "set_params")
            .collect();
        assert_eq!(
            st.called, generated,
            "the functions compared here differ from the ones generated"
        );
        eprintln!(
            "{}: {} values compared, {} not bit-identical, max normwise relative difference {:e}",
            sm::NAME,
            st.compared,
            st.differing,
            st.max_rel
        );
        assert!(
            st.failures.is_empty(),
            "{} of {} values differ by more than {TOL:e} relative:\n{}",
            st.failures.len(),
            st.compared,
            st.failures[..st.failures.len().min(20)].join("\n")
        );
        st
    }};
}

/// (Not bit for bit: the module keeps the payload `mp` at run time, the interpreter's model
/// has it folded, and folding reassociates products of constants.)
#[test]
fn flebot2_std_matches_the_interpreter() {
    let st = compare!(
        "flebot2",
        flebot_models::flebot2,
        flebot_models::FLEBOT2_TOML
    );
    assert!(st.compared > 100_000);
}

#[test]
fn flebot2_libm_matches_std() {
    let st = compare!(
        "flebot2",
        flebot_models::libm::flebot2,
        flebot_models::FLEBOT2_TOML
    );
    assert!(st.compared > 100_000);
}

#[test]
fn planar2_std_matches_the_interpreter() {
    let st = compare!(
        "planar2",
        flebot_models::planar2,
        flebot_models::PLANAR2_TOML
    );
    assert!(st.compared > 10_000);
    assert_eq!(
        st.differing, 0,
        "the std path is the interpreter's, bit for bit"
    );
}

#[test]
fn planar2_libm_matches_std() {
    let st = compare!(
        "planar2",
        flebot_models::libm::planar2,
        flebot_models::PLANAR2_TOML
    );
    assert!(st.compared > 10_000);
}

/// The comparison is not vacuous: the two math modules are different implementations (they
/// disagree in the last bit somewhere), the twins call libm's and the modules std's.
#[test]
fn the_two_paths_are_different_code() {
    let xs = (1..20_000).map(|i| i as f64 * 1.2345e-3);
    let differ = xs.clone().filter(|&x| x.sin() != libm::sin(x)).count()
        + xs.filter(|&x| x.powi(3) != libm::pow(x, 3.0)).count();
    assert!(differ > 0, "std and libm agree to the bit everywhere tried");
    let x = (1..20_000)
        .map(|i| i as f64 * 1.2345e-3)
        .find(|&x| x.sin() != libm::sin(x))
        .unwrap();
    assert_eq!(
        flebot_models::libm::runtime::math::sin(x).to_bits(),
        libm::sin(x).to_bits(),
        "the twins' path"
    );
    assert_eq!(
        flebot_runtime::math::sin(x).to_bits(),
        x.sin().to_bits(),
        "the std path"
    );
    // And a twin's output differs from its std module's somewhere: it does call libm.
    let (mut a, mut b) = (
        nalgebra::SMatrix::<f64, 3, 1>::zeros(),
        nalgebra::SMatrix::<f64, 3, 1>::zeros(),
    );
    let differs = (1..2_000).any(|i| {
        let th = nalgebra::SVector::<f64, 3>::from_fn(|k, _| (i * (k + 1)) as f64 * 1.7e-3);
        let e = nalgebra::SVector::<f64, 4>::zeros();
        flebot_models::flebot2::Model::default().tip_position(&th, &e, &mut a);
        flebot_models::libm::flebot2::Model::default().tip_position(&th, &e, &mut b);
        a != b
    });
    assert!(
        differs,
        "the libm twin computes what the std module does to the bit"
    );
}
