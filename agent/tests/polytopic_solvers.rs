//! Clarabel and OSQP agree on the polytopic Chapter 4 step at the accuracy the bench uses, and
//! the polytopic solution is feasible for the conic problem (the approximation is inner).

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
        }
    }
}
