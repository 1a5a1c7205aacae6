//! Synthetic results folders (1, 5 and 200 vessels; with a `model` block and without; broken
//! ones) drawn and checked: the SVG's text says what was drawn.
//!
//! Set `FIGURES_KEEP_TEST_RUNS=1` to keep the folders and figures (the path is printed).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::*;

/// A fresh folder per test, removed at the end unless asked to keep it.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("run-figures-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("temp dir");
        Self(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if std::env::var_os("FIGURES_KEEP_TEST_RUNS").is_some() {
            eprintln!("kept test runs in {}", self.0.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// The header style of `trajectories.csv` and whether `summary.json` has a `model` block.
#[derive(Clone, Copy, PartialEq)]
enum Style {
    Named,
    Positional,
}

const MODEL_BLOCK: &str = r#""model": {"kind": "auv_3dof",
    "states": [{"name": "x", "unit": "m"}, {"name": "psi", "unit": "rad"}],
    "inputs": [{"name": "tau", "unit": "N"}],
    "disturbances": [{"name": "w_x", "unit": null}, {"name": "w_psi", "unit": null}]},
  "schema_version": 1,"#;

/// A run of `vessels` vessels over 50 ticks of 1 s into `dir/name`: two states, one input
/// bounded at 2 (saturating at the start), two disturbances. Vessel `v` starts at `v`, so the
/// highest ids are farthest from the median; vessel 7 also swings wide in `psi`.
fn write_run(dir: &Path, name: &str, vessels: u16, style: Style) -> PathBuf {
    let run = dir.join(name);
    std::fs::create_dir_all(&run).expect("run folder");
    let block = if style == Style::Named {
        MODEL_BLOCK
    } else {
        ""
    };
    let summary = format!(
        "{{\n  \"scenario\": \"synthetic\", {block}\n  \"ticks\": 50, \"metrics\": {{\"input_bound\": 2.0, \"max_abs_input\": 2.0}}\n}}\n"
    );
    std::fs::write(run.join("summary.json"), summary).expect("summary");
    let header = match style {
        Style::Named => "tick,time_s,vessel,x,psi,tau,w_x,w_psi",
        Style::Positional => "tick,time_s,vessel,x1,x2,u1,w1,w2",
    };
    let mut csv = format!("{header}\n");
    for tick in 0..50u32 {
        let t = f64::from(tick);
        for vessel in 1..=vessels {
            let start = f64::from(vessel);
            let x = start * (-0.1 * t).exp();
            let swing = if vessel == 7 { 50.0 } else { 1.0 };
            let psi = swing * (0.3 * t).sin() * (-0.05 * t).exp();
            let tau = (-x).clamp(-2.0, 2.0);
            writeln!(
                csv,
                "{tick},{t},{vessel},{x},{psi},{tau},1e-23,0.30000000000000004"
            )
            .unwrap();
        }
    }
    std::fs::write(run.join("trajectories.csv"), csv).expect("csv");
    run
}

fn text_of(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The SVG's text elements' contents, in order.
fn svg_texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|element| {
            let body = element.split_once('>')?.1;
            Some(body.split("</text>").next()?.trim().to_string())
        })
        .collect()
}

fn assert_png(path: &Path) {
    let bytes = std::fs::read(path).expect("figure written");
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "not a PNG");
    assert!(bytes.len() > 10_000, "{} bytes only", bytes.len());
}

#[test]
fn one_vessel_is_drawn_with_names_units_and_the_bound_as_svg_and_png() {
    let dir = TempDir::new("one");
    let run = write_run(&dir.0, "run", 1, Style::Named);
    let out = dir.0.join("svg");
    let written = draw(&run, &out, Format::Svg, None).expect("drawn");
    assert_eq!(written, [out.join("states.svg"), out.join("inputs.svg")]);
    let states = svg_texts(&text_of(&written[0]));
    for label in [
        "vessel 1",
        "x [m]",
        "psi [rad]",
        "time [s]",
        "synthetic: states, 1 vessel",
    ] {
        assert!(
            states.iter().any(|t| t == label),
            "{label} not in {states:?}"
        );
    }
    let inputs = text_of(&written[1]);
    assert!(svg_texts(&inputs).iter().any(|t| t == "tau [N]"));
    assert!(svg_texts(&inputs).iter().any(|t| t == "bound"));
    // The bound's dashes: many short segments at +2 and -2.
    assert!(inputs.matches("<polyline").count() > 20 || inputs.matches("<line").count() > 20);
    // Integer ticks (time 0..49 s) read without ".0".
    assert!(states.iter().any(|t| t == "10"), "{states:?}");
    assert!(!states.iter().any(|t| t == "10.0"), "{states:?}");

    let png = draw(&run, &dir.0.join("png"), Format::Png, None).expect("drawn");
    png.iter().for_each(|p| assert_png(p));
}

