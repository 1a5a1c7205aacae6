//! Generic numerics for the controller kinds: dense solvers for the small problems a step
//! condenses to, and what every kind that solves with Clarabel shares.
//!
//! - [`cone_qp`]: a dense interior-point solver for small cone QPs (nonnegative orthants and
//!   second-order cones);
//! - [`box_qp`]: a dense box-constrained QP by the primal active-set method, warm-startable;
//! - [`cholesky`]: the dense Cholesky factorisation both use, refactorised in place;
//! - [`kernels`]: the dot products and updates of their inner loops;
//! - [`sparse`]: the one builder of the kinds' Clarabel matrices (triplets in, CSC out, and
//!   where each entry landed);
//! - [`status`]: Clarabel's termination status as the wire's `SolveStatus`;
//! - [`time_limit`]: a step's compute budget as Clarabel's `time_limit`, on a solver built once.
//!
//! Why the dense solvers are hand-written, and what they cost against Clarabel and OSQP:
//! BENCHMARKS.md section 1.

pub mod box_qp;
pub mod cholesky;
pub mod cone_qp;
pub mod kernels;
pub mod sparse;
pub mod status;
pub mod time_limit;
