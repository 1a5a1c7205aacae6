//! Self-triggered min-max DMPC under delays (thesis Chapter 3, problem (3.4), scheduler (3.6),
//! Algorithm 1).

mod params;

pub use params::MinMaxParams;
