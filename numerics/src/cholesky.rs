//! The Cholesky factorisation of the small dense systems of the Chapter 4 step (the input
//! relaxation's and the dense cone solver's), in place on the column-major storage. nalgebra's
//! `Cholesky` does the same arithmetic through a matrix view per column pair, which at 20 x 20
//! costs more than the arithmetic (2.1 us for a factorisation and a solve, measured with a
//! probe); these loops run on plain slices. The input relaxation factors only its free
//! variables' block, in a factor made for all of them.

use nalgebra::DMatrix;

/// A symmetric positive definite matrix of up to its capacity's dimension and, once
/// [`Self::factor`] has run, its Cholesky factor `L` (in its lower triangle) with the inverse
/// of `L`'s diagonal, which the solves multiply by: a division on each step of a triangular
/// solve's dependency chain costs more than the rest of the step at this size.
#[derive(Debug, Clone)]
pub struct Cholesky {
    /// Column-major, `dim x dim`, in the first `dim^2` entries.
    storage: Vec<f64>,
    dim: usize,
    inverse_diagonal: Vec<f64>,
}

impl Cholesky {
    /// A `dim x dim` zero matrix to fill, which [`Self::resize`] may shrink.
    pub fn zeros(dim: usize) -> Self {
        Self {
            storage: vec![0.0; dim * dim],
            dim,
            inverse_diagonal: vec![0.0; dim],
        }
    }

    /// `a` factorised, if it is (numerically) positive definite.
    pub fn of(a: &DMatrix<f64>) -> Option<Self> {
        let mut cholesky = Self::zeros(a.nrows());
        cholesky.matrix_mut().copy_from_slice(a.as_slice());
        cholesky.factor().then_some(cholesky)
    }

    /// Makes the matrix `dim x dim` (at most the capacity it was made with); its entries are
    /// then to be written.
    pub fn resize(&mut self, dim: usize) {
        assert!(dim <= self.inverse_diagonal.len(), "within the capacity");
        self.dim = dim;
    }

    /// The matrix to fill before [`Self::factor`], column-major; only its lower triangle is
    /// read.
    pub fn matrix_mut(&mut self) -> &mut [f64] {
        &mut self.storage[..self.dim * self.dim]
    }

    /// Overwrites the lower triangle with `L`, `a = L L'`; `false` if the matrix is not
    /// (numerically) positive definite. The upper triangle is left as it was.
    pub fn factor(&mut self) -> bool {
        let n = self.dim;
        let storage = &mut self.storage[..n * n];
        for j in 0..n {
            let (done, rest) = storage.split_at_mut(j * n);
            let column_j = &mut rest[j..n];
            subtract_earlier_columns(done, n, j, column_j);
            let pivot = column_j[0];
            if !(pivot > 0.0 && pivot.is_finite()) {
                return false;
            }
            let diagonal = pivot.sqrt();
            let inverse = 1.0 / diagonal;
            column_j[0] = diagonal;
            self.inverse_diagonal[j] = inverse;
            for x in &mut column_j[1..] {
                *x *= inverse;
            }
        }
        true
    }

    /// Solves `L L' x = b` in place (`b` of the matrix's dimension), after [`Self::factor`].
    pub fn solve(&self, x: &mut [f64]) {
        let n = self.dim;
        let l = &self.storage[..n * n];
        for j in 0..n {
            let column = &l[j * n + j + 1..j * n + n];
            x[j] *= self.inverse_diagonal[j];
            let x_j = x[j];
            for (x, l) in x[j + 1..n].iter_mut().zip(column) {
                *x -= x_j * l;
            }
        }
        for j in (0..n).rev() {
            let column = &l[j * n + j + 1..j * n + n];
            let dot = crate::kernels::dot(column, &x[j + 1..n]);
            x[j] = (x[j] - dot) * self.inverse_diagonal[j];
        }
    }
}

/// `column_j -= sum over k < j of L_jk L[j.., k]` (the left-looking update), four columns of
/// `done` at a time so that `column_j` is loaded and stored once per four.
fn subtract_earlier_columns(done: &[f64], n: usize, j: usize, column_j: &mut [f64]) {
    let column = |k: usize| &done[k * n + j..k * n + n];
    let mut k = 0;
    while k + 4 <= j {
        let (c0, c1, c2, c3) = (column(k), column(k + 1), column(k + 2), column(k + 3));
        let (l0, l1, l2, l3) = (c0[0], c1[0], c2[0], c3[0]);
        for ((((x, a0), a1), a2), a3) in column_j.iter_mut().zip(c0).zip(c1).zip(c2).zip(c3) {
            *x -= (l0 * a0 + l1 * a1) + (l2 * a2 + l3 * a3);
        }
        k += 4;
    }
    for k in k..j {
        let column_k = column(k);
        let l_jk = column_k[0];
        for (x, l) in column_j.iter_mut().zip(column_k) {
            *x -= l_jk * l;
        }
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::DVector;

    use super::*;

    #[test]
    fn the_factor_solves_the_system() {
        // Nine columns: the four-column updates and the ones left over.
        let root = DMatrix::from_fn(9, 9, |i, j| ((i * 7 + j * 3) % 5) as f64 - 1.5);
        let a = root.transpose() * &root + DMatrix::identity(9, 9);
        let factor = Cholesky::of(&a).expect("positive definite");
        let b = DVector::from_fn(9, |i, _| i as f64 - 2.0);
        let mut x = b.clone();
        factor.solve(x.as_mut_slice());
        assert!((&a * &x - &b).amax() < 1e-10);
        // The leading 5 x 5 block, in a factor made for 9.
        let mut leading = Cholesky::zeros(9);
        leading.resize(5);
        let block = a.view((0, 0), (5, 5)).clone_owned();
        leading.matrix_mut().copy_from_slice(block.as_slice());
        assert!(leading.factor());
        let mut x = b.rows(0, 5).clone_owned();
        leading.solve(x.as_mut_slice());
        assert!((&block * &x - b.rows(0, 5)).amax() < 1e-10);
        let mut singular = DMatrix::zeros(3, 3);
        singular[(0, 0)] = 1.0;
        assert!(Cholesky::of(&singular).is_none());
    }
}
