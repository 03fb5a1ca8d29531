//! Pole placement: Ackermann's formula (single input) and a parametric eigenvector method
//! (multi-input). Sign convention `u = −K x`: the closed loop is `A − B K`.

use nalgebra::{Complex, DMatrix, DVector};
use thiserror::Error;

/// Why a pole placement failed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PlaceError {
    /// The number of poles does not match the state dimension.
    #[error("{found} poles given for a system of order {order}")]
    WrongCount {
        /// The system order.
        order: usize,
        /// The number of poles given.
        found: usize,
    },
    /// A complex pole without its conjugate.
    #[error(
        "complex pole {} {}{}i has no conjugate in the list",
        crate::validate::g4(*.re),
        if *.im < 0.0 { "-" } else { "+" },
        crate::validate::g4(.im.abs())
    )]
    MissingConjugate {
        /// Real part.
        re: f64,
        /// Imaginary part.
        im: f64,
    },
    /// A pole is not finite.
    #[error("pole {index} is not finite")]
    NonFinite {
        /// Index in the list.
        index: usize,
    },
    /// `A` is not square.
    #[error("matrix A is {rows}x{cols} but must be square")]
    NotSquare {
        /// Rows found.
        rows: usize,
        /// Columns found.
        cols: usize,
    },
    /// `A` or `B` has no rows or columns.
    #[error(
        "matrix {name} is empty ({rows}x{cols}); placement needs n >= 1 states and m >= 1 inputs"
    )]
    Empty {
        /// Which matrix.
        name: &'static str,
        /// Rows found.
        rows: usize,
        /// Columns found.
        cols: usize,
    },
    /// `B` does not have as many rows as `A`.
    #[error("matrix B is {rows}x{cols} but A is {n}x{n}: B needs {n} rows")]
    DimensionMismatch {
        /// The order of `A`.
        n: usize,
        /// Rows of `B`.
        rows: usize,
        /// Columns of `B`.
        cols: usize,
    },
    /// `A` or `B` has a NaN or infinite entry.
    #[error("matrix {name} has a non-finite entry (NaN or infinity)")]
    NonFiniteMatrix {
        /// Which matrix.
        name: &'static str,
    },
    /// `(A, B)` is not controllable (to working precision).
    #[error(
        "(A, B) is not controllable: reciprocal condition of the controllability matrix {rcond:.3e}"
    )]
    Uncontrollable {
        /// Reciprocal condition number found.
        rcond: f64,
    },
    /// The multi-input method needs distinct poles that are not eigenvalues of `A`.
    #[error("the multi-input placement needs distinct poles that are not eigenvalues of A ({0})")]
    Unsupported(&'static str),
    /// The placed poles missed their targets.
    #[error("placement inaccurate: worst relative pole error {error:.3e}")]
    Inaccurate {
        /// Worst relative error.
        error: f64,
    },
}

/// Checks finiteness and that complex poles come in conjugate pairs.
pub fn check_conjugates(poles: &[Complex<f64>]) -> Result<(), PlaceError> {
    for (i, p) in poles.iter().enumerate() {
        if !(p.re.is_finite() && p.im.is_finite()) {
            return Err(PlaceError::NonFinite { index: i });
        }
    }
    let mut used = vec![false; poles.len()];
    for i in 0..poles.len() {
        if used[i] || poles[i].im == 0.0 {
            continue;
        }
        let p = poles[i];
        let tol = 1e-12 * p.norm().max(1.0);
        let mate = (0..poles.len()).find(|&j| {
            j != i && !used[j] && (poles[j] - p.conj()).norm() <= tol && poles[j].im != 0.0
        });
        match mate {
            Some(j) => {
                used[i] = true;
                used[j] = true;
            }
            None => return Err(PlaceError::MissingConjugate { re: p.re, im: p.im }),
        }
    }
    Ok(())
}

/// Real coefficients `[c0, c1, ..., c_{n-1}]` of the monic polynomial `∏(s − p_i)`
/// (`s^n + c_{n-1} s^{n-1} + ... + c0`).
fn characteristic_coefficients(poles: &[Complex<f64>]) -> Vec<f64> {
    let mut coeffs = vec![Complex::new(1.0, 0.0)]; // highest degree last
    for &p in poles {
        let mut next = vec![Complex::new(0.0, 0.0); coeffs.len() + 1];
        for (k, &c) in coeffs.iter().enumerate() {
            next[k + 1] += c;
            next[k] -= c * p;
        }
        coeffs = next;
    }
    coeffs.iter().take(poles.len()).map(|c| c.re).collect()
}

