//! Every generated function of `flebot_models::flebot2` and `flebot_models::planar2` (and every method of
//! their `ArmModel` impls) runs without touching the heap: a counting global allocator sees
//! zero `alloc`/`alloc_zeroed`/`realloc` calls over 1000 calls of each on varying inputs
//! (including non-finite ones, which drive the fallible functions down their `Err` path).
//!
//! Only allocations made by the thread inside a measured region are counted, and measured
//! regions are serialised, so the test harness's own threads cannot disturb the count.

use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};
use std::collections::BTreeSet;
use std::hint::black_box;

use flebot_runtime::{ArmModel, ControlModel};
use nalgebra::{SMatrix, SVector};

/// Calls of each function per measured region.
const CALLS: usize = 1000;

use crate::common;
use common::count_allocs;

fn assert_no_alloc(what: &str, f: impl FnOnce()) {
    let ((), n) = count_allocs(f);
    assert_eq!(n, 0, "{what} allocated {n} times in {CALLS} calls");
}

/// Output buffer of any fixed size (the size is inferred from the function it is passed to).
fn zeros<const R: usize, const C: usize>() -> SMatrix<f64, R, C> {
    SMatrix::zeros()
}

struct Inputs<const NR: usize, const NF: usize> {
    theta: SVector<f64, NR>,
    e: SVector<f64, NF>,
    theta_dot: SVector<f64, NR>,
    e_dot: SVector<f64, NF>,
}

/// The i-th input: random, and every 50th one non-finite (to reach the `Err` paths).
fn inputs<const NR: usize, const NF: usize>(rng: &mut SmallRng, i: usize) -> Inputs<NR, NF> {
    let mut x = Inputs {
        theta: SVector::from_fn(|_, _| rng.random_range(-3.2..3.2)),
        e: SVector::from_fn(|_, _| rng.random_range(-0.02..0.02)),
        theta_dot: SVector::from_fn(|_, _| rng.random_range(-3.0..3.0)),
        e_dot: SVector::from_fn(|_, _| rng.random_range(-0.5..0.5)),
    };
    match i % 50 {
        7 => x.theta[0] = f64::NAN,
        23 => x.theta[NR - 1] = f64::INFINITY,
        41 => x.e[0] = f64::NAN,
        _ => {}
    }
    x
}

/// Call `f` CALLS times on varying inputs inside a measured region; `f` returns whether the
/// call succeeded (always true for infallible functions).
fn measure<const NR: usize, const NF: usize>(
    called: &mut BTreeSet<&'static str>,
    name: &'static str,
    mut f: impl FnMut(&Inputs<NR, NF>) -> bool,
) -> usize {
    called.insert(name);
    let mut rng = SmallRng::seed_from_u64(0x9E37_79B9_7F4A_7C15 ^ name.len() as u64);
    let mut ok = 0usize;
    assert_no_alloc(name, || {
        for i in 0..CALLS {
            let x = inputs::<NR, NF>(&mut rng, i);
            if f(black_box(&x)) {
                ok += 1;
            }
        }
    });
    ok
}

