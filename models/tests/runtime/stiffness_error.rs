//! The plant's stiffness error (`PlantSettings::stiffness_error`, generic over the spec): the
//! static sag scales by 1 / (1 + error), the plant holds its own sag with its own holding
//! voltage (and not the model's), the deflection modes' frequencies scale by sqrt(1 + error)
//! (from the plant's accelerations), the generated path agrees with the reference path, and
//! an error out of range is refused.

use flebot_models::{flebot2, planar2};
use flebot_runtime::plant::{
    holding_voltage_with, static_deflection, static_deflection_with, static_equilibrium_with,
    Plant, PlantError, PlantSettings, PlantState,
};
use flebot_runtime::ArmModel;
use nalgebra::{SMatrix, SVector};

use crate::trials;

const ERRORS: [f64; 4] = [-0.2, -0.1, 0.1, 0.2];

fn settings<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(eps: f64) -> PlantSettings {
    PlantSettings {
        stiffness_error: eps,
        ..PlantSettings::for_model::<A, NR, NF>()
    }
}

/// `e(1 + ε) = e(0)` for the static sag at `theta` (elastic energy quadratic in e and gravity
/// linear in e: exact).
fn sag_scales<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(theta: SVector<f64, NR>) {
    let m = A::default();
    let e0 = static_deflection(&m, &theta, &SVector::zeros()).unwrap();
    assert!(e0.norm() > 1e-4, "{} sags {e0}", A::NAME);
    for eps in ERRORS {
        let e = static_deflection_with(&m, eps, &theta, &SVector::zeros()).unwrap();
        let d = (e * (1.0 + eps) - e0).norm();
        assert!(
            d < 1e-10 * e0.norm(),
            "{} eps {eps}: {e} vs {e0} / (1 + eps)",
            A::NAME
        );
    }
}

#[test]
fn the_static_sag_scales_by_one_over_one_plus_the_error() {
    sag_scales::<flebot2::Model, 3, 4>(trials::start_guess());
    sag_scales::<flebot2::Model, 3, 4>(SVector::from([0.4, 1.0, -1.0]));
    sag_scales::<planar2::Model, 2, 1>(SVector::from([0.3, -0.6]));
}

#[test]
fn the_plant_holds_its_own_sag_and_not_the_models() {
    let m = flebot2::Model::default();
    let (tip, guess) = (trials::start_tip(), trials::start_guess());
    for eps in ERRORS {
        let s = static_equilibrium_with(&m, eps, &tip, &guess).unwrap();
        let v = holding_voltage_with(&m, eps, &s.theta, &s.e).unwrap();
        let mut plant = Plant::with_model(m, s, settings::<flebot2::Model, 3, 4>(eps)).unwrap();
        let (a, b) = plant.acceleration(&s, &v).unwrap();
        assert!(a.norm() < 1e-8 && b.norm() < 1e-6, "eps {eps}: {a} {b}");
        for _ in 0..64 {
            plant.step(&v).unwrap();
        }
        let moved = (plant.state().e - s.e).norm() + (plant.state().theta - s.theta).norm();
        assert!(moved < 1e-9, "eps {eps}: moved {moved}");
        // The model's own sag is not at rest in this plant: the springs pull it by ε.
        let e_model = static_deflection(&m, &s.theta, &s.e).unwrap();
        let (_, b) = plant
            .acceleration(&PlantState::at_rest(s.theta, e_model), &v)
            .unwrap();
        assert!(
            b.norm() > 0.1,
            "eps {eps}: the model's sag accelerates by {b}"
        );
    }
}

/// −∂ë/∂e of the plant at rest at `s` under `v` (central differences).
fn stiffness_of(
    plant: &Plant<flebot2::Model, 3, 4>,
    s: &PlantState<3, 4>,
    v: &SVector<f64, 3>,
) -> SMatrix<f64, 4, 4> {
    let h = 1e-6;
    let mut j = SMatrix::<f64, 4, 4>::zeros();
    for k in 0..4 {
        let (mut p, mut n) = (*s, *s);
        p.e[k] += h;
        n.e[k] -= h;
        let (_, bp) = plant.acceleration(&p, v).unwrap();
        let (_, bn) = plant.acceleration(&n, v).unwrap();
        j.set_column(k, &(-(bp - bn) / (2.0 * h)));
    }
    j
}

/// The squared frequencies of the deflection modes: the eigenvalues of −∂ë/∂e, ascending.
fn omega2(j: &SMatrix<f64, 4, 4>) -> Vec<f64> {
    let mut w: Vec<f64> = j.complex_eigenvalues().iter().map(|z| z.re).collect();
    w.sort_by(f64::total_cmp);
    w
}

