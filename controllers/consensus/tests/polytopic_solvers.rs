//! Clarabel and OSQP agree on the polytopic Chapter 4 step at the accuracy the bench uses, and
//! the polytopic solution is feasible for the conic problem (the approximation is inner). The
//! project's dense solver of the condensed program reaches the same optimal values, for the
//! polytopic version (against Clarabel's) and for the conic problem itself.

#[path = "../benches/support/mod.rs"]
mod support;

fn max_abs_difference(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn clarabel_and_osqp_agree_on_the_polytopic_step() {
    for tick in [0, 3, support::REPRESENTATIVE_TICK] {
        let mut fleet = support::fleet_at(tick);
        for agent in 0..fleet.len() {
            let conic = support::conic_program(&mut fleet, agent);
            let polytopic = conic.polytopic_inner().expect("polytopic");
            let by_clarabel =
                support::clarabel_solve(&mut support::clarabel(&polytopic.to_conic()))
                    .expect("clarabel solved");
            let (by_osqp, _, iterations) = support::osqp_solve(&mut support::osqp(
                &polytopic,
                &support::osqp_settings(false),
            ))
            .expect("osqp solved");
            let difference = max_abs_difference(&by_clarabel, &by_osqp);
            let objective = (
                polytopic.objective_value(&by_clarabel),
                polytopic.objective_value(&by_osqp),
            );
            eprintln!(
                "tick {tick} agent {agent}: |x_clarabel - x_osqp|_inf = {difference:.2e}, \
                 objectives {:.8} / {:.8}, violations {:.1e} / {:.1e}, osqp iterations {iterations}",
                objective.0,
                objective.1,
                polytopic.max_violation(&by_clarabel),
                polytopic.max_violation(&by_osqp),
            );
            assert!(difference < 1e-3, "solutions differ by {difference}");
            assert!((objective.0 - objective.1).abs() <= 1e-4 * (1.0 + objective.0.abs()));
            assert!(polytopic.max_violation(&by_clarabel) < 1e-5);
            assert!(polytopic.max_violation(&by_osqp) < 1e-4);
            // Inner approximation: the polytopic optimum is feasible for the cones too.
            assert!(conic.cone_violation(&by_clarabel) < 1e-5);
            dense_reaches_the_optimal_values(&mut fleet, agent, (&conic, &polytopic), objective.0);
        }
    }
}

/// The condensed programs, both shapes, by the dense solver: the same optimal values as
/// Clarabel's polytopic solve (`polytopic_value`) and Clarabel's conic solve, to the relative
/// 1e-5 that the 1e-6 tolerances give (the variables differ, so only values compare).
fn dense_reaches_the_optimal_values(
    fleet: &mut inproc::InProcessFleet<consensus::RobustConsensus>,
    agent: usize,
    (conic, polytopic): (&consensus::ConicProgram, &consensus::IntervalQp),
    polytopic_value: f64,
) {
    use consensus::CondensedShape;
    let conic_value = {
        let x = support::clarabel_solve(&mut support::clarabel(conic)).expect("clarabel solved");
        // The two programs share their objective; only the constraints differ.
        polytopic.objective_value(&x)
    };
    for (shape, reference) in [
        (CondensedShape::InnerBoxes, polytopic_value),
        (CondensedShape::Cones, conic_value),
    ] {
        let mut program = support::condensed_program(fleet, agent, shape, support::TOLERANCE);
        let iterations = program.solve().expect("dense solver solved");
        let value = program.objective();
        eprintln!("  dense {shape:?}: {iterations} iterations, objective {value:.8} (Clarabel {reference:.8})");
        assert!(
            (value - reference).abs() <= 1e-5 * (1.0 + reference.abs()),
            "{shape:?}: {value} against {reference}"
        );
    }
}
