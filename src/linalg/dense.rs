//! Dense kernels on column-major storage for the matrix-sign iterations: an in-place
//! Gauss-Jordan inverse that also returns `log |det|`, and the Newton sign step.
//!
//! nalgebra's `LU::try_inverse` allocates and goes through generic strided code; these loops run
//! over contiguous columns (one `axpy` per column and pivot), which the compiler vectorises, and
//! reuse caller-owned buffers.

use crate::math::Libm;
use nalgebra::DMatrix;

/// Panel width of the blocked Gauss-Jordan inverse.
const NB: usize = 16;

/// Largest order inverted without blocking.
const UNBLOCKED_MAX: usize = 32;

/// Reusable buffers for [`invert_in_place`].
#[derive(Debug, Clone)]
pub(crate) struct Workspace {
    piv: Vec<usize>,
    col: Vec<f64>,
    panel: DMatrix<f64>,
    rows: DMatrix<f64>,
}

impl Workspace {
    /// Buffers for `n × n` matrices (they grow on demand).
    pub(crate) fn new(n: usize) -> Workspace {
        Workspace {
            piv: vec![0; n],
            col: vec![0.0; n],
            panel: DMatrix::zeros(n, NB.min(n)),
            rows: DMatrix::zeros(NB.min(n), n),
        }
    }
}

/// Adds `log₂ |d|` to the running `(mantissa product, exponent)` pair without calling `ln`.
fn accumulate_log2(prod: &mut f64, exp: &mut i64, d: f64) {
    let d = d.abs();
    let bits = d.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i64;
    if biased == 0 {
        // Subnormal: rare; scale it into the normal range first.
        *prod *= d * 2f64.powi(64);
        *exp -= 64;
    } else {
        let mant = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | (1023_u64 << 52));
        *prod *= mant;
        *exp += biased - 1023;
    }
    if *prod > 2f64.powi(256) || *prod < 2f64.powi(-256) {
        let b = ((prod.to_bits() >> 52) & 0x7ff) as i64 - 1023;
        *prod *= 2f64.powi(-(b as i32));
        *exp += b;
    }
}

/// Inverts the square matrix `a` in place by blocked Gauss-Jordan elimination with partial
/// (row) pivoting and returns `ln |det a|`.
///
/// The Gauss-Jordan "sweep" on a pivot block `A₁₁` maps `A₁₁ → A₁₁⁻¹`, the pivot block column
/// `A_{·1} → −A_{·1} A₁₁⁻¹`, the pivot block row `A_{1·} → A₁₁⁻¹ A_{1·}` and every other block
/// `A_ij → A_ij − A_i1 A₁₁⁻¹ A_1j`. Sweeping the pivots of a panel one at a time on the panel's
/// columns alone gives the panel's part of the block sweep; the rest of the matrix is then
/// updated by matrix products (Quintana-Ortí et al. 2001). Row interchanges are undone at the
/// end as column interchanges. `n³` multiply-adds, most of them in `gemm`.
///
/// `None` when a pivot is zero or not finite, or the inverse has a non-finite entry (then `a`
/// holds garbage).
pub(crate) fn invert_in_place(a: &mut DMatrix<f64>, ws: &mut Workspace) -> Option<f64> {
    let n = a.nrows();
    debug_assert_eq!(n, a.ncols());
    if ws.piv.len() < n {
        *ws = Workspace::new(n);
    }
    let (mut prod, mut exp) = (1.0_f64, 0_i64);
    // Small matrices in one panel: below this size the `gemm` calls cost more than they save.
    let nb = if n <= UNBLOCKED_MAX { n } else { NB };
    let mut kb = 0;
    while kb < n {
        let b = nb.min(n - kb);
        sweep_panel(a, kb, b, &mut ws.piv, &mut ws.col, &mut prod, &mut exp)?;
        if b < n {
            update_outside_panel(a, kb, b, &mut ws.panel, &mut ws.rows);
        }
        kb += b;
    }
    let s = a.as_mut_slice();
    for k in (0..n).rev() {
        let p = ws.piv[k];
        if p != k {
            for i in 0..n {
                s.swap(k * n + i, p * n + i);
            }
        }
    }
    if s.iter().any(|v| !v.is_finite()) {
        return None;
    }
    Some(prod.libm_ln() + exp as f64 * std::f64::consts::LN_2)
}

