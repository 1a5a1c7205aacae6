//! The coordinator: the only reader of the scenario file. It creates the run's services, serves
//! every process its part of the scenario ([`serve`]), collects what the plant and the agents
//! report ([`collect`]), and writes the results directory ([`results`], [`metrics`],
//! [`figures`]). [`progress`] is its stdout protocol with `fleet`.

pub mod collect;
pub mod fault_control;
pub mod figures;
pub mod metrics;
pub mod progress;
pub mod results;
pub mod results_clock;
pub mod results_dir;
mod results_kind;
pub mod results_stream;
pub mod serve;
#[cfg(test)]
mod test_fleet;
