//! The Data workspace holds what the generated functions compute, for both specs.

use flebot_models::{flebot2, planar2};
use flebot_runtime::data::{dynamics, fast_subsystem, kinematics, Data};
use nalgebra::{SMatrix, SVector};

#[test]
fn data_matches_the_free_functions() {
    let theta = SVector::<f64, 3>::new(0.3, 1.1, -1.0);
    let e = SVector::<f64, 4>::new(0.004, -0.002, 0.001, 0.003);
    let td = SVector::<f64, 3>::new(0.4, -0.3, 0.8);
    let ed = SVector::<f64, 4>::new(0.01, 0.02, -0.01, 0.0);
    let mut d = Data::<3, 4>::default();
    kinematics(&flebot2::Model::default(), &mut d, &theta, &e);
    dynamics(&flebot2::Model::default(), &mut d, &theta, &e, &td, &ed);
    fast_subsystem(&flebot2::Model::default(), &mut d, &theta).unwrap();

    let mut p = SVector::<f64, 3>::zeros();
    flebot2::Model::default().tip_position(&theta, &e, &mut p);
    assert_eq!(d.p, p);
    let (mut h1, mut h2) = (SVector::<f64, 3>::zeros(), SVector::<f64, 4>::zeros());
    flebot2::Model::default().coriolis(&theta, &e, &td, &ed, &mut h1, &mut h2);
    assert_eq!((d.h1, d.h2), (h1, h2));
    let mut r = SMatrix::<f64, 3, 4>::zeros();
    flebot2::Model::default().r_matrix(&theta, &mut r).unwrap();
    assert_eq!(d.r, r);
    assert_ne!(d.m22, SMatrix::<f64, 4, 4>::zeros());
    assert!(d.energy.0 > 0.0);

    let mut d2 = Data::<2, 1>::default();
    let q = SVector::<f64, 2>::new(0.2, 1.0);
    let w = SVector::<f64, 1>::new(0.003);
    kinematics(&planar2::Model::default(), &mut d2, &q, &w);
    fast_subsystem(&planar2::Model::default(), &mut d2, &q).unwrap();
    let mut p2 = SVector::<f64, 2>::zeros();
    planar2::Model::default().tip_position(&q, &w, &mut p2);
    assert_eq!(d2.p, p2);
}

#[test]
fn singular_configuration_is_reported() {
    // A non-finite angle makes the pivots NaN: the guarded functions say which matrix (θ2:
    // at e = 0 the quantities do not depend on θ1, which the generated code knows).
    let theta = SVector::<f64, 3>::new(0.1, f64::NAN, -1.0);
    let mut d = Data::<3, 4>::default();
    let err = fast_subsystem(&flebot2::Model::default(), &mut d, &theta).unwrap_err();
    assert!(err.matrix.contains("M21"), "{err}");
}
