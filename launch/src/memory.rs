//! Resident memory of every process of a run, sampled by the supervisor once a second and
//! written to `memory.csv` (`time_s,process,pid,rss_kb`), so a long run shows whether any
//! process grows.

use std::fmt::Write as _;
use std::path::Path;
use std::time::{Duration, Instant};

use crate::children::FleetChild;

const PERIOD: Duration = Duration::from_secs(1);

#[derive(Debug)]
pub struct MemoryLog {
    started: Instant,
    last: Option<Instant>,
    rows: String,
}

impl MemoryLog {
    pub fn new() -> Self {
        Self {
            started: Instant::now(),
            last: None,
            rows: String::from("time_s,process,pid,rss_kb\n"),
        }
    }

    pub fn sample(&mut self, children: &[FleetChild]) {
        if self.last.is_some_and(|t| t.elapsed() < PERIOD) {
            return;
        }
        self.last = Some(Instant::now());
        let time_s = self.started.elapsed().as_secs_f64();
        for child in children.iter().filter(|c| !c.ended) {
            if let Some(rss_kb) = rss_kb(child.pid) {
                let _ = writeln!(
                    self.rows,
                    "{time_s:.1},{},{},{rss_kb}",
                    child.name, child.pid
                );
            }
        }
    }

    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        std::fs::write(path, &self.rows)
    }
}

/// `VmRSS` of `/proc/<pid>/status`, in kB.
pub fn rss_kb(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|kb| kb.parse().ok())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn own_resident_memory_is_read() {
        let kb = rss_kb(std::process::id()).expect("own /proc status");
        assert!(kb > 100, "{kb} kB");
        assert_eq!(rss_kb(u32::MAX), None);
    }
}
