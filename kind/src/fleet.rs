//! The fleet a kind's section is validated against, and that its results are computed over:
//! dimensions, timing, the input bound, the vessels with their neighbours, the links' delays.

use crate::section::FieldError;

/// `controller.kind`: the controller kind `controller` needs one of `models`, the fleet has
/// `model`.
pub fn model_mismatch(controller: &str, models: &[&str], model: &str) -> FieldError {
    let needs: Vec<String> = models.iter().map(|m| format!("`{m}`")).collect();
    FieldError::new(
        "controller.kind",
        format!(
            "`{controller}` needs model.kind = {}, but the model is `{model}`",
            needs.join(" or ")
        ),
    )
}

/// One vessel of the fleet.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetVessel {
    /// In `1..=65535`, unique.
    pub id: u16,
    /// Its place in the scenario's `[[vessel]]` list, which error messages name.
    pub file_index: usize,
    /// Length `state_dim`.
    pub initial_state: Vec<f64>,
    /// `(neighbour id, weight a_ij > 0)`, in file order.
    pub neighbours: Vec<(u16, f64)>,
    /// The vessel's own table of the model's parameters, the model kind's bytes (empty when
    /// the kind has none, `ModelKind::VESSEL_KEY`).
    pub model_vessel: Vec<u8>,
}

impl FleetVessel {
    /// The path of one of the vessel's fields in the scenario (`vessel[2].neighbours`).
    pub fn field(&self, name: &str) -> String {
        format!("vessel[{}].{name}", self.file_index)
    }
}

/// One directed link `from -> to` (`from` is a neighbour of `to`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FleetLink {
    pub from: u16,
    pub to: u16,
    /// The largest delay a message on it can have, in ticks (`>= 1`).
    pub max_delay_ticks: u32,
}

/// What a scenario says of its fleet, already validated.
#[derive(Debug, Clone, PartialEq)]
pub struct Fleet {
    /// The model's `kind` (`[model] kind = ...`).
    pub model: String,
    /// The model's section bytes: a controller kind that predicts with the model decodes them
    /// with the model kind's own `Params`.
    pub model_params: Vec<u8>,
    pub state_dim: usize,
    pub input_dim: usize,
    /// `T`, seconds, > 0.
    pub sampling_period_s: f64,
    pub duration_ticks: u64,
    /// The bound on every vessel's `||u||_inf`, > 0.
    pub input_bound_inf: f64,
    /// Sorted by id.
    pub vessels: Vec<FleetVessel>,
    /// Sorted by `(to, from)`.
    pub links: Vec<FleetLink>,
}

impl Fleet {
    /// The largest delay over all links (1 without links).
    pub fn max_delay_ticks(&self) -> u32 {
        self.links
            .iter()
            .map(|l| l.max_delay_ticks)
            .max()
            .unwrap_or(1)
    }

    /// Requires the fleet's model to be one of `models`, which the controller kind `controller`
    /// predicts with: otherwise an error on `controller.kind` that names both.
    pub fn require_model(&self, controller: &str, models: &[&str]) -> Result<(), FieldError> {
        if models.contains(&self.model.as_str()) {
            return Ok(());
        }
        Err(model_mismatch(controller, models, &self.model))
    }

    /// The vessel `id`, if it is in the fleet.
    pub fn vessel(&self, id: u16) -> Option<&FleetVessel> {
        self.vessels
            .binary_search_by_key(&id, |v| v.id)
            .ok()
            .and_then(|i| self.vessels.get(i))
    }
}
