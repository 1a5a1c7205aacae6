//! The stage cost of problem (3.4a) as the subproblem writes it: squares of affine functions
//! of the state, and the constant they leave out.

use super::plan::{quad, Stage, State};

pub fn neighbour_mean(neighbours: &[Vec<State>], stage: usize) -> State {
    if neighbours.is_empty() {
        return [0.0; 2];
    }
    let count = neighbours.len() as f64;
    let sum = neighbours.iter().fold([0.0; 2], |acc, x| {
        [acc[0] + x[stage][0], acc[1] + x[stage][1]]
    });
    [sum[0] / count, sum[1] / count]
}

/// The state and coupling terms of one stage as one square: with `c` neighbours of mean `m`,
/// `x'Q x + sum_j (x - x_j)'Q_c (x - x_j) = (x - m_s)'M (x - m_s) + const`, where
/// `M = Q + c Q_c` and `m_s = M^-1 c Q_c m`. Two cost rows per stage instead of four.
#[derive(Debug, Clone, Copy)]
pub struct StageCostSquare {
    /// `M`.
    pub weight: [[f64; 2]; 2],
    /// `L'` with `M = L L'`.
    pub factor_t: [[f64; 2]; 2],
    /// `M^-1 c Q_c`: maps the neighbours' mean to the centre `m_s`.
    centring: [[f64; 2]; 2],
}

impl StageCostSquare {
    pub fn of(stage: &Stage, neighbour_count: usize) -> Self {
        let count = neighbour_count as f64;
        let (q, qc) = (stage.state_weight, stage.coupling_weight);
        let weight = [0, 1].map(|i| [0, 1].map(|j| q[i][j] + count * qc[i][j]));
        let det = weight[0][0] * weight[1][1] - weight[0][1] * weight[1][0];
        let inverse = [
            [weight[1][1] / det, -weight[0][1] / det],
            [-weight[1][0] / det, weight[0][0] / det],
        ];
        let centring = [0, 1]
            .map(|i| [0, 1].map(|j| count * (inverse[i][0] * qc[0][j] + inverse[i][1] * qc[1][j])));
        Self {
            weight,
            factor_t: upper_factor(&weight),
            centring,
        }
    }

    pub fn centre(&self, mean: State) -> State {
        let g = &self.centring;
        [
            g[0][0] * mean[0] + g[0][1] * mean[1],
            g[1][0] * mean[0] + g[1][1] * mean[1],
        ]
    }
}

/// What the subproblem's cost rows leave out of the exact cost (3.4a) of every scenario: per
/// stage, `w_s (sum_j x_j'Q_c x_j - m_s'M m_s)`, the exact cost at `x = 0` minus the square's.
pub fn cost_constant(stage: &Stage, neighbours: &[Vec<State>], interval: usize) -> f64 {
    if neighbours.is_empty() {
        return 0.0;
    }
    let square = StageCostSquare::of(stage, neighbours.len());
    (0..stage.horizon)
        .map(|s| {
            let exact = stage.stage_cost([0.0; 2], 0.0, neighbours, s);
            let centre = square.centre(neighbour_mean(neighbours, s));
            stage.stage_weight(s, interval) * (exact - quad(&square.weight, centre))
        })
        .sum()
}

/// `L'` (upper triangular) with `M = L L'`; `M` was checked positive definite on construction.
pub fn upper_factor(m: &[[f64; 2]; 2]) -> [[f64; 2]; 2] {
    let l00 = m[0][0].sqrt();
    let l10 = m[1][0] / l00;
    let l11 = (m[1][1] - l10 * l10).sqrt();
    [[l00, l10], [0.0, l11]]
}

#[cfg(test)]
mod tests {
    use super::super::plan::tests::thesis_stage;
    use super::*;

    /// The square and its constant together are the exact stage cost, at any state.
    #[test]
    fn stage_cost_square_plus_constant_is_the_stage_cost() {
        let mut stage = thesis_stage();
        stage.coupling_weight = [[0.5, 0.1], [0.1, 0.3]];
        let neighbours = vec![
            vec![[0.4, -0.3]; 5],
            vec![[-1.2, 0.7]; 5],
            vec![[0.1, 2.0]; 5],
        ];
        let square = StageCostSquare::of(&stage, neighbours.len());
        let centre = square.centre(neighbour_mean(&neighbours, 2));
        let constant =
            stage.stage_cost([0.0; 2], 0.0, &neighbours, 2) - quad(&square.weight, centre);
        for x in [[0.0, 0.0], [1.5, -0.7], [-0.3, 0.9], [4.0, 3.0]] {
            let exact = stage.stage_cost(x, 0.0, &neighbours, 2);
            let l = square.factor_t;
            let y = [0, 1].map(|i| l[i][0] * (x[0] - centre[0]) + l[i][1] * (x[1] - centre[1]));
            let squared = y[0] * y[0] + y[1] * y[1];
            assert!(
                (squared + constant - exact).abs() < 1e-12,
                "{x:?}: {squared} + {constant} vs {exact}"
            );
        }
    }
}
