//! Slice loops for the dense solvers' vector work (the cone QP's and the Cholesky solves). At
//! the sizes of the Chapter 4 program (20 and 100 entries) nalgebra's generic element-wise
//! operations and column dot products cost several times their arithmetic (a probe had `amax` and `copy_from` at half of the residuals' time);
//! these are written so that the compiler vectorises them.

/// `a' b`, with four partial sums so that the additions need not wait for each other.
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let (chunks_a, chunks_b) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = chunks_a
        .remainder()
        .iter()
        .zip(chunks_b.remainder())
        .map(|(x, y)| x * y)
        .sum();
    let mut sums = [0.0; 4];
    for (x, y) in chunks_a.zip(chunks_b) {
        for i in 0..4 {
            sums[i] += x[i] * y[i];
        }
    }
    (sums[0] + sums[1]) + (sums[2] + sums[3]) + tail
}

/// `y += alpha x`.
#[inline]
pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (y, x) in y.iter_mut().zip(x) {
        *y += alpha * x;
    }
}

/// The largest absolute entry (0 for an empty slice; NaN propagates as a failed comparison
/// would, by making every tolerance test false).
#[inline]
pub fn amax(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m: f64, v| {
        let a = v.abs();
        if a > m || a.is_nan() {
            a
        } else {
            m
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernels_agree_with_plain_loops() {
        let a: Vec<f64> = (0..11).map(|i| f64::from(i) - 4.5).collect();
        let b: Vec<f64> = (0..11).map(|i| 0.5 * f64::from(i * i) - 3.0).collect();
        let plain: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
        assert!((dot(&a, &b) - plain).abs() < 1e-12);
        let mut y = b.clone();
        axpy(2.0, &a, &mut y);
        assert!(y
            .iter()
            .zip(&a)
            .zip(&b)
            .all(|((y, a), b)| *y == b + 2.0 * a));
        assert_eq!(amax(&a), 5.5);
        assert!(amax(&[1.0, f64::NAN, 0.5]).is_nan());
    }
}
