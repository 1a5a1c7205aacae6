//! Table 5.1's mean square errors, two ways. The thesis does not define its MSE; the book
//! companion's plotting script (MPC4AMVs `CH6/II_plot.m`) computes, per axis, the mean over the
//! samples `t = 0..15 s` of the **sum over the three AUVs** of the squared error
//! `x_i - x_r - d_ir,x`, `y_i - y_r - d_ir,y`, `psi_i - psi_r` (heading not wrapped), and scores
//! the auxiliary law on its ESO's estimates `eta_hat` rather than on the true states. This
//! module gives that ([`authors_mse`]) beside the mean over the run and the AUVs with the
//! heading wrapped ([`mse`]), which is a third of the sum for three AUVs when the heading error
//! stays within a half turn. The script has 151 samples (`t = 0..15 s`); a run here has 150, the
//! ticks `t = 0..14.9 s` at which the plant logs a state and the agents step (the state after
//! the last input is not a tick).

use std::collections::BTreeMap;

use kind::TrajectoryRecord;

use crate::auv::wrap_angle;
use crate::diagnostics::Reported;
use crate::params::{DlmpcMode, DlmpcSection};
use crate::setup::reference_at;

/// Mean over the run and the AUVs of the squared tracking error per axis, heading wrapped.
pub fn mse(spec: &DlmpcSection, rows: &[TrajectoryRecord]) -> [f64; 3] {
    let errors = tracking_errors(spec, rows);
    let count = errors.len() as f64;
    std::array::from_fn(|axis| {
        if errors.is_empty() {
            f64::NAN
        } else {
            errors.iter().map(|e| e.state[axis].powi(2)).sum::<f64>() / count
        }
    })
}

/// The tracking errors `(x - x_ir, y - y_ir, wrap_angle(psi - psi_r))` as records, for the
/// stacked figure (thesis Figure 5.9).
pub fn tracking_errors(spec: &DlmpcSection, rows: &[TrajectoryRecord]) -> Vec<TrajectoryRecord> {
    let offsets: BTreeMap<u16, [f64; 2]> = spec.offsets().into_iter().collect();
    let leader = spec.reference;
    rows.iter()
        .filter(|r| r.state.len() >= 3)
        .filter_map(|r| {
            let p = reference_at(&leader, r.time_s, *offsets.get(&r.vessel)?);
            Some(TrajectoryRecord {
                state: vec![
                    r.state[0] - p.eta[0],
                    r.state[1] - p.eta[1],
                    wrap_angle(r.state[2] - p.eta[2]),
                ],
                ..r.clone()
            })
        })
        .collect()
}

/// Which poses the authors' formula scores.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scored {
    /// The plant's true states, every tick it logged.
    PlantStates,
    /// The ESO's estimates `eta_hat(t_k)` the agents reported, one per step, for the auxiliary
    /// law with the ESO (the companion script's `hat_Xa`).
    EsoEstimates,
}

impl Scored {
    pub fn label(self) -> &'static str {
        match self {
            Self::PlantStates => "plant states",
            Self::EsoEstimates => "ESO estimates",
        }
    }
}

/// What [`authors_mse`] found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AuthorsMse {
    /// Per axis `x, y, psi`: mean over the samples of the sum over the AUVs of the squared
    /// error; NaN without samples.
    pub value: [f64; 3],
    /// Ticks at which every AUV had a pose.
    pub samples: usize,
    pub scored: Scored,
}

/// What the scenario runs decides what is scored: the auxiliary law with the ESO on the
/// estimates, everything else on the plant's states.
pub fn authors_scored(spec: &DlmpcSection) -> Scored {
    if spec.mode == DlmpcMode::Auxiliary && spec.use_observer {
        Scored::EsoEstimates
    } else {
        Scored::PlantStates
    }
}

/// The companion script's formula over the poses `(tick, time_s, vessel, [x, y, psi])`; only
/// ticks at which every vessel of `spec.formation` has a pose count.
pub fn authors_mse_of(
    spec: &DlmpcSection,
    poses: impl IntoIterator<Item = (u64, f64, u16, [f64; 3])>,
    scored: Scored,
) -> AuthorsMse {
    let offsets: BTreeMap<u16, [f64; 2]> = spec.offsets().into_iter().collect();
    // Per tick: how many AUVs, and the sums of their squared errors.
    let mut by_tick: BTreeMap<u64, (usize, [f64; 3])> = BTreeMap::new();
    for (tick, time_s, vessel, pose) in poses {
        let Some(offset) = offsets.get(&vessel) else {
            continue;
        };
        let p = reference_at(&spec.reference, time_s, *offset);
        let entry = by_tick.entry(tick).or_default();
        entry.0 += 1;
        for ((sum, pose), reference) in entry.1.iter_mut().zip(pose).zip(p.eta) {
            *sum += (pose - reference).powi(2);
        }
    }
    let complete: Vec<[f64; 3]> = by_tick
        .into_values()
        .filter(|(count, _)| *count == offsets.len())
        .map(|(_, sums)| sums)
        .collect();
    let samples = complete.len();
    let value = std::array::from_fn(|axis| {
        if samples == 0 {
            f64::NAN
        } else {
            complete.iter().map(|s| s[axis]).sum::<f64>() / samples as f64
        }
    });
    AuthorsMse {
        value,
        samples,
        scored,
    }
}

