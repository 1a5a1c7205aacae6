//! The virtual leader (5.30) and its augmentation (Section 5.2.2): shared with the coordinator,
//! which measures the tracking errors against the same reference, so it lives in `msgs::dlmpc`.

pub use msgs::dlmpc::{reference_at, RefPoint};
