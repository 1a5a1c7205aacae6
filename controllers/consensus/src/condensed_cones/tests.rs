//! Solving over growing sets of cones gives the optimum of the program with every cone.

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::super::tests::examples::example_1;
use super::{
    constraint_matrix, Answered, CondensedCones, CondensedModel, CondensedOptions, CondensedStep,
};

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
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let fixture = Fixture::new(&mut rng);
    let (model, u_max) = (fixture.model(), fixture.example.u_max);
    let options = |cone_generation, terminal_multiplier, cone_multipliers| CondensedOptions {
        cone_generation,
        terminal_multiplier,
        cone_multipliers,
    };
    let mut whole = CondensedCones::new(&model);
    // The programs alone over growing sets; the terminal search first; both searches first.
    let mut variants = [
        options(true, false, false),
        options(true, true, false),
        options(true, true, true),
    ]
    .map(|options| (options, CondensedCones::new(&model), Differences::default()));
    let mut answers = std::collections::BTreeMap::new();
    for _ in 0..STEPS {
        let data = random_step(&mut rng, &model, u_max);
        let step = data.step(u_max);
        let answered = whole.solve(&step, options(false, false, false));
        assert_eq!(answered, Ok(Answered::Programs(1)), "the data are feasible");
        for (variant, (options, condensed, differences)) in variants.iter_mut().enumerate() {
            let answered = condensed
                .solve(&step, *options)
                .expect("a relaxation is feasible too");
            *answers.entry((variant, answered)).or_insert(0) += 1;
            differences.record(&fixture.hessian, whole.solution(), condensed.solution());
            let violation = largest_violation(&model, &condensed.rhs, condensed.solution());
            differences.violation = differences.violation.max(violation);
        }
    }
    eprintln!("answers (variant, how): {answers:?}");
    for (options, _, differences) in &variants {
        eprintln!("{options:?}: {differences:?}");
        assert!(differences.cost <= COST_TOLERANCE);
        // Observed 0.9-2.3e-5 over seeds with the interior-point method: both are its answers at
        // a 1e-8 gap, and the cost (its Hessian's smallest eigenvalue here 0.1 or more) is the
        // measure of optimality.
        assert!(differences.input <= 1e-4);
        // The interior-point method's feasibility tolerance.
        assert!(differences.violation <= 1e-8);
    }
    let count = |key| answers.get(&key).copied().unwrap_or(0);
    assert!(
        count((0, Answered::Programs(1))) > 0,
        "the terminal cone alone decides"
    );
    assert!(count((1, Answered::Multiplier)) > 0, "the search decides");
    assert!(
        count((2, Answered::Multipliers)) > 0,
        "the several cones' search decides"
    );
    let needs_more = |variant: usize, fewest: usize| {
        answers
            .keys()
            .any(|&(v, a)| v == variant && a >= Answered::Programs(fewest))
    };
    assert!(
        needs_more(0, 2) && needs_more(1, 1),
        "both need more cones at some steps"
    );
}

/// Example 1's model with a random positive definite `M` and `L^T = I`.
struct Fixture {
    example: super::super::tests::examples::Example,
    hessian: DMatrix<f64>,
    s_factor_t: DMatrix<f64>,
}

impl Fixture {
    fn new(rng: &mut ChaCha8Rng) -> Self {
        let example = example_1();
        let inputs = example.b.ncols() * example.horizon;
        let root = DMatrix::from_fn(inputs, inputs, |_, _| rng.random_range(-1.0..1.0));
        let n = example.a.nrows();
        Self {
            hessian: root.transpose() * &root + DMatrix::identity(inputs, inputs) * 0.1,
            s_factor_t: DMatrix::identity(n, n),
            example,
        }
    }

    fn model(&self) -> CondensedModel<'_> {
        CondensedModel {
            a: &self.example.a,
            b: &self.example.b,
            s_factor_t: &self.s_factor_t,
            horizon: self.example.horizon,
            hessian: &self.hessian,
        }
    }
}

impl RandomStep {
    fn step(&self, u_max: f64) -> CondensedStep<'_> {
        CondensedStep {
            relaxed: None,
            law_states: &self.law_states,
            law_inputs: &self.law_inputs,
            tube_centre: &self.tube_centre,
            u_max,
            tube_radius: self.tube_radius,
            terminal_offset: &self.terminal_offset,
            terminal_radius: self.terminal_radius,
        }
    }
}

#[test]
fn cones_out_of_reach_are_not_reported_solved() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let fixture = Fixture::new(&mut rng);
    let (model, u_max) = (fixture.model(), fixture.example.u_max);
    let mut condensed = CondensedCones::new(&model);
    let options = CondensedOptions {
        cone_generation: true,
        terminal_multiplier: true,
        cone_multipliers: true,
    };
    for _ in 0..10 {
        let data = random_step(&mut rng, &model, u_max);
        let far_offset = &data.terminal_offset * 1e3;
        // The terminal set a thousand times farther than the inputs reach; or the terminal
        // set as drawn (its search succeeds) with tubes too thin to meet together.
        for (terminal_offset, terminal_radius, tube_radius) in [
            (&far_offset, 1e-3, data.tube_radius),
            (&data.terminal_offset, data.terminal_radius, 1e-9),
        ] {
            let step = CondensedStep {
                tube_radius,
                terminal_offset,
                terminal_radius,
                ..data.step(u_max)
            };
            let answered = condensed.solve(&step, options);
            assert!(answered.is_err(), "{answered:?}");
        }
    }
}

/// The largest differences of a way of solving from the whole program's answer.
#[derive(Debug, Default)]
struct Differences {
    /// Of the cost, relative to `1 + cost`.
    cost: f64,
    /// Of the inputs, inf-norm.
    input: f64,
    /// Of the answer from the bounds and cones, [`largest_violation`].
    violation: f64,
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

/// How far `d` lies outside the bounds and cones of the program with right-hand side `rhs`:
/// the largest `-(t - ||v||) / max(1, t)` over the cones and `-s` over the bounds (zero inside).
fn largest_violation(model: &CondensedModel<'_>, rhs: &DVector<f64>, d: &DVector<f64>) -> f64 {
    let (g, layout) = constraint_matrix(model);
    let slack = rhs - &g * d;
    let bounds = (0..layout.bounds).map(|i| -slack[i]);
    let cones = (0..layout.cones).map(|k| {
        let start = layout.cone_start(k);
        let t = slack[start];
        let v = slack.rows(start + 1, layout.cone_dim - 1).norm();
        (v - t) / t.max(1.0)
    });
    bounds.chain(cones).fold(0.0, f64::max)
}
