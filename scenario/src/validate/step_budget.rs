//! The compute budget per step: `[controller] step_budget_ms` (split off before the kind
//! decodes its section) and each vessel's own `step_budget_ms`.

use std::collections::BTreeMap;

use crate::error::FieldError;
use crate::limits::{MAX_STEP_BUDGET_MS, MIN_STEP_BUDGET_MS};
use crate::raw::{split_step_budget, RawVessel, STEP_BUDGET_KEY};
use crate::types::StepBudget;

/// Each vessel's own budget as the file gives it: `(id, ms)` in file order.
pub(super) fn of_vessels(vessels: &[RawVessel]) -> Vec<(u16, Option<f64>)> {
    vessels.iter().map(|v| (v.id, v.step_budget_ms)).collect()
}

/// Takes the fleet's budget out of `controller` and checks it and every vessel's
/// ([`of_vessels`]).
pub(super) fn build(
    controller: &mut toml::Value,
    vessels: &[(u16, Option<f64>)],
) -> Result<StepBudget, FieldError> {
    let fleet_ms = split_step_budget(controller)?
        .map(|ms| check(ms, &format!("controller.{STEP_BUDGET_KEY}")))
        .transpose()?;
    let mut vessel_ms = BTreeMap::new();
    for (index, &(id, ms)) in vessels.iter().enumerate() {
        if let Some(ms) = ms {
            let ms = check(ms, &format!("vessel[{index}].{STEP_BUDGET_KEY}"))?;
            vessel_ms.insert(id, ms);
        }
    }
    Ok(StepBudget {
        fleet_ms,
        vessel_ms,
    })
}

fn check(ms: f64, field: &str) -> Result<f64, FieldError> {
    super::real_in_range(ms, (MIN_STEP_BUDGET_MS, MAX_STEP_BUDGET_MS), "ms", field)
}
