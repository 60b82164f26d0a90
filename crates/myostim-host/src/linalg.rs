//! The host's dense linear algebra: two small symmetric positive definite kernels,
//! the inverse of the identification's normalised Gauss–Newton matrix
//! ([`spd_inverse`], nalgebra's `Cholesky`) and the co-actuation's dual Newton systems
//! ([`cholesky_solve`], hand-written where nalgebra is slower: see its comment). The
//! benchmark `cargo bench -p myostim-benches --bench linalg` runs each beside the
//! other implementation.

use nalgebra::{Cholesky, SMatrix};

/// The inverse of the symmetric positive definite `N×N` matrix `a` (row-major; only
/// its lower triangle is read), by a Cholesky factorisation.
///
/// `Err(j)`: the first column `j` whose pivot (the diagonal of the Schur complement
/// that elimination in column order meets there, `L_jj²`) is not above `tol` or is not
/// a number: column `j` is, to within `tol`, a combination of the columns before it.
/// These are the pivots of a Gauss–Jordan inversion pivoting on the diagonal in order.
///
/// nalgebra rather than a hand-written kernel although it is slower per call (`cargo
/// bench -p myostim-benches --bench linalg`: 350 ns against 37 ns for Gauss–Jordan at
/// N = 3, 600 against 88 ns at N = 4): it runs once per identification fit, whose
/// simulations take milliseconds, so the difference is not measurable there.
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
/// triangle is stored row-major in `h` (destroyed): Cholesky, then the two triangular
/// solves. False if a pivot is not positive (H not positive definite, or not finite).
///
/// Hand-written, not nalgebra: this is the co-actuation's dual Newton step (m = 3
/// joints, every Newton step of every frame), where nalgebra is slower.
/// `cargo bench -p myostim-benches --bench linalg -- --warm-up-time 1
/// --measurement-time 3` (2 vCPU, shared; criterion's median, H filled from 18
/// variables then solved): this kernel 373 ns, nalgebra's `Cholesky` on a reused
/// `DMatrix` 572 ns, on a stack `Matrix3` see `docs/perf-consol.txt`. A cycle of CF1
/// takes about 0.2 ms for 101 frames, so 0.2 µs more per step would be 10–30 % more.
// Index loops read as the factorisation's formulas; `!(d > 0)` is true for NaN too.
#[allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]
pub fn cholesky_solve(h: &mut [f64], m: usize, rhs: &mut [f64]) -> bool {
    for j in 0..m {
        let mut d = h[j * m + j];
        for k in 0..j {
            d -= h[j * m + k] * h[j * m + k];
        }
        if !(d > 0.0) {
            return false;
        }
        let d = d.sqrt();
        h[j * m + j] = d;
        for i in j + 1..m {
            let mut s = h[i * m + j];
            for k in 0..j {
                s -= h[i * m + k] * h[j * m + k];
            }
            h[i * m + j] = s / d;
        }
    }
    for i in 0..m {
        let mut s = rhs[i];
        for k in 0..i {
            s -= h[i * m + k] * rhs[k];
        }
        rhs[i] = s / h[i * m + i];
    }
    for i in (0..m).rev() {
        let mut s = rhs[i];
        for k in i + 1..m {
            s -= h[k * m + i] * rhs[k];
        }
        rhs[i] = s / h[i * m + i];
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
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
        // H = [[4, 2], [2, 3]] (lower triangle), H·y = (2, 1) → y = (0.5, 0).
        let mut h = [4.0, 0.0, 2.0, 3.0];
        let mut y = [2.0, 1.0];
        assert!(cholesky_solve(&mut h, 2, &mut y));
        assert!((y[0] - 0.5).abs() < 1e-15 && y[1].abs() < 1e-15, "{y:?}");
        let mut h = [1.0, 0.0, 2.0, 1.0];
        assert!(!cholesky_solve(&mut h, 2, &mut y));
        let mut h = [f64::NAN];
        assert!(!cholesky_solve(&mut h, 1, &mut y));
    }
}
