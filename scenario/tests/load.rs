//! Loading valid files from disk: the fixture, base layering, seed override,
//! base-chain limits.

use std::path::{Path, PathBuf};

use kind::testing::{ProbeKind, ProbeSection};
use kind::{ControllerPlugin, ModelPlugin, Registry};
use scenario::{DelaySpec, DisturbanceSpec};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

/// A fresh directory per test under cargo's integration-test tmpdir.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("scenario-tests")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

/// The linear models and the probe controller kind (`kind::testing`): the loading rules are
/// the scenario's, whatever the kinds.
static REGISTRY: Registry = Registry {
    controllers: &[&ControllerPlugin::<ProbeKind>::NEW],
    models: &[&ModelPlugin::<linear::LinearDiscreteKind>::NEW],
};

/// The probe section of `s`, as its kind reads it.
fn probe(s: &scenario::Scenario) -> ProbeSection {
    let plugged = &s.controller;
    assert_eq!(plugged.kind.name(), "probe");
    kind::decode_params(&plugged.params).expect("its own bytes")
}

#[test]
fn ring3_fixture_loads() {
    let s = scenario::load(&fixture("ring3.toml"), &REGISTRY).expect("fixture is valid");
    assert_eq!(s.name, "ring3");
    assert_eq!(s.seed, 7);
    assert_eq!((s.state_dim, s.input_dim), (2, 1));
    let model = &s.model.model;
    let (a, _) = linear::matrices(model.kind.name(), &model.params).expect("a linear model");
    assert_eq!(a[(1, 0)], -1.15);
    assert_eq!(s.vessels.len(), 3);
    assert_eq!(s.links.len(), 6);
    assert_eq!(
        s.link(1, 2).map(|l| l.delay),
        Some(DelaySpec::Fixed { ticks: 2 })
    );
    assert_eq!(s.link(3, 2).map(|l| l.delay.max_ticks()), Some(3));
    assert_eq!(
        s.vessel(1).map(|v| v.disturbance.clone()),
        Some(DisturbanceSpec::None)
    );
    let c = probe(&s);
    assert!(c.horizon == 10 && c.gain == 0.3, "{c:?}");
    assert_eq!(
        s.summary_line(),
        "ring3: 3 vessels, n=2, m=1, 80 ticks of 1 s, probe N=10"
    );
}

#[test]
fn resolved_toml_reloads_to_the_same_scenario() {
    let s = scenario::load(&fixture("ring3-child.toml"), &REGISTRY).expect("valid");
    assert!(!s.resolved_toml.contains("base"), "{}", s.resolved_toml);
    let again = scenario::load_str(
        &s.resolved_toml,
        Path::new("resolved.toml"),
        None,
        &REGISTRY,
    )
    .expect("valid");
    assert_eq!(s, again);
}

#[test]
fn child_overrides_base_deeply_and_replaces_arrays() {
    let s = scenario::load(&fixture("ring3-child.toml"), &REGISTRY).expect("valid");
    assert_eq!(s.name, "ring3-child");
    assert_eq!(s.seed, 11);
    assert_eq!(s.duration_ticks, 40);
    assert_eq!(s.sampling_period_s, 1.0, "inherited from the base");
    assert_eq!(
        s.vessels.len(),
        2,
        "vessel array replaced, not concatenated"
    );
    let c = probe(&s);
    assert_eq!(c.horizon, 5);
    assert_eq!(c.gain, 0.3, "other controller keys inherited");
}

#[test]
fn seed_override() {
    let s = scenario::load_with_seed(&fixture("ring3.toml"), Some(1234), &REGISTRY).expect("valid");
    assert_eq!(s.seed, 1234);
    let reloaded =
        scenario::load_str(&s.resolved_toml, Path::new("r.toml"), None, &REGISTRY).expect("valid");
    assert_eq!(reloaded.seed, 1234);
    let s = scenario::load_with_seed(&fixture("ring3.toml"), None, &REGISTRY).expect("valid");
    assert_eq!(s.seed, 7);
}

#[test]
fn missing_file_is_a_file_error() {
    let err = scenario::load(Path::new("/nonexistent/x.toml"), &REGISTRY).expect_err("missing");
    assert_eq!(err.field, "(file)");
    assert_eq!(err.file, PathBuf::from("/nonexistent/x.toml"));
}

#[test]
fn self_referencing_base_is_a_cycle() {
    let dir = scratch("self-cycle");
    std::fs::write(dir.join("a.toml"), "base = \"a.toml\"\n").expect("write");
    let err = scenario::load(&dir.join("a.toml"), &REGISTRY).expect_err("cycle");
    assert_eq!(err.field, "base");
    assert!(err.reason.contains("cycle"), "{err}");
}