/// The mode frequencies from the plant's accelerations: −∂ë/∂e is `J_g + (1 + ε) J_el`, its
/// elastic part scaled exactly (affine in ε, to the differences' precision); its gravity
/// part (the joints' gravity torque moves with e, ∂g1/∂e) is not, so the frequencies scale by
/// √(1 + ε) only to within 4e-4 here (the largest deviation measured: 0.894760 against
/// 0.894427 at −20 %; the test allows 1e-3) and exactly in the plant's time scales (K22 and
/// M22).
#[test]
fn the_mode_frequencies_scale_by_the_root_of_one_plus_the_error() {
    let m = flebot2::Model::default();
    let (tip, guess) = (trials::start_tip(), trials::start_guess());
    let s = static_equilibrium_with(&m, 0.0, &tip, &guess).unwrap();
    let v = holding_voltage_with(&m, 0.0, &s.theta, &s.e).unwrap();
    let plant = |eps| Plant::with_model(m, s, settings::<flebot2::Model, 3, 4>(eps)).unwrap();
    let nominal = plant(0.0);
    let j0 = stiffness_of(&nominal, &s, &v);
    let w0 = omega2(&j0);
    assert!(w0.iter().all(|w| *w > 1.0), "{w0:?}");
    let j1 = stiffness_of(&plant(0.1), &s, &v);
    let scales0 = nominal.time_scales().unwrap().mode_omega;
    for eps in ERRORS {
        let p = plant(eps);
        let j = stiffness_of(&p, &s, &v);
        let affine = (j - j0) - (j1 - j0) * (eps / 0.1);
        assert!(affine.norm() < 1e-6 * j0.norm(), "eps {eps}: {affine}");
        for (a, b) in omega2(&j).iter().zip(&w0) {
            let ratio = (a / b).sqrt();
            assert!(
                (ratio / (1.0 + eps).sqrt() - 1.0).abs() < 1e-3,
                "eps {eps}: omega ratio {ratio}"
            );
        }
        let scales = p.time_scales().unwrap().mode_omega;
        for i in 0..4 {
            let ratio = scales[i] / scales0[i];
            assert!(
                (ratio - (1.0 + eps).sqrt()).abs() < 1e-12,
                "eps {eps}: {ratio}"
            );
            // The structural damping keeps its ratio ζ: d scales by √(1 + ε) too.
            let ratio = p.damping()[i] / nominal.damping()[i];
            assert!(
                (ratio - (1.0 + eps).sqrt()).abs() < 1e-12,
                "eps {eps}: {ratio}"
            );
        }
    }
}

#[test]
fn the_generated_path_agrees_with_the_reference_under_a_stiffness_error() {
    let m = flebot2::Model::default();
    let s0 =
        static_equilibrium_with(&m, 0.15, &trials::start_tip(), &trials::start_guess()).unwrap();
    let mut s = s0;
    s.e *= 1.3;
    s.theta_dot = SVector::from([0.3, -0.2, 0.4]);
    s.e_dot = SVector::from([0.01, -0.02, 0.015, 0.005]);
    let f = (
        SVector::from([1.0, -2.0, 0.5]),
        SVector::from([0.1, 0.0, -0.2, 0.3]),
    );
    let shift = (
        SVector::from([0.01, 0.02, 0.03]),
        SVector::from([0.0, 0.1, 0.0, 0.2]),
    );
    let mut previous: Option<(SVector<f64, 3>, SVector<f64, 4>)> = None;
    for eps in [0.0, 0.15] {
        let plant = Plant::with_model(m, s0, settings::<flebot2::Model, 3, 4>(eps)).unwrap();
        let (a, b) = plant.dynamics(&s, &f.0, &f.1, &shift.0, &shift.1).unwrap();
        let (ar, br) = plant
            .dynamics_reference(&s, &f.0, &f.1, &shift.0, &shift.1)
            .unwrap();
        let scale = 1.0 + a.norm() + b.norm();
        assert!(
            (a - ar).norm() + (b - br).norm() < 1e-9 * scale,
            "eps {eps}"
        );
        if let Some((pa, pb)) = previous {
            let d: f64 = (a - pa).norm() + (b - pb).norm();
            assert!(d > 1e-3 * scale, "the error changes the dynamics: {d}");
        }
        previous = Some((a, b));
    }
}

#[test]
fn a_stiffness_error_out_of_range_is_refused() {
    let m = flebot2::Model::default();
    let s = static_equilibrium_with(&m, 0.0, &trials::start_tip(), &trials::start_guess()).unwrap();
    for eps in [-1.0, -1.5, 10.5, f64::NAN, f64::INFINITY] {
        let r = Plant::with_model(m, s, settings::<flebot2::Model, 3, 4>(eps));
        assert!(
            matches!(
                r,
                Err(PlantError::Settings {
                    setting: "stiffness_error",
                    ..
                })
            ),
            "eps {eps}"
        );
        assert!(matches!(
            static_deflection_with(&m, eps, &s.theta, &s.e),
            Err(PlantError::Settings {
                setting: "stiffness_error",
                ..
            })
        ));
        assert!(holding_voltage_with(&m, eps, &s.theta, &s.e).is_err());
    }
}
