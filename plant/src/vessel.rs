//! One vessel as the plant sees it: true state, model, and the input sequence to apply.

use models::vectors::refill;
use models::{ModelDisturbance, PeriodInput};
use msgs::agent_to_plant::AncillaryPlan;
use msgs::plant_to_coordinator::{InputSource, SubstepSummary};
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
    /// Robust MPC: the ancillary plan for the interval of the tick it came with.
    ancillary: Option<AncillaryPlan>,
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
            ancillary: None,
        }
    }

    /// Replaces the input sequence with one the agent just sent.
    pub fn accept_sequence(&mut self, inputs: &[Vec<f64>]) {
        self.accept_sequence_at(inputs, 0);
    }

    /// Replaces the input sequence, the next input being `inputs[index]` (real time: the
    /// answer arrived `index` ticks after its measurement; beyond the end the input is zero).
    pub fn accept_sequence_at(&mut self, inputs: &[Vec<f64>], index: usize) {
        // Into the last sequence's vectors: a new vector per input per answer was about 40 %
        // of the plant's allocations in a 100-agent fleet (HISTORY.md 3.11).
        refill(&mut self.sequence, inputs.iter().map(Vec::as_slice));
        self.next_in_sequence = index;
        self.ancillary = None;
    }

    /// Keeps the ancillary plan that came with this tick's sequence.
    pub fn accept_ancillary(&mut self, plan: Option<AncillaryPlan>) {
        self.ancillary = plan;
    }

    /// Moves the vessel over `[time_s, time_s + dt)` with `input`; returns the disturbance to
    /// log and, when the model evaluated an ancillary law, what it applied. The model moves
    /// itself ([`models::VesselModel::advance`]): with a fresh plan, the ancillary law around
    /// `input` (the plan is used once); with a disturbance of its own (one that depends on the
    /// state) evaluated inside its integrator, or a function of time it may evaluate at its
    /// stages, or one sampled at the tick's start and held.
    pub fn advance(
        &mut self,
        input: &DVector<f64>,
        (time_s, dt): (f64, f64),
        fresh: bool,
    ) -> (DVector<f64>, Option<SubstepSummary>) {
        let plan = self.ancillary.take().filter(|_| fresh);
        let input = match &plan {
            Some(plan) => PeriodInput::Ancillary { u_bar: input, plan },
            None => PeriodInput::Held(input),
        };
        let period = (time_s, dt);
        let (advanced, held) = match self.disturbance.own() {
            Some(name) => {
                let own = ModelDisturbance::Own(name);
                let held = DVector::zeros(self.disturbance.dim());
                (self.dynamics.advance(&self.state, input, own, period), held)
            }
            None => {
                let held = self.disturbance.sample(time_s);
                let signal = &self.disturbance;
                let at = |t: f64| signal.at_time(t).unwrap_or_else(|| held.clone());
                let w = if signal.is_function_of_time() {
                    ModelDisturbance::OfTime {
                        sample: &held,
                        at: &at,
                    }
                } else {
                    ModelDisturbance::Held(&held)
                };
                let advanced = self.dynamics.advance(&self.state, input, w, period);
                (advanced, held)
            }
        };
        self.state = advanced.next;
        (advanced.disturbance.unwrap_or(held), advanced.substeps)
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

    pub fn input_dim(&self) -> usize {
        self.input_dim
    }

    /// Whether an ancillary plan matches this vessel: a model that takes ancillary laws,
    /// `n`-long states, an `m x n` gain.
    pub fn fits(&self, plan: &AncillaryPlan) -> bool {
        let n = self.state.len();
        self.dynamics.takes_ancillary_laws()
            && plan.nominal_states.iter().all(|s| s.len() == n)
            && plan.gain.len() == self.input_dim
            && plan.gain.iter().all(|row| row.len() == n)
    }

    /// A summary as large as this vessel's can be (to size the log publisher).
    pub fn largest_substep_summary(&self) -> Option<SubstepSummary> {
        let n = self.state.len();
        self.dynamics
            .takes_ancillary_laws()
            .then(|| SubstepSummary {
                nominal_start: vec![0.0; n],
                nominal_end: vec![0.0; n],
                max_abs_input: 0.0,
                max_abs_feedback: 0.0,
                mean_input: vec![0.0; self.input_dim],
                max_abs_deviation: vec![0.0; n],
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::coordinator_to_all::DisturbanceSetup;
    use nalgebra::DMatrix;

    pub(super) fn linear_dynamics(a: DMatrix<f64>, b: DMatrix<f64>) -> Dynamics {
        std::sync::Arc::new(linear::Linear::new(a, b, None))
    }

    fn vessel() -> Vessel {
        let dynamics = linear_dynamics(DMatrix::identity(1, 1), DMatrix::identity(1, 1));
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

    /// Each sequence refills the last one's vectors: what is left of a longer one, or a
    /// vector of another length, must not show through.
    #[test]
    fn a_new_sequence_replaces_the_last_whatever_their_lengths() {
        let mut v = vessel();
        let inputs = |v: &mut Vessel| {
            let mut taken = Vec::new();
            while let (input, InputSource::Fresh | InputSource::Held) =
                v.take_input(taken.is_empty())
            {
                taken.push(input.as_slice().to_vec());
            }
            taken
        };
        for sequence in [
            vec![vec![1.0], vec![2.0], vec![3.0]],
            vec![vec![4.0]],
            vec![vec![5.0, 6.0], vec![7.0]],
            vec![vec![8.0], vec![9.0], vec![10.0], vec![11.0]],
        ] {
            v.accept_sequence(&sequence);
            assert_eq!(inputs(&mut v), sequence);
        }
    }
}

#[cfg(test)]
mod plan_tests {
    use super::*;
    use models::{Advanced, Quantity, VesselModel};
    use msgs::coordinator_to_all::DisturbanceSetup;
    use nalgebra::DMatrix;

    /// A unit mass pushed by its input, `x' = v`, `v' = u`, that takes ancillary laws.
    #[derive(Debug)]
    struct Cart;

    static STATES: [Quantity; 2] = [Quantity::new("x", "m"), Quantity::new("v", "m/s")];
    static INPUTS: [Quantity; 1] = [Quantity::new("u", "N")];

    impl VesselModel for Cart {
        fn states(&self) -> &[Quantity] {
            &STATES
        }
        fn inputs(&self) -> &[Quantity] {
            &INPUTS
        }
        fn step(
            &self,
            x: &DVector<f64>,
            _: &DVector<f64>,
            _: &DVector<f64>,
            _: f64,
        ) -> DVector<f64> {
            x.clone()
        }
        fn advance(
            &self,
            x: &DVector<f64>,
            input: PeriodInput<'_>,
            _: ModelDisturbance<'_>,
            period: (f64, f64),
        ) -> Advanced {
            let f = |_: f64, x: &[f64], u: &[f64]| vec![x[1], u[0]];
            let (next, substeps) =
                models::ancillary::rk4_with_input(&f, input, x.as_slice(), period, 10);
            Advanced {
                next: DVector::from_vec(next),
                disturbance: None,
                substeps,
            }
        }
        fn takes_ancillary_laws(&self) -> bool {
            true
        }
    }

    fn cart_vessel() -> Vessel {
        let disturbance = Disturbance::new(DisturbanceSetup::None, 0, 1, 2);
        let id = VesselId::new(1).expect("valid");
        let state = DVector::from_vec(vec![0.0, 1.0]);
        Vessel::new(id, state, std::sync::Arc::new(Cart), disturbance, 1)
    }

    fn plan() -> AncillaryPlan {
        AncillaryPlan {
            nominal_states: vec![vec![0.0, 1.0], vec![0.1, 1.0]],
            gain: vec![vec![13.0, 23.0]],
        }
    }

    #[test]
    fn plans_must_fit_the_vessel() {
        let v = cart_vessel();
        let good = plan();
        assert!(v.fits(&good));
        let mut wide = good.clone();
        wide.nominal_states = vec![vec![0.0, 1.0, 0.0], vec![0.1, 1.0, 0.0]];
        wide.gain = vec![vec![1.0, 2.0, 3.0]];
        assert!(!v.fits(&wide));
        let mut two_inputs = good.clone();
        two_inputs.gain.push(vec![0.0, 0.0]);
        assert!(!v.fits(&two_inputs));
        // A model that takes no ancillary laws gets no plan at all.
        let linear = Vessel::new(
            v.id,
            DVector::zeros(2),
            super::tests::linear_dynamics(DMatrix::identity(2, 2), DMatrix::zeros(2, 1)),
            Disturbance::new(DisturbanceSetup::None, 0, 1, 2),
            1,
        );
        assert!(!linear.fits(&good));
    }

    #[test]
    fn a_plan_is_used_once_and_only_for_its_own_tick() {
        let mut v = cart_vessel();
        v.accept_sequence(&[vec![0.0], vec![0.0]]);
        v.accept_ancillary(Some(plan()));
        let (u, source) = v.take_input(true);
        let (_, summary) = v.advance(&u, (0.0, 0.1), source == InputSource::Fresh);
        assert!(summary.is_some(), "the fresh tick uses the plan");
        let (u, source) = v.take_input(false);
        assert_eq!(source, InputSource::Held);
        let (_, summary) = v.advance(&u, (0.1, 0.1), false);
        assert!(summary.is_none(), "a held input gets no stale feedback");
    }
}
