//! The platoon's reference: the leader's desired speed `mu_0(t)`, its position and
//! acceleration, which every process of a platoon run knows.

/// The desired speed `mu_0(t)` of the platoon's reference, piecewise linear through
/// `(time_s, speed)` breakpoints (times strictly increasing, the first at 0), held after the
/// last. Thesis (6.26) with the continuous reading of THESIS-NOTES note 9.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedProfile {
    pub breakpoints: Vec<(f64, f64)>,
}

impl SpeedProfile {
    /// `mu_0(t)`.
    pub fn speed(&self, t: f64) -> f64 {
        let points = &self.breakpoints;
        let Some(&(_, first)) = points.first() else {
            return 0.0;
        };
        if t <= points[0].0 {
            return first;
        }
        for pair in points.windows(2) {
            let ((t0, v0), (t1, v1)) = (pair[0], pair[1]);
            if t <= t1 {
                return v0 + (v1 - v0) * (t - t0) / (t1 - t0);
            }
        }
        points.last().map_or(0.0, |p| p.1)
    }

    /// `x_0(t) = int_0^t mu_0`, exact for the piecewise-linear profile.
    pub fn position(&self, t: f64) -> f64 {
        let points = &self.breakpoints;
        let mut x = 0.0;
        for pair in points.windows(2) {
            let ((t0, v0), (t1, _)) = (pair[0], pair[1]);
            if t <= t0 {
                return x;
            }
            let end = t.min(t1);
            x += (v0 + self.speed(end)) * 0.5 * (end - t0);
            if t <= t1 {
                return x;
            }
        }
        let (t_last, v_last) = points.last().copied().unwrap_or((0.0, 0.0));
        x + v_last * (t - t_last).max(0.0)
    }

    /// `d mu_0 / dt` (right derivative at a breakpoint).
    pub fn acceleration(&self, t: f64) -> f64 {
        for pair in self.breakpoints.windows(2) {
            let ((t0, v0), (t1, v1)) = (pair[0], pair[1]);
            if t >= t0 && t < t1 {
                return (v1 - v0) / (t1 - t0);
            }
        }
        0.0
    }

    /// The profile of `[time_s, speed]` breakpoints (validated: times from 0, increasing).
    pub fn of(points: &[[f64; 2]]) -> Self {
        Self {
            breakpoints: points.iter().map(|&[t, v]| (t, v)).collect(),
        }
    }
}

/// The reference (6.26) of Section 6.5 (THESIS-NOTES note 9), for the tests.
#[cfg(test)]
pub(crate) fn thesis_profile() -> SpeedProfile {
    SpeedProfile::of(&[
        [0.0, 1.0],
        [1.6, 1.0],
        [2.0, 1.56],
        [3.9, 1.56],
        [4.4, 0.76],
        [6.0, 0.76],
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profile_follows_note_9() {
        let p = thesis_profile();
        assert!((p.speed(1.8) - (1.0 + 1.4 * 0.2)).abs() < 1e-12);
        assert!((p.speed(4.0) - (1.56 - 1.6 * 0.1)).abs() < 1e-12);
        assert!((p.acceleration(1.7) - 1.4).abs() < 1e-12);
        assert!((p.acceleration(4.0) + 1.6).abs() < 1e-12);
        assert_eq!(p.speed(100.0), 0.76);
        // position is the integral: check against a fine midpoint sum
        let (mut x, h) = (0.0, 1e-4);
        for k in 0..50_000 {
            x += p.speed((k as f64 + 0.5) * h) * h;
        }
        assert!(
            (p.position(5.0) - x).abs() < 1e-6,
            "{} {x}",
            p.position(5.0)
        );
    }
}
