//! The full law's LQ design with Q > 0 (issue 29, `flebot_runtime::fast::design_lq`) against a
//! DMatrix Riccati recursion of its own (`crate::full_law_oracle::full_law_lq_gain`) over the working
//! region and payloads 0.1–0.8 kg, at the full law's radius and with the observed law's
//! default weights and radius bound; Q = 0 is the minimum-energy design bit for bit; the poles
//! lie inside the radius ρ; bad weights are typed errors.

use flebot_runtime::controller::DEFAULT_FULL_RADIUS;
use flebot_runtime::fast::{design, design_lq, zoh, FastError, LqWeights};
use flebot_runtime::{ArmModel, ControlModel};
use nalgebra::{DMatrix, SMatrix, SVector};

type F2 = flebot_models::flebot2::Model;

fn dyn_of<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_fn(R, C, |r, c| m[(r, c)])
}

fn halton(mut i: usize, b: usize) -> f64 {
    let (mut f, mut r) = (1.0, 0.0);
    while i > 0 {
        f /= b as f64;
        r += f * (i % b) as f64;
        i /= b;
    }
    r
}

/// The model's fast terms at the n-th Halton point of the working region and payload.
fn terms_at(n: usize) -> flebot_runtime::ControlTerms<3, 4> {
    let setup = flebot::simulate::flebot2();
    let region = &setup.experiment.region.theta;
    let theta = SVector::<f64, 3>::from_fn(|i, _| {
        let (lo, hi) = region[i];
        lo + (hi - lo) * halton(n, [2, 3, 5][i])
    });
    let mut model = F2::default();
    <F2 as ArmModel<3, 4>>::set_param(&mut model, "mp", 0.1 + 0.7 * halton(n, 7)).unwrap();
    let mut t = flebot_runtime::ControlTerms::<3, 4>::default();
    <F2 as ControlModel<3, 4>>::control_terms(
        &model,
        &theta,
        &SVector::zeros(),
        &SVector::zeros(),
        &mut t,
    )
    .unwrap();
    t
}

fn omega() -> SVector<f64, 3> {
    SVector::from(<F2 as ArmModel<3, 4>>::DRIVERS.unwrap().omega)
}

/// The weights the tests use: the energy weight q on both blocks, and each block alone.
const WEIGHTS: [LqWeights; 3] = [
    LqWeights {
        chi1: 1e3,
        chi2: 1e3,
    },
    LqWeights {
        chi1: 3e4,
        chi2: 0.0,
    },
    LqWeights {
        chi1: 0.0,
        chi2: 1e4,
    },
];

#[test]
fn lq_gain_matches_a_dmatrix_riccati_recursion_and_its_poles_lie_inside_rho() {
    let ts = <F2 as ArmModel<3, 4>>::TS;
    let om = omega();
    let mut worst = 0.0f64;
    let mut worst_radius = 0.0f64;
    let mut worst_margin = 0.0f64;
    let (mut fewest, mut most) = (usize::MAX, 0usize);
    for n in 1..=12 {
        let t = terms_at(n);
        let z = zoh(&t.m22_0, &t.k22_0, &t.m21_0, ts).unwrap();
        let (ad, bd) = crate::full_law_oracle::full_law_zoh(
            &dyn_of(&t.m22_0),
            &dyn_of(&t.k22_0),
            &dyn_of(&t.m21_0),
            ts,
        )
        .unwrap();
        // The three weightings at the full law's radius, and the observed law's default.
        let [q1, q2] = flebot::simulate::options::DEFAULT_LQ;
        let default = (
            LqWeights { chi1: q1, chi2: q2 },
            flebot::simulate::options::DEFAULT_LQ_RADIUS,
        );
        for (w, radius) in WEIGHTS
            .iter()
            .map(|w| (*w, DEFAULT_FULL_RADIUS))
            .chain([default])
        {
            let g = design_lq(&z, radius, &om, &w, &t.k22_0, &t.m22_0).unwrap();
            let me = design(&z, radius, &om).unwrap().doublings;
            fewest = fewest.min(g.doublings - me);
            most = most.max(g.doublings - me);
            let mut q = DMatrix::<f64>::zeros(8, 8);
            let (k22, m22) = (dyn_of(&t.k22_0), dyn_of(&t.m22_0));
            q.view_mut((0, 0), (4, 4)).copy_from(&(&k22 * w.chi1));
            q.view_mut((4, 4), (4, 4)).copy_from(&(&m22 * w.chi2));
            let want = crate::full_law_oracle::full_law_lq_gain(
                &ad,
                &bd,
                om.as_slice(),
                radius,
                &q,
                400_000,
            )
            .expect("the recursion settles");
            let got = DMatrix::from_fn(3, 8, |i, j| {
                if j < 4 {
                    g.k1[(i, j)]
                } else {
                    g.k2[(i, j - 4)]
                }
            });
            let d = (&got - &want).amax() / want.amax();
            worst = worst.max(d);
            assert!(
                d < 1e-7,
                "point {n}, {w:?}: gain differs by {d:.2e}\n{got}\n{want}"
            );
            let r = (&ad - &bd * &got)
                .complex_eigenvalues()
                .iter()
                .fold(0.0f64, |m, z| m.max(z.norm()));
            worst_radius = worst_radius.max(r);
            assert!(r < radius.sqrt(), "point {n}, {w:?}: a pole at |z| = {r}");
            worst_margin = worst_margin.max(r / radius.sqrt());
        }
    }
    println!(
        "LQ gain vs DMatrix Riccati recursion: worst relative difference {worst:.2e}; largest \
         pole modulus {worst_radius:.4} (at most {worst_margin:.4} rho); the Newton steps' \
         doublings {fewest}..={most}"
    );
}

