//! What a sweep runs: the seeds, the grid of settings, and every run checked before the first
//! one starts.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use scenario::Setting;

/// Most runs one sweep may plan (seeds times grid points).
pub const MAX_RUNS: usize = 10_000;

/// `--seeds`: `1..20` (both ends included), `1,5,9` or `3`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Seeds(pub Vec<u64>);

impl FromStr for Seeds {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let number = |part: &str| {
            part.trim()
                .parse::<u64>()
                .map_err(|_| format!("`{part}` is not a seed (a whole number from 0)"))
        };
        if let Some((first, last)) = text.split_once("..") {
            let (first, last) = (number(first)?, number(last)?);
            if last < first {
                return Err(format!("`{text}`: the range is empty ({last} < {first})"));
            }
            if last - first >= MAX_RUNS as u64 {
                return Err(format!("`{text}`: more than {MAX_RUNS} seeds"));
            }
            return Ok(Self((first..=last).collect()));
        }
        text.split(',')
            .map(number)
            .collect::<Result<_, _>>()
            .map(Self)
    }
}

/// `--grid key=v1,v2,...`: one axis of the grid, each value a setting of `key`. Commas inside
/// brackets or quotes belong to a value (`--grid delays.bounds=[1,2],[1,3]`).
#[derive(Debug, Clone, PartialEq)]
pub struct GridAxis {
    pub key: String,
    pub values: Vec<Setting>,
}

impl FromStr for GridAxis {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let (key, values) = text
            .split_once('=')
            .ok_or_else(|| format!("`{text}` is not KEY=V1,V2,..."))?;
        let key = key.trim().to_string();
        let values = top_level_parts(values)
            .into_iter()
            .map(|value| Setting::from_str(&format!("{key}={value}")).map_err(|e| e.to_string()))
            .collect::<Result<Vec<_>, _>>()?;
        if values.is_empty() {
            return Err(format!("`{text}` has no values"));
        }
        Ok(Self { key, values })
    }
}

/// `text` split at the commas outside brackets, braces and quotes; empty parts dropped.
fn top_level_parts(text: &str) -> Vec<String> {
    let mut parts = vec![String::new()];
    let (mut depth, mut quoted) = (0i32, false);
    for c in text.chars() {
        match c {
            '"' => quoted = !quoted,
            '[' | '{' if !quoted => depth += 1,
            ']' | '}' if !quoted => depth -= 1,
            ',' if !quoted && depth == 0 => {
                parts.push(String::new());
                continue;
            }
            _ => {}
        }
        if let Some(last) = parts.last_mut() {
            last.push(c);
        }
    }
    parts
        .into_iter()
        .map(|p| p.trim().to_string())
        .filter(|p| !p.is_empty())
        .collect()
}

/// One run of the sweep.
#[derive(Debug, Clone)]
pub struct PlannedRun {
    /// 1-based, in the order of `sweep.csv`.
    pub index: usize,
    /// Which grid point (0-based, in the order of `points`).
    pub point: usize,
    pub seed: u64,
    /// `--set` then the grid point's settings.
    pub sets: Vec<Setting>,
    pub out: PathBuf,
}

/// Every run, and the grid points they belong to.
#[derive(Debug)]
pub struct Plan {
    pub points: Vec<Vec<Setting>>,
    pub runs: Vec<PlannedRun>,
}

