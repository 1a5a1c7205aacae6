//! Vessels: ids, initial states, neighbour lists, weights, disturbances.

use std::collections::{BTreeMap, BTreeSet};

use crate::error::FieldError;
use crate::limits::MAX_VESSELS;
use crate::raw::{RawDisturbance, RawVessel};
use crate::types::{DisturbanceSpec, ModelSpec, Vessel};
use crate::validate::matrix::{non_negative_vector_of, vector, vector_of};

/// Length of the disturbance vectors, how an error names it, and the model's own disturbances.
#[derive(Debug, Clone)]
pub(crate) struct DisturbanceDim<'a> {
    pub len: usize,
    pub what: String,
    /// The model's `kind`.
    pub model: &'static str,
    pub kinds: &'a kind::Registry,
}

/// The model's disturbance dimension: n, unless the model names its own components.
pub(crate) fn disturbance_dim<'a>(
    model: &ModelSpec,
    kinds: &'a kind::Registry,
) -> DisturbanceDim<'a> {
    let model_name = model.kind_name();
    let len = model.disturbance_dim();
    let what = match &model.shape.disturbance {
        Some(own) => {
            let names: Vec<&str> = own.iter().map(|q| &*q.name).collect();
            format!("{len} (the {model_name}'s d = [{}])", names.join(", "))
        }
        None => format!("n = {len} (the state dimension)"),
    };
    DisturbanceDim {
        len,
        what,
        model: model_name,
        kinds,
    }
}

/// The validated fleet plus where each vessel was in the file, because error
/// messages must point at `vessel[i]` (file order) while [`Vessel`]s are
/// sorted by id.
#[derive(Debug)]
pub(crate) struct Fleet {
    /// Sorted by id.
    pub vessels: Vec<Vessel>,
    /// id → index in the file's `[[vessel]]` array.
    pub file_index: BTreeMap<u16, usize>,
}

impl Fleet {
    /// The field path of a vessel, e.g. `vessel[2]`.
    pub fn path(&self, id: u16) -> String {
        match self.file_index.get(&id) {
            Some(i) => format!("vessel[{i}]"),
            None => "vessel".to_string(),
        }
    }

    pub fn get(&self, id: u16) -> Option<&Vessel> {
        self.vessels
            .binary_search_by_key(&id, |v| v.id)
            .ok()
            .and_then(|i| self.vessels.get(i))
    }
}

