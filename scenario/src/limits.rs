//! Numeric limits enforced by validation.
//!
//! They are public so other crates (and error messages) can quote the same
//! numbers instead of duplicating them. Most exist to turn typos ("horizon =
//! 10000") into clear errors rather than hour-long runs or huge allocations.

/// Range of `sampling_period_s`, seconds: a microsecond to an hour.
pub const MIN_SAMPLING_PERIOD_S: f64 = 1e-6;
pub const MAX_SAMPLING_PERIOD_S: f64 = 3600.0;
/// Largest `input_bound.inf_norm`: beyond it no figure or solver is meaningful.
pub const MAX_INPUT_BOUND: f64 = 1e9;
/// Range of `clock.time_scale` (simulated seconds per wall second).
pub const MIN_TIME_SCALE: f64 = 1e-3;
pub const MAX_TIME_SCALE: f64 = 1e6;
/// Longest scenario `name`: it becomes part of the run id and of the results folder.
pub const MAX_NAME_LEN: usize = 64;
/// Upper bound on `duration_ticks`.
pub const MAX_DURATION_TICKS: u64 = 10_000_000;
/// Lower bound on `clock.tick_deadline_ms`.
pub const MIN_TICK_DEADLINE_MS: u64 = 1;
/// Upper bound on `clock.tick_deadline_ms` (10 minutes).
pub const MAX_TICK_DEADLINE_MS: u64 = 600_000;
/// Default of `clock.tick_deadline_ms`.
pub const DEFAULT_TICK_DEADLINE_MS: u64 = 5000;
/// Largest fleet (one process per vessel, so this is already generous).
pub const MAX_VESSELS: usize = 4096;
/// Largest `processes.agents_per_process`: the whole largest fleet in one process.
pub const MAX_AGENTS_PER_PROCESS: usize = MAX_VESSELS;
/// Largest MPC prediction horizon N.
pub const MAX_HORIZON: usize = 500;
/// Largest link delay in ticks.
pub const MAX_DELAY_TICKS: u32 = 1000;
/// Deepest chain of `base` files (child → base → base … at most this many bases).
pub const MAX_BASE_DEPTH: usize = 8;
/// Largest scenario file, bytes: a 4096-vessel fleet is well under 2 MiB; anything larger (or
/// endless, like `/dev/zero`) is not a scenario.
pub const MAX_FILE_BYTES: u64 = 16 << 20;
/// Relative tolerance of the symmetry check on weight matrices.
pub const SYMMETRY_RELATIVE_TOLERANCE: f64 = 1e-9;
/// Largest bound on the sequential-convex-programming iterations of the min-max controller.
pub const MAX_SCP_ITERATIONS: usize = 100;
/// Shortest wall-clock tick of a real-time run (`sampling_period_s / time_scale`): below it
/// the operating system's timers and the bus cannot keep a period.
pub const MIN_REALTIME_PERIOD_MS: f64 = 1.0;
/// Largest `|clock.drift_ppm|` (10 %).
pub const MAX_DRIFT_PPM: f64 = 1e5;
/// Largest `clock.offset_ms`, in periods (an agent that starts later misses the run).
pub const MAX_OFFSET_PERIODS: f64 = 100.0;
/// Range of `step_budget_ms` (`[controller]` or a vessel's): 10 microseconds, about the
/// resolution of a step's clock and of the operating system's scheduling, to 10 minutes (the
/// longest tick deadline).
pub const MIN_STEP_BUDGET_MS: f64 = 0.01;
pub const MAX_STEP_BUDGET_MS: f64 = 600_000.0;
