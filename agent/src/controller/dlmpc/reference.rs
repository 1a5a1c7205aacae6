//! The virtual leader (5.30) and its augmentation (Section 5.2.2), computed from time: every
//! AUV knows it (node 0 is in every `N_i`), so no message carries it.

use msgs::auv::Vec3;
use msgs::dlmpc::SineReference;

/// The desired trajectory of one AUV at one instant: `eta_ir = eta_r + (d_ir, 0)` and its
/// derivatives, and the reference velocity `nu_r = (u_r, v_r = 0, r_r)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefPoint {
    pub eta: Vec3,
    pub eta_dot: Vec3,
    pub eta_ddot: Vec3,
    pub nu: Vec3,
}

/// `x_r = speed t`, `y_r = amplitude sin(omega t + phase)`; with `speed > 0` the path never
/// stops, so `psi_r = atan2(y_r', x_r')` and `r_r` are smooth (Assumption 5.2).
pub fn reference_at(reference: &SineReference, t: f64, offset: [f64; 2]) -> RefPoint {
    let SineReference {
        speed,
        amplitude,
        omega,
        phase,
    } = *reference;
    let angle = omega * t + phase;
    let (sin, cos) = angle.sin_cos();
    let (x, y) = (speed * t, amplitude * sin);
    let (xd, yd) = (speed, amplitude * omega * cos);
    let (xdd, ydd) = (0.0, -amplitude * omega * omega * sin);
    let (xddd, yddd) = (0.0, -amplitude * omega.powi(3) * cos);
    let speed_sq = xd * xd + yd * yd;
    let turn = xd * ydd - yd * xdd;
    let r = turn / speed_sq;
    let turn_dot = xd * yddd - yd * xddd;
    let speed_sq_dot = 2.0 * (xd * xdd + yd * ydd);
    let r_dot = (turn_dot * speed_sq - turn * speed_sq_dot) / (speed_sq * speed_sq);
    RefPoint {
        eta: [x + offset[0], y + offset[1], yd.atan2(xd)],
        eta_dot: [xd, yd, r],
        eta_ddot: [xdd, ydd, r_dot],
        nu: [speed_sq.sqrt(), 0.0, r],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const THESIS: SineReference = SineReference {
        speed: 0.5,
        amplitude: 1.0,
        omega: 0.5,
        phase: std::f64::consts::FRAC_PI_2,
    };

    #[test]
    fn derivatives_match_finite_differences() {
        let h = 1e-5;
        for t in [0.0, 1.3, 4.0, 11.7] {
            let (a, b, c) = (
                reference_at(&THESIS, t - h, [0.0, 1.0]),
                reference_at(&THESIS, t, [0.0, 1.0]),
                reference_at(&THESIS, t + h, [0.0, 1.0]),
            );
            for i in 0..3 {
                let d = (c.eta[i] - a.eta[i]) / (2.0 * h);
                assert!((d - b.eta_dot[i]).abs() < 1e-6, "t={t} i={i}");
                let dd = (c.eta_dot[i] - a.eta_dot[i]) / (2.0 * h);
                assert!((dd - b.eta_ddot[i]).abs() < 1e-6, "t={t} i={i}");
            }
        }
        let start = reference_at(&THESIS, 0.0, [-1.0, 0.0]);
        assert!((start.eta[0] + 1.0).abs() < 1e-12 && (start.eta[1] - 1.0).abs() < 1e-12);
        assert!(start.eta[2].abs() < 1e-12);
        assert_eq!(start.nu[0], 0.5);
    }
}