impl Plan {
    /// Every grid point for every seed (seeds innermost); each run's results go to
    /// `out/run-NNNN`.
    pub fn new(
        seeds: &[u64],
        sets: &[Setting],
        grid: &[GridAxis],
        out: &Path,
    ) -> Result<Self, String> {
        let point_count = grid.iter().fold(1usize, |count, axis| {
            count.saturating_mul(axis.values.len())
        });
        let total = point_count.saturating_mul(seeds.len());
        if total > MAX_RUNS {
            return Err(format!(
                "{total} runs ({point_count} grid points x {} seeds): at most {MAX_RUNS}",
                seeds.len()
            ));
        }
        let mut points: Vec<Vec<Setting>> = vec![Vec::new()];
        for axis in grid {
            points = points
                .iter()
                .flat_map(|point| {
                    axis.values.iter().map(move |value| {
                        let mut next = point.clone();
                        next.push(value.clone());
                        next
                    })
                })
                .collect();
        }
        let mut runs = Vec::with_capacity(total);
        for (point_index, point) in points.iter().enumerate() {
            for &seed in seeds {
                let index = runs.len() + 1;
                runs.push(PlannedRun {
                    index,
                    point: point_index,
                    seed,
                    sets: sets.iter().chain(point).cloned().collect(),
                    out: out.join(format!("run-{index:04}")),
                });
            }
        }
        Ok(Self { points, runs })
    }

    /// Loads every run's scenario as `fleet run` would: a bad value is reported, with the run
    /// it belongs to, before anything starts.
    pub fn check(&self, scenario: &Path) -> Result<(), String> {
        for run in &self.runs {
            let overrides = scenario::Overrides {
                seed: Some(run.seed),
                sets: run.sets.clone(),
                ..scenario::Overrides::default()
            };
            scenario::load_with(scenario, &overrides, &kinds::REGISTRY)
                .map_err(|error| format!("run {} (seed {}): {error}", run.index, run.seed))?;
        }
        Ok(())
    }
}

/// A grid point as `key=value` pairs, for tables and logs (`-` for the point of a sweep
/// without a grid).
pub fn describe(point: &[Setting]) -> String {
    if point.is_empty() {
        return "-".into();
    }
    let parts: Vec<String> = point.iter().map(ToString::to_string).collect();
    parts.join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_are_ranges_lists_or_one() {
        assert_eq!("1..4".parse::<Seeds>(), Ok(Seeds(vec![1, 2, 3, 4])));
        assert_eq!("3,1,9".parse::<Seeds>(), Ok(Seeds(vec![3, 1, 9])));
        assert_eq!("7".parse::<Seeds>(), Ok(Seeds(vec![7])));
        for bad in ["5..2", "a..3", "-1", "1..100000", ""] {
            assert!(bad.parse::<Seeds>().is_err(), "{bad}");
        }
    }

    #[test]
    fn grid_values_keep_their_brackets_and_the_plan_crosses_axes_with_seeds() {
        let axis: GridAxis = "delays.bounds=[1, 2], [1,3]".parse().expect("axis");
        let values: Vec<&str> = axis.values.iter().map(Setting::value_text).collect();
        assert_eq!(values, ["[1, 2]", "[1,3]"]);
        assert!("horizon".parse::<GridAxis>().is_err());
        assert!("horizon=".parse::<GridAxis>().is_err());

        let horizon: GridAxis = "controller.horizon=5,10".parse().expect("axis");
        let set: Setting = "duration_ticks=20".parse().expect("setting");
        let plan =
            Plan::new(&[1, 2, 3], &[set], &[horizon, axis], Path::new("out")).expect("a plan");
        assert_eq!((plan.points.len(), plan.runs.len()), (4, 12));
        let last = plan.runs.last().expect("runs");
        assert_eq!((last.index, last.point, last.seed), (12, 3, 3));
        assert_eq!(last.out, Path::new("out/run-0012"));
        let sets: Vec<String> = last.sets.iter().map(ToString::to_string).collect();
        assert_eq!(
            sets,
            [
                "duration_ticks=20",
                "controller.horizon=10",
                "delays.bounds=[1,3]"
            ]
        );
        assert_eq!(
            describe(&plan.points[1]),
            "controller.horizon=5 delays.bounds=[1,3]"
        );

        let wide: GridAxis = "controller.horizon=1,2,3,4".parse().expect("axis");
        let too_many = vec![wide; 40];
        assert!(Plan::new(&[1, 2], &[], &too_many, Path::new("o")).is_err());
    }
}
