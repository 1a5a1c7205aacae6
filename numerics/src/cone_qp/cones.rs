//! The cone algebra of [`super::ConeQp`]: the nonnegative orthant and second-order cones
//! `{(t, v) : ||v|| <= t}`, each cone a contiguous block of a vector. Jordan products, their
//! inverses, the Nesterov-Todd scaling and the longest step that stays in the cone, on slices
//! and without allocation.
//!
//! Formulas from L. Vandenberghe, *The CVXOPT linear and quadratic cone program solvers*
//! (2010), sections 2-4. For a second-order cone the scaling is `W = beta W_bar` with
//! `W_bar = [w0, w1'; w1, I + w1 w1' / (1 + w0)]`, `w' J w = 1`, `J = diag(1, -1, ..., -1)`;
//! then `W_bar^-1 = J W_bar J` and `W_bar^2 = 2 w w' - J`, which is what lets the reduced
//! system be formed from one vector per cone.

use crate::kernels::dot;

/// One block of the cone `K`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cone {
    /// `dim` nonnegative entries.
    Nonnegative { dim: usize },
    /// One second-order cone of dimension `dim` (at least 2).
    SecondOrder { dim: usize },
}

impl Cone {
    pub fn dim(self) -> usize {
        match self {
            Cone::Nonnegative { dim } | Cone::SecondOrder { dim } => dim,
        }
    }

    /// The cone's degree: its share of the barrier parameter `nu`.
    pub fn degree(self) -> usize {
        match self {
            Cone::Nonnegative { dim } => dim,
            Cone::SecondOrder { .. } => 1,
        }
    }
}

/// `x0^2 - ||x1||^2` of a second-order block; positive in the interior.
#[inline]
pub fn soc_determinant(x: &[f64]) -> f64 {
    let tail: f64 = x[1..].iter().map(|v| v * v).sum();
    (x[0] - tail.sqrt()) * (x[0] + tail.sqrt())
}

/// Whether `x` lies strictly inside the cone.
#[cfg(test)]
#[inline]
pub fn is_interior(cone: Cone, x: &[f64]) -> bool {
    match cone {
        Cone::Nonnegative { .. } => x.iter().all(|v| *v > 0.0),
        Cone::SecondOrder { .. } => x[0] > 0.0 && soc_determinant(x) > 0.0,
    }
}

/// How far `x` must be moved along the cone's identity `e` to reach its boundary: the
/// smallest `a` with `x + a e` in the cone (negative when `x` is inside).
#[inline]
pub fn distance_outside(cone: Cone, x: &[f64]) -> f64 {
    match cone {
        Cone::Nonnegative { .. } => x.iter().fold(f64::NEG_INFINITY, |m, v| m.max(-v)),
        Cone::SecondOrder { .. } => norm(&x[1..]) - x[0],
    }
}

/// Adds `a e` to `x`.
#[inline]
pub fn add_identity(cone: Cone, x: &mut [f64], a: f64) {
    match cone {
        Cone::Nonnegative { .. } => x.iter_mut().for_each(|v| *v += a),
        Cone::SecondOrder { .. } => x[0] += a,
    }
}

/// The Jordan product `out = u o v`.
#[inline]
pub fn product(cone: Cone, u: &[f64], v: &[f64], out: &mut [f64]) {
    match cone {
        Cone::Nonnegative { .. } => {
            for ((o, a), b) in out.iter_mut().zip(u).zip(v) {
                *o = a * b;
            }
        }
        Cone::SecondOrder { .. } => {
            out[0] = dot(u, v);
            for i in 1..u.len() {
                out[i] = u[0] * v[i] + v[0] * u[i];
            }
        }
    }
}

/// `out = lambda \ r`, the `x` with `lambda o x = r` (`lambda` interior).
#[inline]
pub fn divide(cone: Cone, lambda: &[f64], r: &[f64], out: &mut [f64]) {
    match cone {
        Cone::Nonnegative { .. } => {
            for ((o, l), v) in out.iter_mut().zip(lambda).zip(r) {
                *o = v / l;
            }
        }
        Cone::SecondOrder { .. } => {
            let tail_dot = dot(&lambda[1..], &r[1..]);
            let x0 = (lambda[0] * r[0] - tail_dot) / soc_determinant(lambda);
            out[0] = x0;
            for i in 1..lambda.len() {
                out[i] = (r[i] - x0 * lambda[i]) / lambda[0];
            }
        }
    }
}