/// Scalar sweeps of pivots `kb..kb+b` restricted to the panel columns `kb..kb+b`, with partial
/// pivoting (rows interchanged across the whole matrix).
fn sweep_panel(
    a: &mut DMatrix<f64>,
    kb: usize,
    b: usize,
    piv: &mut [usize],
    f: &mut [f64],
    prod: &mut f64,
    exp: &mut i64,
) -> Option<()> {
    let n = a.nrows();
    let f = &mut f[..n];
    let s = a.as_mut_slice();
    for k in kb..kb + b {
        let col = &s[k * n..(k + 1) * n];
        let mut p = k;
        let mut best = col[k].abs();
        for (i, v) in col.iter().enumerate().skip(k + 1) {
            if v.abs() > best {
                best = v.abs();
                p = i;
            }
        }
        if !(best > 0.0 && best.is_finite()) {
            return None;
        }
        piv[k] = p;
        if p != k {
            for j in 0..n {
                s.swap(j * n + k, j * n + p);
            }
        }
        let d = s[k * n + k];
        accumulate_log2(prod, exp, d);
        let inv = 1.0 / d;
        // Multipliers of column k (row k excluded); column k becomes e_k before the update.
        {
            let colk = &mut s[k * n..(k + 1) * n];
            f.copy_from_slice(colk);
            colk.fill(0.0);
            colk[k] = 1.0;
        }
        f[k] = 0.0;
        for j in kb..kb + b {
            s[j * n + k] *= inv;
        }
        for j in kb..kb + b {
            let t = s[j * n + k];
            if t != 0.0 {
                let cj = &mut s[j * n..(j + 1) * n];
                for (x, fi) in cj.iter_mut().zip(f.iter()) {
                    *x -= fi * t;
                }
            }
        }
    }
    Some(())
}

/// The block sweep outside the swept panel `K = kb..kb+b`: with `P` the swept panel columns
/// and `R` the old pivot rows, `A[T, C] += P[T, ·] R[·, C]` for the other rows `T` and
/// `A[K, C] = P[K, ·] R[·, C]`, for the other columns `C`.
fn update_outside_panel(
    a: &mut DMatrix<f64>,
    kb: usize,
    b: usize,
    panel: &mut DMatrix<f64>,
    rows: &mut DMatrix<f64>,
) {
    let n = a.nrows();
    if panel.nrows() != n || panel.ncols() != b {
        *panel = DMatrix::zeros(n, b);
    }
    if rows.nrows() != b || rows.ncols() != n {
        *rows = DMatrix::zeros(b, n);
    }
    panel.copy_from(&a.columns(kb, b));
    rows.copy_from(&a.rows(kb, b));
    let row_ranges = [(0, kb), (kb + b, n - kb - b)];
    let col_ranges = row_ranges;
    for &(c0, nc) in &col_ranges {
        if nc == 0 {
            continue;
        }
        for &(r0, nr) in &row_ranges {
            if nr == 0 {
                continue;
            }
            a.view_mut((r0, c0), (nr, nc)).gemm(
                1.0,
                &panel.view((r0, 0), (nr, b)),
                &rows.view((0, c0), (b, nc)),
                1.0,
            );
        }
        a.view_mut((kb, c0), (b, nc)).gemm(
            1.0,
            &panel.view((kb, 0), (b, b)),
            &rows.view((0, c0), (b, nc)),
            0.0,
        );
    }
}

