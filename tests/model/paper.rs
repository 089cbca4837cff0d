//! (8) The paper's own numbers where they are consistent, and the printed Jacobians against the
//! derived ones. The printed transcription (`[printed]` of the spec) is evaluated with
//! `flebot_audit::printed`, in its own scope (parameters, coordinates, printed definitions).

use crate::common;

use std::collections::BTreeMap;

use common::{flebot2, State};
use flebot_audit::printed::Printed;

fn printed() -> Printed {
    Printed::new(&flebot2().spec).expect("flebot2 has a [printed] section")
}

/// A printed scalar at theta = 0, e = 0 (for constants).
fn printed_scalar(p: &mut Printed, name: &str) -> f64 {
    let v = p
        .eval_f64(name, &[0.0; 3], &[0.0; 4])
        .unwrap_or_else(|| panic!("no printed `{name}`"));
    assert_eq!((v.rows, v.cols), (1, 1), "`{name}` is not a scalar");
    match &v.entries[0] {
        Ok(x) => *x,
        Err(u) => panic!("`{name}` reads the undefined `{}`", u.0),
    }
}

fn within_rel(x: f64, want: f64, rel: f64) -> bool {
    (x - want).abs() <= rel * want.abs()
}

#[test]
fn d11_is_about_1004() {
    let c = flebot2();
    let mut p = printed();
    for (i, s) in common::grid(&common::flebot2_region(), 3)
        .iter()
        .enumerate()
    {
        let k22 = c.gen(s, "stiffness", "K22");
        let d11 = k22[(0, 0)];
        if i == 0 {
            println!("K22[0][0] = D11 = {d11:.6} N/m (eq 54 prints 1004)");
        }
        assert!((d11 - 1003.68).abs() <= 0.5, "D11 = {d11} at {:?}", s.theta);
        // The printed definition D11 is the same number.
        let pd11 = printed_scalar(&mut p, "D11");
        assert!((pd11 - d11).abs() <= 1e-12 * d11.abs(), "{pd11} vs {d11}");
    }
    // Eq (54) prints 1004.
    let eq54 = p.eval_f64("K22_eq54", &[0.0; 3], &[0.0; 4]).unwrap();
    assert_eq!(eq54.at(0, 0), &Ok(1004.0));
}

#[test]
fn k_mu_epsilon_match_eq_54_55() {
    let mut p = printed();
    let (k, mu, eps) = (
        printed_scalar(&mut p, "k"),
        printed_scalar(&mut p, "mu"),
        printed_scalar(&mut p, "epsilon"),
    );
    assert_eq!((k, mu, eps), (462.0, 0.00216, 0.0465), "transcription");
    let (dk, dmu, deps) = (
        flebot_models::flebot2::K,
        flebot_models::flebot2::MU,
        flebot_models::flebot2::EPSILON,
    );
    println!(
        "k = {dk:.3} N/m ({:+.2} % of 462), mu = {dmu:.6} ({:+.2} % of 0.00216), \
         epsilon = {deps:.5} ({:+.2} % of 0.0465)",
        100.0 * (dk / k - 1.0),
        100.0 * (dmu / mu - 1.0),
        100.0 * (deps / eps - 1.0)
    );
    assert!(within_rel(dk, k, 0.015), "k = {dk}");
    assert!(within_rel(dmu, mu, 0.015), "mu = {dmu}");
    assert!(within_rel(deps, eps, 0.01), "epsilon = {deps}");
    // k is D12 (the printed definition) and mu = 1/k, epsilon = sqrt(mu).
    let d12 = printed_scalar(&mut p, "D12");
    assert!((d12 - dk).abs() <= 1e-12 * dk, "D12 {d12} vs k {dk}");
    assert!((dmu * dk - 1.0).abs() <= 1e-15);
    assert!((deps * deps - dmu).abs() <= 1e-15 * dmu);
}

#[test]
fn closed_forms_of_d8_d9_under_eq_56_equal_the_appendix() {
    let mut p = printed();
    for (def, closed) in [("D8", "D8_eq56"), ("D9", "D9_eq56")] {
        let a = printed_scalar(&mut p, def);
        let b = printed_scalar(&mut p, closed);
        println!("{def} = {a:.12}, {closed} = {b:.12}");
        assert!(
            (a - b).abs() <= 1e-12 * a.abs().max(1.0),
            "{def} {a} vs {closed} {b}"
        );
    }
}

/// How a printed entry compares with the derived one over a set of states.
#[derive(Clone, Debug, PartialEq)]
enum Status {
    /// Agrees everywhere to 1e-9 relative; the worst relative error.
    Agrees(f64),
    /// Disagrees somewhere; the worst relative error.
    Disagrees(f64),
    /// Cannot be evaluated: reads this undefined symbol.
    Unresolved(String),
}

const TOL_PRINTED: f64 = 1e-9;

