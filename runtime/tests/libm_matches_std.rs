//! The no_std (libm) path of the generated code agrees with the std path to 1e-12 relative
//! (normwise per output: see [`Stats::cmp`]).
//!
//! Without building the crate twice: the very files `build.rs` wrote to `OUT_DIR` are
//! `include!`d a second time here, in modules whose `crate::math` is
//! `runtime::math::libm_fns` (the functions the crate calls without its `std` feature),
//! while `runtime::flebot2` / `runtime::planar2` themselves were built with `std`. The
//! generated code uses nothing of nalgebra but its storage, so this is the no_std build's
//! arithmetic exactly.

use std::collections::BTreeSet;

use nalgebra::SMatrix;

// What the generated code names through `crate::` (`ArmModel`, `Singular`, ...).
use runtime::*;

/// The generated code's `crate::math`, here libm's.
mod math {
    pub use runtime::math::libm_fns::*;
}

#[allow(dead_code)]
mod libm_flebot2 {
    include!(concat!(env!("OUT_DIR"), "/flebot2.rs"));
}

#[allow(dead_code)]
mod libm_planar2 {
    include!(concat!(env!("OUT_DIR"), "/planar2.rs"));
}

const TOL: f64 = 1e-12;
const CASES: usize = 500;

fn zeros<const R: usize, const C: usize>() -> SMatrix<f64, R, C> {
    SMatrix::zeros()
}

struct Rng(u64);
impl Rng {
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        lo + (hi - lo) * ((x >> 11) as f64 / (1u64 << 53) as f64)
    }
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

/// Run `f` of the std module and of the libm module into fresh outputs.
macro_rules! both {
    ($sm:ident, $lm:ident, $f:ident ($($arg:expr),*) => $($o:ident),+) => {{
        let mut a = ($({ let $o = zeros(); $o },)+);
        let mut b = a;
        let ($($o,)+) = &mut a;
        let ra = $sm::$f($($arg,)* $($o),+);
        let sa = [$($o.as_slice().to_vec()),+];
        let ($($o,)+) = &mut b;
        let rb = $lm::$f($($arg,)* $($o),+);
        let sb = [$($o.as_slice().to_vec()),+];
        let names = [$(stringify!($o)),+];
        (ra, rb, sa, sb, names)
    }};
}

macro_rules! infallible {
    ($st:ident, $sm:ident, $lm:ident, $case:expr, $f:ident ($($arg:expr),*) => $($o:ident),+) => {{
        let ((), (), sa, sb, names) = both!($sm, $lm, $f($($arg),*) => $($o),+);
        for i in 0..names.len() {
            $st.cmp(stringify!($f), names[i], $case, &sa[i], &sb[i]);
        }
    }};
}

macro_rules! fallible {
    ($st:ident, $sm:ident, $lm:ident, $case:expr, $f:ident ($($arg:expr),*) => $($o:ident),+) => {{
        let (ra, rb, sa, sb, names) = both!($sm, $lm, $f($($arg),*) => $($o),+);
        $st.ok(stringify!($f), $case, ra.is_ok(), rb.is_ok());
        if ra.is_ok() && rb.is_ok() {
            for i in 0..names.len() {
                $st.cmp(stringify!($f), names[i], $case, &sa[i], &sb[i]);
            }
        }
    }};
}

macro_rules! compare {
    ($s:ident, $l:ident) => {{
        use runtime::$s as sm;
        use $l as lm;
        const NR: usize = sm::N_R;
        const NF: usize = sm::N_F;
        let mut st = Stats::default();
        let mut rng = Rng(0x0123_4567_89AB_CDEF);
        for case in 0..CASES {
            let th = nalgebra::SVector::<f64, NR>::from_fn(|_, _| rng.range(-3.2, 3.2));
            let e = nalgebra::SVector::<f64, NF>::from_fn(|_, _| rng.range(-0.02, 0.02));
            let thd = nalgebra::SVector::<f64, NR>::from_fn(|_, _| rng.range(-3.0, 3.0));
            let ed = nalgebra::SVector::<f64, NF>::from_fn(|_, _| rng.range(-0.5, 0.5));
            let (th, e, thd, ed) = (&th, &e, &thd, &ed);
            infallible!(st, sm, lm, case, tip_position(th, e) => p);
            infallible!(st, sm, lm, case, jacobians(th, e) => j_theta, j_e);
            infallible!(st, sm, lm, case, mass_matrix(th, e) => m11, m12, m21, m22);
            infallible!(st, sm, lm, case, stiffness(th, e) => k22, k22_tilde);
            infallible!(st, sm, lm, case, gravity(th, e) => g1, g2);
            infallible!(st, sm, lm, case, coriolis(th, e, thd, ed) => h1, h2);
            infallible!(st, sm, lm, case, elastic_force(th, e) => u1, u2);
            infallible!(st, sm, lm, case, potential(th, e) => u, v_g);
            infallible!(st, sm, lm, case, body_positions(th, e) => r);
            fallible!(st, sm, lm, case, m21_pinv(th) => m21_pinv);
            fallible!(st, sm, lm, case, r_matrix(th) => r);
            infallible!(st, sm, lm, case, gains(th) => k1, k2);
            infallible!(st, sm, lm, case, gains_paper(th) => k1, k2);
            fallible!(st, sm, lm, case, fast_subsystem(th) => g, h);
            fallible!(st, sm, lm, case, fast_subsystem_paper(th) => g, h);
            fallible!(st, sm, lm, case, e_bar_gravity(th) => e_bar);
            fallible!(st, sm, lm, case, control_terms(th, e, thd) =>
                p, j_theta, m21_pinv, k1, k1_paper, k2, m21_0, m22_0, k22_0, g2_0, h2_0,
                jdot_theta_dot);
        }
        let generated: BTreeSet<&str> = sm::OP_COUNTS.iter().map(|(n, _)| *n).collect();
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

#[test]
fn flebot2_libm_matches_std() {
    let st = compare!(flebot2, libm_flebot2);
    assert!(st.compared > 100_000);
}

#[test]
fn planar2_libm_matches_std() {
    let st = compare!(planar2, libm_planar2);
    assert!(st.compared > 10_000);
}

/// The comparison is not vacuous: the two math modules are different implementations (they
/// disagree in the last bit somewhere), and the libm-built module really calls libm.
#[test]
fn the_two_paths_are_different_code() {
    let xs = (1..20_000).map(|i| i as f64 * 1.2345e-3);
    let differ = xs
        .clone()
        .filter(|&x| runtime::math::std_fns::sin(x) != runtime::math::libm_fns::sin(x))
        .count()
        + xs.filter(|&x| runtime::math::std_fns::powi(x, 3) != runtime::math::libm_fns::powi(x, 3))
            .count();
    assert!(differ > 0, "std and libm agree to the bit everywhere tried");
    assert_eq!(math::sin(0.5).to_bits(), libm::sin(0.5).to_bits());
}
