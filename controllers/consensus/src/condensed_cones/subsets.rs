//! The condensed (4.16) solved over some of its cones first. In the 100-agent fleet's
//! condensed steps the terminal cone alone is active at the optimum in about four of five
//! (HISTORY.md, 1.6), and a program of the bounds and one cone takes half the time per
//! interior-point iteration of one with all ten, in as many iterations.
//!
//! Leaving cones out relaxes the program, so an optimum of the relaxed program that lies in the
//! cones left out (to the solver's feasibility tolerance) is the optimum of the whole. When it
//! misses some, they are added and the program is solved again; the set only grows, so there
//! are at most as many solves as cones.

use nalgebra::{DMatrix, DVector};

use super::super::cone_qp::{ConeQp, NotSolved, Tolerances};
use super::{included_cones, Layout};

/// Programs kept, each with its solver (built the first time its set of cones is solved); the
/// least recently used goes first.
const KEPT_PROGRAMS: usize = 8;
/// A cone left out holds when its `t - ||v||` is at least `-LEFT_OUT_SLACK * max(1, t)`: the
/// solver's own feasibility tolerance.
const LEFT_OUT_SLACK: f64 = 1e-8;

/// A program over the bounds and some of the cones, with its solver and its right-hand side.
#[derive(Debug, Clone)]
struct Program {
    included: Vec<bool>,
    solver: ConeQp,
    rhs: DVector<f64>,
}

/// `min 1/2 x' P x + q' x  s.t.  G x + s = h`, `s` in the bounds and the cones of [`Layout`],
/// solved over growing sets of cones.
#[derive(Debug, Clone)]
pub(super) struct ConeSubsets {
    p: DMatrix<f64>,
    g: DMatrix<f64>,
    layout: Layout,
    tolerances: Tolerances,
    /// Most recently used last.
    kept: Vec<Program>,
    /// The set of cones being solved.
    included: Vec<bool>,
    /// One cone's `s = h - G x`.
    slack: DVector<f64>,
}

impl ConeSubsets {
    pub fn new(p: DMatrix<f64>, g: DMatrix<f64>, layout: Layout, tolerances: Tolerances) -> Self {
        assert_eq!(
            g.nrows(),
            layout.cone_start(layout.cones),
            "the layout covers G's rows"
        );
        Self {
            p,
            g,
            layout,
            tolerances,
            kept: Vec::with_capacity(KEPT_PROGRAMS),
            included: vec![false; layout.cones],
            slack: DVector::zeros(layout.cone_dim),
        }
    }

    /// Solves for `q` and `h` (the whole program's), starting with the cones `first` (all of
    /// them if `None`). Returns how many programs were solved; the minimiser is
    /// [`Self::solution`].
    pub fn solve(
        &mut self,
        q: &DVector<f64>,
        h: &DVector<f64>,
        first: Option<&[usize]>,
    ) -> Result<usize, NotSolved> {
        match first {
            Some(cones) => {
                self.included.fill(false);
                cones.iter().for_each(|&k| self.included[k] = true);
            }
            None => self.included.fill(true),
        }
        self.solve_included(q, h)
    }

    /// Whether `x` lies in every cone but `known` (the ones it was solved with); if not, the
    /// next [`Self::solve_included`] starts from `known` and the cones `x` misses.
    pub fn lies_in_cones(&mut self, h: &DVector<f64>, x: &DVector<f64>, known: &[usize]) -> bool {
        self.included.fill(false);
        known.iter().for_each(|&k| self.included[k] = true);
        self.lies_in_cones_left_out(h, x)
    }

    /// Whether `x` lies in every cone the current set leaves out; those it misses join the set.
    pub fn lies_in_cones_left_out(&mut self, h: &DVector<f64>, x: &DVector<f64>) -> bool {
        include_missed(
            (&self.layout, &self.g, h, x),
            &mut self.included,
            &mut self.slack,
        ) == 0
    }

