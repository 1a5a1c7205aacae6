//! The dense solver against Clarabel on random problems with both kinds of cone.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Cone, ConeQp, NotSolved, Tolerances};

const VARIABLES: usize = 8;
const NONNEGATIVE: usize = 6;
const SOC_DIM: usize = 4;
const SOCS: usize = 3;

struct Problem {
    p: DMatrix<f64>,
    q: DVector<f64>,
    g: DMatrix<f64>,
    h: DVector<f64>,
}

fn cones() -> Vec<Cone> {
    let mut cones = vec![Cone::Nonnegative { dim: NONNEGATIVE }];
    cones.extend((0..SOCS).map(|_| Cone::SecondOrder { dim: SOC_DIM }));
    cones
}

/// A random problem; `feasible`: `h = G x0 + s0` for a random `x0` and an interior `s0`,
/// else the first cone's rows ask for `x_0 >= 1` and `x_0 <= -1` at once.
fn random_problem(rng: &mut ChaCha8Rng, feasible: bool) -> Problem {
    let rows = NONNEGATIVE + SOCS * SOC_DIM;
    let mut uniform =
        |r: usize, c: usize| DMatrix::from_fn(r, c, |_, _| rng.random_range(-1.0..1.0));
    let root = uniform(VARIABLES, VARIABLES);
    let p = root.transpose() * &root + DMatrix::identity(VARIABLES, VARIABLES) * 0.1;
    let q = uniform(VARIABLES, 1).column(0) * 3.0;
    let mut g = uniform(rows, VARIABLES);
    let x0 = uniform(VARIABLES, 1).column(0).clone_owned();
    let mut s0 = DVector::zeros(rows);
    for i in 0..NONNEGATIVE {
        s0[i] = 0.1 + rng.random_range(0.0..1.0);
    }
    for k in 0..SOCS {
        let at = NONNEGATIVE + k * SOC_DIM;
        for i in 1..SOC_DIM {
            s0[at + i] = rng.random_range(-1.0..1.0);
        }
        s0[at] = s0.rows(at + 1, SOC_DIM - 1).norm() + 0.05;
    }
    let mut h = &g * &x0 + s0;
    if !feasible {
        g.rows_mut(0, 2).fill(0.0);
        (g[(0, 0)], h[0]) = (-1.0, -1.0);
        (g[(1, 0)], h[1]) = (1.0, -1.0);
    }
    Problem {
        p,
        q: q.clone_owned(),
        g,
        h,
    }
}

/// Clarabel's status and solution at the tolerances `tol` (gap and feasibility).
fn clarabel(problem: &Problem, tol: f64) -> (SolverStatus, Vec<f64>) {
    let dense_to_csc = |m: &DMatrix<f64>, upper: bool| {
        let (mut rows, mut cols, mut values) = (vec![], vec![], vec![]);
        for c in 0..m.ncols() {
            for r in 0..m.nrows() {
                if m[(r, c)] != 0.0 && (!upper || r <= c) {
                    rows.push(r);
                    cols.push(c);
                    values.push(m[(r, c)]);
                }
            }
        }
        CscMatrix::new_from_triplets(m.nrows(), m.ncols(), rows, cols, values)
    };
    let mut cones = vec![SupportedConeT::NonnegativeConeT(NONNEGATIVE)];
    cones.extend((0..SOCS).map(|_| SupportedConeT::SecondOrderConeT(SOC_DIM)));
    let settings = DefaultSettings {
        verbose: false,
        tol_gap_abs: tol,
        tol_gap_rel: tol,
        tol_feas: tol,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(
        &dense_to_csc(&problem.p, true),
        problem.q.as_slice(),
        &dense_to_csc(&problem.g, false),
        problem.h.as_slice(),
        &cones,
        settings,
    )
    .expect("a valid problem");
    solver.solve();
    (solver.solution.status, solver.solution.x.clone())
}

/// The dense solver for `problem` at its default tolerances.
fn dense_solver(problem: &Problem) -> ConeQp {
    ConeQp::new(
        problem.p.clone(),
        problem.g.clone(),
        cones(),
        Tolerances::default(),
    )
}

#[test]
fn random_problems_match_clarabel() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (mut worst_ours, mut worst_clarabel) = (0.0_f64, 0.0_f64);
    for case in 0..50 {
        let problem = random_problem(&mut rng, true);
        let mut dense = dense_solver(&problem);
        let iterations = dense
            .solve(&problem.q, &problem.h)
            .unwrap_or_else(|e| panic!("case {case}: {e:?}"));
        // Both solvers stop at a duality gap of 1e-8, where a solution is only known to a
        // few 1e-5 (Clarabel at 1e-8 is up to 3.4e-5 from its own 1e-13 answer on these cases):
        // compare both with that answer.
        let (status, reference) = clarabel(&problem, 1e-8);
        assert_eq!(status, SolverStatus::Solved, "case {case}");
        let (_, exact) = clarabel(&problem, 1e-13);
        let distance = |x: &[f64]| {
            x.iter()
                .zip(&exact)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        };
        let objective = |x: &[f64]| {
            let x = DVector::from_column_slice(x);
            0.5 * x.dot(&(&problem.p * &x)) + problem.q.dot(&x)
        };
        let ours = dense.solution().as_slice();
        worst_ours = worst_ours.max(distance(ours));
        worst_clarabel = worst_clarabel.max(distance(&reference));
        assert!(
            distance(ours) < 5e-5,
            "case {case}: {iterations} iterations, {} from the exact solution",
            distance(ours)
        );
        let relative = (objective(ours) - objective(&exact)) / objective(&exact).abs().max(1.0);
        assert!(
            relative.abs() < 1e-8,
            "case {case}: objective off by {relative}"
        );
        // Feasible to the tolerance: G x <= h on the nonnegative rows.
        let slack = &problem.h - &problem.g * dense.solution();
        assert!(slack.rows(0, NONNEGATIVE).min() > -1e-7, "case {case}");
    }
    eprintln!(
        "largest distance to the exact solution: dense {worst_ours:e}, Clarabel {worst_clarabel:e}"
    );
}

#[test]
fn an_infeasible_problem_is_not_solved() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..5 {
        let problem = random_problem(&mut rng, false);
        let mut dense = dense_solver(&problem);
        let outcome = dense.solve(&problem.q, &problem.h);
        assert!(
            matches!(
                outcome,
                Err(NotSolved::IterationLimit | NotSolved::Stalled | NotSolved::Numerical)
            ),
            "{outcome:?}"
        );
        assert_eq!(clarabel(&problem, 1e-8).0, SolverStatus::PrimalInfeasible);
    }
}
