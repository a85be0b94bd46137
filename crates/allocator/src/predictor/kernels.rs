//! The predictor's small dense kernels: a partial Cholesky factorisation and the
//! smallest eigenpair of a symmetric matrix (cyclic Jacobi), both on column-major slices.
//!
//! Each is compiled for every size from 1 to 12 with the size a compile-time constant
//! ([`with_const_size`]), so that the compiler unrolls the loops and drops the bounds
//! checks on small robots (12 covers a 9-thruster robot on 3 joints), and once with the
//! size given at run time for the others; the results are the same.

/// Evaluates `$body` with `$d` a `const usize` equal to `$n` when `1 <= $n <= 12`, else
/// `0` (the kernels then read the size at run time).
macro_rules! with_const_size {
    ($n:expr, $d:ident => $body:expr) => {
        match $n {
            1 => {
                const $d: usize = 1;
                $body
            }
            2 => {
                const $d: usize = 2;
                $body
            }
            3 => {
                const $d: usize = 3;
                $body
            }
            4 => {
                const $d: usize = 4;
                $body
            }
            5 => {
                const $d: usize = 5;
                $body
            }
            6 => {
                const $d: usize = 6;
                $body
            }
            7 => {
                const $d: usize = 7;
                $body
            }
            8 => {
                const $d: usize = 8;
                $body
            }
            9 => {
                const $d: usize = 9;
                $body
            }
            10 => {
                const $d: usize = 10;
                $body
            }
            11 => {
                const $d: usize = 11;
                $body
            }
            12 => {
                const $d: usize = 12;
                $body
            }
            _ => {
                const $d: usize = 0;
                $body
            }
        }
    };
}
pub(crate) use with_const_size;

/// Cholesky on columns `from..to` of the lower triangle of the symmetric `dim x dim`
/// matrix `a` (column-major), whose columns before `from` are already factored and have
/// updated it; the trailing block after `to` is updated too (it becomes the Schur
/// complement). The pivots must be positive (the callers guarantee it). Each entry
/// receives its updates `-l_ip l_jp` in increasing `p`, as in the right-looking order.
pub(crate) fn cholesky_columns(a: &mut [f64], dim: usize, from: usize, to: usize) {
    with_const_size!(dim, D => cholesky_columns_sized::<D>(a, dim, from, to))
}

/// [`cholesky_columns`] with `dim = D` known at compile time, or given at run time when
/// `D` is 0.
fn cholesky_columns_sized<const D: usize>(a: &mut [f64], dim: usize, from: usize, to: usize) {
    let dim = if D > 0 { D } else { dim };
    assert!(from <= to && to <= dim && a.len() >= dim * dim);
    for k in from..to {
        let mut pivot = a[k * dim + k];
        for p in from..k {
            pivot -= a[p * dim + k] * a[p * dim + k];
        }
        let pivot = pivot.sqrt();
        a[k * dim + k] = pivot;
        for i in k + 1..dim {
            let mut v = a[k * dim + i];
            for p in from..k {
                v -= a[p * dim + i] * a[p * dim + k];
            }
            a[k * dim + i] = v / pivot;
        }
    }
    for j in to..dim {
        for i in j..dim {
            let mut v = a[j * dim + i];
            for p in from..to {
                v -= a[p * dim + i] * a[p * dim + j];
            }
            a[j * dim + i] = v;
        }
    }
}

/// Eigenvalues of the symmetric `n x n` matrix `a` (column-major) by cyclic Jacobi
/// rotations: on return `a` is diagonal (the eigenvalues) and `v`'s columns are the unit
/// eigenvectors. Returns the smallest eigenvalue. `n` is the joint count: tiny.
pub(super) fn smallest_eigenpair(a: &mut [f64], v: &mut [f64], n: usize) -> f64 {
    with_const_size!(n, N => smallest_eigenpair_sized::<N>(a, v, n))
}

/// [`smallest_eigenpair`] with `n = N` known at compile time (any size when `N` is 0).
fn smallest_eigenpair_sized<const N: usize>(a: &mut [f64], v: &mut [f64], n: usize) -> f64 {
    let n = if N > 0 { N } else { n };
    assert!(a.len() == n * n && v.len() == n * n);
    // Jacobi converges quadratically; this many sweeps is far beyond what n <= 10 needs.
    const MAX_SWEEPS: usize = 50;
    v.fill(0.0);
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    for _ in 0..MAX_SWEEPS {
        let mut off = 0.0;
        let mut diag = 0.0;
        for j in 0..n {
            for i in 0..n {
                let x = a[j * n + i] * a[j * n + i];
                if i == j {
                    diag += x;
                } else {
                    off += x;
                }
            }
        }
        if off <= f64::EPSILON * f64::EPSILON * diag || off == 0.0 {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[q * n + p];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                let t = if theta == 0.0 {
                    1.0
                } else {
                    theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
                };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                // A <- G^T A G and V <- V G for the rotation G in the (p, q) plane.
                for m in [&mut *a, &mut *v] {
                    for k in 0..n {
                        let (xp, xq) = (m[p * n + k], m[q * n + k]);
                        m[p * n + k] = c * xp - s * xq;
                        m[q * n + k] = s * xp + c * xq;
                    }
                }
                for k in 0..n {
                    let (xp, xq) = (a[k * n + p], a[k * n + q]);
                    a[k * n + p] = c * xp - s * xq;
                    a[k * n + q] = s * xp + c * xq;
                }
            }
        }
    }
    (0..n).map(|i| a[i * n + i]).fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_finds_the_smallest_eigenvalue() {
        // [[2, 1], [1, 2]]: eigenvalues 1 and 3.
        let (mut a, mut v) = ([2.0, 1.0, 1.0, 2.0], [0.0; 4]);
        assert!((smallest_eigenpair(&mut a, &mut v, 2) - 1.0).abs() < 1e-14);
        // The eigenvector of 1 is (1, -1)/sqrt 2, in the column whose diagonal is 1.
        let k = if a[0] < a[3] { 0 } else { 1 };
        assert!((v[2 * k] + v[2 * k + 1]).abs() < 1e-14);
        // A 3x3 with eigenvalues -1, 2, 4 (Q diag Q^T with a rotation Q).
        let q = nalgebra::Rotation3::from_euler_angles(0.3, -0.7, 1.1).into_inner();
        let m = q
            * nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(2.0, -1.0, 4.0))
            * q.transpose();
        let mut a: Vec<f64> = m.as_slice().to_vec();
        let mut v = [0.0; 9];
        assert!((smallest_eigenpair(&mut a, &mut v, 3) + 1.0).abs() < 1e-12);
        let vm = nalgebra::Matrix3::from_column_slice(&v);
        let d = nalgebra::Matrix3::from_column_slice(&a);
        assert!((vm * d * vm.transpose() - m).norm() < 1e-12);
    }

    #[test]
    fn cholesky_columns_factors() {
        let m = nalgebra::Matrix3::new(4.0, 2.0, 0.6, 2.0, 5.0, 1.0, 0.6, 1.0, 3.0);
        let mut a: Vec<f64> = m.as_slice().to_vec();
        cholesky_columns(&mut a, 3, 0, 1);
        cholesky_columns(&mut a, 3, 1, 3);
        let l = nalgebra::Matrix3::from_column_slice(&a).lower_triangle();
        assert!((l * l.transpose() - m).norm() < 1e-12);
    }
}
