//! A run's results folder: a new one by default, never one that holds an earlier run's files
//! unless `--force` says so (a Chapter 4 run over a Chapter 3 one used to keep the old run's
//! `mu_psi.csv` and figures beside the new results).

use std::path::{Path, PathBuf};
use std::time::SystemTime;

/// Why a results folder cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum OutDirError {
    #[error(
        "{0} holds files (an earlier run?): choose another --out, or add --force to empty it first"
    )]
    NotEmpty(PathBuf),
    #[error("{0} is not a folder")]
    NotAFolder(PathBuf),
    #[error(
        "{0} does not look like a run's results (no summary.json, scenario.toml or logs/): --force empties only those"
    )]
    NotAResultsFolder(PathBuf),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// The default results folder: `runs/<scenario>-<UTC time>`, e.g.
/// `runs/harbour-2026-12-24T141903Z`.
pub fn default_for(scenario: &str, now: SystemTime) -> PathBuf {
    let stamp = humantime::format_rfc3339_seconds(now)
        .to_string()
        .replace(':', "");
    PathBuf::from("runs").join(format!("{scenario}-{stamp}"))
}

/// Makes `out` ready for a run: created if absent, used if empty or if it holds symbolic links
/// only (a results file linked elsewhere beforehand, a big `trajectories.csv` to another disk, or
/// `/dev/full` in the tests of a full disk); a folder with files in it is refused, or with
/// `force` emptied first if it holds a run's results.
pub fn prepare(out: &Path, force: bool) -> Result<(), OutDirError> {
    let io = |source| OutDirError::Io {
        path: out.to_path_buf(),
        source,
    };
    match std::fs::symlink_metadata(out) {
        Err(error) if error.kind() == std::io::ErrorKind::NotFound => {
            return std::fs::create_dir_all(out).map_err(io);
        }
        Err(error) => return Err(io(error)),
        Ok(meta) if !meta.is_dir() => return Err(OutDirError::NotAFolder(out.to_path_buf())),
        Ok(_) => {}
    }
    let mut entries = std::fs::read_dir(out).map_err(io)?;
    let prepared = entries.try_fold(true, |links_only, entry| {
        let kind = entry?.file_type()?;
        Ok::<bool, std::io::Error>(links_only && kind.is_symlink())
    });
    if prepared.map_err(io)? {
        return Ok(());
    }
    if !force {
        return Err(OutDirError::NotEmpty(out.to_path_buf()));
    }
    // A mistyped `--out ~ --force` must not empty a home folder.
    let results = ["summary.json", "scenario.toml", "logs"]
        .iter()
        .any(|name| out.join(name).exists());
    if !results {
        return Err(OutDirError::NotAResultsFolder(out.to_path_buf()));
    }
    std::fs::remove_dir_all(out).map_err(io)?;
    std::fs::create_dir_all(out).map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("out-dir-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn an_earlier_run_is_kept_unless_forced_and_other_folders_are_never_emptied() {
        let out = scratch("run");
        prepare(&out, false).expect("created");
        prepare(&out, false).expect("empty: used");
        std::os::unix::fs::symlink("/dev/null", out.join("trajectories.csv")).expect("link");
        prepare(&out, false).expect("links only: used");
        std::fs::write(out.join("summary.json"), "{}").expect("write");
        std::fs::write(out.join("mu_psi.csv"), "").expect("write");
        let error = prepare(&out, false).expect_err("an earlier run");
        assert!(matches!(error, OutDirError::NotEmpty(_)), "{error}");
        prepare(&out, true).expect("forced");
        assert!(std::fs::read_dir(&out).expect("folder").next().is_none());

        let other = scratch("other");
        std::fs::create_dir_all(&other).expect("folder");
        std::fs::write(other.join("notes.txt"), "mine").expect("write");
        let error = prepare(&other, true).expect_err("not a run's folder");
        assert!(
            matches!(error, OutDirError::NotAResultsFolder(_)),
            "{error}"
        );
        assert!(other.join("notes.txt").exists());
        let file = other.join("notes.txt");
        assert!(matches!(
            prepare(&file, true),
            Err(OutDirError::NotAFolder(_))
        ));
        let _ = std::fs::remove_dir_all(&out);
        let _ = std::fs::remove_dir_all(&other);
    }

    #[test]
    fn the_default_folder_carries_a_readable_utc_time() {
        let at = SystemTime::UNIX_EPOCH + std::time::Duration::from_secs(1_798_121_943);
        let path = default_for("harbour", at);
        assert_eq!(path, PathBuf::from("runs/harbour-2026-12-24T141903Z"));
    }
}
