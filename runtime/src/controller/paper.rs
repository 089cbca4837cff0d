//! The paper's vibration law for the reference tick, eq (46)-(48):
//! `V_reff = Ω M21⁺ (K1 χ1 + K2 χ2)` with the gains of eq (46) (the generated ones at the
//! spec's Ts and poles, else from [`eq46_coefficients`]).

use nalgebra::{SMatrix, SVector};

use super::{GainLaw, PaperLaw, Settings, Vibration};
use crate::{eq46_coefficients, ControlModel, ControlTerms};

/// The gains K1, K2 in force at this tick's configuration (from the terms `t` of this tick's
/// `control_terms`).
fn gains<A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(
    law: &PaperLaw<NF>,
    s: &Settings<NR, NF>,
    t: &ControlTerms<NR, NF>,
    model: &A,
    k1: &mut SMatrix<f64, NF, NF>,
    k2: &mut SMatrix<f64, NF, NF>,
) {
    if s.spec_gains::<A>() {
        *k1 = match law.gains {
            GainLaw::Physical => t.k1,
            GainLaw::Paper => t.k1_paper,
        };
        *k2 = t.k2;
        return;
    }
    // Eq (46) with overridden Ts or poles: K1 = diag(c1) M22 − K22, K2 = diag(c2) M22.
    let stiff = match law.gains {
        GainLaw::Physical => t.k22_0,
        GainLaw::Paper => t.k22_0 / model.scale(),
    };
    for r in 0..NF {
        let (c1, c2) = eq46_coefficients(law.poles[r], s.ts);
        for c in 0..NF {
            k1[(r, c)] = c1 * t.m22_0[(r, c)] - stiff[(r, c)];
            k2[(r, c)] = c2 * t.m22_0[(r, c)];
        }
    }
}

/// The paper's vibration command at this tick: `χ2 = e − ē`, χ1 integrated by the
/// rectangle rule.
#[allow(clippy::too_many_arguments)]
pub(super) fn vibration<A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(
    law: &PaperLaw<NF>,
    s: &Settings<NR, NF>,
    t: &ControlTerms<NR, NF>,
    model: &A,
    chi1: &SVector<f64, NF>,
    chi2: SVector<f64, NF>,
    e_bar: SVector<f64, NF>,
) -> Vibration<NR, NF> {
    let (mut k1, mut k2) = (SMatrix::zeros(), SMatrix::zeros());
    gains(law, s, t, model, &mut k1, &mut k2);
    let w = k1 * chi1 + k2 * chi2;
    Vibration {
        v_reff: s.omega.component_mul(&(t.m21_pinv * w)),
        chi1_next: chi1 + chi2 * s.ts,
        e_bar,
        chi_gain: t.m21_pinv * k1,
    }
}