#[test]
fn five_vessels_each_get_a_line_and_a_legend_entry() {
    let dir = TempDir::new("five");
    let run = write_run(&dir.0, "run", 5, Style::Named);
    let written = draw(&run, &run.join("figures"), Format::Svg, Some("states")).expect("drawn");
    assert_eq!(written, [run.join("figures").join("states.svg")]);
    let texts = svg_texts(&text_of(&written[0]));
    for vessel in 1..=5 {
        let name = format!("vessel {vessel}");
        assert_eq!(
            texts.iter().filter(|t| **t == name).count(),
            1,
            "{name}: {texts:?}"
        );
    }
    assert!(!texts.iter().any(|t| t == "median"), "{texts:?}");
}

#[test]
fn two_hundred_vessels_are_a_median_with_bands_and_three_named_outliers() {
    let dir = TempDir::new("many");
    let run = write_run(&dir.0, "run", 200, Style::Named);
    let written = draw(&run, &dir.0.join("svg"), Format::Svg, None).expect("drawn");
    let texts = svg_texts(&text_of(&written[0]));
    for label in [
        "median",
        "10–90 %",
        "min–max",
        "synthetic: states, 200 vessels",
    ] {
        assert!(texts.iter().any(|t| t == label), "{label} not in {texts:?}");
    }
    let named: Vec<&String> = texts.iter().filter(|t| t.starts_with("vessel ")).collect();
    assert_eq!(named.len(), OUTLIERS, "{named:?}");
    // Vessel 7's psi swings fifty times wider than anyone's; 1 and 200 start farthest in x.
    for outlier in ["vessel 7", "vessel 1", "vessel 200"] {
        assert!(named.iter().any(|t| *t == outlier), "{outlier}: {named:?}");
    }
    assert!(!named.iter().any(|t| *t == "vessel 150"), "{named:?}");
    // Bands are filled polygons.
    assert!(text_of(&written[0]).contains("<polygon"));

    let png = draw(&run, &dir.0.join("png"), Format::Png, None).expect("drawn");
    png.iter().for_each(|p| assert_png(p));
}

#[test]
fn an_old_run_without_a_model_block_has_positional_names_and_no_units() {
    let dir = TempDir::new("old");
    let run = write_run(&dir.0, "run", 2, Style::Positional);
    let written = draw(&run, &dir.0.join("out"), Format::Svg, None).expect("drawn");
    let states = svg_texts(&text_of(&written[0]));
    assert!(
        states.iter().any(|t| t == "x1") && states.iter().any(|t| t == "x2"),
        "{states:?}"
    );
    assert!(
        !states.iter().any(|t| t.contains('[') && t != "time [s]"),
        "{states:?}"
    );
    assert!(svg_texts(&text_of(&written[1])).iter().any(|t| t == "u1"));
}

/// A coordinator that writes the `model` block before its header carries the names: the
/// positional header with the block's dimensions reads, labelled from the block.
#[test]
fn a_positional_header_with_a_model_block_takes_the_block_names() {
    let dir = TempDir::new("transition");
    let run = write_run(&dir.0, "run", 1, Style::Positional);
    let summary = text_of(&run.join("summary.json"))
        .replace("\"scenario\"", &format!("{MODEL_BLOCK} \"scenario\""));
    std::fs::write(run.join("summary.json"), summary).unwrap();
    let written = draw(&run, &dir.0.join("out"), Format::Svg, Some("states")).expect("drawn");
    assert!(svg_texts(&text_of(&written[0]))
        .iter()
        .any(|t| t == "psi [rad]"));
}

