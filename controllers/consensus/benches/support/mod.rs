//! Shared by the solver benches and the solver-agreement test: the Chapter 4 Example 1 fleet
//! run in-process to a representative tick, and the two QP solvers set up at equal accuracy.

#![allow(dead_code)]

pub mod cpu_time;

use std::path::Path;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus};
use consensus::{
    CondensedProgram, CondensedShape, ConicProgram, IntervalQp, RobustConsensus, SolveOptions,
};
use inproc::InProcessFleet;

/// Residual tolerance both solvers are held to (issue 7: "equal accuracy, e.g. 1e-6").
pub const TOLERANCE: f64 = 1e-6;
/// A tick of the transient, where the input bound and the tube are active for some agents.
pub const REPRESENTATIVE_TICK: u64 = 10;
/// OSQP stands in for infinity with 1e30 (`OSQP_INFTY`).
const OSQP_INFINITY: f64 = 1e30;

/// Example 1 with the proposed controller, as a concrete type so its program can be read.
pub fn example_1_fleet() -> InProcessFleet<RobustConsensus> {
    example_1_fleet_with(&SolveOptions::default())
}

/// [`example_1_fleet`] with other solve options in the controllers.
pub fn example_1_fleet_with(options: &SolveOptions) -> InProcessFleet<RobustConsensus> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/ch4-ex1-proposed.toml");
    let scenario = scenario::load(&path, &kinds::REGISTRY).expect("the Example 1 scenario loads");
    InProcessFleet::with_controllers(&scenario, &kinds::REGISTRY, |setup| {
        let params = consensus::kinds::robust_consensus_params_of(setup)?;
        Ok(Box::new(RobustConsensus::with_options(
            &params,
            options.clone(),
        )?))
    })
    .expect("the fleet builds")
}

/// The fleet after `ticks` lockstep ticks.
pub fn fleet_at(ticks: u64) -> InProcessFleet<RobustConsensus> {
    advance(example_1_fleet(), ticks)
}

/// `fleet` after `ticks` lockstep ticks.
pub fn advance(
    mut fleet: InProcessFleet<RobustConsensus>,
    ticks: u64,
) -> InProcessFleet<RobustConsensus> {
    for _ in 0..ticks {
        fleet.step().expect("tick");
    }
    fleet
}

/// Agent `index`'s conic program at the fleet's next tick.
pub fn conic_program(fleet: &mut InProcessFleet<RobustConsensus>, index: usize) -> ConicProgram {
    fleet
        .with_next_context(index, |controller, ctx| controller.conic_program(ctx))
        .expect("program")
}

/// Agent `index`'s condensed program at the fleet's next tick, in `shape`, its dense solver at
/// the gap and feasibility tolerance `tolerance`.
pub fn condensed_program(
    fleet: &mut InProcessFleet<RobustConsensus>,
    index: usize,
    shape: CondensedShape,
    tolerance: f64,
) -> CondensedProgram {
    fleet
        .with_next_context(index, |controller, ctx| {
            controller.condensed_program(ctx, shape, tolerance)
        })
        .expect("program")
}

/// Clarabel's settings at [`TOLERANCE`] on gap and feasibility (presolve and zero dropping off,
/// as the controller builds its own solver).
pub fn clarabel_settings() -> DefaultSettings<f64> {
    DefaultSettings {
        verbose: false,
        presolve_enable: false,
        input_sparse_dropzeros: false,
        tol_gap_abs: TOLERANCE,
        tol_gap_rel: TOLERANCE,
        tol_feas: TOLERANCE,
        tol_ktratio: TOLERANCE,
        ..DefaultSettings::default()
    }
}

/// Clarabel with [`clarabel_settings`], built once.
pub fn clarabel(program: &ConicProgram) -> DefaultSolver<f64> {
    clarabel_with(program, clarabel_settings())
}

pub fn clarabel_with(program: &ConicProgram, settings: DefaultSettings<f64>) -> DefaultSolver<f64> {
    DefaultSolver::new(
        &program.objective,
        &program.linear_cost,
        &program.constraints,
        &program.b,
        &program.cones,
        settings,
    )
    .expect("clarabel set-up")
}

/// Solves and returns the primal solution, or the status if not solved.
pub fn clarabel_solve(solver: &mut DefaultSolver<f64>) -> Result<Vec<f64>, SolverStatus> {
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved => Ok(solver.solution.x.clone()),
        other => Err(other),
    }
}

fn osqp_matrix(matrix: &CscMatrix<f64>) -> osqp::CscMatrix<'static> {
    osqp::CscMatrix {
        nrows: matrix.m,
        ncols: matrix.n,
        indptr: matrix.colptr.clone().into(),
        indices: matrix.rowval.clone().into(),
        data: matrix.nzval.clone().into(),
    }
}

fn osqp_bound(value: f64) -> f64 {
    value.clamp(-OSQP_INFINITY, OSQP_INFINITY)
}

/// OSQP settings: [`TOLERANCE`] on the absolute and relative residuals, iterations enough.
pub fn osqp_settings(warm_starting: bool) -> osqp::Settings {
    osqp::Settings::default()
        .verbose(false)
        .eps_abs(TOLERANCE)
        .eps_rel(TOLERANCE)
        .max_iter(100_000)
        .warm_start(warm_starting)
}

pub fn osqp(qp: &IntervalQp, settings: &osqp::Settings) -> osqp::Problem {
    let lower: Vec<f64> = qp.lower.iter().copied().map(osqp_bound).collect();
    let upper: Vec<f64> = qp.upper.iter().copied().map(osqp_bound).collect();
    osqp::Problem::new(
        osqp_matrix(&qp.objective),
        &qp.linear_cost,
        osqp_matrix(&qp.constraints),
        &lower,
        &upper,
        settings,
    )
    .expect("osqp set-up")
}

/// Solves; returns `(x, y, iterations)` when solved.
pub fn osqp_solve(problem: &mut osqp::Problem) -> Result<(Vec<f64>, Vec<f64>, u32), String> {
    let status = problem.solve();
    let iterations = status.iter();
    match status {
        osqp::Status::Solved(solution) => {
            Ok((solution.x().to_vec(), solution.y().to_vec(), iterations))
        }
        other => Err(format!("{other:?}")),
    }
}
