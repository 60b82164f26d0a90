//! The dense linear-algebra kernels on nalgebra (`myostim_host::linalg`) beside the
//! hand-written kernels they replaced, in one run:
//!
//! * `linalg_spd_inverse/<N>`: the inverse of the identification's normalised
//!   Gauss–Newton matrix (N = 3 and 4 parameters, as the identification fits them):
//!   `gauss_jordan` (diagonal pivoting, the former `identify/lsq.rs` kernel) against
//!   `nalgebra_cholesky` ([`myostim_host::linalg::spd_inverse`]).
//! * `linalg_newton_system/3`: one co-actuation dual Newton system H·d = r (3 joints,
//!   H summed over 18 variables, then solved, H in a row-major slice as
//!   `coactuation::dense` keeps it): `hand_cholesky` (the former `coactuation/dense.rs`
//!   kernel) against `spd_solve` ([`myostim_host::linalg::spd_solve`], nalgebra's
//!   `Cholesky` on a stack `Matrix3`), and nalgebra on a `DMatrix` kept between solves
//!   (`nalgebra_dmatrix`) and on a `Matrix3` filled directly (`nalgebra_matrix3`);
//!   `linalg_newton_solve/3`: the solve alone, H already filled.
//!
//! Run: `cargo bench -p myostim-benches --bench linalg`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use myostim_host::linalg::{spd_inverse, spd_solve};
use nalgebra::{Cholesky, DMatrix, DVectorViewMut, Matrix3, Vector3};

/// The former identification kernel: Gauss–Jordan with pivoting on the diagonal.
fn gauss_jordan<const N: usize>(a: &[[f64; N]; N]) -> Option<[[f64; N]; N]> {
    let mut a = *a;
    let mut inv = [[0.0; N]; N];
    for (i, row) in inv.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for col in 0..N {
        let piv = a[col][col];
        if piv.is_nan() || piv.abs() <= 1e-12 {
            return None;
        }
        for k in 0..N {
            a[col][k] /= piv;
            inv[col][k] /= piv;
        }
        for i in 0..N {
            if i != col {
                let f = a[i][col];
                for k in 0..N {
                    a[i][k] -= f * a[col][k];
                    inv[i][k] -= f * inv[col][k];
                }
            }
        }
    }
    Some(inv)
}