/// The Nesterov-Todd scaling of the pair `s, z` (both interior) into `w` (nonnegative:
/// `w_i = sqrt(s_i / z_i)`; second order: the unit vector `w_bar`), returning `beta` (1 for a
/// nonnegative block). `None` if either left the interior.
#[inline]
pub fn nt_scaling(cone: Cone, s: &[f64], z: &[f64], w: &mut [f64]) -> Option<f64> {
    match cone {
        Cone::Nonnegative { .. } => {
            for ((w, s), z) in w.iter_mut().zip(s).zip(z) {
                if *s <= 0.0 || *z <= 0.0 {
                    return None;
                }
                *w = (s / z).sqrt();
            }
            Some(1.0)
        }
        Cone::SecondOrder { .. } => {
            let (s_det, z_det) = (soc_determinant(s), soc_determinant(z));
            if s[0] <= 0.0 || z[0] <= 0.0 || s_det <= 0.0 || z_det <= 0.0 {
                return None;
            }
            let (s_norm, z_norm) = (s_det.sqrt(), z_det.sqrt());
            // gamma = sqrt((1 + s_bar' z_bar) / 2), s_bar = s / s_norm, z_bar = z / z_norm.
            let gamma = ((1.0 + dot(s, z) / (s_norm * z_norm)) / 2.0).sqrt();
            // w_bar = (s_bar + J z_bar) / (2 gamma).
            w[0] = (s[0] / s_norm + z[0] / z_norm) / (2.0 * gamma);
            for i in 1..s.len() {
                w[i] = (s[i] / s_norm - z[i] / z_norm) / (2.0 * gamma);
            }
            Some((s_norm / z_norm).sqrt())
        }
    }
}

/// `out = W v` for the scaling `(w, beta)` of [`nt_scaling`].
#[inline]
pub fn apply_scaling(cone: Cone, w: &[f64], beta: f64, v: &[f64], out: &mut [f64]) {
    match cone {
        Cone::Nonnegative { .. } => {
            for ((o, w), v) in out.iter_mut().zip(w).zip(v) {
                *o = w * v;
            }
        }
        Cone::SecondOrder { .. } => apply_soc(w, beta, v, out, 1.0),
    }
}

/// `out = W^-1 v` for the scaling `(w, beta)` of [`nt_scaling`].
#[inline]
pub fn apply_inverse_scaling(cone: Cone, w: &[f64], beta: f64, v: &[f64], out: &mut [f64]) {
    match cone {
        Cone::Nonnegative { .. } => {
            for ((o, w), v) in out.iter_mut().zip(w).zip(v) {
                *o = v / w;
            }
        }
        // W^-1 = J W_bar J / beta: W_bar with the sign of w1 flipped.
        Cone::SecondOrder { .. } => apply_soc(w, 1.0 / beta, v, out, -1.0),
    }
}

/// `out = scale W_bar(w0, sign w1) v`.
#[inline]
fn apply_soc(w: &[f64], scale: f64, v: &[f64], out: &mut [f64], sign: f64) {
    let tail_dot = sign * dot(&w[1..], &v[1..]);
    out[0] = scale * (w[0] * v[0] + tail_dot);
    let along = sign * (v[0] + tail_dot / (1.0 + w[0]));
    for i in 1..w.len() {
        out[i] = scale * (v[i] + along * w[i]);
    }
}

/// The largest `a` (up to `limit`) with `x + a d` in the cone, for `x` interior.
#[inline]
pub fn step_length(cone: Cone, x: &[f64], d: &[f64], limit: f64) -> f64 {
    match cone {
        Cone::Nonnegative { .. } => {
            x.iter().zip(d).fold(
                limit,
                |step, (x, d)| {
                    if *d < 0.0 {
                        step.min(-x / d)
                    } else {
                        step
                    }
                },
            )
        }
        Cone::SecondOrder { .. } => limit.min(soc_step_length(x, d)),
    }
}

