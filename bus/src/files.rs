//! A run's files on disk, found by their names alone: every file whose name starts with the
//! run's shared-memory prefix, under the folders where iceoryx2 and the bells keep them. None
//! is opened or mapped, so a corrupted one is removed like any other.
//!
//! `fleet` gives each run a prefix of its own, [`RunPrefix`]: the base prefix and the pid and
//! start time of the `fleet` process that owns the run. Whatever the run leaves is removed by
//! that `fleet` when the run ends, or, if it was killed, by the next `fleet` that finds the
//! owner gone.

use std::path::{Path, PathBuf};

/// The folders where a prefix's files live: POSIX shared memory (segments, bells, and
/// iceoryx2's root inside it: nodes, services, their sockets), and iceoryx2's default root,
/// where builds before [`crate::ICEORYX2_ROOT`] kept theirs.
pub fn roots() -> Vec<PathBuf> {
    let default_root = iceoryx2::config::Config::default()
        .global
        .root_path()
        .to_string();
    vec![PathBuf::from("/dev/shm"), PathBuf::from(default_root)]
}

/// Every file of `prefix`: under [`roots`], and the iceoryx2 configuration `bus` writes for it
/// into the temporary folder.
pub fn files_of_prefix(prefix: &str) -> Vec<PathBuf> {
    let mut found = Vec::new();
    for root in roots() {
        collect(&root, prefix, &mut found);
    }
    if let Ok(entries) = std::fs::read_dir(std::env::temp_dir()) {
        let config = format!("{prefix}iceoryx2.toml");
        for entry in entries.flatten() {
            if entry.file_name().to_string_lossy().starts_with(&config) {
                found.push(entry.path());
            }
        }
    }
    found
}

fn collect(dir: &Path, prefix: &str, found: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let Ok(kind) = entry.file_type() else {
            continue;
        };
        if kind.is_dir() {
            collect(&entry.path(), prefix, found);
        } else if entry.file_name().to_string_lossy().starts_with(prefix) {
            found.push(entry.path());
        }
    }
}

/// Removes every file of `prefix`; returns how many went.
pub fn remove_files_of_prefix(prefix: &str) -> usize {
    files_of_prefix(prefix)
        .iter()
        .filter(|path| std::fs::remove_file(path).is_ok())
        .count()
}

/// iceoryx2 creates a prefix's domain counter (`*.global_mgmt` in `/dev/shm`) readable and
/// writable by every user; this makes it the owner's only. Returns how many were changed.
pub fn restrict_domain_counter(prefix: &str) -> usize {
    use std::os::unix::fs::PermissionsExt;
    let Ok(entries) = std::fs::read_dir("/dev/shm") else {
        return 0;
    };
    entries
        .flatten()
        .filter(|entry| {
            let name = entry.file_name();
            let name = name.to_string_lossy();
            name.starts_with(prefix) && name.ends_with(".global_mgmt")
        })
        .filter(|entry| {
            std::fs::set_permissions(entry.path(), std::fs::Permissions::from_mode(0o600)).is_ok()
        })
        .count()
}

/// A run's own prefix: `<base>r<pid>s<start>_`, the owner's pid and start time (the pair
/// names one process for as long as the machine runs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct RunPrefix {
    pub pid: u32,
    pub start: u64,
}

impl RunPrefix {
    pub fn under(self, base: &str) -> String {
        format!("{base}r{}s{}_", self.pid, self.start)
    }

    /// The run prefix under `base` that the file `name` belongs to, if any.
    pub fn of_file(base: &str, name: &str) -> Option<Self> {
        let rest = name.strip_prefix(base)?.strip_prefix('r')?;
        let (pid, rest) = rest.split_once('s')?;
        let (start, _) = rest.split_once('_')?;
        Some(Self {
            pid: pid.parse().ok()?,
            start: start.parse().ok()?,
        })
    }

    /// Every run prefix under `base` that has files.
    pub fn all_under(base: &str) -> std::collections::BTreeSet<Self> {
        files_of_prefix(base)
            .iter()
            .filter_map(|path| Self::of_file(base, &path.file_name()?.to_string_lossy()))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_prefix_is_read_back_from_its_files_names() {
        let run = RunPrefix {
            pid: 4711,
            start: 123_456,
        };
        let prefix = run.under("dmpc_");
        assert_eq!(prefix, "dmpc_r4711s123456_");
        let file = format!("{prefix}9204dd183d1c4d8e_node.0_10_0.global_mgmt");
        assert_eq!(RunPrefix::of_file("dmpc_", &file), Some(run));
        assert_eq!(RunPrefix::of_file("dmpc_", "dmpc_9204dd_node"), None);
        assert_eq!(RunPrefix::of_file("other_", &file), None);
        assert_eq!(RunPrefix::of_file("dmpc_", "dmpc_rxs1_"), None);
    }

    #[test]
    fn every_file_of_a_prefix_is_removed_unread() {
        let prefix = format!("dmpctest{}_files_", std::process::id());
        let garbage = Path::new("/dev/shm").join(format!("{prefix}segment.data"));
        std::fs::write(&garbage, [0xff_u8; 64]).expect("a file in /dev/shm");
        let config = std::env::temp_dir().join(format!("{prefix}iceoryx2.toml"));
        std::fs::write(&config, "not toml").expect("a file in the temporary folder");
        assert_eq!(files_of_prefix(&prefix).len(), 2);
        assert_eq!(remove_files_of_prefix(&prefix), 2);
        assert!(files_of_prefix(&prefix).is_empty());
    }

    #[test]
    fn the_domain_counter_is_made_the_owners_only() {
        use std::os::unix::fs::PermissionsExt;
        let prefix = format!("dmpctest{}_counter_", std::process::id());
        let counter = Path::new("/dev/shm").join(format!("{prefix}9204dd_node.0_10_0.global_mgmt"));
        std::fs::write(&counter, [0_u8; 16]).expect("a file in /dev/shm");
        std::fs::set_permissions(&counter, std::fs::Permissions::from_mode(0o666)).expect("0666");
        assert_eq!(restrict_domain_counter(&prefix), 1);
        let mode = std::fs::metadata(&counter)
            .expect("still there")
            .permissions()
            .mode();
        assert_eq!(mode & 0o777, 0o600);
        remove_files_of_prefix(&prefix);
    }
}
