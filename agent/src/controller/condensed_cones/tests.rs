//! Solving over growing sets of cones gives the optimum of the program with every cone.

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::super::tests::examples::example_1;
use super::{Answered, CondensedCones, CondensedModel, CondensedOptions, CondensedStep};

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
    let options = |cone_generation, terminal_multiplier| CondensedOptions {
        cone_generation,
        terminal_multiplier,
    };
    let mut whole = CondensedCones::new(&model);
    let mut variants = [
        (
            options(true, false),
            CondensedCones::new(&model),
            Differences::default(),
        ),
        (
            options(true, true),
            CondensedCones::new(&model),
            Differences::default(),
        ),
    ];
    let mut answers = std::collections::BTreeMap::new();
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
        let answered = whole.solve(&step, options(false, false));
        assert_eq!(answered, Ok(Answered::Programs(1)), "the data are feasible");
        for (options, condensed, differences) in &mut variants {
            let answered = condensed
                .solve(&step, *options)
                .expect("a relaxation is feasible too");
            *answers
                .entry((options.terminal_multiplier, answered))
                .or_insert(0) += 1;
            differences.record(&hessian, whole.solution(), condensed.solution());
        }
    }
    eprintln!("answers (terminal multiplier on, how): {answers:?}");
    for (options, _, differences) in &variants {
        eprintln!("{options:?}: {differences:?}");
        assert!(differences.cost <= COST_TOLERANCE);
        // Observed 0.9-2.3e-5 over seeds with the interior-point method: both are its answers at
        // a 1e-8 gap, and the cost (its Hessian's smallest eigenvalue here 0.1 or more) is the
        // measure of optimality.
        assert!(differences.input <= 1e-4);
    }
    let count = |key| answers.get(&key).copied().unwrap_or(0);
    assert!(
        count((false, Answered::Programs(1))) > 0,
        "the terminal cone alone decides"
    );
    assert!(
        count((true, Answered::Multiplier)) > 0,
        "the search decides"
    );
    let needs_more = |multiplier: bool, fewest: usize| {
        answers
            .keys()
            .any(|&(m, a)| m == multiplier && a >= Answered::Programs(fewest))
    };
    assert!(
        needs_more(false, 2) && needs_more(true, 1),
        "both need more cones at some steps"
    );
}

/// The largest differences of a way of solving from the whole program's answer.
#[derive(Debug, Default)]
struct Differences {
    /// Of the cost, relative to `1 + cost`.
    cost: f64,
    /// Of the inputs, inf-norm.
    input: f64,
}

impl Differences {
    fn record(&mut self, hessian: &DMatrix<f64>, expected: &DVector<f64>, got: &DVector<f64>) {
        let cost = |d: &DVector<f64>| d.dot(&(hessian * d));
        let (expected_cost, got_cost) = (cost(expected), cost(got));
        self.cost = self
            .cost
            .max((got_cost - expected_cost).abs() / (1.0 + expected_cost));
        self.input = self.input.max((expected - got).amax());
    }
}