    /// Solves for `q` and `h` from the set of cones a [`Self::solve`] or
    /// [`Self::lies_in_cones`] left; returns how many programs were solved.
    pub fn solve_included(
        &mut self,
        q: &DVector<f64>,
        h: &DVector<f64>,
    ) -> Result<usize, NotSolved> {
        let layout = self.layout;
        for programs in 1..=layout.cones {
            let program = self.program_for_included();
            fill_rhs(&layout, &program.included, h, &mut program.rhs);
            program.solver.solve(q, &program.rhs)?;
            // Field by field: the solution is borrowed from the kept programs.
            let x = self.kept.last().expect("just solved").solver.solution();
            let data = (&self.layout, &self.g, h, x);
            if include_missed(data, &mut self.included, &mut self.slack) == 0 {
                return Ok(programs);
            }
        }
        unreachable!("after as many solves as cones every cone is in the program")
    }

    /// The current set of cones, by cone.
    pub fn included(&self) -> &[bool] {
        &self.included
    }

    /// The last solve's minimiser.
    pub fn solution(&self) -> &DVector<f64> {
        self.kept.last().expect("a solve has run").solver.solution()
    }

    /// The kept program of the current set, built if it is not kept, moved to the end.
    fn program_for_included(&mut self) -> &mut Program {
        let position = self.kept.iter().position(|p| p.included == self.included);
        let program = match position {
            Some(at) => self.kept.remove(at),
            None => {
                if self.kept.len() == KEPT_PROGRAMS {
                    self.kept.remove(0);
                }
                self.build(&self.included)
            }
        };
        self.kept.push(program);
        self.kept.last_mut().expect("just pushed")
    }

    fn build(&self, included: &[bool]) -> Program {
        let layout = &self.layout;
        let cones = included.iter().filter(|&&i| i).count();
        let rows = layout.bounds + cones * layout.cone_dim;
        let mut g = DMatrix::zeros(rows, self.g.ncols());
        g.rows_mut(0, layout.bounds)
            .copy_from(&self.g.rows(0, layout.bounds));
        for (at, k) in included_cones(included).enumerate() {
            let dim = layout.cone_dim;
            g.rows_mut(layout.bounds + at * dim, dim)
                .copy_from(&self.g.rows(layout.cone_start(k), dim));
        }
        let blocks = Layout { cones, ..*layout }.blocks();
        Program {
            included: included.to_vec(),
            solver: ConeQp::new(self.p.clone(), g, blocks, self.tolerances),
            rhs: DVector::zeros(rows),
        }
    }
}

/// Adds to `included` the cones left out that `x` misses; returns how many.
fn include_missed(
    (layout, g, h, x): (&Layout, &DMatrix<f64>, &DVector<f64>, &DVector<f64>),
    included: &mut [bool],
    slack: &mut DVector<f64>,
) -> usize {
    let dim = layout.cone_dim;
    let mut missed = 0;
    for (k, included_k) in included.iter_mut().enumerate() {
        if *included_k {
            continue;
        }
        let start = layout.cone_start(k);
        slack.copy_from(&h.rows(start, dim));
        slack.gemv(-1.0, &g.rows(start, dim), x, 1.0);
        let (t, v) = (slack[0], slack.rows(1, dim - 1).norm());
        if t - v < -LEFT_OUT_SLACK * t.max(1.0) {
            *included_k = true;
            missed += 1;
        }
    }
    missed
}

/// The program's right-hand side: the bounds' rows and the included cones' rows of `h`.
fn fill_rhs(layout: &Layout, included: &[bool], h: &DVector<f64>, out: &mut DVector<f64>) {
    out.rows_mut(0, layout.bounds)
        .copy_from(&h.rows(0, layout.bounds));
    for (at, k) in included_cones(included).enumerate() {
        let dim = layout.cone_dim;
        out.rows_mut(layout.bounds + at * dim, dim)
            .copy_from(&h.rows(layout.cone_start(k), dim));
    }
}
