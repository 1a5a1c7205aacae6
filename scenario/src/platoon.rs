//! Validated Chapter 6 types: surge parameters and the platoon controller.

/// One vessel's surge model (thesis (6.2)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurgeSpec {
    /// `M_x = m - X_udot`, > 0.
    pub mass_x: f64,
    /// `X_u <= 0`.
    pub linear_drag: f64,
    /// `X_|u|u <= 0`.
    pub quadratic_drag: f64,
}

/// The ancillary law and tube of one vessel (robust variant).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AncillarySpec {
    pub k_p: f64,
    pub k_d: f64,
    /// Tightened nominal input bound, in `(0, input_bound]`.
    pub nominal_input_bound: f64,
    /// `e^x_max >= 0`.
    pub tube_position_bound: f64,
}

/// Where the nominal state starts at each sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NominalStartSpec {
    Propagated,
    Measured,
}

/// Diagonal weights of the cost (6.10), `[position, velocity]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlatoonWeightsSpec {
    pub q: [f64; 2],
    pub q_pred: [f64; 2],
    pub p: [f64; 2],
    pub p_pred: [f64; 2],
    pub h: [f64; 2],
    pub f: [f64; 2],
    pub r: f64,
    pub r_pred: f64,
}

/// Tube-based platoon DMPC (thesis ch. 6); the nominal baseline when `ancillary` is `None`.
#[derive(Debug, Clone, PartialEq)]
pub struct TubePlatoonSpec {
    pub horizon: usize,
    pub spacing_m: f64,
    pub safe_distance_m: f64,
    pub terminal_level: f64,
    pub assumed_bound: f64,
    /// `(time_s, speed)`, first time 0, times increasing.
    pub reference_speed: Vec<(f64, f64)>,
    pub terminal_gain: [f64; 2],
    pub scp_max_iterations: u32,
    pub scp_tolerance: f64,
    pub plan_points: u32,
    pub nominal_start: NominalStartSpec,
    pub weights: PlatoonWeightsSpec,
    /// One per vessel, in id order (robust variant only).
    pub ancillary: Option<Vec<AncillarySpec>>,
}
