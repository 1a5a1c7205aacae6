//! The Cholesky factorisation of the small dense systems of the Chapter 4 step (the input
//! relaxation's and the dense cone solver's), in place on the column-major storage. nalgebra's
//! `Cholesky` does the same arithmetic through a matrix view per column pair, which at 20 x 20
//! costs more than the arithmetic (2.1 us for a factorisation and a solve, measured with a
//! probe); these loops run on plain slices.

use nalgebra::{DMatrix, DVector};

/// Overwrites the lower triangle of the symmetric `a` with `L`, `a = L L'`; `false` if `a` is
/// not (numerically) positive definite. The upper triangle is left as it was.
pub(crate) fn factor_in_place(a: &mut DMatrix<f64>) -> bool {
    let n = a.nrows();
    let storage = a.as_mut_slice();
    for j in 0..n {
        let (done, rest) = storage.split_at_mut(j * n);
        let column_j = &mut rest[j..n];
        for k in 0..j {
            let column_k = &done[k * n + j..k * n + n];
            let l_jk = column_k[0];
            if l_jk != 0.0 {
                for (x, l) in column_j.iter_mut().zip(column_k) {
                    *x -= l_jk * l;
                }
            }
        }
        let pivot = column_j[0];
        if !(pivot > 0.0 && pivot.is_finite()) {
            return false;
        }
        let diagonal = pivot.sqrt();
        column_j[0] = diagonal;
        for x in &mut column_j[1..] {
            *x /= diagonal;
        }
    }
    true
}

/// Solves `L L' x = b` in place, `L` from [`factor_in_place`].
pub(crate) fn solve_in_place(factor: &DMatrix<f64>, b: &mut DVector<f64>) {
    let n = factor.nrows();
    let l = factor.as_slice();
    let x = b.as_mut_slice();
    for j in 0..n {
        let column = &l[j * n + j..j * n + n];
        x[j] /= column[0];
        let x_j = x[j];
        for (x, l) in x[j + 1..].iter_mut().zip(&column[1..]) {
            *x -= x_j * l;
        }
    }
    for j in (0..n).rev() {
        let column = &l[j * n + j..j * n + n];
        let dot: f64 = column[1..]
            .iter()
            .zip(&x[j + 1..])
            .map(|(l, x)| l * x)
            .sum();
        x[j] = (x[j] - dot) / column[0];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_factor_solves_the_system() {
        let root = DMatrix::from_fn(6, 6, |i, j| ((i * 7 + j * 3) % 5) as f64 - 1.5);
        let a = root.transpose() * &root + DMatrix::identity(6, 6);
        let mut factor = a.clone();
        assert!(factor_in_place(&mut factor));
        let b = DVector::from_fn(6, |i, _| i as f64 - 2.0);
        let mut x = b.clone();
        solve_in_place(&factor, &mut x);
        assert!((&a * &x - &b).amax() < 1e-10);
        let mut singular = DMatrix::zeros(3, 3);
        singular[(0, 0)] = 1.0;
        assert!(!factor_in_place(&mut singular));
    }
}
