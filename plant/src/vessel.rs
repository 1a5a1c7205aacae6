//! One vessel as the plant sees it: true state, model, and the input sequence to apply.

use msgs::plant_to_coordinator::InputSource;
use msgs::VesselId;
use nalgebra::DVector;

use crate::disturbance::Disturbance;
use crate::dynamics::Dynamics;

#[derive(Debug)]
pub struct Vessel {
    pub id: VesselId,
    pub state: DVector<f64>,
    pub dynamics: Dynamics,
    pub disturbance: Disturbance,
    input_dim: usize,
    /// The agent's last sequence and the index of the next input to apply from it.
    sequence: Vec<DVector<f64>>,
    next_in_sequence: usize,
}

impl Vessel {
    pub fn new(
        id: VesselId,
        state: DVector<f64>,
        dynamics: Dynamics,
        disturbance: Disturbance,
        input_dim: usize,
    ) -> Self {
        Self {
            id,
            state,
            dynamics,
            disturbance,
            input_dim,
            sequence: Vec::new(),
            next_in_sequence: 0,
        }
    }

    /// Replaces the input sequence with one the agent just sent.
    pub fn accept_sequence(&mut self, inputs: &[Vec<f64>]) {
        self.sequence = inputs
            .iter()
            .map(|u| DVector::from_column_slice(u))
            .collect();
        self.next_in_sequence = 0;
    }

    /// The input for this tick: the next element of the last sequence (fresh if the sequence
    /// arrived for this tick), else zero. Advances the sequence.
    pub fn take_input(&mut self, fresh: bool) -> (DVector<f64>, InputSource) {
        match self.sequence.get(self.next_in_sequence) {
            Some(u) => {
                let source = if fresh && self.next_in_sequence == 0 {
                    InputSource::Fresh
                } else {
                    InputSource::Held
                };
                self.next_in_sequence += 1;
                (u.clone(), source)
            }
            None => (DVector::zeros(self.input_dim), InputSource::Zero),
        }
    }

    /// Steps the vessel over one tick with `input` held; returns the next state and the
    /// disturbance to log. The ocean current (5.31) depends on the state, so it is evaluated
    /// inside the integrator, not sampled once per tick.
    pub fn advance(
        &mut self,
        input: &DVector<f64>,
        time_s: f64,
        dt: f64,
    ) -> (DVector<f64>, DVector<f64>) {
        if let Dynamics::Auv3Dof { params, substeps } = &self.dynamics {
            let with_current = self.disturbance.is_ocean_current();
            return crate::models::auv::step(
                params,
                *substeps,
                &self.state,
                input,
                time_s,
                dt,
                with_current,
            );
        }
        let disturbance = self.disturbance.sample(time_s);
        let next = self.dynamics.step(&self.state, input, &disturbance, dt);
        (next, disturbance)
    }

    pub fn input_dim(&self) -> usize {
        self.input_dim
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::coordinator_to_all::DisturbanceSetup;
    use nalgebra::DMatrix;

    fn vessel() -> Vessel {
        let dynamics = Dynamics::LinearDiscrete {
            a: DMatrix::identity(1, 1),
            b: DMatrix::identity(1, 1),
        };
        let disturbance = Disturbance::new(DisturbanceSetup::None, 0, 1, 1);
        Vessel::new(
            VesselId::new(1).expect("valid"),
            DVector::zeros(1),
            dynamics,
            disturbance,
            1,
        )
    }

    #[test]
    fn holds_the_sequence_then_falls_back_to_zero() {
        let mut v = vessel();
        assert_eq!(v.take_input(false).1, InputSource::Zero);
        v.accept_sequence(&[vec![1.0], vec![2.0]]);
        assert_eq!(
            v.take_input(true),
            (DVector::from_element(1, 1.0), InputSource::Fresh)
        );
        assert_eq!(
            v.take_input(false),
            (DVector::from_element(1, 2.0), InputSource::Held)
        );
        assert_eq!(v.take_input(false).1, InputSource::Zero);
    }
}