#[test]
fn base_chain_of_eight_is_allowed_nine_is_not() {
    let dir = scratch("deep");
    let ring = std::fs::read_to_string(fixture("ring3.toml")).expect("fixture");
    std::fs::write(dir.join("b8.toml"), ring).expect("write");
    for level in (0..8).rev() {
        let text = format!("base = \"b{}.toml\"\n", level + 1);
        std::fs::write(dir.join(format!("b{level}.toml")), text).expect("write");
    }
    // b0 -> b1 -> ... -> b8: eight bases.
    scenario::load(&dir.join("b0.toml"), &REGISTRY).expect("eight bases are allowed");
    std::fs::write(dir.join("top.toml"), "base = \"b0.toml\"\n").expect("write");
    let err = scenario::load(&dir.join("top.toml"), &REGISTRY).expect_err("nine bases");
    assert_eq!(err.field, "base");
    assert!(err.reason.contains("deeper than 8"), "{err}");
}

#[test]
fn a_time_scale_from_the_command_line_is_held_to_the_same_range() {
    let path = fixture("ring3.toml");
    for scale in [1e-300, 0.0, 1e7] {
        let overrides = scenario::Overrides {
            clock_mode: Some(scenario::ClockMode::Realtime),
            time_scale: Some(scale),
            ..scenario::Overrides::default()
        };
        let err = scenario::load_with(&path, &overrides, &REGISTRY).expect_err("outside the range");
        assert_eq!(err.field, "clock.time_scale", "{scale}: {err}");
    }
    let overrides = scenario::Overrides {
        clock_mode: Some(scenario::ClockMode::Realtime),
        time_scale: Some(100.0),
        ..scenario::Overrides::default()
    };
    let s = scenario::load_with(&path, &overrides, &REGISTRY).expect("in range");
    assert_eq!(s.clock.time_scale, 100.0);
}

#[test]
fn special_and_huge_files_are_refused_before_they_are_read() {
    let err = scenario::load(Path::new("/dev/zero"), &REGISTRY).expect_err("a device");
    assert_eq!(err.field, "(file)");
    assert!(err.reason.contains("not a regular file"), "{err}");
    let dir = scratch("special");
    std::fs::write(dir.join("child.toml"), "base = \"/dev/zero\"\n").expect("write");
    let err = scenario::load(&dir.join("child.toml"), &REGISTRY).expect_err("a device as base");
    assert_eq!(err.field, "base");
    assert!(err.reason.contains("not a regular file"), "{err}");
    let huge = format!("# {}\n", "x".repeat(17 << 20));
    std::fs::write(dir.join("huge.toml"), huge).expect("write");
    let err = scenario::load(&dir.join("huge.toml"), &REGISTRY).expect_err("too large");
    assert_eq!(err.field, "(file)");
    assert!(err.reason.contains("larger than 16 MiB"), "{err}");
}

/// `--set key=value` goes through the same checks as the file: the same field and reason for
/// a bad value, and what ran is in `resolved_toml`.
#[test]
fn a_setting_from_the_command_line_is_checked_like_the_file() {
    let path = fixture("ring3.toml");
    let with = |sets: &[&str]| scenario::Overrides {
        sets: sets.iter().map(|s| s.parse().expect("a setting")).collect(),
        ..scenario::Overrides::default()
    };
    let dir = scratch("settings");
    for (setting, line) in [
        ("duration_ticks=0", "duration_ticks = 0"),
        (
            "input_bound.inf_norm=-1.0",
            "[input_bound]\ninf_norm = -1.0",
        ),
        (
            "communication.delay.max_ticks=\"three\"",
            "[communication.delay]\nmax_ticks = \"three\"",
        ),
    ] {
        let file = dir.join("child.toml");
        let text = format!("base = {:?}\n{line}\n", path.display().to_string());
        std::fs::write(&file, text).expect("write");
        let in_file = scenario::load(&file, &REGISTRY).expect_err("refused in the file");
        let on_line = scenario::load_with(&path, &with(&[setting]), &REGISTRY)
            .expect_err("refused on the command line");
        // Each names where the value came from after the same reason.
        let base_note = format!(" (after merging base {})", path.display());
        let set_note = format!(" (with --set {setting})");
        assert_eq!(on_line.field, in_file.field, "{setting}");
        let on_line_reason = on_line.reason.strip_suffix(&set_note);
        let in_file_reason = in_file.reason.strip_suffix(&base_note);
        assert!(on_line_reason.is_some(), "{on_line}");
        assert_eq!(on_line_reason, in_file_reason, "{setting}");
        assert!(
            on_line.to_string().contains(&format!("--set {setting}")),
            "{on_line}"
        );
    }
    let s = scenario::load_with(
        &path,
        &with(&["duration_ticks=12", "duration_ticks=20"]),
        &REGISTRY,
    )
    .expect("valid");
    assert_eq!(s.duration_ticks, 20);
    assert!(
        s.resolved_toml.contains("duration_ticks = 20"),
        "{}",
        s.resolved_toml
    );
    let err = scenario::load_with(&path, &with(&["model.a.x=1"]), &REGISTRY).expect_err("an array");
    assert_eq!(err.field, "model.a.x");
    assert!(err.reason.contains("`model.a` is an array"), "{err}");
}
