//! A conic program as Clarabel takes it, and its polytopic inner approximation in the
//! interval form `lower <= A z <= upper` that solvers without cones (OSQP) take.
//!
//! Used to compare solvers on the Chapter 4 step ([`super::RobustConsensus::conic_program`]):
//! each second-order cone `||v|| <= t` whose `t` is data (the tube (4.16e) and the terminal set
//! (4.14) are such cones) is replaced by the box `|v_i| <= t / sqrt(d)`, `d = dim v`, which lies
//! inside the ball, so every point feasible for the approximation is feasible for (4.16).
//! Both solvers then get the same polytopic program: OSQP in interval form, Clarabel through
//! [`IntervalQp::to_conic`] (equalities in a zero cone, each finite side of an interval one
//! nonnegative row).

use clarabel::algebra::CscMatrix;
use clarabel::solver::SupportedConeT;

/// `min 1/2 z' P z + q' z  s.t.  A z + s = b, s in cones` (Clarabel's form).
#[derive(Debug, Clone)]
pub struct ConicProgram {
    /// `P`, upper triangle.
    pub objective: CscMatrix<f64>,
    pub linear_cost: Vec<f64>,
    pub constraints: CscMatrix<f64>,
    pub b: Vec<f64>,
    pub cones: Vec<SupportedConeT<f64>>,
}

/// `min 1/2 z' P z + q' z  s.t.  lower <= A z <= upper` (OSQP's form; infinite sides allowed).
#[derive(Debug, Clone)]
pub struct IntervalQp {
    /// `P`, upper triangle.
    pub objective: CscMatrix<f64>,
    pub linear_cost: Vec<f64>,
    pub constraints: CscMatrix<f64>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PolytopicError {
    #[error("cone {0} is not supported by the polytopic approximation")]
    UnsupportedCone(String),
    #[error("second-order cone at row {0}: its radius row depends on the variables")]
    VariableRadius(usize),
    #[error("second-order cone at row {row}: negative radius {radius}")]
    NegativeRadius { row: usize, radius: f64 },
}

/// One row of the new matrix: which old row it copies, scaled by `scale`.
struct RowMap {
    source: Vec<usize>,
    scale: Vec<f64>,
}

impl RowMap {
    fn with_capacity(rows: usize) -> Self {
        Self {
            source: Vec::with_capacity(rows),
            scale: Vec::with_capacity(rows),
        }
    }

    fn push(&mut self, source: usize, scale: f64) {
        self.source.push(source);
        self.scale.push(scale);
    }

    /// `A` restricted to (and scaled by) the mapped rows, in their new order.
    fn apply(&self, matrix: &CscMatrix<f64>) -> CscMatrix<f64> {
        let mut targets: Vec<Vec<(usize, f64)>> = vec![Vec::new(); matrix.m];
        for (new_row, (&old_row, &scale)) in self.source.iter().zip(&self.scale).enumerate() {
            targets[old_row].push((new_row, scale));
        }
        let (mut rows, mut cols, mut values) = (Vec::new(), Vec::new(), Vec::new());
        for col in 0..matrix.n {
            for entry in matrix.colptr[col]..matrix.colptr[col + 1] {
                for &(new_row, scale) in &targets[matrix.rowval[entry]] {
                    rows.push(new_row);
                    cols.push(col);
                    values.push(scale * matrix.nzval[entry]);
                }
            }
        }
        CscMatrix::new_from_triplets(self.source.len(), matrix.n, rows, cols, values)
    }
}

fn row_has_entries(matrix: &CscMatrix<f64>, row: usize) -> bool {
    matrix.rowval.contains(&row)
}

/// `A z` for a CSC `A`.
fn multiply(a: &CscMatrix<f64>, z: &[f64]) -> Vec<f64> {
    let mut az = vec![0.0; a.m];
    for (col, value) in z.iter().enumerate().take(a.n) {
        for entry in a.colptr[col]..a.colptr[col + 1] {
            az[a.rowval[entry]] += a.nzval[entry] * value;
        }
    }
    az
}

impl ConicProgram {
    /// Largest violation of `b - A z` in the cones at `z` (0 when feasible). Zero, nonnegative
    /// and second-order cones; other cones count as infinitely violated.
    pub fn cone_violation(&self, z: &[f64]) -> f64 {
        let slack: Vec<f64> = multiply(&self.constraints, z)
            .iter()
            .zip(&self.b)
            .map(|(az, b)| b - az)
            .collect();
        let mut row = 0;
        let mut worst: f64 = 0.0;
        for cone in &self.cones {
            let (violation, dim) = match *cone {
                SupportedConeT::ZeroConeT(d) => (
                    slack[row..row + d]
                        .iter()
                        .map(|s| s.abs())
                        .fold(0.0, f64::max),
                    d,
                ),
                SupportedConeT::NonnegativeConeT(d) => (
                    slack[row..row + d].iter().map(|s| -s).fold(0.0, f64::max),
                    d,
                ),
                SupportedConeT::SecondOrderConeT(d) => {
                    let tail = slack[row + 1..row + d].iter().map(|s| s * s).sum::<f64>();
                    ((tail.sqrt() - slack[row]).max(0.0), d)
                }
                _ => return f64::INFINITY,
            };
            worst = worst.max(violation);
            row += dim;
        }
        worst
    }

