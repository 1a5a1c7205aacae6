//! A fleet's spread per tick (min, 10 %, median, 90 %, max over the vessels) and the vessels
//! farthest from the median: what a figure of more than a handful of vessels draws.

use std::collections::BTreeMap;

use super::load::VesselTrack;

/// One component's quantiles over the vessels at every tick any vessel has.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Spread {
    pub ticks: Vec<u64>,
    pub times: Vec<f64>,
    pub min: Vec<f64>,
    pub p10: Vec<f64>,
    pub median: Vec<f64>,
    pub p90: Vec<f64>,
    pub max: Vec<f64>,
}

impl Spread {
    /// Component `k` of every vessel; non-finite values are left out, a tick with none is too.
    pub(crate) fn of<'a>(vessels: impl Iterator<Item = &'a VesselTrack>, k: usize) -> Self {
        let mut by_tick: BTreeMap<u64, (f64, Vec<f64>)> = BTreeMap::new();
        for track in vessels {
            let rows = track.ticks.iter().zip(&track.times).zip(&track.values[k]);
            for ((&tick, &time), &value) in rows {
                let entry = by_tick.entry(tick).or_insert((time, Vec::new()));
                if value.is_finite() {
                    entry.1.push(value);
                }
            }
        }
        let mut spread = Spread::default();
        for (tick, (time, mut values)) in by_tick {
            if values.is_empty() {
                continue;
            }
            values.sort_by(f64::total_cmp);
            spread.ticks.push(tick);
            spread.times.push(time);
            spread.min.push(values[0]);
            spread.p10.push(quantile(&values, 0.1));
            spread.median.push(quantile(&values, 0.5));
            spread.p90.push(quantile(&values, 0.9));
            spread.max.push(values[values.len() - 1]);
        }
        spread
    }

    /// The median at `tick`, if any vessel had a value there.
    fn median_at(&self, tick: u64) -> Option<f64> {
        self.ticks.binary_search(&tick).ok().map(|i| self.median[i])
    }

    /// Largest minus smallest value over the whole run (0 if there is none).
    fn range(&self) -> f64 {
        let lo = self.min.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = self.max.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if hi > lo {
            hi - lo
        } else {
            0.0
        }
    }
}

/// The `q`-quantile of sorted, non-empty `values`, interpolated between the two nearest ranks.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let position = q * (sorted.len() - 1) as f64;
    let (below, above) = (position.floor() as usize, position.ceil() as usize);
    let weight = position - below as f64;
    sorted[below] + weight * (sorted[above] - sorted[below])
}

/// The `count` vessels farthest from the median, farthest first. A vessel's distance is, in
/// the component where it is largest, the root mean square over its rows of its gap to the
/// median, relative to that component's range over the run (so that components of any unit
/// weigh alike). A mean rather than the largest gap, so that a vessel that stays away is
/// named before one that only started away, and saturated inputs (many vessels at the same
/// largest gap) do not tie. Vessels that never leave the median are not named.
pub(crate) fn farthest_from_median(
    vessels: &BTreeMap<u16, VesselTrack>,
    components: &[(usize, &Spread)],
    count: usize,
) -> Vec<u16> {
    let mut distances: Vec<(u16, f64)> = vessels
        .iter()
        .map(|(&id, track)| (id, distance(track, components)))
        .filter(|&(_, d)| d > 0.0)
        .collect();
    distances.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    distances
        .into_iter()
        .take(count)
        .map(|(id, _)| id)
        .collect()
}

fn distance(track: &VesselTrack, components: &[(usize, &Spread)]) -> f64 {
    let mut largest = 0.0f64;
    for &(k, spread) in components {
        let range = spread.range();
        if range <= 0.0 {
            continue;
        }
        let (mut squares, mut rows) = (0.0, 0usize);
        for (&tick, &value) in track.ticks.iter().zip(&track.values[k]) {
            if let (true, Some(median)) = (value.is_finite(), spread.median_at(tick)) {
                squares += ((value - median) / range).powi(2);
                rows += 1;
            }
        }
        if rows > 0 {
            largest = largest.max((squares / rows as f64).sqrt());
        }
    }
    largest
}

#[cfg(test)]
mod tests {
    use super::*;

    fn track(values: &[f64]) -> VesselTrack {
        VesselTrack {
            ticks: (0..values.len() as u64).collect(),
            times: (0..values.len()).map(|t| t as f64).collect(),
            values: vec![values.to_vec()],
        }
    }

    #[test]
    fn quantiles_interpolate_between_ranks() {
        let sorted = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0];
        assert_eq!(quantile(&sorted, 0.5), 5.0);
        assert_eq!(quantile(&sorted, 0.1), 1.0);
        assert_eq!(quantile(&[2.0, 4.0], 0.5), 3.0);
        assert_eq!(quantile(&[7.0], 0.9), 7.0);
    }

    #[test]
    fn the_spread_skips_non_finite_values_and_the_outlier_is_found() {
        let vessels = BTreeMap::from([
            (1, track(&[0.0, 1.0, 2.0])),
            (2, track(&[0.0, 1.0, f64::NAN])),
            (3, track(&[0.0, 9.0, 2.0])),
            (4, track(&[0.0, 1.0, 2.0])),
        ]);
        let spread = Spread::of(vessels.values(), 0);
        assert_eq!(spread.median, [0.0, 1.0, 2.0]);
        assert_eq!(spread.max, [0.0, 9.0, 2.0]);
        assert_eq!(farthest_from_median(&vessels, &[(0, &spread)], 3), [3]);
    }

    /// A vessel that stays away is farther than one that only started away.
    #[test]
    fn staying_away_counts_more_than_starting_away() {
        let mut vessels: BTreeMap<u16, VesselTrack> =
            (1..=5).map(|id| (id, track(&[0.0; 10]))).collect();
        let mut started = [0.0; 10];
        started[0] = 10.0;
        vessels.insert(6, track(&started));
        vessels.insert(7, track(&[4.0; 10]));
        let spread = Spread::of(vessels.values(), 0);
        assert_eq!(farthest_from_median(&vessels, &[(0, &spread)], 2), [7, 6]);
        assert_eq!(farthest_from_median(&vessels, &[(0, &spread)], 5), [7, 6]);
    }
}
