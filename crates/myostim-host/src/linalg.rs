//! The host's dense linear algebra on nalgebra: two small symmetric positive definite
//! kernels, the inverse of the identification's normalised Gauss–Newton matrix
//! ([`spd_inverse`]) and the co-actuation's dual Newton systems ([`spd_solve`]), both
//! by nalgebra's `Cholesky`. The benchmark `cargo bench -p myostim-benches --bench
//! linalg` runs each beside the hand-written kernel it replaced.

use nalgebra::{Cholesky, DMatrix, DVectorViewMut, Matrix3, SMatrix, Vector3};

/// The inverse of the symmetric positive definite `N×N` matrix `a` (row-major; only
/// its lower triangle is read), by a Cholesky factorisation.
///
/// `Err(j)`: the first column `j` whose pivot (the diagonal of the Schur complement
/// that elimination in column order meets there, `L_jj²`) is not above `tol` or is not
/// a number: column `j` is, to within `tol`, a combination of the columns before it.
/// These are the pivots of a Gauss–Jordan inversion pivoting on the diagonal in order.
///
/// nalgebra rather than the former hand-written Gauss–Jordan kernel although it is
/// slower per call (`cargo bench -p myostim-benches --bench linalg`, criterion's
/// median on the shared 2-core machine: 52 ns against 27 ns at N = 3, 118 against
/// 56 ns at N = 4): it runs once per identification fit, whose simulations take
/// milliseconds, so a difference of some 0.1 µs per fit is not measurable there.
// `!(p > tol)` is true for NaN too.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
pub fn spd_inverse<const N: usize>(
    a: &[[f64; N]; N],
    tol: f64,
) -> std::result::Result<[[f64; N]; N], usize> {
    let m = SMatrix::<f64, N, N>::from_fn(|i, k| a[i][k]);
    // A pivot that is not positive (or NaN) is replaced by the least positive number,
    // so that the factorisation goes on and the check below names the first column.
    let chol = Cholesky::new_with_substitute(m, f64::MIN_POSITIVE).ok_or(0usize)?;
    let l = chol.l_dirty();
    for j in 0..N {
        let p = l[(j, j)] * l[(j, j)];
        if !(p > tol) {
            return Err(j);
        }
    }
    let inv = chol.inverse();
    Ok(std::array::from_fn(|i| {
        std::array::from_fn(|k| inv[(i, k)])
    }))
}

/// Solves `H·y = rhs` in place for a symmetric positive definite `m×m` H whose lower
/// triangle is stored row-major in `h` (the upper triangle is not read): nalgebra's
/// Cholesky factorisation, on a stack `Matrix3` for the co-actuation's 3 joints (no
/// allocation), on a `DMatrix` otherwise. False if a pivot is not positive (H not
/// positive definite, or not finite).
pub fn spd_solve(h: &[f64], m: usize, rhs: &mut [f64]) -> bool {
    if m == 3 {
        let Some(chol) = Cholesky::new(Matrix3::from_row_slice(&h[..9])) else {
            return false;
        };
        let y = chol.solve(&Vector3::new(rhs[0], rhs[1], rhs[2]));
        rhs[..3].copy_from_slice(y.as_slice());
        return true;
    }
    let Some(chol) = Cholesky::new(DMatrix::from_row_slice(m, m, &h[..m * m])) else {
        return false;
    };
    chol.solve_mut(&mut DVectorViewMut::from_slice(&mut rhs[..m], m));
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn the_inverse_of_a_correlation_matrix() {
        let a = [[1.0, 0.5, 0.0], [0.5, 1.0, 0.25], [0.0, 0.25, 1.0]];
        let inv = spd_inverse(&a, 1e-12).unwrap();
        for i in 0..3 {
            for k in 0..3 {
                let p: f64 = (0..3).map(|j| a[i][j] * inv[j][k]).sum();
                let want = if i == k { 1.0 } else { 0.0 };
                assert!((p - want).abs() < 1e-14, "({i},{k}): {p}");
            }
        }
    }

    #[test]
    fn a_dependent_column_is_named() {
        // Column 2 is column 0 + column 1 (to rounding); column 1 is independent.
        let a = [[1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [1.0, 1.0, 2.0]];
        assert_eq!(spd_inverse(&a, 1e-12), Err(2));
        let b = [[1.0, 1.0], [1.0, 1.0]];
        assert_eq!(spd_inverse(&b, 1e-12), Err(1));
        assert_eq!(spd_inverse(&[[f64::NAN]], 1e-12), Err(0));
        assert_eq!(spd_inverse(&[[-1.0]], 1e-12), Err(0));
    }

    #[test]
    fn a_system_solves_and_reports_a_non_positive_pivot() {
        // H = [[4, 2, 0], [2, 3, 0], [0, 0, 2]] (lower triangle; the upper one is not
        // read), H·y = (2, 1, 3) → y = (0.5, 0, 1.5); the same 2×2 block alone.
        let h3 = [4.0, 9.0, 9.0, 2.0, 3.0, 9.0, 0.0, 0.0, 2.0];
        let mut y = [2.0, 1.0, 3.0];
        assert!(spd_solve(&h3, 3, &mut y));
        assert!(
            (y[0] - 0.5).abs() < 1e-15 && y[1].abs() < 1e-15 && (y[2] - 1.5).abs() < 1e-15,
            "{y:?}"
        );
        let mut y = [2.0, 1.0];
        assert!(spd_solve(&[4.0, 9.0, 2.0, 3.0], 2, &mut y));
        assert!((y[0] - 0.5).abs() < 1e-15 && y[1].abs() < 1e-15, "{y:?}");
        assert!(!spd_solve(&[1.0, 0.0, 2.0, 1.0], 2, &mut y));
        let not_pd = [1.0, 0.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        assert!(!spd_solve(&not_pd, 3, &mut [1.0; 3]));
        assert!(!spd_solve(&[f64::NAN], 1, &mut y));
    }
}