/// One scaled Newton step of the matrix sign function, in place:
/// `Z ← ½ (c Z + Z⁻¹ / c)` given `zinv = Z⁻¹`. Returns `‖Z_new − Z‖₁ / ‖Z_new‖₁`
/// (entrywise 1-norms).
pub(crate) fn sign_step(z: &mut DMatrix<f64>, zinv: &DMatrix<f64>, c: f64) -> f64 {
    let hc = 0.5 * c;
    let hic = 0.5 / c;
    // Eight partial sums, so the loop is not bound by the latency of one running sum.
    let (mut diff, mut norm) = ([0.0_f64; 8], [0.0_f64; 8]);
    let zs = z.as_mut_slice();
    let mut zc = zs.chunks_exact_mut(8);
    let mut yc = zinv.as_slice().chunks_exact(8);
    for (xs, ys) in (&mut zc).zip(&mut yc) {
        for l in 0..8 {
            let new = hc * xs[l] + hic * ys[l];
            diff[l] += (new - xs[l]).abs();
            norm[l] += new.abs();
            xs[l] = new;
        }
    }
    for (x, y) in zc.into_remainder().iter_mut().zip(yc.remainder()) {
        let new = hc * *x + hic * *y;
        diff[0] += (new - *x).abs();
        norm[0] += new.abs();
        *x = new;
    }
    diff.iter().sum::<f64>() / norm.iter().sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_and_determinant_match_lu() {
        // A matrix that needs pivoting (zero leading entry) and has a known determinant.
        let a = DMatrix::from_row_slice(
            4,
            4,
            &[
                0.0, 2.0, 1.0, -1.0, 3.0, 0.5, 0.0, 2.0, 1.0, -1.0, 4.0, 0.0, 2.0, 1.0, 1.0, 5.0,
            ],
        );
        let mut inv = a.clone();
        let mut ws = Workspace::new(4);
        let ld = invert_in_place(&mut inv, &mut ws).unwrap();
        let id = &a * &inv;
        assert!((id - DMatrix::identity(4, 4)).amax() < 1e-14);
        let det = a.clone().lu().determinant();
        assert!(
            (ld - det.abs().libm_ln()).abs() < 1e-13,
            "{ld} vs {}",
            det.abs().libm_ln()
        );
    }

    #[test]
    fn singular_and_nan_are_refused() {
        let mut ws = Workspace::new(3);
        let mut s = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 1.0, 1.0]);
        assert!(invert_in_place(&mut s, &mut ws).is_none());
        let mut s =
            DMatrix::from_row_slice(3, 3, &[1.0, 0.0, 0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0, 1.0]);
        assert!(invert_in_place(&mut s, &mut ws).is_none());
    }

    #[test]
    fn log_determinant_survives_overflowing_products() {
        // det = 1e200^3 overflows f64; its logarithm does not.
        let mut d = DMatrix::from_diagonal(&nalgebra::DVector::from_element(3, 1e200));
        let mut ws = Workspace::new(3);
        let ld = invert_in_place(&mut d, &mut ws).unwrap();
        assert!((ld - 3.0 * 1e200f64.libm_ln()).abs() < 1e-10);
        assert!((d[(0, 0)] - 1e-200).abs() < 1e-214);
    }
}

/// The matrix exponential `e^A` by scaling and squaring: `A / 2^s` with its 1-norm at most ½,
/// its Taylor series summed until a term no longer changes the sum (at most 30 terms; the
/// remainder is below `½^k / k!`), then squared `s` times. Plain products and sums only, so
/// the same bits on every CPU.
pub fn expm(a: &DMatrix<f64>) -> DMatrix<f64> {
    let n = a.nrows();
    let norm1 = (0..a.ncols())
        .map(|j| a.column(j).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let mut s = 0u32;
    let mut scale = 1.0;
    while norm1 * scale > 0.5 && s < 1100 {
        scale *= 0.5;
        s += 1;
    }
    let x = a * scale;
    let mut sum = DMatrix::<f64>::identity(n, n);
    let mut term = DMatrix::<f64>::identity(n, n);
    for k in 1..=30 {
        term = &term * &x / k as f64;
        let before = sum.clone();
        sum += &term;
        if sum == before {
            break;
        }
    }
    for _ in 0..s {
        sum = &sum * &sum;
    }
    sum
}

#[cfg(test)]
mod expm_tests {
    use super::expm;
    use crate::math::Libm;
    use nalgebra::DMatrix;

    /// Closed forms: a diagonal matrix, a rotation generator (`e^{θJ}` is the rotation by θ),
    /// a nilpotent block (`e^N = I + N + N²/2`), and a large norm (many squarings).
    #[test]
    fn matches_closed_forms() {
        let d = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![-3.0, 0.5, 7.0]));
        let e = expm(&d);
        for (i, v) in [-3.0f64, 0.5, 7.0].iter().enumerate() {
            assert!((e[(i, i)] - v.libm_exp()).abs() <= 1e-14 * v.libm_exp());
        }
        assert!(e[(0, 1)] == 0.0 && e[(2, 0)] == 0.0);
        for th in [0.1f64, 1.0, 3.0, 25.0] {
            let j = DMatrix::from_row_slice(2, 2, &[0.0, -th, th, 0.0]);
            let r = expm(&j);
            let (s, c) = th.libm_sin_cos();
            let want = DMatrix::from_row_slice(2, 2, &[c, -s, s, c]);
            assert!((r - want).amax() < 1e-13 * th.max(1.0), "rotation {th}");
        }
        let n = DMatrix::from_row_slice(3, 3, &[0.0, 2.0, 5.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0]);
        let want = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 8.0, 0.0, 1.0, 3.0, 0.0, 0.0, 1.0]);
        assert!((expm(&n) - want).amax() < 1e-14);
    }
}
