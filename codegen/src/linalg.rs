//! Small symbolic matrices over the IR (row-major `Vec<Id>`), and a straight-line LDLᵀ solve
//! that exploits structural zeros: a zero entry folds away every product it takes part in, so
//! the generated code only does the work the structure needs. No pivoting: it is used on
//! matrices that are symmetric positive definite where the model is sound (M22, K22, M21ᵀM21),
//! and every pivot is guarded at run time.

use crate::ir::{Graph, Id};

#[derive(Clone, Debug, PartialEq)]
pub struct Mat {
    pub rows: usize,
    pub cols: usize,
    pub data: Vec<Id>,
}

/// A pivot that must be positive (relative to the diagonal entry it came from) for a
/// factorisation to be valid: `node > 0` at run time, or the function reports the matrix as
/// singular.
#[derive(Clone, Debug, PartialEq)]
pub struct Guard {
    pub node: Id,
    /// What is factorised, e.g. "M22(theta, 0)".
    pub matrix: String,
    pub pivot: usize,
}

/// Relative size below which an LDLᵀ pivot counts as zero: `d_j <= PIVOT_TOL * A_jj`.
pub const PIVOT_TOL: f64 = 1e-12;

impl Mat {
    pub fn new(rows: usize, cols: usize, data: Vec<Id>) -> Mat {
        assert_eq!(data.len(), rows * cols, "matrix data of wrong length");
        Mat { rows, cols, data }
    }
    pub fn zeros(g: &mut Graph, rows: usize, cols: usize) -> Mat {
        let z = g.zero();
        Mat::new(rows, cols, vec![z; rows * cols])
    }
    pub fn identity(g: &mut Graph, n: usize) -> Mat {
        let mut m = Mat::zeros(g, n, n);
        let one = g.one();
        for i in 0..n {
            m.data[i * n + i] = one;
        }
        m
    }
    pub fn diag(g: &mut Graph, d: &[f64]) -> Mat {
        let n = d.len();
        let mut m = Mat::zeros(g, n, n);
        for (i, x) in d.iter().enumerate() {
            m.data[i * n + i] = g.constant(*x);
        }
        m
    }
    pub fn col(v: Vec<Id>) -> Mat {
        let n = v.len();
        Mat::new(n, 1, v)
    }
    pub fn at(&self, r: usize, c: usize) -> Id {
        self.data[r * self.cols + c]
    }
    pub fn set(&mut self, r: usize, c: usize, v: Id) {
        self.data[r * self.cols + c] = v;
    }
    pub fn transpose(&self) -> Mat {
        let mut data = Vec::with_capacity(self.data.len());
        for c in 0..self.cols {
            for r in 0..self.rows {
                data.push(self.at(r, c));
            }
        }
        Mat::new(self.cols, self.rows, data)
    }
    /// Rows `r0..r1`, columns `c0..c1`.
    pub fn block(&self, r0: usize, r1: usize, c0: usize, c1: usize) -> Mat {
        let mut data = Vec::new();
        for r in r0..r1 {
            for c in c0..c1 {
                data.push(self.at(r, c));
            }
        }
        Mat::new(r1 - r0, c1 - c0, data)
    }
    /// [[a, b], [c, d]]
    pub fn blocks(a: &Mat, b: &Mat, c: &Mat, d: &Mat) -> Mat {
        let rows = a.rows + c.rows;
        let cols = a.cols + b.cols;
        let mut data = Vec::with_capacity(rows * cols);
        for r in 0..a.rows {
            data.extend((0..a.cols).map(|k| a.at(r, k)));
            data.extend((0..b.cols).map(|k| b.at(r, k)));
        }
        for r in 0..c.rows {
            data.extend((0..c.cols).map(|k| c.at(r, k)));
            data.extend((0..d.cols).map(|k| d.at(r, k)));
        }
        Mat::new(rows, cols, data)
    }
    /// [a, b]
    pub fn hstack(a: &Mat, b: &Mat) -> Mat {
        let mut data = Vec::with_capacity(a.rows * (a.cols + b.cols));
        for r in 0..a.rows {
            data.extend((0..a.cols).map(|k| a.at(r, k)));
            data.extend((0..b.cols).map(|k| b.at(r, k)));
        }
        Mat::new(a.rows, a.cols + b.cols, data)
    }
    /// [a; b]
    pub fn vstack(a: &Mat, b: &Mat) -> Mat {
        let mut data = a.data.clone();
        data.extend_from_slice(&b.data);
        Mat::new(a.rows + b.rows, a.cols, data)
    }