/// Validates all vessels against the state dimension `n` and the disturbance dimension `d`;
/// `model_vessels` are their own tables of the model's parameters, by file index (empty when
/// the model has none).
pub(crate) fn build(
    raw: Vec<RawVessel>,
    mut model_vessels: Vec<Vec<u8>>,
    (n, d): (usize, DisturbanceDim<'_>),
) -> Result<Fleet, FieldError> {
    check_count(raw.len())?;
    let file_index = index_ids(&raw)?;
    model_vessels.resize(raw.len(), Vec::new());
    let mut vessels = raw
        .into_iter()
        .zip(model_vessels)
        .enumerate()
        .map(|(i, (v, model_vessel))| {
            let mut vessel = build_vessel(v, &format!("vessel[{i}]"), (n, &d), &file_index)?;
            vessel.model_vessel = model_vessel;
            vessel.file_index = i;
            Ok(vessel)
        })
        .collect::<Result<Vec<_>, FieldError>>()?;
    vessels.sort_by_key(|v| v.id);
    Ok(Fleet {
        vessels,
        file_index,
    })
}

pub(crate) fn check_count(count: usize) -> Result<(), FieldError> {
    if count == 0 {
        return Err(FieldError::new(
            "vessel",
            "the fleet is empty: add at least one [[vessel]] table",
        ));
    }
    if count > MAX_VESSELS {
        let reason = format!("the fleet has {count} vessels, at most {MAX_VESSELS} are supported");
        return Err(FieldError::new("vessel", reason));
    }
    Ok(())
}

/// Maps ids to file positions, rejecting id 0 (reserved, so "no vessel" can
/// be encoded on the wire) and duplicates.
fn index_ids(raw: &[RawVessel]) -> Result<BTreeMap<u16, usize>, FieldError> {
    let mut index = BTreeMap::new();
    for (i, vessel) in raw.iter().enumerate() {
        let field = format!("vessel[{i}].id");
        if vessel.id == 0 {
            return Err(FieldError::new(field, "must be in 1..=65535, got 0"));
        }
        if let Some(previous) = index.insert(vessel.id, i) {
            let reason = format!(
                "duplicate vessel id {} (also used by vessel[{previous}])",
                vessel.id
            );
            return Err(FieldError::new(field, reason));
        }
    }
    Ok(index)
}

fn build_vessel(
    raw: RawVessel,
    path: &str,
    (n, d): (usize, &DisturbanceDim<'_>),
    ids: &BTreeMap<u16, usize>,
) -> Result<Vessel, FieldError> {
    let initial_state = vector(&raw.initial_state, n, &format!("{path}.initial_state"))?;
    check_neighbours(raw.id, &raw.neighbours, ids, &format!("{path}.neighbours"))?;
    let weights = weights(
        raw.weights,
        raw.neighbours.len(),
        &format!("{path}.weights"),
    )?;
    let disturbance = match raw.disturbance {
        None => DisturbanceSpec::None,
        Some(value) => disturbance(value, d, &format!("{path}.disturbance"))?,
    };
    Ok(Vessel {
        id: raw.id,
        initial_state,
        neighbours: raw.neighbours.into_iter().zip(weights).collect(),
        disturbance,
        model_vessel: Vec::new(),
        file_index: 0,
    })
}

fn check_neighbours(
    id: u16,
    neighbours: &[u16],
    ids: &BTreeMap<u16, usize>,
    field: &str,
) -> Result<(), FieldError> {
    let mut seen = BTreeSet::new();
    for &j in neighbours {
        if j == id {
            return Err(FieldError::new(
                field,
                format!("vessel {id} lists itself (self-loops are not allowed)"),
            ));
        }
        if !ids.contains_key(&j) {
            return Err(FieldError::new(field, format!("vessel {j} does not exist")));
        }
        if !seen.insert(j) {
            return Err(FieldError::new(
                field,
                format!("vessel {j} is listed twice"),
            ));
        }
    }
    Ok(())
}

/// Explicit weights a_ij must match the neighbour list; the default is the
/// uniform average a_ij = 1/|N_i| used throughout thesis ch. 2.
fn weights(raw: Option<Vec<f64>>, count: usize, field: &str) -> Result<Vec<f64>, FieldError> {
    let Some(weights) = raw else {
        // count >= 1 here whenever the result is used (zip with neighbours).
        return Ok(vec![1.0 / count.max(1) as f64; count]);
    };
    if weights.len() != count {
        let reason = format!(
            "has {} entries, expected {count} (one per neighbour)",
            weights.len()
        );
        return Err(FieldError::new(field, reason));
    }
    if let Some((i, w)) = weights
        .iter()
        .enumerate()
        .find(|(_, w)| !(w.is_finite() && **w > 0.0))
    {
        return Err(FieldError::new(
            field,
            format!("entry {i} is {w}, weights must be > 0"),
        ));
    }
    Ok(weights)
}

/// A disturbance the fleet's model evaluates itself; another model's is refused naming it.
fn own_disturbance(
    name: String,
    d: &DisturbanceDim<'_>,
    path: &str,
) -> Result<DisturbanceSpec, FieldError> {
    match d.kinds.disturbance_owner(&name) {
        Some(owner) if owner.name() == d.model => Ok(DisturbanceSpec::Model(name)),
        owner => {
            let owner = owner.map_or("another", |o| o.name());
            Err(FieldError::new(
                format!("{path}.kind"),
                format!("{name} needs the {owner} model, the model is `{}`", d.model),
            ))
        }
    }
}

fn disturbance(
    value: toml::Value,
    d: &DisturbanceDim<'_>,
    path: &str,
) -> Result<DisturbanceSpec, FieldError> {
    let field = |name: &str| format!("{path}.{name}");
    let (len, what) = (d.len, d.what.as_str());
    Ok(match RawDisturbance::decode(value, path, d.kinds)? {
        RawDisturbance::None => DisturbanceSpec::None,
        RawDisturbance::Model(name) => own_disturbance(name, d, path)?,
        RawDisturbance::Sine(sine) => DisturbanceSpec::Sine {
            amplitude: non_negative_vector_of(&sine.amplitude, len, what, &field("amplitude"))?,
            angular_frequency: vector_of(
                &sine.angular_frequency,
                len,
                what,
                &field("angular_frequency"),
            )?,
            phase: match sine.phase {
                Some(phase) => vector_of(&phase, len, what, &field("phase"))?,
                None => nalgebra::DVector::zeros(len),
            },
        },
        RawDisturbance::Uniform(uniform) => DisturbanceSpec::Uniform {
            bound: non_negative_vector_of(&uniform.bound, len, what, &field("bound"))?,
        },
    })
}