#[test]
fn several_runs_overlay_with_their_folder_names() {
    let dir = TempDir::new("overlay");
    let a = write_run(&dir.0, "run-a", 3, Style::Named);
    let b = write_run(&dir.0, "run-b", 200, Style::Named);
    let out = dir.0.join("both");
    let written = draw_runs(&[&a, &b], &out, Format::Svg, None).expect("drawn");
    assert_eq!(written.len(), 2);
    let texts = svg_texts(&text_of(&written[1]));
    for label in ["run-a", "run-b", "bound", "tau [N]"] {
        assert!(texts.iter().any(|t| t == label), "{label} not in {texts:?}");
    }
    assert!(!texts.iter().any(|t| t.starts_with("vessel")), "{texts:?}");

    let other = write_run(&dir.0, "old", 3, Style::Positional);
    std::fs::write(
        other.join("trajectories.csv"),
        "tick,time_s,vessel,x1,u1\n0,0,1,1,1\n",
    )
    .unwrap();
    let error = draw_runs(&[&a, &other], &out, Format::Svg, None).expect_err("different models");
    assert!(matches!(error, RunFigureError::Mismatch { .. }), "{error}");
    assert!(
        error
            .to_string()
            .contains("2 states and 1 inputs against 1 and 1"),
        "{error}"
    );
}

#[test]
fn broken_folders_are_errors_that_name_the_file() {
    let dir = TempDir::new("broken");
    let empty = dir.0.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let error = draw(&empty, &dir.0.join("out"), Format::Svg, None).expect_err("not a run");
    assert!(matches!(error, RunFigureError::NotARun { .. }), "{error}");

    let run = write_run(&dir.0, "run", 2, Style::Named);
    let csv = run.join("trajectories.csv");
    let good = text_of(&csv);
    let cases = [
        (
            good.replacen("\n0,0,1,", "\n0,0,1,oops,", 1),
            "not valid CSV",
        ),
        (
            good.replacen("\n0,0,1,1,", "\n0,0,1,one,", 1),
            "line 2: column `x` holds `one`",
        ),
        (
            good.replacen("psi,", "theta,", 1),
            "column 5 should be `psi`, found `theta`",
        ),
        (
            "tick,time_s,vessel,x,psi,tau,w_x,w_psi\n".to_string(),
            "has no rows",
        ),
    ];
    for (text, expected) in cases {
        std::fs::write(&csv, text).unwrap();
        let error = draw(&run, &dir.0.join("out"), Format::Png, None).expect_err("broken CSV");
        let message = error.to_string();
        assert!(message.contains(expected), "{message}");
        assert!(message.contains("trajectories.csv"), "{message}");
    }
    std::fs::write(&csv, good).unwrap();
    std::fs::write(
        run.join("summary.json"),
        "{\"metrics\": {\"input_bound\": \"two\"}}",
    )
    .unwrap();
    let error = draw(&run, &dir.0.join("out"), Format::Png, None).expect_err("bad summary");
    assert!(
        error
            .to_string()
            .contains("summary.json is not a run summary"),
        "{error}"
    );
    std::fs::remove_file(run.join("summary.json")).unwrap();
    let error = draw(&run, &dir.0.join("out"), Format::Png, None).expect_err("no summary");
    assert!(
        matches!(error, RunFigureError::MissingFile { .. }),
        "{error}"
    );
    std::fs::write(run.join("summary.json"), "{\"schema_version\": 2}").unwrap();
    let error = draw(&run, &dir.0.join("out"), Format::Png, None).expect_err("newer");
    assert!(error.to_string().contains("schema_version 2"), "{error}");
}

#[test]
fn an_unknown_figure_name_lists_the_known_ones() {
    let dir = TempDir::new("unknown");
    let run = write_run(&dir.0, "run", 1, Style::Named);
    let error = draw(&run, &dir.0.join("out"), Format::Svg, Some("speed")).expect_err("unknown");
    assert_eq!(
        error.to_string(),
        "unknown figure `speed` (known: states, inputs)"
    );
    assert!(
        !dir.0.join("out").exists(),
        "nothing is written for a bad request"
    );
    assert_eq!("SVG".parse::<Format>(), Ok(Format::Svg));
    assert!("pdf".parse::<Format>().is_err());
}