/// The smallest positive root of `(x0 + a d0)^2 - ||x1 + a d1||^2`, or infinity: the
/// quadratic is positive at `a = 0` (x interior), and `x0 + a d0` cannot change sign before
/// it vanishes.
#[inline]
fn soc_step_length(x: &[f64], d: &[f64]) -> f64 {
    let quadratic = soc_determinant(d);
    let linear = 2.0 * (x[0] * d[0] - dot(&x[1..], &d[1..]));
    let constant = soc_determinant(x);
    if quadratic == 0.0 {
        return if linear < 0.0 {
            -constant / linear
        } else {
            f64::INFINITY
        };
    }
    let discriminant = linear * linear - 4.0 * quadratic * constant;
    if discriminant < 0.0 || (quadratic > 0.0 && linear >= 0.0) {
        return f64::INFINITY;
    }
    // The two roots without cancellation: q = -(b + sign(b) sqrt(D)) / 2, roots q / a, c / q.
    let q = -0.5 * (linear + linear.signum() * discriminant.sqrt());
    let roots = [q / quadratic, constant / q];
    roots
        .into_iter()
        .filter(|r| *r > 0.0)
        .fold(f64::INFINITY, f64::min)
}

fn norm(v: &[f64]) -> f64 {
    dot(v, v).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    const SOC: Cone = Cone::SecondOrder { dim: 4 };

    #[test]
    fn the_scaling_maps_z_and_s_to_the_same_point() {
        let s = [2.0, 0.3, -0.5, 1.1];
        let z = [1.5, -0.9, 0.2, 0.4];
        let mut w = [0.0; 4];
        let beta = nt_scaling(SOC, &s, &z, &mut w).expect("both interior");
        assert!((soc_determinant(&w) - 1.0).abs() < 1e-12, "w'Jw = 1");
        let (mut wz, mut winv_s) = ([0.0; 4], [0.0; 4]);
        apply_scaling(SOC, &w, beta, &z, &mut wz);
        apply_inverse_scaling(SOC, &w, beta, &s, &mut winv_s);
        for (a, b) in wz.iter().zip(&winv_s) {
            assert!((a - b).abs() < 1e-12, "W z = {wz:?}, W^-1 s = {winv_s:?}");
        }
        // W^-1 undoes W.
        let mut back = [0.0; 4];
        apply_inverse_scaling(SOC, &w, beta, &wz, &mut back);
        for (a, b) in back.iter().zip(&z) {
            assert!((a - b).abs() < 1e-12);
        }
    }

    #[test]
    fn divide_inverts_the_jordan_product() {
        let lambda = [1.7, 0.2, -0.6, 0.9];
        let r = [0.4, -1.0, 2.0, 0.3];
        let (mut x, mut back) = ([0.0; 4], [0.0; 4]);
        divide(SOC, &lambda, &r, &mut x);
        product(SOC, &lambda, &x, &mut back);
        for (a, b) in back.iter().zip(&r) {
            assert!((a - b).abs() < 1e-12, "{back:?} vs {r:?}");
        }
    }

    #[test]
    fn the_step_length_ends_on_the_boundary() {
        let x = [2.0, 0.3, -0.5, 1.1];
        let d = [-1.0, 0.8, 0.1, 0.2];
        let step = step_length(SOC, &x, &d, f64::INFINITY);
        let at: Vec<f64> = x.iter().zip(&d).map(|(x, d)| x + step * d).collect();
        assert!(soc_determinant(&at).abs() < 1e-10 && at[0] > 0.0, "{at:?}");
        let inside: Vec<f64> = x.iter().zip(&d).map(|(x, d)| x + 0.99 * step * d).collect();
        assert!(is_interior(SOC, &inside));
        // A direction into the cone has no limit.
        assert!(step_length(SOC, &x, &[1.0, 0.0, 0.0, 0.0], f64::INFINITY).is_infinite());
    }
}