    pub fn mul(&self, g: &mut Graph, o: &Mat) -> Mat {
        assert_eq!(self.cols, o.rows, "matrix product of mismatched shapes");
        let mut data = Vec::with_capacity(self.rows * o.cols);
        for r in 0..self.rows {
            for c in 0..o.cols {
                let mut acc = g.zero();
                for k in 0..self.cols {
                    let p = g.mul(self.at(r, k), o.at(k, c));
                    acc = g.add(acc, p);
                }
                data.push(acc);
            }
        }
        Mat::new(self.rows, o.cols, data)
    }
    pub fn add(&self, g: &mut Graph, o: &Mat) -> Mat {
        let data = self
            .data
            .iter()
            .zip(&o.data)
            .map(|(a, b)| g.add(*a, *b))
            .collect();
        Mat::new(self.rows, self.cols, data)
    }
    /// The entrywise product.
    pub fn hadamard(&self, g: &mut Graph, o: &Mat) -> Mat {
        let data = self
            .data
            .iter()
            .zip(&o.data)
            .map(|(a, b)| g.mul(*a, *b))
            .collect();
        Mat::new(self.rows, self.cols, data)
    }
    pub fn sub(&self, g: &mut Graph, o: &Mat) -> Mat {
        let data = self
            .data
            .iter()
            .zip(&o.data)
            .map(|(a, b)| g.sub(*a, *b))
            .collect();
        Mat::new(self.rows, self.cols, data)
    }
    pub fn scale(&self, g: &mut Graph, s: Id) -> Mat {
        let data = self.data.iter().map(|a| g.mul(s, *a)).collect();
        Mat::new(self.rows, self.cols, data)
    }
    pub fn neg(&self, g: &mut Graph) -> Mat {
        let data = self.data.iter().map(|a| g.neg(*a)).collect();
        Mat::new(self.rows, self.cols, data)
    }
    pub fn map(&self, f: impl FnMut(&Id) -> Id) -> Mat {
        Mat::new(self.rows, self.cols, self.data.iter().map(f).collect())
    }
}

/// X = A⁻¹ B for a symmetric A (only its lower triangle is read), by LDLᵀ without pivoting.
/// Pushes one guard per pivot that is not a positive constant; fails when a pivot is a
/// non-positive constant (the matrix is singular at every configuration).
pub fn ldlt_solve(
    g: &mut Graph,
    a: &Mat,
    b: &Mat,
    name: &str,
    guards: &mut Vec<Guard>,
) -> Result<Mat, String> {
    ldlt_solve_relative(g, a, b, None, name, guards)
}

/// [`ldlt_solve`] with each pivot guarded relative to `reference[j]` instead of `A_jj`
/// (`d_j > PIVOT_TOL · reference[j]`): the articulated-body recursion factorises a small
/// block whose diagonal is already reduced, and guards it against its link's own inertia.
pub fn ldlt_solve_relative(
    g: &mut Graph,
    a: &Mat,
    b: &Mat,
    reference: Option<&[Id]>,
    name: &str,
    guards: &mut Vec<Guard>,
) -> Result<Mat, String> {
    let n = a.rows;
    assert_eq!(b.rows, n, "ldlt right-hand side of wrong height");
    let zero = g.zero();
    let (l, inv_d) = ldlt_factor(g, a, reference, name, guards)?;
    let mut x = Mat::zeros(g, n, b.cols);
    for c in 0..b.cols {
        // L y = b
        let mut y = vec![zero; n];
        for i in 0..n {
            let mut s = b.at(i, c);
            for k in 0..i {
                let t = g.mul(l[i * n + k], y[k]);
                s = g.sub(s, t);
            }
            y[i] = s;
        }
        // D z = y
        let z: Vec<Id> = (0..n).map(|i| g.mul(y[i], inv_d[i])).collect();
        // Lᵀ x = z
        let mut xs = vec![zero; n];
        for i in (0..n).rev() {
            let mut s = z[i];
            for k in i + 1..n {
                let t = g.mul(l[k * n + i], xs[k]);
                s = g.sub(s, t);
            }
            xs[i] = s;
        }
        for (i, &xi) in xs.iter().enumerate().take(n) {
            x.set(i, c, xi);
        }
    }
    Ok(x)
}

