//! A controller kind for the generic crates' own tests (feature `testing`): it has a section,
//! validation and a graph requirement like a real kind, so the scenario's rules can be tested
//! without naming any real kind. It never runs: `build` refuses, because nothing in it
//! computes an input.

use serde::{Deserialize, Serialize};

use crate::controller::{Controller, ControllerError};
use crate::fleet::Fleet;
use crate::registry::ControllerKind;
use crate::section::{in_range, positive, FieldError};
use msgs::coordinator_to_all::AgentSetup;

/// `[controller] kind = "probe"`.
#[derive(Debug)]
pub struct ProbeKind;

/// The probe's section: a horizon and a gain with ranges, and whether the kind asks for an
/// undirected, connected graph.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeSection {
    /// In `1..=100`.
    pub horizon: usize,
    /// Finite, > 0.
    pub gain: f64,
    /// Whether the scenario must check the graph for the probe.
    #[serde(default)]
    pub undirected_graph: bool,
}

impl ControllerKind for ProbeKind {
    const NAME: &'static str = "probe";
    type Params = ProbeSection;

    fn validate(params: &ProbeSection, _fleet: &Fleet) -> Result<(), FieldError> {
        in_range(params.horizon, 1, 100, "controller.horizon")?;
        positive(params.gain, "controller.gain")?;
        Ok(())
    }

    fn build(
        _params: &ProbeSection,
        _agent: &AgentSetup,
    ) -> Result<Box<dyn Controller>, ControllerError> {
        Err(ControllerError::invalid(
            "kind",
            "the probe kind only validates; it has no controller",
        ))
    }

    fn describe(params: &ProbeSection) -> String {
        format!("N={}", params.horizon)
    }

    fn needs_connected_undirected_graph(params: &ProbeSection) -> bool {
        params.undirected_graph
    }
}