/// The former co-actuation kernel (`coactuation/dense.rs`): Cholesky of the lower
/// triangle of `h` (row-major), then the two triangular solves.
#[allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]
fn hand_cholesky_solve(h: &mut [f64], m: usize, rhs: &mut [f64]) -> bool {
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

/// A correlation matrix of N parameters that are correlated but determined.
fn correlation<const N: usize>() -> [[f64; N]; N] {
    std::array::from_fn(|i| {
        std::array::from_fn(|k| {
            if i == k {
                1.0
            } else {
                0.9f64.powi((i as i32 - k as i32).abs())
            }
        })
    })
}

fn spd_inverses(c: &mut Criterion) {
    fn pair<const N: usize>(c: &mut Criterion) {
        let a = correlation::<N>();
        let (gj, na) = (gauss_jordan(&a).unwrap(), spd_inverse(&a, 1e-12).unwrap());
        for i in 0..N {
            for k in 0..N {
                assert!((gj[i][k] - na[i][k]).abs() <= 1e-12 * gj[i][i].abs());
            }
        }
        let mut g = c.benchmark_group(format!("linalg_spd_inverse/{N}"));
        g.bench_function("gauss_jordan", |b| b.iter(|| gauss_jordan(black_box(&a))));
        g.bench_function("nalgebra_cholesky", |b| {
            b.iter(|| spd_inverse(black_box(&a), 1e-12))
        });
        g.finish();
    }
    pair::<3>(c);
    pair::<4>(c);
}

/// 18 variables (15 muscles, 3 orthosis torques) of one frame: columns `a_i` (3 joints)
/// and curvatures `1/h_i`.
fn newton_data() -> (Vec<[f64; 3]>, Vec<f64>, [f64; 3]) {
    let cols: Vec<[f64; 3]> = (0..18)
        .map(|i| {
            if i >= 15 {
                let mut e = [0.0; 3];
                e[i - 15] = 1.0;
                e
            } else {
                let x = i as f64;
                [
                    0.05 * (0.7 * x).sin() * 900.0,
                    0.04 * (1.3 * x).cos() * 700.0,
                    0.03 * (0.4 * x + 1.0).sin() * 500.0,
                ]
            }
        })
        .collect();
    let inv_h: Vec<f64> = (0..18).map(|i| 1.0 / (1.0 + 0.1 * i as f64)).collect();
    (cols, inv_h, [12.0, -30.0, 4.5])
}

/// Calls `add(i, k, a_i·a_k/h)` for every variable and every entry of H's lower
/// triangle (H = Σ a·aᵀ/h over the variables).
fn add_lower(cols: &[[f64; 3]], inv_h: &[f64], mut add: impl FnMut(usize, usize, f64)) {
    for (a, &w) in cols.iter().zip(inv_h) {
        for i in 0..3 {
            for k in 0..=i {
                add(i, k, a[i] * a[k] * w);
            }
        }
    }
}

fn newton_systems(c: &mut Criterion) {
    let (cols, inv_h, r) = newton_data();
    let m = 3;
    let hand = |cols: &[[f64; 3]], r: &[f64; 3]| {
        let mut h = [0.0; 9];
        add_lower(cols, &inv_h, |i, k, v| h[i * m + k] += v);
        let mut y = *r;
        assert!(hand_cholesky_solve(&mut h, m, &mut y));
        y
    };
    let nalg = |cols: &[[f64; 3]], r: &[f64; 3]| {
        let mut h = [0.0; 9];
        add_lower(cols, &inv_h, |i, k, v| h[i * m + k] += v);
        let mut y = *r;
        assert!(spd_solve(&h, m, &mut y));
        y
    };
    let mut buf = Some(DMatrix::<f64>::zeros(m, m));
    let mut dmatrix = |cols: &[[f64; 3]], r: &[f64; 3]| {
        let mut h = buf.take().expect("kept");
        h.fill(0.0);
        add_lower(cols, &inv_h, |i, k, v| h[(i, k)] += v);
        let chol = Cholesky::new(h).expect("positive definite");
        let mut y = *r;
        chol.solve_mut(&mut DVectorViewMut::from_slice(&mut y, m));
        buf = Some(chol.unpack_dirty());
        y
    };
    let matrix3 = |cols: &[[f64; 3]], r: &[f64; 3]| {
        let mut h = Matrix3::<f64>::zeros();
        add_lower(cols, &inv_h, |i, k, v| h[(i, k)] += v);
        let chol = Cholesky::new(h).expect("positive definite");
        let y = chol.solve(&Vector3::new(r[0], r[1], r[2]));
        [y[0], y[1], y[2]]
    };
    let y0 = hand(&cols, &r);
    for y in [nalg(&cols, &r), dmatrix(&cols, &r), matrix3(&cols, &r)] {
        for k in 0..m {
            assert!(
                (y0[k] - y[k]).abs() <= 1e-12 * y0[k].abs().max(1e-300),
                "{y0:?} {y:?}"
            );
        }
    }
    let mut g = c.benchmark_group("linalg_newton_system/3");
    g.bench_function("hand_cholesky", |b| {
        b.iter(|| hand(black_box(&cols), black_box(&r)))
    });
    g.bench_function("spd_solve", |b| {
        b.iter(|| nalg(black_box(&cols), black_box(&r)))
    });
    g.bench_function("nalgebra_dmatrix", |b| {
        b.iter(|| dmatrix(black_box(&cols), black_box(&r)))
    });
    g.bench_function("nalgebra_matrix3", |b| {
        b.iter(|| matrix3(black_box(&cols), black_box(&r)))
    });
    g.finish();
    // The solve alone, H already filled (row-major lower triangle, as `dense` keeps it).
    let mut h0 = [0.0; 9];
    add_lower(&cols, &inv_h, |i, k, v| h0[i * m + k] += v);
    let mut g = c.benchmark_group("linalg_newton_solve/3");
    g.bench_function("hand_cholesky", |b| {
        b.iter(|| {
            let mut h = black_box(h0);
            let mut y = black_box(r);
            assert!(hand_cholesky_solve(&mut h, m, &mut y));
            y
        })
    });
    g.bench_function("spd_solve", |b| {
        b.iter(|| {
            let mut y = black_box(r);
            assert!(spd_solve(&black_box(h0), m, &mut y));
            y
        })
    });
    g.bench_function("nalgebra_matrix3", |b| {
        b.iter(|| {
            let h = Matrix3::from_row_slice(&black_box(h0));
            let r = black_box(r);
            let chol = Cholesky::new(h).expect("positive definite");
            let y = chol.solve(&Vector3::new(r[0], r[1], r[2]));
            [y[0], y[1], y[2]]
        })
    });
    g.finish();
}

criterion_group!(benches, spd_inverses, newton_systems);
criterion_main!(benches);