/// Every generated function of a module: through its `ArmModel` method (which forwards to the
/// generated method), and the generated methods the trait does not carry directly.
macro_rules! exercise {
    ($m:ident) => {{
        use flebot_models::$m as gm;
        const NR: usize = gm::N_R;
        const NF: usize = gm::N_F;
        let mut called = BTreeSet::new();
        let c = &mut called;

        type Mo = gm::Model;
        // Preallocated outputs, reused by every call.
        let mut p = zeros();
        let (mut jt, mut je) = (zeros(), zeros());
        let (mut m11, mut m12, mut m21, mut m22) = (zeros(), zeros(), zeros(), zeros());
        let (mut k22, mut k22t) = (zeros(), zeros());
        let (mut g1, mut g2) = (zeros(), zeros());
        let (mut h1, mut h2) = (zeros(), zeros());
        let (mut u1, mut u2) = (zeros(), zeros());
        let mut bodies = zeros();
        let mut pinv = zeros();
        let mut r = zeros();
        let (mut k1, mut k2) = (zeros(), zeros());
        let (mut gg, mut hh) = (zeros(), zeros());
        let mut eb = zeros();
        let mut fd = (zeros(), zeros());
        let tick_in = flebot_runtime::ControlInput::<NR, NF> {
            p_d: nalgebra::SVector::repeat(0.5),
            kp: nalgebra::SMatrix::identity(),
            ki: nalgebra::SMatrix::identity(),
            omega: nalgebra::SVector::repeat(1.0),
            c1: nalgebra::SVector::repeat(100.0),
            c2: nalgebra::SVector::repeat(10.0),
            ..Default::default()
        };
        let mut tick_out = flebot_runtime::ControlOutput::<NR, NF>::default();

        // Setting the run-time parameters (a module without any still has `set_params`
        // when its OP_COUNTS lists it: only modules with run-time parameters do).
        if gm::OP_COUNTS.iter().any(|(n, _)| *n == "set_params") {
            let mut model = gm::Model::default();
            let p0 = *model.params();
            measure::<NR, NF>(c, "set_params", |_| model.set_params(black_box(p0)).is_ok());
        }
        measure::<NR, NF>(c, "body_positions", |x| {
            gm::Model::default().body_positions(&x.theta, &x.e, &mut bodies);
            black_box(&mut bodies);
            true
        });
        measure::<NR, NF>(c, "tip_position", |x| {
            <Mo as ArmModel<NR, NF>>::tip_position(&Mo::default(), &x.theta, &x.e, &mut p);
            black_box(&mut p);
            true
        });
        measure::<NR, NF>(c, "jacobians", |x| {
            <Mo as ArmModel<NR, NF>>::jacobians(&Mo::default(), &x.theta, &x.e, &mut jt, &mut je);
            black_box((&mut jt, &mut je));
            true
        });
        measure::<NR, NF>(c, "mass_matrix", |x| {
            <Mo as ArmModel<NR, NF>>::mass_matrix(
                &Mo::default(),
                &x.theta,
                &x.e,
                &mut m11,
                &mut m12,
                &mut m21,
                &mut m22,
            );
            black_box((&mut m11, &mut m12, &mut m21, &mut m22));
            true
        });
        measure::<NR, NF>(c, "stiffness", |x| {
            <Mo as ArmModel<NR, NF>>::stiffness(
                &Mo::default(),
                &x.theta,
                &x.e,
                &mut k22,
                &mut k22t,
            );
            black_box((&mut k22, &mut k22t));
            true
        });
        measure::<NR, NF>(c, "gravity", |x| {
            <Mo as ArmModel<NR, NF>>::gravity(&Mo::default(), &x.theta, &x.e, &mut g1, &mut g2);
            black_box((&mut g1, &mut g2));
            true
        });
        measure::<NR, NF>(c, "coriolis", |x| {
            <Mo as ArmModel<NR, NF>>::coriolis(
                &Mo::default(),
                &x.theta,
                &x.e,
                &x.theta_dot,
                &x.e_dot,
                &mut h1,
                &mut h2,
            );
            black_box((&mut h1, &mut h2));
            true
        });
        measure::<NR, NF>(c, "elastic_force", |x| {
            <Mo as ArmModel<NR, NF>>::elastic_force(
                &Mo::default(),
                &x.theta,
                &x.e,
                &mut u1,
                &mut u2,
            );
            black_box((&mut u1, &mut u2));
            true
        });
        measure::<NR, NF>(c, "potential", |x| {
            black_box(<Mo as ArmModel<NR, NF>>::potential(
                &Mo::default(),
                &x.theta,
                &x.e,
            ));
            true
        });
        measure::<NR, NF>(c, "gains", |x| {
            <Mo as ControlModel<NR, NF>>::gains(&Mo::default(), &x.theta, &mut k1, &mut k2);
            black_box((&mut k1, &mut k2));
            true
        });
        measure::<NR, NF>(c, "gains_paper", |x| {
            <Mo as ControlModel<NR, NF>>::gains_paper(&Mo::default(), &x.theta, &mut k1, &mut k2);
            black_box((&mut k1, &mut k2));
            true
        });
        let mut terms = flebot_runtime::ControlTerms::<NR, NF>::default();
        let fallible = [
            (
                "m21_pinv",
                measure::<NR, NF>(c, "m21_pinv", |x| {
                    black_box(<Mo as ControlModel<NR, NF>>::m21_pinv(
                        &Mo::default(),
                        &x.theta,
                        &mut pinv,
                    ))
                    .is_ok()
                }),
            ),
            (
                "r_matrix",
                measure::<NR, NF>(c, "r_matrix", |x| {
                    black_box(<Mo as ControlModel<NR, NF>>::r_matrix(
                        &Mo::default(),
                        &x.theta,
                        &mut r,
                    ))
                    .is_ok()
                }),
            ),
            (
                "e_bar_gravity",
                measure::<NR, NF>(c, "e_bar_gravity", |x| {
                    black_box(<Mo as ControlModel<NR, NF>>::e_bar_gravity(
                        &Mo::default(),
                        &x.theta,
                        &mut eb,
                    ))
                    .is_ok()
                }),
            ),
            (
                "control_terms",
                measure::<NR, NF>(c, "control_terms", |x| {
                    let r = <Mo as ControlModel<NR, NF>>::control_terms(
                        &Mo::default(),
                        &x.theta,
                        &x.e,
                        &x.theta_dot,
                        &mut terms,
                    );
                    black_box(&mut terms);
                    black_box(r).is_ok()
                }),
            ),
            (
                "fast_subsystem",
                measure::<NR, NF>(c, "fast_subsystem", |x| {
                    black_box(gm::Model::default().fast_subsystem(&x.theta, &mut gg, &mut hh))
                        .is_ok()
                }),
            ),
            (
                "fast_subsystem_paper",
                measure::<NR, NF>(c, "fast_subsystem_paper", |x| {
                    black_box(gm::Model::default().fast_subsystem_paper(&x.theta, &mut gg, &mut hh))
                        .is_ok()
                }),
            ),
            (
                "forward_dynamics",
                measure::<NR, NF>(c, "forward_dynamics", |x| {
                    let r = <gm::Model as ArmModel<NR, NF>>::forward_dynamics(
                        &gm::Model::default(),
                        &x.theta,
                        &x.e,
                        &x.theta_dot,
                        &x.e_dot,
                        &x.theta_dot,
                        &x.e_dot,
                        &x.theta_dot.abs(),
                        &x.e_dot.abs(),
                        &mut fd.0,
                        &mut fd.1,
                    );
                    black_box(&mut fd);
                    black_box(r).is_ok()
                }),
            ),
            (
                "control_tick",
                measure::<NR, NF>(c, "control_tick", |x| {
                    let r = <gm::Model as ControlModel<NR, NF>>::control_tick(
                        &gm::Model::default(),
                        &x.theta,
                        &x.e,
                        &x.theta_dot,
                        &tick_in,
                        &mut tick_out,
                    );
                    black_box(&mut tick_out);
                    black_box(r).is_some_and(|r| r.is_ok())
                }),
            ),
            (
                "control_tick_spec",
                measure::<NR, NF>(c, "control_tick_spec", |x| {
                    let r = <gm::Model as ControlModel<NR, NF>>::control_tick_spec(
                        &gm::Model::default(),
                        &x.theta,
                        &x.e,
                        &x.theta_dot,
                        &tick_in,
                        &mut tick_out,
                    );
                    black_box(&mut tick_out);
                    black_box(r).is_some_and(|r| r.is_ok())
                }),
            ),
        ];
        // The Ok path of each fallible function was taken, and the Err path of at least one
        // (a function whose pivots are constant has no run-time guard and never fails).
        for (name, ok) in fallible {
            assert!(ok > 0, "{name}: no call of {CALLS} succeeded");
        }
        let failing = fallible.iter().filter(|(_, ok)| *ok < CALLS).count();
        assert!(
            failing >= 1,
            "no fallible function took its Err path: {fallible:?}"
        );

        // Every generated function is covered: OP_COUNTS lists them all.
        let generated: BTreeSet<&str> = gm::OP_COUNTS.iter().map(|(n, _)| *n).collect();
        assert_eq!(
            called,
            generated,
            "the functions called here differ from the ones generated in {}",
            stringify!($m)
        );
    }};
}

