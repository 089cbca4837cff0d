//! The full law's vibration design (`flebot_runtime::fast`) against general DMatrix
//! implementations that share none of its code path: the ZOH by nalgebra's matrix
//! exponential of the augmented continuous system, the Stein equation by a Kronecker-product
//! linear solve, the closed-loop poles by a Schur decomposition. Over the working region of
//! experiments/flebot2-trials.toml and payloads 0.1–0.8 kg (the controller's model follows
//! its payload estimate), FLEBOT II and planar2.

use flebot_runtime::fast::{design, zoh, FullGains, Zoh};
use flebot_runtime::ArmModel;
use nalgebra::{Complex, DMatrix, SMatrix, SVector};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

type F2 = flebot_models::flebot2::Model;
type P2 = flebot_models::planar2::Model;

/// The radius the full law designs for by default.
const RADIUS: f64 = flebot_runtime::controller::DEFAULT_FULL_RADIUS;

struct Fast<const NR: usize, const NF: usize> {
    m22: SMatrix<f64, NF, NF>,
    k22: SMatrix<f64, NF, NF>,
    m21: SMatrix<f64, NF, NR>,
}

fn fast_terms<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    theta: &SVector<f64, NR>,
) -> Fast<NR, NF> {
    let mut t = flebot_runtime::ControlTerms::<NR, NF>::default();
    model
        .control_terms(theta, &SVector::zeros(), &SVector::zeros(), &mut t)
        .expect("control terms in the working region");
    Fast {
        m22: t.m22_0,
        k22: t.k22_0,
        m21: t.m21_0,
    }
}

fn dyn_of<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_fn(R, C, |r, c| m[(r, c)])
}

/// `(A_d, B_d)` by `exp([[A, B], [0, 0]] Ts)`.
fn reference_zoh<const NR: usize, const NF: usize>(
    f: &Fast<NR, NF>,
    ts: f64,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let (nf, nr) = (NF, NR);
    let m22i = dyn_of(&f.m22).try_inverse().unwrap();
    let w = &m22i * dyn_of(&f.k22);
    let b = -(&m22i * dyn_of(&f.m21));
    let n = 2 * nf + nr;
    let mut aug = DMatrix::<f64>::zeros(n, n);
    for i in 0..nf {
        aug[(i, nf + i)] = 1.0;
        for j in 0..nf {
            aug[(nf + i, j)] = -w[(i, j)];
        }
        for j in 0..nr {
            aug[(nf + i, 2 * nf + j)] = b[(i, j)];
        }
    }
    let e = (aug * ts).exp();
    (
        e.view((0, 0), (2 * nf, 2 * nf)).into_owned(),
        e.view((0, 2 * nf), (2 * nf, nr)).into_owned(),
    )
}

fn blocks_dyn<const NR: usize, const NF: usize>(z: &Zoh<NR, NF>) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut a = DMatrix::zeros(2 * NF, 2 * NF);
    let mut b = DMatrix::zeros(2 * NF, NR);
    for r in 0..NF {
        for c in 0..NF {
            a[(r, c)] = z.ad.a[(r, c)];
            a[(r, NF + c)] = z.ad.b[(r, c)];
            a[(NF + r, c)] = z.ad.c[(r, c)];
            a[(NF + r, NF + c)] = z.ad.d[(r, c)];
        }
        for c in 0..NR {
            b[(r, c)] = z.bd.top[(r, c)];
            b[(NF + r, c)] = z.bd.bot[(r, c)];
        }
    }
    (a, b)
}

fn gain_dyn<const NR: usize, const NF: usize>(g: &FullGains<NR, NF>) -> DMatrix<f64> {
    DMatrix::from_fn(NR, 2 * NF, |r, c| {
        if c < NF {
            g.k1[(r, c)]
        } else {
            g.k2[(r, c - NF)]
        }
    })
}

/// The minimum-energy gain of the scaled system by a different road: the Stein equation
/// `X = F X Fᵀ + G` as one linear system `(I − F ⊗ F) vec X = vec G` (LU), then
/// `K = (R + Bᵀ P B)⁻¹ Bᵀ P A` with `P = X⁻¹` and `A, B` scaled by `1/ρ`.
fn reference_gain(ad: &DMatrix<f64>, bd: &DMatrix<f64>, omega: &[f64], radius: f64) -> DMatrix<f64> {
    let n = ad.nrows();
    let rho = radius.sqrt();
    let a = ad / rho;
    let b = bd / rho;
    let f = a.clone().try_inverse().unwrap();
    let r = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
        omega.len(),
        omega.iter().map(|o| o * o),
    ));
    let ri = r.clone().try_inverse().unwrap();
    let g = &f * &b * &ri * b.transpose() * f.transpose();
    let kron = f.kronecker(&f);
    let lhs = DMatrix::<f64>::identity(n * n, n * n) - kron;
    let vec_g = DMatrix::from_column_slice(n * n, 1, g.as_slice());
    let vec_x = lhs.lu().solve(&vec_g).unwrap();
    let x = DMatrix::from_column_slice(n, n, vec_x.as_slice());
    let p = x.try_inverse().unwrap();
    let lhs = &r + b.transpose() * &p * &b;
    lhs.lu().solve(&(b.transpose() * &p * &a)).unwrap()
}

