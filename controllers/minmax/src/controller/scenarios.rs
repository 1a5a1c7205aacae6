//! Scenario generation for the subproblem: solve it over the scenarios that matter and add the
//! others only when the solution does not meet their rows.
//!
//! Dropping a scenario's rows relaxes the subproblem, so when the relaxed solution meets the
//! dropped rows (checked by rolling the proposal through that scenario's linearisation,
//! [`row_excess`]) it is optimal for the subproblem over all scenarios, to the solver's
//! tolerance. The min-max cost is usually set by one or two scenarios; a program over one
//! scenario solves in about a sixth of the time of one over all five (Chapter 3 bench).
//!
//! Each scenario count has its own program, built once per agent; which scenarios fill its
//! slots is data. A relaxed program that proves infeasibility proves it for the full
//! subproblem too; any other failure of a relaxed solve is decided on the full one.

use super::linearised::{row_excess, SLACK};
use super::plan::{Plan, Stage, SCENARIOS};
use super::program::{Linearisation, Program, ScenarioRows};
use kind::controller::{ControllerError, SolveStatus};

/// A scenario whose rows come within this of binding at a solution is kept for the next
/// subproblem's first solve: the next linearisation is near this one.
const NEAR_BINDING: f64 = 1e-3;

/// Programs for every scenario count and row set, and where to start the next solve.
#[derive(Debug)]
pub struct ScenarioPrograms {
    /// `programs[2 (k - 1)]` hosts `k` scenarios with their core rows, the next one with all.
    programs: Vec<Program>,
    /// Scenarios of the current or last solve, ascending.
    active: Vec<usize>,
    /// The last solution's scenarios whose rows bind, ascending.
    binding: Vec<usize>,
    /// Whether a bound or consistency row bound at the last solution.
    binding_rows: ScenarioRows,
    /// Index of the program of the last solve.
    last: usize,
}

impl ScenarioPrograms {
    /// Builds every program around `lin`.
    pub fn new(stage: &Stage, lin: &Linearisation<'_>) -> Result<Self, ControllerError> {
        let mut programs = Vec::with_capacity(2 * SCENARIOS);
        for count in 1..=SCENARIOS {
            for rows in [ScenarioRows::Core, ScenarioRows::All] {
                programs.push(Program::new(stage, lin, count, rows)?);
            }
        }
        Ok(Self {
            programs,
            active: Vec::with_capacity(SCENARIOS),
            binding: Vec::with_capacity(SCENARIOS),
            binding_rows: ScenarioRows::Core,
            last: 0,
        })
    }

    /// Solves the subproblem around `lin` over every scenario and row, writing the proposal
    /// into `out`. Starts from what bound the last solution and the scenario whose exact cost
    /// is the worst at the linearisation plan; when a solution misses rows, adds the bound and
    /// consistency rows (if an included scenario missed one) or else the scenario that missed
    /// most, and solves again.
    pub fn solve(
        &mut self,
        stage: &Stage,
        lin: &Linearisation<'_>,
        out: &mut Plan,
    ) -> Result<SolveStatus, ControllerError> {
        self.active.clone_from(&self.binding);
        self.include(lin.evaluation.worst_scenario);
        let mut rows = self.binding_rows;
        loop {
            self.last = 2 * (self.active.len() - 1) + usize::from(rows == ScenarioRows::All);
            let program = &mut self.programs[self.last];
            let status = program.solve(stage, lin, &self.active, out)?;
            let complete = self.active.len() == SCENARIOS && rows == ScenarioRows::All;
            // Out of time (only a deadline gives Clarabel a finite limit): no more programs.
            let out_of_time = status == SolveStatus::MaxTime;
            if out_of_time
                || status == SolveStatus::PrimalInfeasible
                || (complete && !status.is_usable())
            {
                return Ok(status);
            }
            if !status.is_usable() {
                self.active.clear();
                self.active.extend(0..SCENARIOS);
                rows = ScenarioRows::All;
                continue;
            }
            let gamma = program.gamma();
            match self.check(stage, lin, out, rows, gamma) {
                Missed::Nothing => return Ok(status),
                Missed::Rows => rows = ScenarioRows::All,
                Missed::Scenario(sigma) => self.include(sigma),
            }
        }
    }

    /// Checks every scenario's rows against the proposal `out` of a solve over `self.active`
    /// with `rows`, and records what binds.
    fn check(
        &mut self,
        stage: &Stage,
        lin: &Linearisation<'_>,
        out: &Plan,
        rows: ScenarioRows,
        gamma: f64,
    ) -> Missed {
        let mut most_missed: Option<(f64, usize)> = None;
        let mut rows_missed = false;
        self.binding.clear();
        self.binding_rows = ScenarioRows::Core;
        for sigma in 0..SCENARIOS {
            let excess = row_excess(stage, lin, out, sigma, gamma);
            if self.active.contains(&sigma) {
                match rows {
                    ScenarioRows::Core => rows_missed |= excess.bounds_and_consistency > SLACK,
                    ScenarioRows::All if excess.bounds_and_consistency >= -NEAR_BINDING => {
                        self.binding_rows = ScenarioRows::All;
                    }
                    ScenarioRows::All => {}
                }
                if excess.worst() >= -NEAR_BINDING {
                    self.binding.push(sigma);
                }
            } else if excess.worst() > SLACK
                && most_missed.is_none_or(|(worst, _)| excess.worst() > worst)
            {
                most_missed = Some((excess.worst(), sigma));
            }
        }
        match (rows_missed, most_missed) {
            (true, _) => Missed::Rows,
            (false, Some((_, sigma))) => Missed::Scenario(sigma),
            (false, None) => Missed::Nothing,
        }
    }

