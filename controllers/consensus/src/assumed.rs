//! Assumed predicted trajectories (thesis (4.7)) and the predesigned closed-loop law used to
//! extend predictions beyond what was optimised or broadcast.

use nalgebra::{DMatrix, DVector};

use super::{ControllerError, NeighbourInfo};

/// Neighbour `j`'s assumed trajectory at `now_tick`, thesis (4.7): `len` states
/// `x_hat_j(k | now) = states[now - sent_tick + k]` while that index lies inside the broadcast.
///
/// Beyond the broadcast the trajectory is extended with the free response `x+ = A x`: the
/// neighbour's own coupling to *its* neighbours is unknown to us, so its predesigned law cannot
/// be simulated here. The broadcast carries `broadcast_extension` (= largest delay) extra states
/// so that this extension is only reached when a delay exceeds the configured bound.
pub fn assumed_trajectory(
    info: &NeighbourInfo<'_>,
    now_tick: u64,
    len: usize,
    a: &DMatrix<f64>,
) -> Result<Vec<DVector<f64>>, ControllerError> {
    let n = a.nrows();
    let mut out = vec![DVector::zeros(n); len];
    assumed_trajectory_into(info, now_tick, a, &mut out)?;
    Ok(out)
}

/// [`assumed_trajectory`] into a caller-owned buffer of `out.len()` states of dimension `n`.
pub fn assumed_trajectory_into(
    info: &NeighbourInfo<'_>,
    now_tick: u64,
    a: &DMatrix<f64>,
    out: &mut [DVector<f64>],
) -> Result<(), ControllerError> {
    let n = a.nrows();
    let last = info
        .states
        .len()
        .checked_sub(1)
        .ok_or(ControllerError::EmptyBroadcast { id: info.id })?;
    let age = now_tick
        .checked_sub(info.sent_tick)
        .ok_or(ControllerError::BroadcastFromFuture {
            id: info.id,
            sent_tick: info.sent_tick,
            now_tick,
        })?;
    let offset = usize::try_from(age).unwrap_or(usize::MAX);
    for k in 0..out.len() {
        let index = offset.saturating_add(k);
        let (done, todo) = out.split_at_mut(k);
        let slot = &mut todo[0];
        check_dim(slot, n)?;
        if index <= last {
            let state = &info.states[index];
            check_dim(state, n)?;
            slot.copy_from(state);
        } else if let Some(previous) = done.last() {
            slot.gemv(1.0, a, previous, 0.0);
        } else {
            // The whole window lies beyond the broadcast (a delay far above the configured
            // bound): propagate the last broadcast state. Rare path, may allocate.
            check_dim(&info.states[last], n)?;
            let steps = u32::try_from(index - last).unwrap_or(u32::MAX);
            *slot = a.pow(steps) * &info.states[last];
        }
    }
    Ok(())
}

fn check_dim(state: &DVector<f64>, n: usize) -> Result<(), ControllerError> {
    if state.len() == n {
        Ok(())
    } else {
        Err(ControllerError::DimensionMismatch {
            what: "assumed trajectory state",
            expected: (n, 1),
            found: (state.len(), 1),
        })
    }
}