#[test]
fn flebot2_functions_do_not_allocate() {
    exercise!(flebot2);
}

#[test]
fn planar2_functions_do_not_allocate() {
    exercise!(planar2);
}

// The counter really counts: without these, a broken allocator hook would make the tests above
// pass vacuously.

#[test]
fn counter_sees_alloc_and_realloc() {
    let ((), n) = count_allocs(|| {
        let mut v: Vec<u64> = black_box(Vec::with_capacity(1));
        for i in 0..64 {
            v.push(black_box(i));
        }
        black_box(&v);
    });
    // One alloc, then at least one realloc as the vector grows.
    assert!(n >= 2, "counted {n} allocations, expected at least 2");

    let ((), n) = count_allocs(|| {
        black_box(vec![0u8; 1024]); // alloc_zeroed
    });
    assert!(n >= 1, "counted {n} allocations of a zeroed Vec");

    // Allocations outside a measured region are not counted against it.
    let ((), n) = count_allocs(|| {
        black_box(1 + 1);
    });
    assert_eq!(n, 0);
}

#[test]
#[should_panic(expected = "allocated")]
fn an_allocating_call_fails_the_check() {
    let theta = SVector::<f64, 3>::new(0.1, 0.2, 0.3);
    let e = SVector::<f64, 4>::zeros();
    let mut p = SVector::<f64, 3>::zeros();
    assert_no_alloc("tip_position + Vec", || {
        for _ in 0..CALLS {
            flebot_models::flebot2::Model::default().tip_position(
                black_box(&theta),
                black_box(&e),
                &mut p,
            );
            black_box(vec![p[0]; 3]);
        }
    });
}
