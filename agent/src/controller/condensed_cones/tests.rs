//! Solving over growing sets of cones gives the optimum of the program with every cone.

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::super::tests::examples::example_1;
use super::{CondensedCones, CondensedModel, CondensedStep};

const STEPS: usize = 60;
/// Observed 8.5e-10 (both at Clarabel's default gap tolerance 1e-8).
const COST_TOLERANCE: f64 = 1e-7;

/// One random step of Example 1's model: the law's prediction and inputs, and tube centres and
/// a terminal offset placed so that a random input sequence `d0` within the bound meets every
/// cone with a margin while `d = 0` (the cost's minimiser) misses some.
struct RandomStep {
    law_states: Vec<DVector<f64>>,
    law_inputs: Vec<DVector<f64>>,
    tube_centre: Vec<DVector<f64>>,
    terminal_offset: DVector<f64>,
    tube_radius: f64,
    terminal_radius: f64,
}

fn random_step(rng: &mut ChaCha8Rng, model: &CondensedModel<'_>, u_max: f64) -> RandomStep {
    let eta = 10f64.powf(rng.random_range(-1.5..-0.5));
    let (n, m, horizon) = (model.a.nrows(), model.b.ncols(), model.horizon);
    let mut uniform =
        |len: usize, scale: f64| DVector::from_fn(len, |_, _| scale * rng.random_range(-1.0..1.0));
    let law_inputs: Vec<_> = (0..horizon).map(|_| uniform(m, 0.3 * u_max)).collect();
    let offsets: Vec<_> = (0..horizon).map(|_| uniform(m, 0.6 * u_max)).collect();
    let law_states: Vec<_> = (0..=horizon).map(|_| uniform(n, 1.0)).collect();
    // x(k) - x_law(k) = S_k d0, rolled out.
    let mut response = DVector::zeros(n);
    let mut tube_centre = vec![DVector::zeros(n)];
    for k in 1..=horizon {
        response = model.a * &response + model.b * &offsets[k - 1];
        tube_centre.push(&law_states[k] + &response + uniform(n, 0.9 * eta / (n as f64).sqrt()));
    }
    tube_centre.truncate(horizon);
    let terminal_offset = -(model.s_factor_t * &response) + uniform(n, 0.02 / (n as f64).sqrt());
    RandomStep {
        law_states,
        law_inputs,
        tube_centre,
        terminal_offset,
        tube_radius: eta,
        terminal_radius: 10f64.powf(rng.random_range(-1.5..1.0)),
    }
}

#[test]
fn growing_sets_of_cones_reach_the_whole_programs_optimum() {
    let example = example_1();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let inputs = example.b.ncols() * example.horizon;
    let root = DMatrix::from_fn(inputs, inputs, |_, _| rng.random_range(-1.0..1.0));
    let hessian = root.transpose() * &root + DMatrix::identity(inputs, inputs) * 0.1;
    let s_factor_t = DMatrix::identity(example.a.nrows(), example.a.nrows());
    let model = CondensedModel {
        a: &example.a,
        b: &example.b,
        s_factor_t: &s_factor_t,
        horizon: example.horizon,
        hessian: &hessian,
    };
    let (mut generated, mut whole) = (CondensedCones::new(&model), CondensedCones::new(&model));
    let (mut one_program, mut more_programs) = (0, 0);
    let (mut largest_cost_difference, mut largest_input_difference) = (0.0_f64, 0.0_f64);
    for _ in 0..STEPS {
        let data = random_step(&mut rng, &model, example.u_max);
        let step = CondensedStep {
            law_states: &data.law_states,
            law_inputs: &data.law_inputs,
            tube_centre: &data.tube_centre,
            u_max: example.u_max,
            tube_radius: data.tube_radius,
            terminal_offset: &data.terminal_offset,
            terminal_radius: data.terminal_radius,
        };
        assert_eq!(whole.solve(&step, false), Ok(1), "the data are feasible");
        let programs = generated
            .solve(&step, true)
            .expect("a relaxation is feasible too");
        *(if programs == 1 {
            &mut one_program
        } else {
            &mut more_programs
        }) += 1;
        let cost = |d: &DVector<f64>| d.dot(&(&hessian * d));
        let (expected, got) = (cost(whole.solution()), cost(generated.solution()));
        largest_cost_difference =
            largest_cost_difference.max((got - expected).abs() / (1.0 + expected));
        largest_input_difference =
            largest_input_difference.max((whole.solution() - generated.solution()).amax());
    }
    eprintln!(
        "{one_program} steps decided by the terminal cone alone, {more_programs} with more; \
         largest cost difference {largest_cost_difference:.1e}, input {largest_input_difference:.1e}"
    );
    assert!(one_program > 0 && more_programs > 0, "both paths are taken");
    assert!(largest_cost_difference <= COST_TOLERANCE);
    // Observed 0.9-2.3e-5 over seeds: both are interior-point answers at a 1e-8 gap, and the
    // cost (its Hessian's smallest eigenvalue here 0.1 or more) is the measure of optimality.
    assert!(largest_input_difference <= 1e-4);
}
