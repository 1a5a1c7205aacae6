//! Disturbance signals, each vessel with its own seeded stream so that runs are reproducible
//! and one vessel's draws never depend on another's.

use msgs::coordinator_to_all::DisturbanceSetup;
use nalgebra::DVector;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[derive(Debug, Clone)]
pub struct Disturbance {
    setup: DisturbanceSetup,
    rng: ChaCha8Rng,
    dim: usize,
}

impl Disturbance {
    /// `stream` separates vessels: the vessel id.
    pub fn new(setup: DisturbanceSetup, seed: u64, stream: u64, dim: usize) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Self { setup, rng, dim }
    }

    /// Length of every sample.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The signal at any time `t`, for the kinds that are a function of time (none and sine);
    /// `None` for the random kind, which is drawn once per tick and held.
    pub fn at_time(&self, t: f64) -> Option<DVector<f64>> {
        match &self.setup {
            // A model's own disturbance depends on the state: its integrator evaluates it.
            DisturbanceSetup::Uniform { .. } | DisturbanceSetup::Model { .. } => None,
            DisturbanceSetup::None => Some(DVector::zeros(self.dim)),
            DisturbanceSetup::Sine {
                amplitude,
                angular_frequency,
                phase,
            } => Some(sine(amplitude, angular_frequency, phase, t)),
        }
    }

    /// Whether the signal is a function of time that a model may evaluate at any instant of a
    /// tick (a sine), rather than one draw held over the tick.
    pub fn is_function_of_time(&self) -> bool {
        matches!(self.setup, DisturbanceSetup::Sine { .. })
    }

    /// The name of the model's own disturbance, when this is one (see `Vessel::advance`).
    pub fn own(&self) -> Option<&str> {
        match &self.setup {
            DisturbanceSetup::Model { name } => Some(name.as_str()),
            _ => None,
        }
    }

    /// The disturbance over the tick starting at `time_s`.
    pub fn sample(&mut self, time_s: f64) -> DVector<f64> {
        match &self.setup {
            // A model's own disturbance depends on the state; `Vessel::advance` evaluates it.
            DisturbanceSetup::None | DisturbanceSetup::Model { .. } => DVector::zeros(self.dim),
            DisturbanceSetup::Sine {
                amplitude,
                angular_frequency,
                phase,
            } => sine(amplitude, angular_frequency, phase, time_s),
            DisturbanceSetup::Uniform { bound } => {
                let rng = &mut self.rng;
                DVector::from_iterator(
                    self.dim,
                    bound.iter().map(|&b| {
                        if b > 0.0 {
                            rng.random_range(-b..=b)
                        } else {
                            0.0
                        }
                    }),
                )
            }
        }
    }
}

/// `w_r(t) = amplitude_r sin(angular_frequency_r t + phase_r)`.
fn sine(amplitude: &[f64], angular_frequency: &[f64], phase: &[f64], t: f64) -> DVector<f64> {
    DVector::from_iterator(
        amplitude.len(),
        (0..amplitude.len()).map(|i| amplitude[i] * (angular_frequency[i] * t + phase[i]).sin()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shifted_sine_gives_the_chapter_3_signals() {
        // Section 3.5 (THESIS-NOTES 1): w = 0.15 cos(t/(3 pi)), v = 0.1 sin(t/(4 pi)), d = [w, v].
        let pi = std::f64::consts::PI;
        let setup = DisturbanceSetup::Sine {
            amplitude: vec![0.15, 0.1],
            angular_frequency: vec![1.0 / (3.0 * pi), 1.0 / (4.0 * pi)],
            phase: vec![pi / 2.0, 0.0],
        };
        let mut d = Disturbance::new(setup, 1, 1, 2);
        for t in [0.0, 0.3, 4.5, 14.7] {
            let sample = d.sample(t);
            assert!((sample[0] - 0.15 * (t / (3.0 * pi)).cos()).abs() < 1e-15);
            assert!((sample[1] - 0.1 * (t / (4.0 * pi)).sin()).abs() < 1e-15);
        }
    }

    #[test]
    fn uniform_is_reproducible_and_bounded() {
        let setup = DisturbanceSetup::Uniform {
            bound: vec![0.1, 0.0],
        };
        let mut first = Disturbance::new(setup.clone(), 5, 1, 2);
        let mut again = Disturbance::new(setup.clone(), 5, 1, 2);
        let mut other_vessel = Disturbance::new(setup, 5, 2, 2);
        let a: Vec<_> = (0..20).map(|k| first.sample(f64::from(k))).collect();
        let b: Vec<_> = (0..20).map(|k| again.sample(f64::from(k))).collect();
        let c: Vec<_> = (0..20).map(|k| other_vessel.sample(f64::from(k))).collect();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert!(a.iter().all(|w| w[0].abs() <= 0.1 && w[1] == 0.0));
    }
}
