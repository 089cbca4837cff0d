//! The audit's small dense matrices: nalgebra's `DMatrix`, with the singularity test the audit
//! needs (a pivot below 1e-13 of the largest entry counts as zero) and the pseudo-inverses of
//! the recombined forms.

use nalgebra::DMatrix;

use crate::numbers::fmt_num;

/// A dense matrix of f64.
pub(crate) type Mat = DMatrix<f64>;

/// A matrix from its entries, row-major (the order of the interpreter's values and of the
/// spec's printed entries).
pub(crate) fn from_rows(rows: usize, cols: usize, data: &[f64]) -> Mat {
    Mat::from_row_slice(rows, cols, data)
}

/// The largest |entry| (0 for an empty matrix; NaN entries are passed over).
pub(crate) fn max_abs(m: &Mat) -> f64 {
    m.iter().fold(0.0, |a, x| a.max(x.abs()))
}

/// The inverse by nalgebra's LU with partial pivoting; `None` when the matrix is not square or
/// a pivot is below 1e-13 of its largest entry (singular to working precision) or not finite.
pub(crate) fn inverse(m: &Mat) -> Option<Mat> {
    if !m.is_square() {
        return None;
    }
    let scale = max_abs(m).max(f64::MIN_POSITIVE);
    let lu = m.clone().lu();
    if lu.u().diagonal().iter().any(|p| !(p.abs() > 1e-13 * scale)) {
        return None;
    }
    lu.try_inverse()
}

/// Left pseudo-inverse (AᵀA)⁻¹Aᵀ of a tall matrix, right one Aᵀ(AAᵀ)⁻¹ of a wide one.
pub(crate) fn pinv(m: &Mat) -> Option<Mat> {
    let at = m.transpose();
    if m.nrows() >= m.ncols() {
        Some(inverse(&(&at * m))? * &at)
    } else {
        Some(&at * inverse(&(m * &at))?)
    }
}

/// `[[a, b], [c, d]]`, each entry by [`fmt_num`].
pub(crate) fn fmt_matrix(m: &Mat) -> String {
    let rows: Vec<String> = m
        .row_iter()
        .map(|row| {
            let v: Vec<String> = row.iter().map(|x| fmt_num(*x)).collect();
            format!("[{}]", v.join(", "))
        })
        .collect();
    format!("[{}]", rows.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_and_singularity() {
        let a = from_rows(2, 2, &[4.0, 7.0, 2.0, 6.0]);
        let inv = inverse(&a).expect("invertible");
        let id = &a * &inv;
        assert!((id - Mat::identity(2, 2)).amax() < 1e-15);
        // Rank one: the second pivot is round-off.
        assert!(inverse(&from_rows(2, 2, &[1.0, 2.0, 2.0, 4.0])).is_none());
        // A pivot of 1e-14 of the largest entry counts as zero, one of 1e-12 does not.
        assert!(inverse(&from_rows(2, 2, &[1.0, 0.0, 0.0, 1e-14])).is_none());
        assert!(inverse(&from_rows(2, 2, &[1.0, 0.0, 0.0, 1e-12])).is_some());
        assert!(inverse(&from_rows(1, 2, &[1.0, 2.0])).is_none());
        assert!(inverse(&from_rows(1, 1, &[f64::NAN])).is_none());
    }

    #[test]
    fn pseudo_inverses() {
        let tall = from_rows(3, 2, &[1.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
        let left = pinv(&tall).expect("full column rank");
        assert!((&left * &tall - Mat::identity(2, 2)).amax() < 1e-14);
        let wide = tall.transpose();
        let right = pinv(&wide).expect("full row rank");
        assert!((&wide * &right - Mat::identity(2, 2)).amax() < 1e-14);
    }

    #[test]
    fn row_major_and_format() {
        let m = from_rows(2, 3, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(m[(0, 2)], 3.0);
        assert_eq!(m[(1, 0)], 4.0);
        assert_eq!(fmt_matrix(&m), "[[1, 2, 3], [4, 5, 6]]");
        assert_eq!(max_abs(&from_rows(1, 2, &[-7.0, 3.0])), 7.0);
    }
}
