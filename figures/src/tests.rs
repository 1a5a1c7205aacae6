//! Renders every figure from synthetic data and checks a real PNG came out.
//!
//! Set `COORDINATOR_KEEP_TEST_FIGURES=1` to keep the PNGs (the path is
//! printed) so they can be looked at by eye.

use std::path::PathBuf;

use super::*;

/// A fresh directory per test so parallel tests never share files.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let dir =
            std::env::temp_dir().join(format!("coordinator-figures-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if std::env::var_os("COORDINATOR_KEEP_TEST_FIGURES").is_some() {
            eprintln!("kept test figures in {}", self.0.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// Three vessels converging from different starts, 3 states, 2 inputs,
/// with the input saturating at the start. Vessel 3 misses some ticks.
fn synthetic_records() -> Vec<TrajectoryRecord> {
    let mut records = Vec::new();
    for vessel in 1..=3u16 {
        let offset = f64::from(vessel) - 2.0;
        for tick in 0..200u64 {
            if vessel == 3 && (50..60).contains(&tick) {
                continue;
            }
            let t = tick as f64 * 0.1;
            let decay = (-0.3 * t).exp();
            records.push(TrajectoryRecord {
                tick,
                time_s: t,
                vessel,
                state: vec![
                    5.0 * offset * decay + t,
                    2.0 * offset * decay * (t).cos(),
                    0.5 * offset * decay,
                ],
                input: vec![
                    (-3.0 * offset * decay).clamp(-1.5, 1.5),
                    0.8 * offset * decay * (2.0 * t).sin(),
                ],
                disturbance: vec![0.0, 0.0],
                substeps: None,
            });
        }
    }
    records
}

fn assert_png(path: &std::path::Path, min_bytes: u64) {
    let bytes = std::fs::read(path).unwrap();
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "not a PNG");
    let len = bytes.len() as u64;
    assert!(len > min_bytes, "{} is only {len} bytes", path.display());
}

#[test]
fn states_figure_renders() {
    let dir = TempDir::new("states");
    let path = dir.0.join("states.png");
    plot_states(&path, "Vessel states", &synthetic_records()).unwrap();
    assert_png(&path, 20_000);
}

/// An absurd bound is left off the figure instead of stretching (or overflowing) its axis: a
/// bound of 1e308 once hung the coordinator here.
#[test]
fn inputs_figure_renders_with_a_bound_far_beyond_the_data() {
    let dir = TempDir::new("inputs-huge-bound");
    for bound in [1e9, 1e308, f64::MAX] {
        let path = dir.0.join(format!("inputs-{bound:e}.png"));
        plot_inputs(&path, "Control inputs", &synthetic_records(), bound).unwrap();
        assert_png(&path, 20_000);
    }
}

#[test]
fn inputs_figure_renders() {
    let dir = TempDir::new("inputs");
    let path = dir.0.join("inputs.png");
    plot_inputs(&path, "Control inputs", &synthetic_records(), 1.5).unwrap();
    assert_png(&path, 20_000);
}

#[test]
fn log_series_figure_renders_with_clipped_values() {
    let dir = TempDir::new("log");
    let path = dir.0.join("disagreement.png");
    let protocol = |label: &str, rate: f64| Series {
        label: label.to_string(),
        points: (0..=300)
            .map(|k| {
                let t = f64::from(k) * 0.1;
                (t, 10.0 * (-rate * t).exp())
            })
            .collect(),
    };
    let mut exact = protocol("exact consensus", 2.0);
    exact.points.push((30.1, 0.0)); // clipped to LOG_FLOOR, must not fail
    exact.points.push((30.2, f64::NAN)); // dropped
    let series = [
        protocol("robust DMPC", 0.5),
        protocol("nominal DMPC", 0.2),
        exact,
    ];
    plot_series_log(&path, "Disagreement D(t)", "time [s]", "D(t)", &series).unwrap();
    assert_png(&path, 20_000);
}

#[test]
fn log_log_plot_places_positive_x_and_drops_the_rest() {
    let dir = TempDir::new("loglog");
    let path = dir.0.join("scaling.png");
    let rate = |label: &str, scale: f64| Series {
        label: label.into(),
        points: [5.0, 20.0, 50.0, 100.0, 200.0, 1000.0]
            .iter()
            .map(|&vessels| (vessels, scale / vessels))
            .collect(),
    };
    let mut runtime = rate("runtime", 3e4);
    runtime.points.push((0.0, 1.0)); // not on a log x axis: dropped, must not fail
    plot_series_log_log(
        &path,
        "ticks/s",
        "vessels",
        "ticks/s",
        &[runtime, rate("in-process", 2e5)],
    )
    .unwrap();
    assert_png(&path, 20_000);

    let only_nonpositive = [Series {
        label: "none placeable".into(),
        points: vec![(0.0, 1.0), (-3.0, 2.0)],
    }];
    let result = plot_series_log_log(&path, "t", "x", "y", &only_nonpositive);
    assert!(matches!(result, Err(FigureError::NoData(_))));
}

#[test]
fn empty_inputs_are_errors_not_panics() {
    let dir = TempDir::new("empty");
    let path = dir.0.join("empty.png");
    assert!(matches!(
        plot_states(&path, "t", &[]),
        Err(FigureError::NoData(_))
    ));
    assert!(matches!(
        plot_inputs(&path, "t", &[], 1.0),
        Err(FigureError::NoData(_))
    ));
    let empty = [Series {
        label: "nothing".into(),
        points: vec![],
    }];
    let result = plot_series_log(&path, "t", "x", "y", &empty);
    assert!(matches!(result, Err(FigureError::NoData(_))));
}

#[test]
fn unwritable_path_is_a_drawing_error() {
    let path = std::path::Path::new("/nonexistent-dir/for/sure/figure.png");
    let result = plot_states(path, "t", &synthetic_records());
    assert!(
        matches!(result, Err(FigureError::Drawing { .. })),
        "{result:?}"
    );
}

#[test]
fn degenerate_data_still_renders() {
    let dir = TempDir::new("degenerate");
    let states = dir.0.join("single_states.png");
    let inputs = dir.0.join("single_inputs.png");
    let one = [TrajectoryRecord {
        tick: 0,
        time_s: 0.0,
        vessel: 7,
        state: vec![1.0],
        input: vec![0.0],
        disturbance: vec![],
        substeps: None,
    }];
    plot_states(&states, "single sample", &one).unwrap();
    plot_inputs(&inputs, "single sample", &one, 0.0).unwrap();
    assert_png(&states, 1_000);
    assert_png(&inputs, 1_000);
    plot_inputs(&inputs, "unbounded", &one, f64::INFINITY).unwrap();
    plot_inputs(&inputs, "bad bound", &one, f64::NAN).unwrap();
}

#[test]
fn zero_order_hold_makes_steps() {
    let recs = synthetic_records();
    let rows: Vec<&TrajectoryRecord> = recs.iter().filter(|r| r.vessel == 1).take(3).collect();
    let points = component_points(&rows, |r| &r.input, 0, true);
    assert_eq!(points.len(), 5);
    assert_eq!(points[1], (rows[1].time_s, rows[0].input[0]));
}

/// `(width, height)` from the PNG's IHDR chunk.
fn png_size(path: &std::path::Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    let be = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap());
    (be(16), be(20))
}

#[test]
fn many_vessels_and_states_grow_the_figure_and_wrap_the_legend() {
    let dir = TempDir::new("fleet");
    let path = dir.0.join("fleet.png");
    let records: Vec<TrajectoryRecord> = (1..=12u16)
        .flat_map(|vessel| {
            (0..100u64).map(move |tick| TrajectoryRecord {
                tick,
                time_s: tick as f64,
                vessel,
                state: (0..6)
                    .map(|k| f64::from(vessel) * (k as f64 + tick as f64 * 0.05).sin())
                    .collect(),
                input: vec![],
                disturbance: vec![],
                substeps: None,
            })
        })
        .collect();
    plot_states(&path, "Twelve vessels, six states", &records).unwrap();
    let (width, height) = png_size(&path);
    assert_eq!(width, WIDTH);
    // Title, two legend rows and six panels.
    assert!(
        height > TITLE_HEIGHT + 6 * PANEL_HEIGHT + 2 * 28,
        "height {height}"
    );
}

/// A log chart as a figure of its own, to draw it as SVG and read its labels.
struct LogFigure<'t>(LogChart<'t>);