#[test]
fn zero_weights_are_the_minimum_energy_design_and_bad_weights_are_typed_errors() {
    let ts = <F2 as ArmModel<3, 4>>::TS;
    let t = terms_at(3);
    let z = zoh(&t.m22_0, &t.k22_0, &t.m21_0, ts).unwrap();
    let zero = LqWeights {
        chi1: 0.0,
        chi2: 0.0,
    };
    assert_eq!(
        design_lq(&z, DEFAULT_FULL_RADIUS, &omega(), &zero, &t.k22_0, &t.m22_0).unwrap(),
        design(&z, DEFAULT_FULL_RADIUS, &omega()).unwrap()
    );
    // A tiny weight: the poles tend to the minimum-energy design's ρ² e^{±jωTs}.
    let tiny = LqWeights {
        chi1: 1e-9,
        chi2: 1e-9,
    };
    let a = design_lq(&z, DEFAULT_FULL_RADIUS, &omega(), &tiny, &t.k22_0, &t.m22_0).unwrap();
    let b = design(&z, DEFAULT_FULL_RADIUS, &omega()).unwrap();
    let d = (a.k1 - b.k1).amax().max((a.k2 - b.k2).amax()) / b.k1.amax().max(b.k2.amax());
    assert!(d < 1e-6, "a tiny weight moves the gain by {d:.2e}");
    for bad in [
        LqWeights {
            chi1: -1.0,
            chi2: 0.0,
        },
        LqWeights {
            chi1: 0.0,
            chi2: f64::NAN,
        },
        LqWeights {
            chi1: f64::INFINITY,
            chi2: 1.0,
        },
    ] {
        assert!(
            matches!(
                design_lq(&z, DEFAULT_FULL_RADIUS, &omega(), &bad, &t.k22_0, &t.m22_0),
                Err(FastError::Weights { .. })
            ),
            "{bad:?}"
        );
    }
}

/// `simulate --lq` and `--lq-radius` out of range: a usage error naming the flag, nothing on
/// stdout.
#[test]
fn simulate_refuses_bad_lq_flags() {
    let exe = env!("CARGO_BIN_EXE_flebot");
    let cases: [&[&str]; 6] = [
        &["--lq", "1"],
        &["--lq", "1,2,3"],
        &["--lq=-1,0"],
        &["--lq", "nan,0"],
        &["--lq-radius", "1.5"],
        &["--lq-radius", "0"],
    ];
    for args in cases {
        let out = std::process::Command::new(exe)
            .arg("simulate")
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        let flag = args[0].split('=').next().unwrap();
        assert!(
            out.stdout.is_empty() && err.contains(flag),
            "{args:?}: {err}"
        );
    }
}

/// The observed law's own settings out of range are refused by the settings builder, each
/// with a typed error naming the setting (not at the first tick).
#[test]
fn observed_law_settings_out_of_range_are_typed_errors() {
    use flebot_runtime::controller::{Law, ObservedLaw, SettingsBuilder};
    use flebot_runtime::observer::ObserverSettings;
    let build = |o: ObservedLaw| {
        SettingsBuilder::<F2, 3, 4>::default()
            .law(Law::Observed(o))
            .build()
    };
    let d = ObservedLaw::default();
    assert!(build(d).is_ok());
    let cases = [
        (ObservedLaw { radius: 1.0, ..d }, "full_radius"),
        (
            ObservedLaw {
                radius: f64::NAN,
                ..d
            },
            "full_radius",
        ),
        (
            ObservedLaw {
                lq: LqWeights {
                    chi1: -1.0,
                    chi2: 0.0,
                },
                ..d
            },
            "lq",
        ),
        (
            ObservedLaw {
                lq: LqWeights {
                    chi1: 1.0,
                    chi2: f64::INFINITY,
                },
                ..d
            },
            "lq",
        ),
        (
            ObservedLaw {
                observer: ObserverSettings::new(0.0),
                ..d
            },
            "sigma_e",
        ),
        (
            ObservedLaw {
                observer: ObserverSettings {
                    sigma_u: f64::NAN,
                    ..ObserverSettings::new(2e-5)
                },
                ..d
            },
            "sigma_u",
        ),
    ];
    for (o, setting) in cases {
        let e = build(o).expect_err(setting);
        assert_eq!(e.setting(), setting, "{o:?}: {e}");
        assert!(e.to_string().contains(setting), "{e}");
    }
}