    fn include(&mut self, sigma: usize) {
        if let Err(at) = self.active.binary_search(&sigma) {
            self.active.insert(at, sigma);
        }
    }

    /// The linearised model's prediction of the last proposal's worst-case cost.
    pub fn predicted_cost(&self) -> f64 {
        self.programs[self.last].predicted_cost()
    }
}

/// What a relaxed solution left out.
enum Missed {
    Nothing,
    /// A bound or consistency row of an included scenario.
    Rows,
    /// Rows of a scenario not included.
    Scenario(usize),
}

#[cfg(test)]
mod tests {
    use super::super::linearised::RowExcess;
    use super::super::plan::tests::thesis_stage;
    use super::super::plan::{Context, Evaluation};
    use super::super::program::TrustRegion;
    use super::*;

    /// One subproblem solved by generation and by the program over every scenario and row.
    #[derive(Debug)]
    struct Case {
        x0: [f64; 2],
        interval: usize,
        /// `(offset of the reference from the origin, Delta)`, or no consistency constraint.
        consistency: Option<([f64; 2], f64)>,
        neighbours: usize,
        u_max: f64,
    }

    /// Solves `case` over every scenario and row, then by generation, and checks that both
    /// reach the same optimum and that the generated proposal meets every row. (The proposals
    /// themselves may differ: scenarios below the worst cost leave the later policy
    /// coefficients free but for the regulariser.) Returns the generation's last program.
    fn assert_generation_matches(case: &Case) -> usize {
        let stage = Stage {
            u_max: case.u_max,
            ..thesis_stage()
        };
        let mut ctx = Context {
            x0: case.x0,
            neighbours: (0..case.neighbours)
                .map(|j| vec![[0.3 * j as f64 - 0.2, 0.1]; stage.horizon])
                .collect(),
            ..Context::default()
        };
        if let Some((offset, bound)) = case.consistency {
            ctx.consistency_reference = Some(vec![offset; stage.horizon + 1]);
            ctx.consistency_bound = bound;
        }
        let mut plan = Plan::terminal(stage.horizon);
        plan.interval = case.interval;
        let mut evaluation = Evaluation::default();
        stage.evaluate(&plan, &ctx, &mut evaluation);
        let lin = Linearisation {
            plan: &plan,
            evaluation: &evaluation,
            ctx: &ctx,
            trust: TrustRegion {
                input: 8.0,
                policy: [2.0, 2.0, 4.0],
            },
        };
        let mut full = Program::new(&stage, &lin, SCENARIOS, ScenarioRows::All).unwrap();
        let mut full_plan = plan.clone();
        let all: Vec<usize> = (0..SCENARIOS).collect();
        assert!(full
            .solve(&stage, &lin, &all, &mut full_plan)
            .unwrap()
            .is_usable());
        // The check agrees with the program's own rows: the full solution meets them all, and
        // the worst scenario's cost binds its epigraph.
        let excess = |proposal: &Plan, gamma: f64| -> Vec<RowExcess> {
            (0..SCENARIOS)
                .map(|sigma| row_excess(&stage, &lin, proposal, sigma, gamma))
                .collect()
        };
        let full_excess = excess(&full_plan, full.gamma());
        assert!(
            full_excess.iter().all(|e| e.worst() <= SLACK),
            "{full_excess:?}"
        );
        let binding = full_excess
            .iter()
            .map(|e| e.cost_and_terminal)
            .fold(f64::MIN, f64::max);
        assert!(binding.abs() <= 1e-5, "{full_excess:?}");

        let mut generation = ScenarioPrograms::new(&stage, &lin).unwrap();
        let mut generated = plan.clone();
        assert!(generation
            .solve(&stage, &lin, &mut generated)
            .unwrap()
            .is_usable());
        let (full_cost, cost) = (full.predicted_cost(), generation.predicted_cost());
        assert!(
            (full_cost - cost).abs() <= 1e-5 * full_cost.max(1.0),
            "{full_cost} vs {cost}"
        );
        let gamma = generation.programs[generation.last].gamma();
        let generated_excess = excess(&generated, gamma);
        assert!(
            generated_excess.iter().all(|e| e.worst() <= SLACK),
            "{generated_excess:?}"
        );
        generation.last
    }

    #[test]
    fn generation_solves_the_full_subproblem() {
        let case = |x0, interval, consistency, u_max| Case {
            x0,
            interval,
            consistency,
            neighbours: 1,
            u_max,
        };
        let tight = Some(([0.3, 0.2], 0.8));
        // (case, whether bound or consistency rows must be added, whether scenarios must be)
        for (case, rows_added, scenarios_added) in [
            (case([1.5, 0.7], 1, None, 4.0), false, true),
            (
                case([0.05, -0.005], 4, Some(([0.0; 2], 3.58)), 4.0),
                false,
                true,
            ),
            (case([0.0, 0.0], 1, None, 1.0), false, true),
            (case([-1.9, 0.0], 1, None, 1.0), true, false),
            (case([1.0, -1.5], 2, tight, 4.0), true, true),
            (case([1.0, 0.0], 2, tight, 4.0), true, true),
        ] {
            let last = assert_generation_matches(&case);
            let (count, rows) = (last / 2 + 1, last % 2 == 1);
            assert_eq!(rows, rows_added, "{:?}: last program {last}", case.x0);
            assert_eq!(
                count > 1,
                scenarios_added,
                "{:?}: last program {last}",
                case.x0
            );
        }
    }
}
