//! The states and inputs figures of one run, or of several overlaid, as stacked panels: one
//! line per vessel up to [`LINES_UP_TO`] vessels, beyond that the median, the 10-90 % and
//! min-max bands and the [`OUTLIERS`] vessels farthest from the median.

use plotters::style::{RGBColor, BLACK};

use super::load::{Column, RunData};
use super::spread::{farthest_from_median, Spread};
use crate::layered::{Bound, Layer, LayeredPanel};
use crate::legend::{LegendEntry, Sample};
use crate::panel::{self, line_colour};

/// Up to this many vessels a run's figure draws each as its own line, with its own legend entry.
pub const LINES_UP_TO: usize = 8;
/// How many of the vessels farthest from the median a spread figure names.
pub const OUTLIERS: usize = 3;

const MIN_MAX_OPACITY: f64 = 0.15;
const P10_P90_OPACITY: f64 = 0.3;
/// A run's 10-90 % band in an overlay, light enough for two runs' bands to cross visibly.
const OVERLAY_BAND_OPACITY: f64 = 0.2;
/// The spread's median: the palette's first colour, which its bands are shaded in too.
const SPREAD_COLOUR: RGBColor = RGBColor(31, 119, 180);

/// The generic figures of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Figure {
    States,
    Inputs,
}

impl Figure {
    pub const ALL: [Figure; 2] = [Figure::States, Figure::Inputs];

    /// The name `--only` takes, which is also the file's stem.
    pub fn name(self) -> &'static str {
        match self {
            Figure::States => "states",
            Figure::Inputs => "inputs",
        }
    }

    /// The model's columns this figure draws, and their component indices.
    fn columns(self, run: &RunData) -> Vec<(usize, &Column)> {
        let states = run.model.states.len();
        match self {
            Figure::States => run.model.states.iter().enumerate().collect(),
            Figure::Inputs => run
                .model
                .inputs
                .iter()
                .enumerate()
                .map(|(i, c)| (states + i, c))
                .collect(),
        }
    }

    /// Inputs are held over `[tick, tick + 1)`: drawn as steps, since a straight line between
    /// samples would suggest bound violations (or margins) that never happened.
    fn holds(self) -> bool {
        self == Figure::Inputs
    }
}

/// A figure's title, legend and panels, before layout.
#[derive(Debug)]
pub(crate) struct Composed {
    pub title: String,
    pub legend: Vec<LegendEntry>,
    pub panels: Vec<LayeredPanel>,
}

/// `figure` of one run; `None` if the model has no such columns (no inputs).
pub(crate) fn one_run(run: &RunData, figure: Figure) -> Option<Composed> {
    let columns = figure.columns(run);
    if columns.is_empty() {
        return None;
    }
    let vessels = run.vessels.len();
    let (layers, mut legend): (Vec<Vec<Layer>>, Vec<LegendEntry>) = if vessels <= LINES_UP_TO {
        vessel_lines(run, figure, &columns)
    } else {
        spread_layers(run, figure, &columns)
    };
    let bounds = bound_of(run, figure).map(|level| Bound {
        level,
        colour: BLACK,
    });
    let panels = stack(
        run_time_span(&[run]),
        &columns,
        layers,
        bounds.into_iter().collect(),
    );
    if panels.iter().any(|p| p.shown_bounds().next().is_some()) {
        legend.push(bound_entry("bound", BLACK));
    }
    let count = if vessels == 1 {
        "1 vessel".to_string()
    } else {
        format!("{vessels} vessels")
    };
    Some(Composed {
        title: format!("{}: {}, {count}", run.scenario, figure.name()),
        legend,
        panels,
    })
}