/// `s(k) = sum_j a_ij x_hat_j(k)` for `k = 0..sum.len()`, using `scratch` (same length as `sum`)
/// for each neighbour's assumed trajectory.
pub(crate) fn weighted_neighbour_sum_into(
    neighbours: &[NeighbourInfo<'_>],
    now_tick: u64,
    a: &DMatrix<f64>,
    scratch: &mut [DVector<f64>],
    sum: &mut [DVector<f64>],
) -> Result<(), ControllerError> {
    sum.iter_mut().for_each(|s| s.fill(0.0));
    for info in neighbours {
        assumed_trajectory_into(info, now_tick, a, scratch)?;
        for (s, x_hat) in sum.iter_mut().zip(scratch.iter()) {
            s.axpy(info.weight, x_hat, 1.0);
        }
    }
    Ok(())
}

/// The predesigned consensus law `u = K (w x - s)` in closed loop:
/// `x+ = A x + B K (w x - s) = (A + w B K) x - B K s`.
#[derive(Debug, Clone)]
pub(crate) struct PredesignedLaw {
    /// `B K`.
    bk: DMatrix<f64>,
    /// `A + w B K` for the current weight sum `w`.
    a_closed: DMatrix<f64>,
    weight_sum: f64,
}

impl PredesignedLaw {
    pub fn new(a: &DMatrix<f64>, b: &DMatrix<f64>, gain_k: &DMatrix<f64>, weight_sum: f64) -> Self {
        let bk = b * gain_k;
        let a_closed = a + &bk * weight_sum;
        Self {
            bk,
            a_closed,
            weight_sum,
        }
    }

    pub fn weight_sum(&self) -> f64 {
        self.weight_sum
    }

    pub fn a_closed(&self) -> &DMatrix<f64> {
        &self.a_closed
    }

    pub fn bk(&self) -> &DMatrix<f64> {
        &self.bk
    }

    /// Re-targets the law to a new weight sum without allocating.
    pub fn set_weight_sum(&mut self, a: &DMatrix<f64>, weight_sum: f64) {
        self.a_closed.copy_from(a);
        self.a_closed
            .zip_apply(&self.bk, |closed, bk| *closed += weight_sum * bk);
        self.weight_sum = weight_sum;
    }

    /// `next = (A + w B K) x - B K s`.
    pub fn step_into(&self, x: &DVector<f64>, s: &DVector<f64>, next: &mut DVector<f64>) {
        next.gemv(1.0, &self.a_closed, x, 0.0);
        next.gemv(-1.0, &self.bk, s, 1.0);
    }

    /// Extends `states[from..]` from `states[from - 1]` with the law; `s[k]` pairs with `states[k]`.
    pub fn extend(&self, states: &mut [DVector<f64>], from: usize, s: &[DVector<f64>]) {
        for k in from.max(1)..states.len() {
            let (done, todo) = states.split_at_mut(k);
            self.step_into(&done[k - 1], &s[k - 1], &mut todo[0]);
        }
    }
}

/// Own tube centre `x_hat_i(k | t)`: the previous plan (computed at `plan_tick`) shifted to
/// `now_tick`, extended beyond its end with the predesigned law and the current neighbour sums
/// `s`. Without a plan covering `now_tick` (first step, or a gap longer than the plan), the free
/// response `A^k x(t)` is used, as in Algorithm 2's initialisation.
pub(crate) fn own_tube_centre_into(
    plan: Option<(u64, &[DVector<f64>])>,
    now_tick: u64,
    state: &DVector<f64>,
    a: &DMatrix<f64>,
    law: &PredesignedLaw,
    s: &[DVector<f64>],
    centre: &mut [DVector<f64>],
) {
    let covering = plan.and_then(|(plan_tick, states)| {
        let shift = usize::try_from(now_tick.checked_sub(plan_tick)?).ok()?;
        (shift < states.len()).then_some((shift, states))
    });
    match covering {
        Some((shift, states)) => {
            let available = (states.len() - shift).min(centre.len());
            for (slot, planned) in centre.iter_mut().zip(&states[shift..]) {
                slot.copy_from(planned);
            }
            law.extend(centre, available, s);
        }
        None => free_response_into(a, state, centre),
    }
}

/// `out[k] = A^k x0`.
pub(crate) fn free_response_into(a: &DMatrix<f64>, x0: &DVector<f64>, out: &mut [DVector<f64>]) {
    for k in 0..out.len() {
        let (done, todo) = out.split_at_mut(k);
        match done.last() {
            Some(previous) => todo[0].gemv(1.0, a, previous, 0.0),
            None => todo[0].copy_from(x0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scalar_states(values: &[f64]) -> Vec<DVector<f64>> {
        values
            .iter()
            .map(|v| DVector::from_element(1, *v))
            .collect()
    }

    fn values(states: &[DVector<f64>]) -> Vec<f64> {
        states.iter().map(|s| s[0]).collect()
    }

    fn info(states: &[DVector<f64>], sent_tick: u64) -> NeighbourInfo<'_> {
        NeighbourInfo {
            id: 7,
            weight: 0.5,
            sent_tick,
            states,
        }
    }

    #[test]
    fn shifts_by_the_age_of_the_broadcast() {
        let states = scalar_states(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        let a = DMatrix::from_element(1, 1, 10.0);
        let fresh = assumed_trajectory(&info(&states, 4), 4, 3, &a).unwrap();
        assert_eq!(values(&fresh), [1.0, 2.0, 3.0]);
        let two_old = assumed_trajectory(&info(&states, 4), 6, 3, &a).unwrap();
        assert_eq!(values(&two_old), [3.0, 4.0, 5.0]);
    }

    #[test]
    fn extends_beyond_the_broadcast_with_the_free_response() {
        let states = scalar_states(&[1.0, 2.0, 3.0]);
        let a = DMatrix::from_element(1, 1, 2.0);
        let x_hat = assumed_trajectory(&info(&states, 0), 1, 5, &a).unwrap();
        assert_eq!(values(&x_hat), [2.0, 3.0, 6.0, 12.0, 24.0]);
        // Window entirely past the end: A^(index - last) applied to the last state.
        let stale = assumed_trajectory(&info(&states, 0), 4, 2, &a).unwrap();
        assert_eq!(values(&stale), [3.0 * 4.0, 3.0 * 8.0]);
    }

    #[test]
    fn rejects_empty_future_and_misshaped_broadcasts() {
        let a = DMatrix::identity(1, 1);
        let empty: Vec<DVector<f64>> = Vec::new();
        assert!(matches!(
            assumed_trajectory(&info(&empty, 0), 0, 2, &a),
            Err(ControllerError::EmptyBroadcast { id: 7 })
        ));
        let states = scalar_states(&[1.0]);
        assert!(matches!(
            assumed_trajectory(&info(&states, 3), 2, 2, &a),
            Err(ControllerError::BroadcastFromFuture { .. })
        ));
        let wide = vec![DVector::zeros(2)];
        assert!(matches!(
            assumed_trajectory(&info(&wide, 0), 0, 2, &a),
            Err(ControllerError::DimensionMismatch { .. })
        ));
    }

    #[test]
    fn weighted_sum_adds_weighted_assumed_trajectories() {
        let a = DMatrix::from_element(1, 1, 1.0);
        let first = scalar_states(&[1.0, 1.0]);
        let second = scalar_states(&[4.0, 8.0]);
        let neighbours = [
            NeighbourInfo {
                id: 1,
                weight: 0.5,
                sent_tick: 0,
                states: &first,
            },
            NeighbourInfo {
                id: 2,
                weight: 0.25,
                sent_tick: 0,
                states: &second,
            },
        ];
        let mut scratch = vec![DVector::zeros(1); 3];
        let mut sum = vec![DVector::zeros(1); 3];
        weighted_neighbour_sum_into(&neighbours, 0, &a, &mut scratch, &mut sum).unwrap();
        assert_eq!(values(&sum), [1.5, 2.5, 2.5]);
    }

    #[test]
    fn own_centre_shifts_the_plan_and_extends_with_the_predesigned_law() {
        let a = DMatrix::from_element(1, 1, 1.0);
        let b = DMatrix::from_element(1, 1, 1.0);
        let k = DMatrix::from_element(1, 1, -0.5);
        let law = PredesignedLaw::new(&a, &b, &k, 1.0);
        let plan = scalar_states(&[0.0, 1.0, 2.0, 4.0]);
        let s = scalar_states(&[0.0; 4]);
        let x = DVector::from_element(1, 1.0);
        let mut centre = scalar_states(&[0.0; 4]);
        own_tube_centre_into(Some((10, &plan)), 11, &x, &a, &law, &s, &mut centre);
        // x+ = x + (-0.5)(x - 0) = 0.5 x beyond the plan's end.
        assert_eq!(values(&centre), [1.0, 2.0, 4.0, 2.0]);
        // No plan covering the tick: free response A^k x(t).
        own_tube_centre_into(Some((10, &plan)), 20, &x, &a, &law, &s, &mut centre);
        assert_eq!(values(&centre), [1.0; 4]);
        own_tube_centre_into(None, 0, &x, &a, &law, &s, &mut centre);
        assert_eq!(values(&centre), [1.0; 4]);
    }
}
