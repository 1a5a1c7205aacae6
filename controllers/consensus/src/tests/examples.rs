//! Parameters of thesis Section 4.6, Examples 1 and 2 (printed values, `+` sign of note 5).

use nalgebra::{DMatrix, DVector};

use super::super::{BaselineParams, ConsensusParams, RobustConsensusParams};

/// One of the thesis examples: model, fleet and controller parameters.
#[derive(Debug, Clone)]
pub(crate) struct Example {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub gain_k: DMatrix<f64>,
    /// Gain of the bounded protocol [169] (`K'`).
    pub bounded_gain: DMatrix<f64>,
    pub horizon: usize,
    pub eta: f64,
    pub epsilon_squared: f64,
    pub cost_weight_p: DMatrix<f64>,
    pub terminal_weight_s: DMatrix<f64>,
    pub u_max: f64,
    pub tau_max: u64,
    pub initial_states: Vec<DVector<f64>>,
    /// 0-based neighbour lists; every edge weight is `weight`.
    pub neighbours: Vec<Vec<usize>>,
    pub weight: f64,
}

impl Example {
    pub fn fleet_size(&self) -> usize {
        self.initial_states.len()
    }

    /// Robust DMPC parameters with the broadcast extended by `extension` states.
    pub fn robust(&self, extension: usize) -> ConsensusParams {
        ConsensusParams::RobustConsensus(RobustConsensusParams {
            a: self.a.clone(),
            b: self.b.clone(),
            gain_k: self.gain_k.clone(),
            horizon: self.horizon,
            eta: self.eta,
            epsilon_squared: self.epsilon_squared,
            terminal_weight_s: self.terminal_weight_s.clone(),
            cost_weight_p: self.cost_weight_p.clone(),
            u_max: self.u_max,
            fleet_size: self.fleet_size(),
            broadcast_extension: extension,
        })
    }

    pub fn predesigned(&self) -> ConsensusParams {
        ConsensusParams::Predesigned(self.baseline(&self.gain_k))
    }

    pub fn bounded(&self) -> ConsensusParams {
        ConsensusParams::Bounded(self.baseline(&self.bounded_gain))
    }

    fn baseline(&self, gain: &DMatrix<f64>) -> BaselineParams {
        BaselineParams {
            a: self.a.clone(),
            b: self.b.clone(),
            gain_k: gain.clone(),
            u_max: self.u_max,
        }
    }
}

fn vectors(rows: &[&[f64]]) -> Vec<DVector<f64>> {
    rows.iter().map(|r| DVector::from_row_slice(r)).collect()
}

/// Example 1: five semi-stable agents (model of [68]), ring 1-2-3-5-4-1.
pub(crate) fn example_1() -> Example {
    #[rustfmt::skip]
    let a = DMatrix::from_row_slice(5, 5, &[
        0.8, 0.1, 0.1, 0.0, 0.0,
        0.0, 0.9, 0.0, 0.1, 0.0,
        0.1, 0.1, 0.6, 0.1, 0.1,
        0.0, 0.1, 0.1, 0.8, 0.0,
        0.1, 0.1, 0.0, 0.0, 0.8,
    ]);
    #[rustfmt::skip]
    let b = DMatrix::from_row_slice(5, 2, &[
        -0.1, 0.1,
        0.1, -0.2,
        0.0, -0.3,
        0.08, 0.1,
        0.2, 0.08,
    ]);
    #[rustfmt::skip]
    let gain_k = DMatrix::from_row_slice(2, 5, &[
        0.1258, -0.1015, 0.0542, 0.0071, -2.443,
        -0.0787, 0.1863, 0.0637, 0.0982, -0.1376,
    ]);
    #[rustfmt::skip]
    let bounded_gain = DMatrix::from_row_slice(2, 5, &[
        0.0846, -0.1523, 0.0028, -0.1044, -0.2256,
        -0.0818, 0.2567, 0.2256, -0.0423, -0.0479,
    ]);
    #[rustfmt::skip]
    let terminal_weight_s = DMatrix::from_row_slice(5, 5, &[
        2.551, -0.447, 0.119, -0.813, -1.069,
        -0.447, 4.028, 0.227, 1.356, -2.664,
        0.119, 0.227, 1.799, 0.74, -2.431,
        -0.813, 1.356, 0.74, 3.884, -3.689,
        -1.069, -2.664, -2.431, -3.689, 10.081,
    ]);
    Example {
        a,
        b,
        gain_k,
        bounded_gain,
        horizon: 10,
        eta: 0.3,
        epsilon_squared: 60.0,
        cost_weight_p: DMatrix::identity(2, 2),
        terminal_weight_s,
        u_max: 0.3,
        tau_max: 3,
        initial_states: vectors(&[
            &[0.94, 1.22, -1.12, 1.24, 0.40],
            &[1.21, -0.66, 0.14, 1.37, 1.39],
            &[-1.03, 1.41, 1.37, -0.04, 0.90],
            &[-1.07, -0.23, 1.25, 0.88, 1.38],
            &[0.47, -1.39, 1.05, 1.30, 0.54],
        ]),
        neighbours: vec![vec![1, 3], vec![0, 2], vec![1, 4], vec![0, 4], vec![2, 3]],
        weight: 0.5,
    }
}

/// Example 2: four unstable oscillators (model of [105]), ring 1-2-3-4-1. The thesis gives
/// no `K'` for this example: the bounded protocol saturates the predesigned `K`.
pub(crate) fn example_2() -> Example {
    let gain_k = DMatrix::from_row_slice(1, 2, &[0.2748, -0.3148]);
    Example {
        a: DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.15, 0.0]),
        b: DMatrix::from_column_slice(2, 1, &[0.5, 0.5]),
        bounded_gain: gain_k.clone(),
        gain_k,
        horizon: 7,
        eta: 0.1,
        epsilon_squared: 0.96,
        cost_weight_p: DMatrix::from_element(1, 1, 50.0),
        terminal_weight_s: DMatrix::from_row_slice(2, 2, &[4.4733, 0.8746, 0.8746, 3.3690]),
        u_max: 0.1,
        tau_max: 2,
        initial_states: vectors(&[
            &[-0.18, 0.21],
            &[0.32, -0.18],
            &[-0.29, -0.14],
            &[-0.22, 0.24],
        ]),
        neighbours: vec![vec![1, 3], vec![0, 2], vec![1, 3], vec![0, 2]],
        weight: 0.5,
    }
}