/// `figure` of several runs overlaid, a colour per run (its folder's name in the legend);
/// `None` if the model has no such columns. The runs share a model (checked by the caller).
pub(crate) fn overlay(runs: &[RunData], figure: Figure) -> Option<Composed> {
    let first = runs.first()?;
    let columns = figure.columns(first);
    if columns.is_empty() {
        return None;
    }
    let mut layers: Vec<Vec<Layer>> = vec![Vec::new(); columns.len()];
    let mut legend = Vec::new();
    for (i, run) in runs.iter().enumerate() {
        let colour = line_colour(i);
        for (panel, &(k, _)) in layers.iter_mut().zip(&columns) {
            panel.extend(run_layers(run, figure, k, colour));
        }
        legend.push(LegendEntry::line(run.label.clone(), colour));
    }
    let bounds = overlay_bounds(runs, figure);
    let levels = bounds.iter().map(|(_, b)| *b).collect();
    let panels = stack(
        run_time_span(&runs.iter().collect::<Vec<_>>()),
        &columns,
        layers,
        levels,
    );
    let shown = |b: &Bound| panels.iter().any(|p| p.shown_bounds().any(|s| s == b));
    for (label, bound) in bounds.iter().filter(|(_, b)| shown(b)) {
        legend.push(bound_entry(label, bound.colour));
    }
    if runs.iter().any(|r| r.vessels.len() > LINES_UP_TO) {
        legend.push(LegendEntry {
            label: format!(
                "(a run of more than {LINES_UP_TO} vessels: its median and 10–90 % band)"
            ),
            colour: BLACK,
            sample: Sample::Caption,
        });
    }
    Some(Composed {
        title: format!("{} of {} runs", figure.name(), runs.len()),
        legend,
        panels,
    })
}

/// One run's layers in one panel of an overlay: its vessels' lines in its colour, or beyond
/// [`LINES_UP_TO`] vessels its 10-90 % band and median.
fn run_layers(run: &RunData, figure: Figure, k: usize, colour: RGBColor) -> Vec<Layer> {
    if run.vessels.len() > LINES_UP_TO {
        let spread = Spread::of(run.vessels.values(), k);
        return vec![
            band(
                &spread,
                figure,
                (&spread.p10, &spread.p90),
                colour,
                OVERLAY_BAND_OPACITY,
            ),
            line(
                points(&spread.times, &spread.median, figure),
                colour,
                panel::LINE_WIDTH,
            ),
        ];
    }
    let width = if run.vessels.len() == 1 {
        panel::LINE_WIDTH
    } else {
        1
    };
    run.vessels
        .values()
        .map(|track| {
            line(
                points(&track.times, &track.values[k], figure),
                colour,
                width,
            )
        })
        .collect()
}

/// Each vessel its own line and legend entry "vessel N", coloured by its place in id order.
fn vessel_lines(
    run: &RunData,
    figure: Figure,
    columns: &[(usize, &Column)],
) -> (Vec<Vec<Layer>>, Vec<LegendEntry>) {
    let layers = columns
        .iter()
        .map(|&(k, _)| {
            let tracks = run.vessels.values().enumerate();
            tracks
                .map(|(i, track)| {
                    line(
                        points(&track.times, &track.values[k], figure),
                        line_colour(i),
                        panel::LINE_WIDTH,
                    )
                })
                .collect()
        })
        .collect();
    let legend = run
        .vessels
        .keys()
        .enumerate()
        .map(|(i, id)| LegendEntry::line(vessel_name(*id), line_colour(i)))
        .collect();
    (layers, legend)
}

/// The median, the 10-90 % and min-max bands, and the vessels farthest from the median as
/// thin lines, named in the legend.
fn spread_layers(
    run: &RunData,
    figure: Figure,
    columns: &[(usize, &Column)],
) -> (Vec<Vec<Layer>>, Vec<LegendEntry>) {
    let spreads: Vec<(usize, Spread)> = columns
        .iter()
        .map(|&(k, _)| (k, Spread::of(run.vessels.values(), k)))
        .collect();
    let by_component: Vec<(usize, &Spread)> = spreads.iter().map(|(k, s)| (*k, s)).collect();
    let outliers = farthest_from_median(&run.vessels, &by_component, OUTLIERS);
    // Colours after the median's, so that no outlier is mistaken for it.
    let outlier_colour = |i: usize| line_colour(i + 1);
    let layers = spreads
        .iter()
        .map(|(k, spread)| {
            let mut panel = vec![
                band(
                    spread,
                    figure,
                    (&spread.min, &spread.max),
                    SPREAD_COLOUR,
                    MIN_MAX_OPACITY,
                ),
                band(
                    spread,
                    figure,
                    (&spread.p10, &spread.p90),
                    SPREAD_COLOUR,
                    P10_P90_OPACITY,
                ),
            ];
            for (i, id) in outliers.iter().enumerate() {
                let track = &run.vessels[id];
                panel.push(line(
                    points(&track.times, &track.values[*k], figure),
                    outlier_colour(i),
                    1,
                ));
            }
            panel.push(line(
                points(&spread.times, &spread.median, figure),
                SPREAD_COLOUR,
                panel::LINE_WIDTH,
            ));
            panel
        })
        .collect();
    let mut legend = vec![
        LegendEntry::line("median", SPREAD_COLOUR),
        band_entry("10–90 %", P10_P90_OPACITY + MIN_MAX_OPACITY),
        band_entry("min–max", MIN_MAX_OPACITY),
    ];
    if !outliers.is_empty() {
        legend.push(LegendEntry {
            label: "farthest from the median:".into(),
            colour: BLACK,
            sample: Sample::Caption,
        });
    }
    for (i, id) in outliers.iter().enumerate() {
        legend.push(LegendEntry {
            label: vessel_name(*id),
            colour: outlier_colour(i),
            sample: Sample::Line(1),
        });
    }
    (layers, legend)
}

