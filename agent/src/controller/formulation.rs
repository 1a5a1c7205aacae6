//! Which conic program of problem (4.16) the Chapter 4 controller hands to Clarabel.
//!
//! Both describe the same optimisation problem (the same feasible `c` sequences and the same
//! cost (4.15)); they differ in size and in the solver's work per interior-point iteration.
//! The controller uses [`Formulation::Condensed`]; [`Formulation::Sparse`] is kept as the
//! reference the condensed program is checked against (`tests/formulations.rs`) and benchmarked
//! beside (`benches/solvers.rs`).

use clarabel::algebra::CscMatrix;
use clarabel::solver::SupportedConeT;
use nalgebra::{DMatrix, DVector};

use super::assumed::PredesignedLaw;
use super::linalg::Dims;
use super::qp_condensed::CondensedLayout;
use super::qp_layout::{AffineConstraintValues, ConstraintModel, QpLayout, StepData};

/// The conic program's layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Formulation {
    /// Inputs and predicted states as variables, the dynamics as equality rows
    /// (`N (m + n)` variables; [`super::qp_layout`]).
    Sparse,
    /// The states eliminated, only the `N m` inputs as variables ([`super::qp_condensed`]).
    #[default]
    Condensed,
}

/// A layout with what it needs to refresh the constraint matrix's values.
#[derive(Debug, Clone)]
pub(crate) enum Layout {
    Sparse {
        layout: QpLayout,
        values: AffineConstraintValues,
    },
    Condensed(CondensedLayout),
}

impl Layout {
    /// The layout and its constraint matrix for `law`'s weight sum.
    pub fn new(
        formulation: Formulation,
        dims: Dims,
        horizon: usize,
        model: &ConstraintModel<'_>,
        law: &PredesignedLaw,
    ) -> (Self, CscMatrix<f64>) {
        match formulation {
            Formulation::Sparse => {
                let layout = QpLayout::new(dims, horizon);
                let (mut matrix, values) = layout.constraint_matrix(model);
                values.evaluate_into(law.weight_sum(), &mut matrix.nzval);
                (Self::Sparse { layout, values }, matrix)
            }
            Formulation::Condensed => {
                let mut layout = CondensedLayout::new(dims, horizon, model);
                let matrix = layout.constraint_matrix(law, model.b);
                (Self::Condensed(layout), matrix)
            }
        }
    }

    pub fn num_variables(&self) -> usize {
        match self {
            Self::Sparse { layout, .. } => layout.num_variables(),
            Self::Condensed(layout) => layout.num_variables(),
        }
    }

    pub fn num_constraints(&self) -> usize {
        match self {
            Self::Sparse { layout, .. } => layout.num_constraints(),
            Self::Condensed(layout) => layout.num_constraints(),
        }
    }

    pub fn cones(&self) -> Vec<SupportedConeT<f64>> {
        match self {
            Self::Sparse { layout, .. } => layout.cones(),
            Self::Condensed(layout) => layout.cones(),
        }
    }

    pub fn objective_matrix(&self, cost_weight_p: &DMatrix<f64>) -> CscMatrix<f64> {
        match self {
            Self::Sparse { layout, .. } => layout.objective_matrix(cost_weight_p),
            Self::Condensed(layout) => layout.objective_matrix(cost_weight_p),
        }
    }

    /// The constraint matrix's values for `law`'s weight sum, into `out` (no allocation).
    pub fn constraint_values_into(
        &mut self,
        law: &PredesignedLaw,
        b: &DMatrix<f64>,
        out: &mut [f64],
    ) {
        match self {
            Self::Sparse { values, .. } => values.evaluate_into(law.weight_sum(), out),
            Self::Condensed(layout) => layout.constraint_values_into(law, b, out),
        }
    }

    pub fn fill_b(
        &mut self,
        data: &StepData<'_>,
        scratch_n: &mut DVector<f64>,
        scratch_m: &mut DVector<f64>,
        b: &mut [f64],
    ) {
        match self {
            Self::Sparse { layout, .. } => layout.fill_b(data, scratch_n, scratch_m, b),
            Self::Condensed(layout) => layout.fill_b(data, scratch_n, scratch_m, b),
        }
    }

    pub fn read_inputs(&self, z: &[f64], c: &mut [DVector<f64>]) {
        match self {
            Self::Sparse { layout, .. } => layout.read_inputs(z, c),
            Self::Condensed(layout) => layout.read_inputs(z, c),
        }
    }
}
