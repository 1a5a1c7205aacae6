//! A controller made artificially slow, to test compute budgets with real kinds in real
//! processes: each step first waits as a slow solver would compute, then runs the controller.
//!
//! The wait ends at the step's deadline if that comes first (as a solver given a time limit
//! stops), so the controller then finds its deadline passed and returns what its kind returns
//! for a step cut short. Without a budget the step simply takes the extra time.
//!
//! Only tests turn it on: `DMPC_TEST_SLOW_STEP_MS=<ms>` in an agent's environment (`fleet run`
//! passes its own on to every agent it starts; [`from_env`]), or [`Slowed::new`] directly.

use std::time::{Duration, Instant};

use kind::{Controller, ControllerError, StepContext, StepOutcome};
use nalgebra::DVector;

/// The environment variable that slows every step of an agent's controller, milliseconds.
pub const SLOW_STEP_ENV: &str = "DMPC_TEST_SLOW_STEP_MS";
/// Largest slow-down the variable accepts (a minute per step).
const MAX_SLOW_STEP_MS: f64 = 60_000.0;

/// `inner`, each step `extra` slower (or until its deadline).
pub struct Slowed<C: ?Sized> {
    extra: Duration,
    inner: Box<C>,
}

impl<C: ?Sized> std::fmt::Debug for Slowed<C> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Slowed")
            .field("extra", &self.extra)
            .finish_non_exhaustive()
    }
}

impl<C: Controller + ?Sized> Slowed<C> {
    pub fn new(inner: Box<C>, extra: Duration) -> Self {
        Self { extra, inner }
    }
}

/// The slow-down [`SLOW_STEP_ENV`] asks for, if it is set: a number of milliseconds in
/// `0..=60000`, else an error naming the variable.
pub fn from_env() -> Result<Option<Duration>, ControllerError> {
    let Some(text) = std::env::var_os(SLOW_STEP_ENV) else {
        return Ok(None);
    };
    let parsed = text.to_str().and_then(|t| t.trim().parse::<f64>().ok());
    match parsed {
        Some(ms) if (0.0..=MAX_SLOW_STEP_MS).contains(&ms) => {
            Ok(Some(Duration::from_secs_f64(ms / 1000.0)))
        }
        _ => Err(ControllerError::invalid(
            SLOW_STEP_ENV,
            format!("is {text:?}, must be a number of milliseconds in 0..={MAX_SLOW_STEP_MS}"),
        )),
    }
}

impl<C: Controller + ?Sized> Controller for Slowed<C> {
    fn initial_broadcast(&self, initial_state: &DVector<f64>) -> Vec<DVector<f64>> {
        self.inner.initial_broadcast(initial_state)
    }

    fn step(&mut self, ctx: &StepContext<'_>) -> Result<StepOutcome, ControllerError> {
        let started = Instant::now();
        let slow_until = started + self.extra;
        let wake = ctx
            .deadline
            .map_or(slow_until, |deadline| deadline.min(slow_until));
        std::thread::sleep(wake.saturating_duration_since(started));
        let mut outcome = self.inner.step(ctx)?;
        // The step's time as the reports show it includes the wait.
        let waited = u64::try_from(wake.saturating_duration_since(started).as_micros());
        outcome.solve_time_us = outcome
            .solve_time_us
            .saturating_add(waited.unwrap_or(u64::MAX));
        Ok(outcome)
    }

    fn name(&self) -> &'static str {
        self.inner.name()
    }

    fn recycle(&mut self, outcome: StepOutcome) {
        self.inner.recycle(outcome);
    }

    fn broadcast_dim(&self, state_dim: usize) -> usize {
        self.inner.broadcast_dim(state_dim)
    }

    fn diagnostics(&self) -> Option<Vec<u8>> {
        self.inner.diagnostics()
    }

    fn ancillary_points(&self) -> Option<usize> {
        self.inner.ancillary_points()
    }

    fn drops_aged_neighbours(&self) -> bool {
        self.inner.drops_aged_neighbours()
    }
}
