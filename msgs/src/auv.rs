//! The Chapter 5 AUV on the wire: its parameters travel in the setups. The model itself
//! (dynamics, current, integrator) is `models::auv`, shared by the plant and the agents.

pub use models::auv::*;

use crate::codec::{check_finite, ValidationError};

/// Finite parameters and a positive-definite inertia.
pub(crate) fn check(params: &AuvParams) -> Result<(), ValidationError> {
    let mut all = vec![params.mass, params.inertia_z];
    all.extend(params.added_mass);
    all.extend(params.linear_damping);
    all.extend(params.quadratic_damping);
    check_finite("model.auv", &all)?;
    if params.inertia().iter().any(|m| *m <= 0.0) {
        return Err(ValidationError::new("model.auv", "inertia not positive"));
    }
    Ok(())
}