/// [`authors_mse_of`] on what [`authors_scored`] says: the plant's rows or the agents' reports.
pub fn authors_mse(
    spec: &DlmpcSection,
    rows: &[TrajectoryRecord],
    reports: &[Reported],
    sampling_period_s: f64,
) -> AuthorsMse {
    let scored = authors_scored(spec);
    match scored {
        Scored::PlantStates => authors_mse_of(
            spec,
            rows.iter().filter(|r| r.state.len() >= 3).map(|r| {
                (
                    r.tick,
                    r.time_s,
                    r.vessel,
                    [r.state[0], r.state[1], r.state[2]],
                )
            }),
            scored,
        ),
        Scored::EsoEstimates => authors_mse_of(
            spec,
            reports.iter().filter_map(|r| {
                let e = r.values.position_estimate.get(..3)?;
                let time_s = r.tick as f64 * sampling_period_s;
                Some((r.tick, time_s, r.agent, [e[0], e[1], e[2]]))
            }),
            scored,
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn section() -> DlmpcSection {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/ch5-base.toml");
        let text = std::fs::read_to_string(path).expect("ch5-base.toml");
        let doc: toml::Table = toml::from_str(&text).expect("toml");
        let mut controller = doc["controller"].clone();
        if let Some(table) = controller.as_table_mut() {
            table.remove("kind");
        }
        controller.try_into().expect("a dlmpc section")
    }

    fn row(tick: u64, vessel: u16, state: [f64; 3]) -> TrajectoryRecord {
        TrajectoryRecord {
            tick,
            time_s: tick as f64 * 0.1,
            vessel,
            state: state.to_vec(),
            input: vec![0.0; 3],
            disturbance: vec![0.0; 3],
            substeps: None,
        }
    }

    /// Two ticks, three AUVs, errors chosen by hand around the leader (5.30), one heading error
    /// beyond a half turn; vessel 2 misses tick 2, which therefore does not count.
    #[test]
    fn the_authors_formula_sums_over_the_auvs_and_leaves_the_heading_unwrapped() {
        let spec = section();
        let leader = |tick: u64, id: u16| {
            let d = spec.offsets()[usize::from(id) - 1].1;
            reference_at(&spec.reference, tick as f64 * 0.1, d).eta
        };
        // (tick, vessel, error x, error y, error psi)
        let errors = [
            (0, 1, 0.1, -0.2, 0.0),
            (0, 2, 0.3, 0.0, 0.5),
            (0, 3, -0.4, 0.2, 4.0),
            (1, 1, 0.0, 0.1, -0.1),
            (1, 2, 0.2, 0.2, 0.2),
            (1, 3, 0.1, -0.3, 0.0),
            (2, 1, 5.0, 5.0, 5.0),
        ];
        let rows: Vec<TrajectoryRecord> = errors
            .iter()
            .map(|&(tick, id, ex, ey, ep)| {
                let p = leader(tick, id);
                row(tick, id, [p[0] + ex, p[1] + ey, p[2] + ep])
            })
            .collect();
        let got = authors_mse(&spec, &rows, &[], 0.1);
        // Tick 0: x 0.01 + 0.09 + 0.16 = 0.26, y 0.04 + 0 + 0.04 = 0.08, psi 0 + 0.25 + 16 = 16.25;
        // tick 1: x 0 + 0.04 + 0.01 = 0.05, y 0.01 + 0.04 + 0.09 = 0.14, psi 0.01 + 0.04 + 0 = 0.05.
        let by_hand = [
            (0.26 + 0.05) / 2.0,
            (0.08 + 0.14) / 2.0,
            (16.25 + 0.05) / 2.0,
        ];
        assert_eq!(got.samples, 2);
        assert_eq!(got.scored, Scored::PlantStates);
        for axis in 0..3 {
            assert!(
                (got.value[axis] - by_hand[axis]).abs() < 1e-12,
                "axis {axis}: {:?} vs {by_hand:?}",
                got.value
            );
        }
        // The mean over AUVs wraps 4 and 5 rad to 4 - 2 pi and 5 - 2 pi and divides by the 7
        // rows it has.
        let mean = mse(&spec, &rows);
        let wrapped = |a: f64| (a - std::f64::consts::TAU).powi(2);
        let psi = (0.25 + wrapped(4.0) + 0.01 + 0.04 + wrapped(5.0)) / 7.0;
        assert!((mean[2] - psi).abs() < 1e-12, "{mean:?}");
    }
}