/// Compare every entry of the printed quantities (name, derived function, derived output)
/// over the states.
fn compare_printed(p: &mut Printed, states: &[State]) -> BTreeMap<(String, usize, usize), Status> {
    let c = flebot2();
    let mut out = BTreeMap::new();
    for (name, func, output) in [
        ("p", "tip_position", "p"),
        ("J_theta", "jacobians", "J_theta"),
        ("J_e", "jacobians", "J_e"),
    ] {
        let lowered = p.lower(name).expect("printed quantity");
        let mut worst = vec![0.0f64; lowered.rows * lowered.cols];
        for s in states {
            let derived = c.gen(s, func, output);
            assert_eq!(derived.shape(), (lowered.rows, lowered.cols), "{name}");
            let vars = p.var_values(&s.theta, &s.e, &[], &[]);
            let vals = p.eval::<f64>(&lowered, &vars).expect("no guards");
            for (i, v) in vals.iter().enumerate() {
                if let Ok(x) = v {
                    let (r, col) = (i / lowered.cols, i % lowered.cols);
                    let d = derived[(r, col)];
                    let err = (x - d).abs() / d.abs().max(1.0);
                    worst[i] = worst[i].max(if err.is_nan() { f64::INFINITY } else { err });
                }
            }
        }
        for (i, e) in lowered.entries.iter().enumerate() {
            let st = match e {
                Err(u) => Status::Unresolved(u.0.clone()),
                Ok(_) if worst[i] <= TOL_PRINTED => Status::Agrees(worst[i]),
                Ok(_) => Status::Disagrees(worst[i]),
            };
            out.insert((name.to_string(), i / lowered.cols, i % lowered.cols), st);
        }
    }
    out
}

fn states(e: &[[f64; 4]]) -> Vec<State> {
    common::grid(&common::flebot2_region(), 5)
        .into_iter()
        .flat_map(|s| {
            e.iter().map(move |e| State {
                e: e.to_vec(),
                ..s.clone()
            })
        })
        .collect()
}

fn report(what: &str, st: &BTreeMap<(String, usize, usize), Status>) {
    for ((n, r, c), s) in st {
        println!("[{what}] printed {n}[{r}][{c}]: {s:?}");
    }
}

/// Keys whose status is of a kind.
fn keys(
    st: &BTreeMap<(String, usize, usize), Status>,
    f: impl Fn(&Status) -> bool,
) -> Vec<(String, usize, usize)> {
    st.iter()
        .filter(|(_, s)| f(s))
        .map(|(k, _)| k.clone())
        .collect()
}

fn all_entries(except: &[(&str, usize, usize)]) -> Vec<(String, usize, usize)> {
    let mut v = Vec::new();
    for (n, rows, cols) in [("J_e", 3, 4), ("J_theta", 3, 3), ("p", 3, 1)] {
        for r in 0..rows {
            for c in 0..cols {
                if !except.contains(&(n, r, c)) {
                    v.push((n.to_string(), r, c));
                }
            }
        }
    }
    v
}

#[test]
fn printed_jacobians_against_derived() {
    let at_zero = states(&[[0.0; 4]]);
    let deflected = states(&[
        [0.02, -0.015, 0.01, -0.02],
        [-0.01, 0.02, -0.02, 0.015],
        [0.005, 0.0, 0.0, 0.02],
    ]);
    // J_e[2][0] (the paper's J_e31) reads "D23", defined nowhere.
    let unresolved = vec![("J_e".to_string(), 2, 0)];
    for (what, ss) in [("e = 0", &at_zero), ("e != 0", &deflected)] {
        let mut p = printed();
        let st = compare_printed(&mut p, ss);
        report(what, &st);
        assert_eq!(
            keys(&st, |s| matches!(s, Status::Agrees(_))),
            all_entries(&[("J_e", 2, 0)]),
            "{what}: entries that agree"
        );
        assert_eq!(
            keys(&st, |s| matches!(s, Status::Disagrees(_))),
            Vec::<(String, usize, usize)>::new(),
            "{what}: entries that disagree"
        );
        assert_eq!(
            keys(&st, |s| matches!(s, Status::Unresolved(_))),
            unresolved,
            "{what}: entries that cannot be evaluated"
        );
        assert_eq!(
            st[&("J_e".to_string(), 2, 0)],
            Status::Unresolved("D23".into())
        );

        // Read "D23" as C23 (the same entry of row 2 has C23): then J_e31 agrees too.
        let mut p = printed();
        assert!(p.alias("D23", "C23"));
        let st = compare_printed(&mut p, ss);
        report(&format!("{what}, D23 = C23"), &st);
        assert_eq!(
            keys(&st, |s| matches!(s, Status::Agrees(_))),
            all_entries(&[]),
            "{what}, D23 read as C23: entries that agree"
        );
    }
}