/// Shapes and finiteness of `(A, B)`: `A` square n×n with n ≥ 1, `B` n×m with m ≥ 1.
pub fn check_system(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<(), PlaceError> {
    if a.nrows() != a.ncols() {
        return Err(PlaceError::NotSquare {
            rows: a.nrows(),
            cols: a.ncols(),
        });
    }
    if a.nrows() == 0 {
        return Err(PlaceError::Empty {
            name: "A",
            rows: 0,
            cols: 0,
        });
    }
    if b.ncols() == 0 {
        return Err(PlaceError::Empty {
            name: "B",
            rows: b.nrows(),
            cols: 0,
        });
    }
    if b.nrows() != a.nrows() {
        return Err(PlaceError::DimensionMismatch {
            n: a.nrows(),
            rows: b.nrows(),
            cols: b.ncols(),
        });
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err(PlaceError::NonFiniteMatrix { name: "A" });
    }
    if b.iter().any(|v| !v.is_finite()) {
        return Err(PlaceError::NonFiniteMatrix { name: "B" });
    }
    Ok(())
}

/// `(A, B)` controllable to working precision: the reciprocal condition of the
/// controllability matrix is at least `10⁻¹²` (NaN fails).
pub(crate) fn check_controllable(rcond: f64) -> Result<(), PlaceError> {
    if !(rcond >= 1e-12) {
        return Err(PlaceError::Uncontrollable { rcond });
    }
    Ok(())
}

fn reciprocal_condition(m: &DMatrix<f64>) -> f64 {
    let Some(sv) = super::singular_values(m) else {
        return 0.0;
    };
    if sv.iter().any(|v| !v.is_finite()) {
        return f64::NAN;
    }
    let max = sv.iter().copied().fold(0.0, f64::max);
    let min = sv.iter().copied().fold(f64::INFINITY, f64::min);
    if max == 0.0 { 0.0 } else { min / max }
}

/// Ackermann's formula for a single-input pair: `K = e_nᵀ 𝒞⁻¹ φ(A)` with `𝒞` the
/// controllability matrix and `φ` the desired characteristic polynomial. Returns the 1×n gain.
pub fn ackermann(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    poles: &[Complex<f64>],
) -> Result<DMatrix<f64>, PlaceError> {
    let n = a.nrows();
    check_system(a, &DMatrix::from_column_slice(b.len(), 1, b.as_slice()))?;
    if poles.len() != n {
        return Err(PlaceError::WrongCount {
            order: n,
            found: poles.len(),
        });
    }
    check_conjugates(poles)?;
    let mut ctrb = DMatrix::<f64>::zeros(n, n);
    let mut col = b.clone();
    for j in 0..n {
        ctrb.set_column(j, &col);
        col = a * col;
    }
    let rcond = reciprocal_condition(&ctrb);
    check_controllable(rcond)?;
    let c = characteristic_coefficients(poles);
    // φ(A) = A^n + c_{n-1} A^{n-1} + ... + c0 I, by Horner.
    let mut phi = DMatrix::<f64>::identity(n, n);
    for k in (0..n).rev() {
        phi = a * phi + DMatrix::<f64>::identity(n, n) * c[k];
    }
    let mut en = DVector::<f64>::zeros(n);
    en[n - 1] = 1.0;
    // K = e_nᵀ 𝒞⁻¹ φ(A): solve 𝒞ᵀ y = e_n, K = yᵀ φ(A).
    let y = ctrb
        .transpose()
        .lu()
        .solve(&en)
        .ok_or(PlaceError::Uncontrollable { rcond })?;
    let k = DMatrix::from_row_slice(1, n, (y.transpose() * phi).as_slice());
    verify(
        a,
        &DMatrix::from_column_slice(n, 1, b.as_slice()),
        &k,
        poles,
    )?;
    Ok(k)
}

/// Relative error of the placed poles: for each target, the distance to the nearest
/// closed-loop eigenvalue over `max(|target|, 1)`. Returns the worst.
pub fn pole_error(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k: &DMatrix<f64>,
    poles: &[Complex<f64>],
) -> f64 {
    let ev = super::eigenvalues(&(a - b * k));
    let mut used = vec![false; ev.len()];
    let mut worst: f64 = 0.0;
    for p in poles {
        let mut best = (usize::MAX, f64::INFINITY);
        for (i, e) in ev.iter().enumerate() {
            let d = (e - p).norm();
            if !used[i] && d < best.1 {
                best = (i, d);
            }
        }
        if best.0 == usize::MAX {
            return f64::INFINITY;
        }
        used[best.0] = true;
        worst = worst.max(best.1 / p.norm().max(1.0));
    }
    worst
}

/// Relative tolerance on a simple placed pole.
pub const POLE_TOLERANCE: f64 = 1e-8;

fn verify(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k: &DMatrix<f64>,
    poles: &[Complex<f64>],
) -> Result<(), PlaceError> {
    // A pole of multiplicity μ is determined by any eigenvalue solver only to about tol^(1/μ).
    let multiplicity = poles
        .iter()
        .map(|p| {
            poles
                .iter()
                .filter(|q| (*q - p).norm() <= 1e-6 * p.norm().max(1.0))
                .count()
        })
        .max()
        .unwrap_or(1);
    let tol = POLE_TOLERANCE.powf(1.0 / multiplicity as f64);
    let error = pole_error(a, b, k, poles);
    if error.is_finite() && error < tol {
        Ok(())
    } else {
        Err(PlaceError::Inaccurate { error })
    }
}

/// A small deterministic generator for the free parameters of the multi-input method.
fn splitmix(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

/// General pole placement for `(A, B)` with any number of inputs: `A − B K` gets the given
/// poles. Single input uses [`ackermann`]. Multi-input uses the parametric eigenvector
/// method: for each target `λᵢ` a direction `hᵢ`, eigenvector `vᵢ = (A − λᵢ I)⁻¹ B hᵢ`, and
/// `K = [h₁ … hₙ][v₁ … vₙ]⁻¹` (in real form for conjugate pairs). The directions are drawn
/// from a fixed-seed generator; the best-conditioned of several draws is kept. Needs distinct
/// poles that are not eigenvalues of `A`.
///
/// `A` must be n×n and `B` n×m (n, m ≥ 1), both finite, with n poles, complex ones in
/// conjugate pairs; each violation is its own [`PlaceError`] whose message says what is wrong.
/// Returns the m×n gain `K` (law `u = −K x`), checked: every target is an eigenvalue of
/// `A − B K` to relative accuracy [`POLE_TOLERANCE`] (its `μ`-th root for a pole of
/// multiplicity `μ`).
///
/// ```
/// use nalgebra::{Complex, DMatrix};
/// use quadctl::linalg::place::{place, pole_error};
/// // Two decoupled double integrators, two inputs.
/// let a = DMatrix::from_row_slice(4, 4, &[0., 1., 0., 0., 0., 0., 0., 0., 0., 0., 0., 1., 0., 0., 0., 0.]);
/// let b = DMatrix::from_row_slice(4, 2, &[0., 0., 1., 0., 0., 0., 0., 1.]);
/// let poles = [-1.0, -2.0, -3.0, -4.0].map(|p| Complex::new(p, 0.0));
/// let k = place(&a, &b, &poles).unwrap();
/// assert!(pole_error(&a, &b, &k, &poles) < 1e-10);
/// ```
pub fn place(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    poles: &[Complex<f64>],
) -> Result<DMatrix<f64>, PlaceError> {
    check_system(a, b)?;
    let m = b.ncols();
    if m == 1 {
        // Ackermann, or the eigenvector method where it is more accurate (distinct poles).
        let ack = ackermann(a, &b.column(0).into_owned(), poles);
        if !matches!(ack, Err(PlaceError::Inaccurate { .. })) {
            return ack;
        }
        return eigenvector_placement(a, b, poles).or(ack);
    }
    eigenvector_placement(a, b, poles)
}

fn eigenvector_placement(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    poles: &[Complex<f64>],
) -> Result<DMatrix<f64>, PlaceError> {
    let n = a.nrows();
    let m = b.ncols();
    if poles.len() != n {
        return Err(PlaceError::WrongCount {
            order: n,
            found: poles.len(),
        });
    }
    check_conjugates(poles)?;
    let poles = &pair_conjugates(poles)[..];
    for i in 0..n {
        for j in 0..i {
            if (poles[i] - poles[j]).norm() < 1e-9 * poles[i].norm().max(1.0) {
                return Err(PlaceError::Unsupported("repeated pole"));
            }
        }
    }
    // Controllability check on [B, AB, ..., A^{n-1}B].
    let mut ctrb = DMatrix::<f64>::zeros(n, n * m);
    let mut blk = b.clone();
    for j in 0..n {
        ctrb.view_mut((0, j * m), (n, m)).copy_from(&blk);
        blk = a * blk;
    }
    let rcond = reciprocal_condition(&ctrb);
    check_controllable(rcond)?;
    let ac = a.map(|v| Complex::new(v, 0.0));
    let bc = b.map(|v| Complex::new(v, 0.0));
    let mut seed = 0x5EED_u64;
    let mut best: Option<(f64, DMatrix<f64>)> = None;
    for _attempt in 0..8 {
        let mut v = DMatrix::<f64>::zeros(n, n);
        let mut h = DMatrix::<f64>::zeros(m, n);
        let mut i = 0;
        let mut ok = true;
        while i < n {
            let lam = poles[i];
            let hv = DVector::<Complex<f64>>::from_fn(m, |_, _| {
                let re = splitmix(&mut seed);
                let im = if lam.im != 0.0 {
                    splitmix(&mut seed)
                } else {
                    0.0
                };
                Complex::new(re, im)
            });
            let mut shifted = ac.clone();
            for d in 0..n {
                shifted[(d, d)] -= lam;
            }
            let Some(vi) = shifted.lu().solve(&(&bc * &hv)) else {
                ok = false;
                break;
            };
            if lam.im == 0.0 {
                v.set_column(i, &vi.map(|c| c.re));
                h.set_column(i, &hv.map(|c| c.re));
                i += 1;
            } else {
                // Real form of the pair: columns Re v, Im v; skip the conjugate.
                v.set_column(i, &vi.map(|c| c.re));
                v.set_column(i + 1, &vi.map(|c| c.im));
                h.set_column(i, &hv.map(|c| c.re));
                h.set_column(i + 1, &hv.map(|c| c.im));
                i += 2;
            }
        }
        if !ok {
            return Err(PlaceError::Unsupported("a pole is an eigenvalue of A"));
        }
        // (A − λI) v = B h  ⇒  (A − B K) v = λ v with K v = h.
        let rc = reciprocal_condition(&v);
        let Some(vinv) = v.try_inverse() else {
            continue;
        };
        let k = h * vinv;
        if best.as_ref().is_none_or(|(r, _)| rc > *r) {
            best = Some((rc, k));
        }
    }
    let Some((_, k)) = best else {
        return Err(PlaceError::Unsupported(
            "no invertible eigenvector basis found",
        ));
    };
    verify(a, b, &k, poles)?;
    Ok(k)
}

/// Sorting pairs of conjugate poles so that a pair is adjacent (as [`place`] expects).
pub fn pair_conjugates(poles: &[Complex<f64>]) -> Vec<Complex<f64>> {
    let mut out = Vec::with_capacity(poles.len());
    let mut used = vec![false; poles.len()];
    for i in 0..poles.len() {
        if used[i] {
            continue;
        }
        used[i] = true;
        out.push(poles[i]);
        if poles[i].im != 0.0
            && let Some(j) = (0..poles.len()).find(|&j| {
                !used[j] && (poles[j] - poles[i].conj()).norm() <= 1e-12 * poles[i].norm().max(1.0)
            })
        {
            used[j] = true;
            out.push(poles[j]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_print_poles_with_four_significant_digits() {
        // 0.1 + 0.2 = 0.30000000000000004 and -0.7 - 0.1 = -0.7999999999999999 in binary.
        let e = PlaceError::MissingConjugate {
            re: 0.1 + 0.2,
            im: -0.7 - 0.1,
        };
        assert_eq!(
            e.to_string(),
            "complex pole 0.3 -0.8i has no conjugate in the list"
        );
    }

    #[test]
    fn nan_fails_the_controllability_check() {
        // The old test `rcond < 1e-12` let a NaN through.
        assert!(matches!(
            check_controllable(f64::NAN),
            Err(PlaceError::Uncontrollable { rcond }) if rcond.is_nan()
        ));
        assert!(check_controllable(1e-3).is_ok());
        assert!(check_controllable(1e-13).is_err());
    }

    #[test]
    fn bad_shapes_and_nan_are_typed() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let poles = [Complex::new(-1.0, 0.0), Complex::new(-2.0, 0.0)];
        assert!(place(&a, &b, &poles).is_ok());
        let e = place(&DMatrix::zeros(2, 3), &b, &poles).unwrap_err();
        assert_eq!(e, PlaceError::NotSquare { rows: 2, cols: 3 });
        assert!(e.to_string().contains("must be square"));
        let e = place(&a, &DMatrix::zeros(3, 1), &poles).unwrap_err();
        assert!(e.to_string().contains("B needs 2 rows"), "{e}");
        let e = place(&a, &DMatrix::zeros(2, 0), &poles).unwrap_err();
        assert!(matches!(e, PlaceError::Empty { name: "B", .. }), "{e:?}");
        let nan_a = DMatrix::from_row_slice(2, 2, &[0.0, f64::NAN, 0.0, 0.0]);
        // Before: the NaN reached the SVD and came back as "uncontrollable".
        let e = place(&nan_a, &b, &poles).unwrap_err();
        assert_eq!(e, PlaceError::NonFiniteMatrix { name: "A" });
        let e = ackermann(&nan_a, &b.column(0).into_owned(), &poles).unwrap_err();
        assert_eq!(e, PlaceError::NonFiniteMatrix { name: "A" });
        let nan_b = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, f64::INFINITY, 0.0]);
        let e = place(&a, &nan_b, &poles).unwrap_err();
        assert_eq!(e, PlaceError::NonFiniteMatrix { name: "B" });
        let e = place(&a, &b, &poles[..1]).unwrap_err();
        assert_eq!(e, PlaceError::WrongCount { order: 2, found: 1 });
    }
}