/// The LDLᵀ factor of a symmetric A without pivoting (only its lower triangle is read): the
/// unit lower triangle L (row-major, n × n) and the pivots' inverses 1/d_j. Pushes one guard
/// per pivot that is not a positive constant (`d_j > PIVOT_TOL · reference[j]`, `A_jj` without
/// a reference); fails when a pivot is a non-positive constant.
pub fn ldlt_factor(
    g: &mut Graph,
    a: &Mat,
    reference: Option<&[Id]>,
    name: &str,
    guards: &mut Vec<Guard>,
) -> Result<(Vec<Id>, Vec<Id>), String> {
    let n = a.rows;
    assert_eq!(a.cols, n, "ldlt of a non-square matrix");
    let zero = g.zero();
    let one = g.constant(1.0);
    let mut l = vec![zero; n * n];
    let mut d = vec![zero; n];
    // 1/d_j, once per pivot: every other division is a multiplication by it (a division
    // costs several multiplications' time, and there are n² of them otherwise).
    let mut inv_d = vec![zero; n];
    for j in 0..n {
        // d_j = A_jj - sum_k L_jk^2 d_k
        let mut s = a.at(j, j);
        for k in 0..j {
            let ljk = l[j * n + k];
            let t = g.mul(ljk, ljk);
            let t = g.mul(t, d[k]);
            s = g.sub(s, t);
        }
        d[j] = s;
        inv_d[j] = g.div(one, s);
        match g.as_const(s) {
            Some(x) if x > 0.0 => {}
            Some(x) => {
                return Err(format!(
                    "{name} is singular at every configuration (LDLᵀ pivot {} is the constant {x})",
                    j + 1
                ))
            }
            None => {
                let tol = g.constant(PIVOT_TOL);
                let scaled = g.mul(tol, reference.map_or(a.at(j, j), |r| r[j]));
                let node = g.sub(s, scaled);
                guards.push(Guard {
                    node,
                    matrix: name.to_string(),
                    pivot: j + 1,
                });
            }
        }
        for i in j + 1..n {
            // L_ij = (A_ij - sum_k L_ik L_jk d_k) / d_j
            let mut s = a.at(i, j);
            for k in 0..j {
                let t = g.mul(l[i * n + k], l[j * n + k]);
                let t = g.mul(t, d[k]);
                s = g.sub(s, t);
            }
            l[i * n + j] = g.mul(s, inv_d[j]);
        }
    }
    Ok((l, inv_d))
}

/// The adjugate and the determinant of a small square matrix, by cofactors (straight-line, no
/// pivoting, no division): `A⁻¹ = adj(A) / det(A)` where `det(A) ≠ 0`. The minors are shared
/// (memoised by their row and column sets), so an n×n matrix costs O(n² 2ⁿ) nodes before
/// folding: meant for n ≤ [`MAX_ADJUGATE`].
pub fn adjugate(g: &mut Graph, a: &Mat) -> (Mat, Id) {
    let n = a.rows;
    assert_eq!(a.cols, n, "adjugate of a non-square matrix");
    assert!(n <= 16, "adjugate of a matrix larger than 16x16");
    let mut memo: std::collections::HashMap<(u32, u32), Id> = std::collections::HashMap::new();
    let all = (1u32 << n) - 1;
    let mut adj = Mat::zeros(g, n, n);
    if n == 0 {
        return (adj, g.constant(1.0));
    }
    for i in 0..n {
        for j in 0..n {
            let m = minor(g, a, all & !(1 << i), all & !(1 << j), &mut memo);
            let c = if (i + j) % 2 == 0 { m } else { g.neg(m) };
            // adj(A)_ji = cofactor C_ij
            adj.set(j, i, c);
        }
    }
    // det A = sum_j A_0j C_0j (C_0j = adj_j0)
    let mut det = g.zero();
    for j in 0..n {
        let t = g.mul(a.at(0, j), adj.at(j, 0));
        det = g.add(det, t);
    }
    (adj, det)
}

/// Largest matrix [`adjugate`] is meant for (its node count grows as n² 2ⁿ).
pub const MAX_ADJUGATE: usize = 4;

/// Determinant of the submatrix of `a` on the rows and columns in the bit sets (equal sizes),
/// by expansion along its first row.
fn minor(
    g: &mut Graph,
    a: &Mat,
    rows: u32,
    cols: u32,
    memo: &mut std::collections::HashMap<(u32, u32), Id>,
) -> Id {
    if rows == 0 {
        return g.constant(1.0);
    }
    if let Some(&d) = memo.get(&(rows, cols)) {
        return d;
    }
    let r0 = rows.trailing_zeros() as usize;
    let mut det = g.zero();
    let mut sign = true;
    for c in 0..a.cols {
        if cols & (1 << c) == 0 {
            continue;
        }
        let sub = minor(g, a, rows & !(1 << r0), cols & !(1 << c), memo);
        let t = g.mul(a.at(r0, c), sub);
        det = if sign { g.add(det, t) } else { g.sub(det, t) };
        sign = !sign;
    }
    memo.insert((rows, cols), det);
    det
}
