//! Building the Chapter 4 controller: its parameters checked and its model, relaxation and
//! Clarabel solver set up once.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver};

use super::super::assumed::PredesignedLaw;
use super::super::condensed_cones::CondensedModel;
use super::super::input_relaxation::{InputRelaxation, RelaxationModel};
use super::super::linalg;
use super::super::qp_layout::QpLayout;
use super::super::{ControllerError, RobustConsensusParams};
use super::Model;

pub(super) fn validate(params: &RobustConsensusParams) -> Result<Model, ControllerError> {
    let dims = linalg::validate_system(&params.a, &params.b, &params.gain_k)?;
    if params.horizon == 0 {
        return Err(ControllerError::InvalidParameter {
            name: "horizon",
            reason: "must be at least 1".into(),
        });
    }
    if params.fleet_size == 0 {
        return Err(ControllerError::InvalidParameter {
            name: "fleet_size",
            reason: "must be at least 1".into(),
        });
    }
    linalg::check_positive("eta", params.eta)?;
    linalg::check_positive("epsilon_squared", params.epsilon_squared)?;
    linalg::check_positive("u_max", params.u_max)?;
    linalg::check_shape("cost_weight_p", &params.cost_weight_p, dims.m, dims.m)?;
    // Only checks positive definiteness of P (the factor itself is not needed).
    linalg::cholesky_upper("cost_weight_p", &params.cost_weight_p)?;
    linalg::check_shape(
        "terminal_weight_s",
        &params.terminal_weight_s,
        dims.n,
        dims.n,
    )?;
    let s_factor_t = linalg::cholesky_upper("terminal_weight_s", &params.terminal_weight_s)?;
    Ok(Model {
        dims,
        a: params.a.clone(),
        b: params.b.clone(),
        gain_k: params.gain_k.clone(),
        cost_weight_p: params.cost_weight_p.clone(),
        s_factor_t,
        horizon: params.horizon,
        tube_radius: params.eta,
        epsilon_squared: params.epsilon_squared,
        u_max: params.u_max,
        fleet_size: params.fleet_size,
        broadcast_extension: params.broadcast_extension,
    })
}

pub(super) fn relaxation_model<'a>(
    model: &'a Model,
    law: &'a PredesignedLaw,
) -> RelaxationModel<'a> {
    RelaxationModel {
        b: &model.b,
        gain_k: &model.gain_k,
        cost_weight_p: &model.cost_weight_p,
        a_closed: law.a_closed(),
        weight_sum: law.weight_sum(),
        horizon: model.horizon,
    }
}

pub(super) fn condensed_model<'a>(
    model: &'a Model,
    relaxation: &'a InputRelaxation,
) -> CondensedModel<'a> {
    CondensedModel {
        a: &model.a,
        b: &model.b,
        s_factor_t: &model.s_factor_t,
        horizon: model.horizon,
        hessian: relaxation.hessian(),
    }
}

/// Builds the solver once. Presolve and zero dropping are off so that `update_A`/`update_b` are
/// accepted (chordal decomposition only exists with clarabel's `sdp` feature, which this crate
/// does not enable, and only acts on PSD cones, which this problem has none of).
pub(super) fn build_solver(
    layout: &QpLayout,
    objective: &CscMatrix<f64>,
    constraint_matrix: &CscMatrix<f64>,
    settings: DefaultSettings<f64>,
) -> Result<DefaultSolver<f64>, ControllerError> {
    let settings = DefaultSettings {
        verbose: false,
        presolve_enable: false,
        input_sparse_dropzeros: false,
        ..settings
    };
    let q = vec![0.0; layout.num_variables()];
    let b = vec![0.0; layout.num_constraints()];
    let solver = DefaultSolver::new(
        objective,
        &q,
        constraint_matrix,
        &b,
        &layout.cones(),
        settings,
    )
    .map_err(|e| ControllerError::SolverSetup(e.to_string()))?;
    if solver.is_data_update_allowed() {
        Ok(solver)
    } else {
        Err(ControllerError::SolverSetup(
            "solver does not accept data updates".into(),
        ))
    }
}
