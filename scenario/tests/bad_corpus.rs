//! Every file in `scenarios/bad/` must fail to load, with an error message
//! containing the substring given on its first line (`# expect: ...`).
//!
//! Adding a file to the corpus is enough to have it checked here. Files in
//! subdirectories (e.g. `bases/`) are helpers referenced via `base` and are
//! not loaded directly.

use std::path::{Path, PathBuf};

const EXPECT_PREFIX: &str = "# expect: ";

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/bad")
}

fn corpus_files() -> Vec<PathBuf> {
    let entries = std::fs::read_dir(corpus_dir()).expect("scenarios/bad exists");
    let mut files: Vec<PathBuf> = entries
        .map(|e| e.expect("readable directory entry").path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

/// The expected substring from the first line, which must be an expect comment.
fn expectation(path: &Path) -> String {
    let text = std::fs::read_to_string(path).expect("corpus file readable");
    let first = text.lines().next().unwrap_or_default();
    let expect = first.strip_prefix(EXPECT_PREFIX).unwrap_or_else(|| {
        panic!(
            "{}: first line must be `{EXPECT_PREFIX}<substring>`",
            path.display()
        )
    });
    assert!(
        !expect.trim().is_empty(),
        "{}: empty expectation",
        path.display()
    );
    expect.trim_end().to_string()
}

#[test]
fn every_bad_file_fails_with_the_expected_message() {
    let files = corpus_files();
    assert!(
        files.len() >= 25,
        "corpus unexpectedly small: {} files",
        files.len()
    );
    let mut failures = Vec::new();
    for path in &files {
        let expect = expectation(path);
        match scenario::load(path, &kinds::REGISTRY) {
            Ok(s) => failures.push(format!(
                "{}: loaded successfully ({})",
                path.display(),
                s.summary_line()
            )),
            Err(err) => {
                let message = err.to_string();
                if !message.contains(&expect) {
                    failures.push(format!(
                        "{}:\n  expected: {expect}\n  got:      {message}",
                        path.display()
                    ));
                }
                if err.field.is_empty() {
                    failures.push(format!(
                        "{}: error has an empty field: {message}",
                        path.display()
                    ));
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} corpus file(s) misbehaved:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn errors_name_the_right_file() {
    let dir = corpus_dir();
    let err =
        scenario::load(&dir.join("base-syntax-error.toml"), &kinds::REGISTRY).expect_err("bad");
    assert!(err.file.ends_with("bases/broken.toml"), "{err}");
    assert_eq!(err.field, "(syntax)");
    let err =
        scenario::load(&dir.join("error-after-merge.toml"), &kinds::REGISTRY).expect_err("bad");
    assert!(err.file.ends_with("error-after-merge.toml"), "{err}");
    assert!(err.reason.contains("bases/ring3.toml"), "{err}");
    let err = scenario::load(&dir.join("cycle-a.toml"), &kinds::REGISTRY).expect_err("bad");
    assert!(
        err.reason.contains("cycle-a.toml -> ") && err.reason.contains("cycle-b.toml"),
        "{err}"
    );
}