impl output::Drawable for LogFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (WIDTH, SINGLE_HEIGHT)
    }

    fn draw_on<DB>(&self, root: &DrawingArea<DB, plotters::coord::Shift>) -> DrawResult
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        self.0.draw(root)
    }
}

/// The text of every `<text>` element of an SVG.
fn svg_texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|e| {
            Some(
                e.split_once('>')?
                    .1
                    .split("</text>")
                    .next()?
                    .trim()
                    .to_string(),
            )
        })
        .collect()
}

#[test]
fn log_axes_label_every_decade_as_a_power_of_ten_the_bottom_one_too() {
    let dir = TempDir::new("log-labels");
    let decay = Series {
        label: "D(t)".into(),
        points: (0..=40)
            .map(|k| (f64::from(k), 10.0 * (-0.3 * f64::from(k)).exp()))
            .chain([(41.0, 0.0)]) // exact consensus: drawn at LOG_FLOOR, 1e-12
            .collect(),
    };
    let path = dir.0.join("log.svg");
    let chart = LogChart {
        title: "D(t)",
        x_label: "time [s]",
        y_label: "D(t)",
        lines: vec![clip_for_log(&decay)],
        log_x: false,
    };
    output::render_as(&path, Format::Svg, &LogFigure(chart)).unwrap();
    let texts = svg_texts(&std::fs::read_to_string(&path).unwrap());
    for exponent in ["⁻¹²", "⁻¹¹", "⁻³", "⁰", "¹"] {
        let label = format!("10{exponent}");
        assert!(texts.contains(&label), "{label} not in {texts:?}");
    }
    assert!(!texts.iter().any(|t| t.contains("e-")), "{texts:?}");
    assert!(
        texts.contains(&"40".to_string()),
        "integer time ticks: {texts:?}"
    );

    let fleet = Series {
        label: "ticks/s".into(),
        points: vec![(5.0, 300.0), (100.0, 40.0), (1000.0, 2.0)],
    };
    let chart = LogChart {
        title: "rate",
        x_label: "vessels",
        y_label: "ticks/s",
        lines: vec![fleet],
        log_x: true,
    };
    output::render_as(&path, Format::Svg, &LogFigure(chart)).unwrap();
    let texts = svg_texts(&std::fs::read_to_string(&path).unwrap());
    for label in ["10⁰", "10¹", "10²", "10³"] {
        assert_eq!(
            texts.iter().filter(|t| *t == label).count(),
            2,
            "{label}: {texts:?}"
        );
    }
}
