//! The fleets of any size `fleet bench scale` runs: thesis Chapter 4 Example 1 dynamics and
//! controller (five states, two inputs, `||u||_inf <= 0.3`, delays uniform in [1, 3]) on a
//! seeded random connected graph in which no vessel has more than four neighbours.

use std::collections::BTreeSet;
use std::fmt::Write as _;

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The scaled fleet, for [`crate::kinds::RobustConsensusKind`]'s `scaled_fleets`.
pub const EXAMPLE_1_FLEET: kind::ScaledFleet = kind::ScaledFleet {
    name: "example-1",
    about: "Chapter 4 Example 1 (robust_consensus), random graph of degree <= 4",
    scenario: scale_scenario,
};

/// Largest number of neighbours of any vessel.
pub const MAX_DEGREE: usize = 4;

/// Example 1's model, input bound, delays and controller (scenarios/ch4-ex1-*.toml).
const EXAMPLE_1: &str = r#"sampling_period_s = 1.0

[clock]
mode = "lockstep"
tick_deadline_ms = 20000

[model]
kind = "linear_discrete"
a = [
  [0.8, 0.1, 0.1, 0.0, 0.0],
  [0.0, 0.9, 0.0, 0.1, 0.0],
  [0.1, 0.1, 0.6, 0.1, 0.1],
  [0.0, 0.1, 0.1, 0.8, 0.0],
  [0.1, 0.1, 0.0, 0.0, 0.8],
]
b = [[-0.1, 0.1], [0.1, -0.2], [0.0, -0.3], [0.08, 0.1], [0.2, 0.08]]

[input_bound]
inf_norm = 0.3

[communication.delay]
kind = "uniform"
min_ticks = 1
max_ticks = 3

[controller]
kind = "robust_consensus"
horizon = 10
gain_k = [
  [0.1258, -0.1015, 0.0542, 0.0071, -2.443],
  [-0.0787, 0.1863, 0.0637, 0.0982, -0.1376],
]
eta = 0.3
epsilon_squared = 60.0
cost_weight_p = [[1.0, 0.0], [0.0, 1.0]]
terminal_weight_s = [
  [2.551, -0.447, 0.119, -0.813, -1.069],
  [-0.447, 4.028, 0.227, 1.356, -2.664],
  [0.119, 0.227, 1.799, 0.74, -2.431],
  [-0.813, 1.356, 0.74, 3.884, -3.689],
  [-1.069, -2.664, -2.431, -3.689, 10.081],
]
"#;

/// A connected undirected graph on `0..vessels`, degree at most [`MAX_DEGREE`]: a random tree
/// (each vessel, in a shuffled order, joins a random earlier one that still has room; one
/// always has, a tree's degrees summing to less than `MAX_DEGREE` per vessel), then random
/// extra edges up to about `1.5 * vessels` edges in all (mean degree 3).
pub fn random_graph(vessels: usize, rng: &mut ChaCha8Rng) -> Vec<BTreeSet<usize>> {
    let mut adjacency = vec![BTreeSet::new(); vessels];
    let mut order: Vec<usize> = (0..vessels).collect();
    order.shuffle(rng);
    for (position, &vessel) in order.iter().enumerate().skip(1) {
        let open: Vec<usize> = order[..position]
            .iter()
            .copied()
            .filter(|&v| adjacency[v].len() < MAX_DEGREE)
            .collect();
        let other = open[rng.random_range(0..open.len())];
        adjacency[vessel].insert(other);
        adjacency[other].insert(vessel);
    }
    let target_edges = vessels * 3 / 2;
    let mut edges = vessels.saturating_sub(1);
    let mut attempts = 0;
    while edges < target_edges && attempts < 20 * vessels {
        attempts += 1;
        let (a, b) = (rng.random_range(0..vessels), rng.random_range(0..vessels));
        let room = adjacency[a].len() < MAX_DEGREE && adjacency[b].len() < MAX_DEGREE;
        if a != b && room && adjacency[a].insert(b) {
            adjacency[b].insert(a);
            edges += 1;
        }
    }
    adjacency
}

/// The scenario file of a fleet of `vessels`, `ticks` long, graph and initial states from `seed`.
pub fn scale_scenario(vessels: usize, ticks: u64, seed: u64) -> String {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (vessels as u64) << 32);
    let graph = random_graph(vessels, &mut rng);
    let mut text = format!(
        "name = \"scale-{vessels}\"\ndescription = \"Example 1 consensus, {vessels} vessels, \
         random graph of degree <= {MAX_DEGREE}\"\nseed = {seed}\nduration_ticks = {ticks}\n"
    );
    text.push_str(EXAMPLE_1);
    for (index, neighbours) in graph.iter().enumerate() {
        let state: Vec<String> = (0..5)
            .map(|_| format!("{:.3}", rng.random_range(-1.5..1.5)))
            .collect();
        let ids: Vec<String> = neighbours.iter().map(|n| (n + 1).to_string()).collect();
        let _ = write!(
            text,
            "\n[[vessel]]\nid = {}\ninitial_state = [{}]\nneighbours = [{}]\n",
            index + 1,
            state.join(", "),
            ids.join(", ")
        );
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    fn connected(graph: &[BTreeSet<usize>]) -> bool {
        let mut seen = vec![false; graph.len()];
        let mut stack = vec![0];
        while let Some(v) = stack.pop() {
            if !std::mem::replace(&mut seen[v], true) {
                stack.extend(graph[v].iter().copied());
            }
        }
        seen.iter().all(|s| *s)
    }

    #[test]
    fn graphs_are_connected_symmetric_and_of_bounded_degree() {
        for vessels in [2, 5, 20, 200, 1000] {
            let graph = random_graph(vessels, &mut ChaCha8Rng::seed_from_u64(3));
            assert!(connected(&graph), "{vessels}");
            for (v, neighbours) in graph.iter().enumerate() {
                assert!(!neighbours.is_empty() && neighbours.len() <= MAX_DEGREE);
                assert!(!neighbours.contains(&v));
                assert!(neighbours.iter().all(|n| graph[*n].contains(&v)));
            }
        }
    }

    #[test]
    fn generated_scenarios_validate_and_repeat() {
        let text = scale_scenario(50, 10, 7);
        assert_eq!(text, scale_scenario(50, 10, 7));
        let scenario = scenario::load_str(
            &text,
            std::path::Path::new("scale-50.toml"),
            None,
            &kinds::REGISTRY,
        )
        .expect("a valid scenario");
        assert_eq!(scenario.vessels.len(), 50);
    }
}