fn max_rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    let scale = b.amax();
    (a - b).amax() / scale
}

/// Every value of `got` within `tol` of a distinct value of `want` (greedy matching).
fn same_spectrum(got: &[Complex<f64>], want: &[Complex<f64>], tol: f64) -> Result<(), String> {
    let mut left: Vec<Complex<f64>> = want.to_vec();
    for z in got {
        let (i, d) = left
            .iter()
            .enumerate()
            .map(|(i, w)| (i, (z - w).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .ok_or("more achieved poles than designed")?;
        if d > tol {
            return Err(format!("achieved pole {z} is {d:.3e} from every designed pole {want:?}"));
        }
        left.remove(i);
    }
    Ok(())
}

/// The checks at one configuration; the worst relative errors (ZOH, gain) and the largest
/// achieved |z|.
fn check_at<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    theta: &SVector<f64, NR>,
) -> Result<(f64, f64, f64), String> {
    let ts = A::TS;
    let omega = A::DRIVERS.unwrap().omega;
    let f = fast_terms(model, theta);
    let z = zoh(&f.m22, &f.k22, &f.m21, ts).map_err(|e| e.to_string())?;
    let (ad, bd) = reference_zoh(&f, ts);
    let (ad_got, bd_got) = blocks_dyn(&z);
    let e_zoh = max_rel(&ad_got, &ad).max(max_rel(&bd_got, &bd));
    let g = design(&z, RADIUS, &SVector::from(omega)).map_err(|e| e.to_string())?;
    let k = gain_dyn(&g);
    let k_ref = reference_gain(&ad, &bd, &omega, RADIUS);
    let e_gain = max_rel(&k, &k_ref);
    // Achieved: eig(A_d − B_d K) on the reference ZOH; designed: radius × eig(A_d).
    let achieved = (&ad - &bd * &k).complex_eigenvalues();
    let designed: Vec<Complex<f64>> = ad.complex_eigenvalues().iter().map(|l| l * RADIUS).collect();
    same_spectrum(achieved.as_slice(), &designed, 1e-6)?;
    let zmax = achieved.iter().map(|l| l.norm()).fold(0.0, f64::max);
    Ok((e_zoh, e_gain, zmax))
}

fn region_strategy(region: &[(f64, f64)]) -> impl Strategy<Value = Vec<f64>> {
    region
        .iter()
        .map(|&(lo, hi)| lo..=hi)
        .collect::<Vec<_>>()
}

fn run_region<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
    region: &[(f64, f64)],
    payload: Option<&str>,
) {
    let mut runner = TestRunner::new(Config {
        cases: 256,
        ..Config::default()
    });
    let worst = std::cell::Cell::new((0.0f64, 0.0f64, 0.0f64));
    runner
        .run(&(region_strategy(region), 0.1f64..=0.8), |(th, mp)| {
            let mut model = A::default();
            if let Some(p) = payload {
                model.set_param(p, mp).unwrap();
            }
            let theta = SVector::<f64, NR>::from_column_slice(&th);
            let (ez, eg, zmax) = check_at(&model, &theta).map_err(TestCaseError::fail)?;
            let w = worst.get();
            worst.set((w.0.max(ez), w.1.max(eg), w.2.max(zmax)));
            prop_assert!(ez < 1e-12, "ZOH differs from exp() by {ez:.3e} at {th:?}");
            prop_assert!(eg < 1e-7, "gain differs from the Kronecker solve by {eg:.3e} at {th:?}");
            prop_assert!(zmax <= 0.99, "achieved |z| = {zmax} at {th:?}");
            Ok(())
        })
        .unwrap();
    let w = worst.get();
    println!(
        "{}: worst ZOH error {:.2e}, gain error {:.2e}, largest achieved |z| {:.6}",
        A::NAME,
        w.0,
        w.1,
        w.2
    );
}

use proptest::test_runner::TestCaseError;

#[test]
fn flebot2_full_law_achieves_its_designed_poles_over_the_region() {
    let exp = &flebot::simulate::Setup::flebot2().experiment;
    let payload = exp.payload.as_ref().map(|p| p.parameter.as_str());
    run_region::<F2, 3, 4>(&exp.region.theta, payload);
}

#[test]
fn planar2_full_law_achieves_its_designed_poles() {
    run_region::<P2, 2, 1>(&[(-1.0, 1.0), (0.3, 2.5)], None);
}