    /// The polytopic inner approximation (module docs). Zero and nonnegative cones stay as they
    /// are; other cones than second-order ones are refused.
    pub fn polytopic_inner(&self) -> Result<IntervalQp, PolytopicError> {
        let rows = self.b.len();
        let mut map = RowMap::with_capacity(rows);
        let (mut lower, mut upper) = (Vec::with_capacity(rows), Vec::with_capacity(rows));
        let mut row = 0;
        for cone in &self.cones {
            match *cone {
                SupportedConeT::ZeroConeT(dim) => {
                    for r in row..row + dim {
                        map.push(r, 1.0);
                        lower.push(self.b[r]);
                        upper.push(self.b[r]);
                    }
                    row += dim;
                }
                SupportedConeT::NonnegativeConeT(dim) => {
                    for r in row..row + dim {
                        map.push(r, 1.0);
                        lower.push(f64::NEG_INFINITY);
                        upper.push(self.b[r]);
                    }
                    row += dim;
                }
                SupportedConeT::SecondOrderConeT(dim) => {
                    if row_has_entries(&self.constraints, row) {
                        return Err(PolytopicError::VariableRadius(row));
                    }
                    let radius = self.b[row];
                    if radius < 0.0 {
                        return Err(PolytopicError::NegativeRadius { row, radius });
                    }
                    // s_i = b_i - A_i z, |s_i| <= t / sqrt(d)
                    let half_width = radius / ((dim - 1) as f64).sqrt();
                    for r in row + 1..row + dim {
                        map.push(r, 1.0);
                        lower.push(self.b[r] - half_width);
                        upper.push(self.b[r] + half_width);
                    }
                    row += dim;
                }
                ref other => return Err(PolytopicError::UnsupportedCone(format!("{other:?}"))),
            }
        }
        Ok(IntervalQp {
            objective: self.objective.clone(),
            linear_cost: self.linear_cost.clone(),
            constraints: map.apply(&self.constraints),
            lower,
            upper,
        })
    }
}

impl IntervalQp {
    /// The same program in Clarabel's form: rows with `lower == upper` in one zero cone, then
    /// `A_i z <= upper_i` and `-A_i z <= -lower_i` for every finite side, in one nonnegative
    /// cone.
    pub fn to_conic(&self) -> ConicProgram {
        let rows = self.lower.len();
        let mut map = RowMap::with_capacity(2 * rows);
        let mut b = Vec::with_capacity(2 * rows);
        let equal = |r: usize| self.lower[r] == self.upper[r];
        for r in (0..rows).filter(|&r| equal(r)) {
            map.push(r, 1.0);
            b.push(self.upper[r]);
        }
        let equalities = b.len();
        for r in (0..rows).filter(|&r| !equal(r)) {
            if self.upper[r].is_finite() {
                map.push(r, 1.0);
                b.push(self.upper[r]);
            }
            if self.lower[r].is_finite() {
                map.push(r, -1.0);
                b.push(-self.lower[r]);
            }
        }
        let inequalities = b.len() - equalities;
        ConicProgram {
            objective: self.objective.clone(),
            linear_cost: self.linear_cost.clone(),
            constraints: map.apply(&self.constraints),
            b,
            cones: vec![
                SupportedConeT::ZeroConeT(equalities),
                SupportedConeT::NonnegativeConeT(inequalities),
            ],
        }
    }

    /// Largest violation of `lower <= A z <= upper` at `z` (0 when feasible).
    pub fn max_violation(&self, z: &[f64]) -> f64 {
        let az = multiply(&self.constraints, z);
        az.iter()
            .zip(self.lower.iter().zip(&self.upper))
            .map(|(v, (lo, up))| (lo - v).max(v - up).max(0.0))
            .fold(0.0, f64::max)
    }

    /// `1/2 z' P z + q' z` (`P` given by its upper triangle).
    pub fn objective_value(&self, z: &[f64]) -> f64 {
        let p = &self.objective;
        let mut value: f64 = self.linear_cost.iter().zip(z).map(|(q, v)| q * v).sum();
        for col in 0..p.n {
            for entry in p.colptr[col]..p.colptr[col + 1] {
                let row = p.rowval[entry];
                let term = p.nzval[entry] * z[row] * z[col];
                value += if row == col { 0.5 * term } else { term };
            }
        }
        value
    }
}
