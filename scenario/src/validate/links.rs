//! Communication links and their delays, and the graph properties a controller kind's
//! analysis may need (`ControllerKind::needs_connected_undirected_graph`).

use std::collections::{BTreeMap, BTreeSet, VecDeque};

use crate::error::FieldError;
use crate::limits::MAX_DELAY_TICKS;
use crate::raw::{RawCommunication, RawDelay};
use crate::types::{DelaySpec, Link};
use crate::validate::fleet::Fleet;

/// Builds one link j->i for every j in N_i, with the default delay unless a
/// `[[communication.link]]` entry overrides it. Sorted by `(to, from)`.
pub(crate) fn build(raw: RawCommunication, fleet: &Fleet) -> Result<Vec<Link>, FieldError> {
    let default = match raw.delay {
        Some(value) => delay(value, "communication.delay")?,
        None => DelaySpec::default(),
    };
    let overrides = overrides(raw.link, fleet)?;
    let mut links: Vec<Link> = fleet
        .vessels
        .iter()
        .flat_map(|v| v.neighbours.iter().map(move |&(j, _)| (j, v.id)))
        .map(|(from, to)| Link {
            from,
            to,
            delay: overrides.get(&(from, to)).copied().unwrap_or(default),
        })
        .collect();
    links.sort_by_key(|l| (l.to, l.from));
    Ok(links)
}

/// Per-link overrides keyed by `(from, to)`. Each must name an existing edge
/// (a typo would otherwise silently leave the default delay in place) and
/// appear only once.
fn overrides(
    raw: Vec<crate::raw::RawLink>,
    fleet: &Fleet,
) -> Result<BTreeMap<(u16, u16), DelaySpec>, FieldError> {
    let mut out = BTreeMap::new();
    let mut first_seen = BTreeMap::new();
    for (k, link) in raw.into_iter().enumerate() {
        let path = format!("communication.link[{k}]");
        check_edge(link.from, link.to, fleet, &path)?;
        let spec = delay(link.delay, &format!("{path}.delay"))?;
        if let Some(previous) = first_seen.insert((link.from, link.to), k) {
            let reason = format!(
                "link {}->{} is already overridden by communication.link[{previous}]",
                link.from, link.to
            );
            return Err(FieldError::new(path, reason));
        }
        out.insert((link.from, link.to), spec);
    }
    Ok(out)
}

fn check_edge(from: u16, to: u16, fleet: &Fleet, path: &str) -> Result<(), FieldError> {
    for (id, name) in [(from, "from"), (to, "to")] {
        if fleet.get(id).is_none() {
            return Err(FieldError::new(
                format!("{path}.{name}"),
                format!("vessel {id} does not exist"),
            ));
        }
    }
    let listed = fleet
        .get(to)
        .is_some_and(|v| v.neighbours.iter().any(|&(j, _)| j == from));
    if !listed {
        let reason = format!(
            "there is no link {from}->{to}: vessel {to} does not list {from} in its neighbours"
        );
        return Err(FieldError::new(path, reason));
    }
    Ok(())
}

/// Decodes and range-checks a delay. τ >= 1 because in this project τ = 1
/// already means "no delay" (data of tick k is used at tick k+1).
pub(crate) fn delay(value: toml::Value, path: &str) -> Result<DelaySpec, FieldError> {
    match RawDelay::decode(value, path)? {
        RawDelay::Fixed { ticks } => {
            ticks_in_range(ticks, &format!("{path}.ticks"))?;
            Ok(DelaySpec::Fixed { ticks })
        }
        RawDelay::Uniform {
            min_ticks,
            max_ticks,
        } => {
            ticks_in_range(min_ticks, &format!("{path}.min_ticks"))?;
            ticks_in_range(max_ticks, &format!("{path}.max_ticks"))?;
            if min_ticks > max_ticks {
                let reason =
                    format!("min_ticks = {min_ticks} is greater than max_ticks = {max_ticks}");
                return Err(FieldError::new(format!("{path}.min_ticks"), reason));
            }
            Ok(DelaySpec::Uniform {
                min_ticks,
                max_ticks,
            })
        }
    }
}

fn ticks_in_range(ticks: u32, field: &str) -> Result<(), FieldError> {
    if ticks == 0 {
        return Err(FieldError::new(
            field,
            "must be >= 1 (a delay of 1 tick means \"no delay\")",
        ));
    }
    if ticks > MAX_DELAY_TICKS {
        return Err(FieldError::new(
            field,
            format!("is {ticks}, at most {MAX_DELAY_TICKS} ticks"),
        ));
    }
    Ok(())
}

/// `j ∈ N_i ⇔ i ∈ N_j`, as the controller kind `kind` needs; reports the first one-way edge,
/// in file order so the message points where the user is reading.
pub(crate) fn check_undirected(fleet: &Fleet, kind: &str) -> Result<(), FieldError> {
    let mut by_file: Vec<_> = fleet.vessels.iter().collect();
    by_file.sort_by_key(|v| fleet.file_index.get(&v.id).copied());
    for vessel in by_file {
        for &(j, _) in &vessel.neighbours {
            let back = fleet
                .get(j)
                .is_some_and(|n| n.neighbours.iter().any(|&(k, _)| k == vessel.id));
            if !back {
                let reason = format!(
                    "lists vessel {j}, but vessel {j} does not list vessel {} \
                     (`{kind}` needs an undirected graph: j in N_i iff i in N_j)",
                    vessel.id
                );
                return Err(FieldError::new(
                    format!("{}.neighbours", fleet.path(vessel.id)),
                    reason,
                ));
            }
        }
    }
    Ok(())
}

/// Agreement of the whole fleet is only possible on a connected graph; the
/// error lists the vessels a search from the lowest id cannot reach.
pub(crate) fn check_connected(fleet: &Fleet) -> Result<(), FieldError> {
    let Some(start) = fleet.vessels.first().map(|v| v.id) else {
        return Ok(());
    };
    let mut reached = BTreeSet::from([start]);
    let mut queue = VecDeque::from([start]);
    while let Some(id) = queue.pop_front() {
        for &(j, _) in fleet
            .get(id)
            .map(|v| v.neighbours.as_slice())
            .unwrap_or_default()
        {
            if reached.insert(j) {
                queue.push_back(j);
            }
        }
    }
    let unreachable: Vec<String> = fleet
        .vessels
        .iter()
        .filter(|v| !reached.contains(&v.id))
        .map(|v| v.id.to_string())
        .collect();
    if unreachable.is_empty() {
        return Ok(());
    }
    let (noun, verb) = if unreachable.len() == 1 {
        ("vessel", "is")
    } else {
        ("vessels", "are")
    };
    let reason = format!(
        "the communication graph is not connected: {noun} {} {verb} unreachable from vessel {start}",
        unreachable.join(", ")
    );
    Err(FieldError::new("vessel", reason))
}