/// One name for a vessel everywhere.
pub(crate) fn vessel_name(id: u16) -> String {
    format!("vessel {id}")
}

fn band_entry(label: &str, opacity: f64) -> LegendEntry {
    LegendEntry {
        label: label.into(),
        colour: SPREAD_COLOUR,
        sample: Sample::Band(opacity),
    }
}

fn bound_entry(label: &str, colour: RGBColor) -> LegendEntry {
    LegendEntry {
        label: label.into(),
        colour,
        sample: Sample::Dashed,
    }
}

fn line(points: Vec<(f64, f64)>, colour: RGBColor, width: u32) -> Layer {
    Layer::Line {
        colour,
        width,
        points,
    }
}

fn band(
    spread: &Spread,
    figure: Figure,
    (lower, upper): (&[f64], &[f64]),
    colour: RGBColor,
    opacity: f64,
) -> Layer {
    let lower = points(&spread.times, lower, figure);
    let upper = points(&spread.times, upper, figure);
    let edges = lower
        .iter()
        .zip(&upper)
        .map(|(&(t, lo), &(_, hi))| (t, lo, hi))
        .collect();
    Layer::Band {
        colour,
        opacity,
        edges,
    }
}

/// `(time, value)` of finite samples; held until the next sample's time for the inputs.
fn points(times: &[f64], values: &[f64], figure: Figure) -> Vec<(f64, f64)> {
    let samples: Vec<(f64, f64)> = times
        .iter()
        .zip(values)
        .map(|(&t, &v)| (t, v))
        .filter(|(t, v)| t.is_finite() && v.is_finite())
        .collect();
    if figure.holds() {
        crate::staircase(&samples)
    } else {
        samples
    }
}

/// The input bound, for the inputs figure only.
fn bound_of(run: &RunData, figure: Figure) -> Option<f64> {
    (figure == Figure::Inputs)
        .then_some(run.input_bound)
        .flatten()
}

/// One bound for all runs if they share it (black, "bound"); otherwise each run's in its
/// colour ("bound of RUN").
fn overlay_bounds(runs: &[RunData], figure: Figure) -> Vec<(String, Bound)> {
    let levels: Vec<Option<f64>> = runs.iter().map(|r| bound_of(r, figure)).collect();
    match levels.first() {
        Some(&Some(level)) if levels.iter().all(|l| *l == Some(level)) => {
            vec![(
                "bound".to_string(),
                Bound {
                    level,
                    colour: BLACK,
                },
            )]
        }
        _ => runs
            .iter()
            .zip(levels)
            .enumerate()
            .filter_map(|(i, (run, level))| {
                let bound = Bound {
                    level: level?,
                    colour: line_colour(i),
                };
                Some((format!("bound of {}", run.label), bound))
            })
            .collect(),
    }
}

/// The time span of every vessel of every run, shared by all panels so that they line up.
fn run_time_span(runs: &[&RunData]) -> Option<(f64, f64)> {
    panel::span(
        runs.iter()
            .flat_map(|r| r.vessels.values().flat_map(|t| t.times.iter().copied())),
    )
}

/// One panel per column, top to bottom, the time axis named under the last.
fn stack(
    x_span: Option<(f64, f64)>,
    columns: &[(usize, &Column)],
    layers: Vec<Vec<Layer>>,
    bounds: Vec<Bound>,
) -> Vec<LayeredPanel> {
    let last = columns.len().saturating_sub(1);
    columns
        .iter()
        .zip(layers)
        .enumerate()
        .map(|(i, ((_, column), layers))| LayeredPanel {
            y_label: column.axis_label(),
            x_label: (i == last).then(|| "time [s]".to_string()),
            x_span,
            layers,
            bounds: bounds.clone(),
        })
        .collect()
}
