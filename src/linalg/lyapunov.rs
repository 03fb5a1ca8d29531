//! The continuous Lyapunov equation `F X + X Fᵀ + C = 0`.
//!
//! Two `O(n³)` solvers:
//!
//! - [`bartels_stewart`]: reduce `F = U T Uᵀ` to real Schur form (`T` quasi-upper triangular,
//!   `U` orthogonal), solve `T Y + Y Tᵀ = −Uᵀ C U` block by block (1×1 and 2×2 diagonal
//!   blocks, from the last block column back), and return `X = U Y Uᵀ` (Bartels and Stewart
//!   1972). Needs `λᵢ(F) + λⱼ(F) ≠ 0` for all pairs; works for any `C`, not only symmetric.
//! - [`sign`]: the scaled matrix-sign iteration (Roberts 1980) for a Hurwitz `F`:
//!   `F ← ½ (c F + F⁻¹ / c)`, `C ← ½ (c C + F⁻¹ C F⁻ᵀ / c)`, `X = ½ C_∞`, with determinant
//!   scaling `c = |det F|^(−1/n)` until the step is below 10⁻².

use super::dense::{Workspace, invert_in_place, sign_step};
use super::real_schur;
use crate::math::Libm;
use nalgebra::DMatrix;

/// Solves `F X + X Fᵀ + C = 0` by the Bartels-Stewart algorithm (see the module docs).
///
/// `None` if `F` and `C` are not square of one size or not finite, if the real Schur form of
/// `F` could not be computed, or if the equation is singular to working precision
/// (`λᵢ(F) + λⱼ(F) = 0` for some pair, e.g. an eigenvalue on the imaginary axis).
///
/// ```
/// use nalgebra::DMatrix;
/// use quadctl::linalg::lyapunov::bartels_stewart;
/// // Scalar: f x + x f + c = 0  ⇒  x = −c / (2f).
/// let x = bartels_stewart(&DMatrix::from_element(1, 1, -2.0), &DMatrix::from_element(1, 1, 3.0))
///     .unwrap();
/// assert!((x[(0, 0)] - 0.75).abs() < 1e-15);
/// ```
pub fn bartels_stewart(f: &DMatrix<f64>, c: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = f.nrows();
    if f.ncols() != n || c.nrows() != n || c.ncols() != n {
        return None;
    }
    if f.iter().chain(c.iter()).any(|v| !v.is_finite()) {
        return None;
    }
    if n == 0 {
        return Some(DMatrix::zeros(0, 0));
    }
    let (u, t) = real_schur(f)?;
    // T Y + Y Tᵀ = D with D = −Uᵀ C U.
    let d = -(u.transpose() * c * &u);
    let y = quasi_triangular_lyapunov(&t, &d)?;
    let x = &u * y * u.transpose();
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Diagonal block starts of a quasi-upper-triangular `T` (a block is 2×2 where `T[i+1, i] ≠ 0`).
fn blocks(t: &DMatrix<f64>) -> Vec<(usize, usize)> {
    let n = t.nrows();
    let mut out = Vec::with_capacity(n);
    let mut i = 0;
    while i < n {
        if i + 1 < n && t[(i + 1, i)] != 0.0 {
            out.push((i, 2));
            i += 2;
        } else {
            out.push((i, 1));
            i += 1;
        }
    }
    out
}

/// Solves `T Y + Y Tᵀ = D` for a quasi-upper-triangular `T` (real Schur form).
///
/// Block `(i, j)` of `(T Y + Y Tᵀ)` is `Σ_{k ≥ i} T_ik Y_kj + Σ_{l ≥ j} Y_il T_jlᵀ`, so with the
/// block columns taken last to first and, within one, the block rows last to first, every term
/// but `T_ii Y_ij + Y_ij T_jjᵀ` is known: a Sylvester equation of size at most 2×2, solved
/// through its Kronecker form (at most 4×4, partial pivoting).
pub(crate) fn quasi_triangular_lyapunov(
    t: &DMatrix<f64>,
    d: &DMatrix<f64>,
) -> Option<DMatrix<f64>> {
    let n = t.nrows();
    let bl = blocks(t);
    let mut y = DMatrix::<f64>::zeros(n, n);
    let scale = t.amax().max(f64::MIN_POSITIVE);
    for &(j0, q) in bl.iter().rev() {
        for &(i0, p) in bl.iter().rev() {
            // rhs = D_ij − Σ_{k > i} T_ik Y_kj − Σ_{l > j} Y_il T_jlᵀ.
            let mut rhs = [[0.0_f64; 2]; 2];
            for (a, row) in rhs.iter_mut().enumerate().take(p) {
                for (b, val) in row.iter_mut().enumerate().take(q) {
                    let (ii, jj) = (i0 + a, j0 + b);
                    let mut s = d[(ii, jj)];
                    for k in (i0 + p)..n {
                        s -= t[(ii, k)] * y[(k, jj)];
                    }
                    for l in (j0 + q)..n {
                        s -= y[(ii, l)] * t[(jj, l)];
                    }
                    *val = s;
                }
            }
            // (I_q ⊗ T_ii + T_jj ⊗ I_p) vec(Y_ij) = vec(rhs), vec by columns: index a + p b.
            let dim = p * q;
            let mut k = [[0.0_f64; 5]; 4];
            for b in 0..q {
                for a in 0..p {
                    let r = a + p * b;
                    for bb in 0..q {
                        for aa in 0..p {
                            let c = aa + p * bb;
                            let mut v = 0.0;
                            if b == bb {
                                v += t[(i0 + a, i0 + aa)];
                            }
                            if a == aa {
                                v += t[(j0 + b, j0 + bb)];
                            }
                            k[r][c] = v;
                        }
                    }
                    k[r][4] = rhs[a][b];
                }
            }
            let sol = solve_small(&mut k, dim, scale)?;
            for b in 0..q {
                for a in 0..p {
                    y[(i0 + a, j0 + b)] = sol[a + p * b];
                }
            }
        }
    }
    Some(y)
}

/// Gaussian elimination with partial pivoting on the augmented `dim × (dim + 1)` system stored
/// in `k` (right-hand side in column 4). `None` if a pivot is below `1e-300`-relative to `scale`
/// (the Sylvester block is singular: `λᵢ + λⱼ = 0`).
fn solve_small(k: &mut [[f64; 5]; 4], dim: usize, scale: f64) -> Option<[f64; 4]> {
    for c in 0..dim {
        let p = (c..dim).max_by(|&x, &y| k[x][c].abs().total_cmp(&k[y][c].abs()))?;
        if !(k[p][c].abs() > f64::EPSILON * f64::EPSILON * scale) {
            return None;
        }
        k.swap(c, p);
        let pivot_row = k[c];
        for row in k.iter_mut().take(dim).skip(c + 1) {
            let m = row[c] / pivot_row[c];
            for (x, pv) in row.iter_mut().zip(pivot_row.iter()).skip(c) {
                *x -= m * pv;
            }
        }
    }
    let mut x = [0.0; 4];
    for r in (0..dim).rev() {
        let mut s = k[r][4];
        for (cc, xc) in x.iter().enumerate().take(dim).skip(r + 1) {
            s -= k[r][cc] * xc;
        }
        x[r] = s / k[r][r];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Solves `F X + X Fᵀ + C = 0` for a Hurwitz `F` by the scaled sign-function iteration (see the
/// module docs), stopping when the relative step of `F` is below `tol`.
///
/// `None` if `F` is singular, not square of `C`'s size, or the iteration does not reach `−I`
/// (then `F` was not Hurwitz). Cost about `6 n³` per iteration, typically 6 to 10 iterations.
///
/// ```
/// use nalgebra::DMatrix;
/// use quadctl::linalg::lyapunov::sign;
/// let f = DMatrix::from_row_slice(2, 2, &[-1.0, 1.0, 0.0, -2.0]);
/// let c = DMatrix::identity(2, 2);
/// let x = sign(&f, &c, 1e-14).unwrap();
/// let r = &f * &x + &x * f.transpose() + &c;
/// assert!(r.amax() < 1e-14);
/// ```
pub fn sign(f: &DMatrix<f64>, c: &DMatrix<f64>, tol: f64) -> Option<DMatrix<f64>> {
    let n = f.nrows();
    if f.ncols() != n || c.nrows() != n || c.ncols() != n {
        return None;
    }
    let mut ws = Workspace::new(n);
    sign_with(f, c, tol, &mut ws)
}

/// [`sign`] with caller-owned pivot buffers.
pub(crate) fn sign_with(
    f: &DMatrix<f64>,
    c: &DMatrix<f64>,
    tol: f64,
    ws: &mut Workspace,
) -> Option<DMatrix<f64>> {
    let n = f.nrows();
    if n == 0 {
        return Some(DMatrix::zeros(0, 0));
    }
    let mut fk = f.clone();
    let mut ck = c.clone();
    let mut finv = DMatrix::<f64>::zeros(n, n);
    let mut finv_t = DMatrix::<f64>::zeros(n, n);
    let mut tmp = DMatrix::<f64>::zeros(n, n);
    let mut scaling = true;
    let mut prev = f64::INFINITY;
    for _ in 0..60 {
        finv.copy_from(&fk);
        let log_det = invert_in_place(&mut finv, ws)?;
        let s = if scaling {
            (-log_det / n as f64).libm_exp()
        } else {
            1.0
        };
        if !(s.is_finite() && s > 0.0) {
            return None;
        }
        finv.transpose_to(&mut finv_t);
        tmp.gemm(1.0, &finv, &ck, 0.0);
        ck.gemm(0.5 / s, &tmp, &finv_t, 0.5 * s);
        let change = sign_step(&mut fk, &finv, s);
        if !change.is_finite() {
            return None;
        }
        if change < 1e-2 {
            scaling = false;
        }
        // Converged, or stagnating at round-off after the quadratic phase.
        if change < tol || (!scaling && change < 1e-8 && change > 0.5 * prev) {
            break;
        }
        prev = change;
    }
    // The iterate must have reached sign(F) = −I.
    let mut defect = 0.0_f64;
    for j in 0..n {
        for i in 0..n {
            let target = if i == j { -1.0 } else { 0.0 };
            defect = defect.max((fk[(i, j)] - target).abs());
        }
    }
    if !(defect < 1e-6) || ck.iter().any(|v| !v.is_finite()) {
        return None;
    }
    Some(ck * 0.5)
}
