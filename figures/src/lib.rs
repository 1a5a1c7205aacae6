//! Figures of a finished run (state and input trajectories, disagreement
//! curves in the style of thesis Figure 4.8), and [`run_figures`], which redraws a
//! run's generic figures, PNG or SVG, from its results folder alone (`fleet plot`).
//!
//! Rendering uses plotters' bitmap backend (and its SVG backend, [`Format`]) with
//! the `ab_glyph` text engine and a DejaVu Sans font embedded from the `dejavu`
//! crate, so PNGs render the same on a CI machine that has no system fonts at all. Every failure (font,
//! drawing, file I/O) comes back as a [`FigureError`]; nothing here panics on
//! bad data.

mod layered;
mod legend;
mod output;
pub mod panel;
pub mod run_figures;
mod stacked;
#[cfg(test)]
mod tests;
pub mod ticks;

use std::collections::BTreeMap;
use std::error::Error;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

pub use kind::TrajectoryRecord;
use legend::{LegendEntry, LegendStrip, Sample};
pub use output::{Format, UnknownFormat};
use panel::LogChart;
pub use panel::{DrawResult, LinearPanel};
pub use stacked::{plot_stacked_series, plot_triggers};

/// Figure width in pixels, shared by all figures so they line up in a report.
pub const WIDTH: u32 = 1000;
/// Height of a single-plot figure.
const SINGLE_HEIGHT: u32 = 700;
/// Height of one stacked panel; enough for a readable y axis.
const PANEL_HEIGHT: u32 = 220;
/// Height reserved for the figure title above stacked panels.
const TITLE_HEIGHT: u32 = 60;
/// Floor that values are clipped to on log axes: exact zeros (consensus
/// reached) stay visible, and the axis cannot stretch over hundreds of
/// decades because of a value like 1e-300.
pub const LOG_FLOOR: f64 = 1e-12;

/// The font family name plotters looks up for all text in this module.
pub const FONT_FAMILY: &str = "sans-serif";

/// Why a figure could not be written.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// The embedded font was rejected by plotters' font loader.
    #[error("could not register the embedded DejaVu Sans font ({0} style)")]
    Font(&'static str),
    /// The input contained nothing that could be drawn.
    #[error("nothing to plot: {0}")]
    NoData(&'static str),
    /// plotters failed while drawing or writing the PNG.
    #[error("drawing {path} failed: {source}")]
    Drawing {
        /// The PNG that was being written.
        path: PathBuf,
        /// The underlying plotters or I/O error.
        #[source]
        source: Box<dyn Error + Send + Sync>,
    },
}

/// A named line for [`plot_series_log`].
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// `(x, y)` points, drawn in the given order.
    pub points: Vec<(f64, f64)>,
}

/// One panel per state component (stacked vertically), one line per vessel
/// (legend "vessel 1", ...), x = time in s.
pub fn plot_states(
    path: &Path,
    title: &str,
    records: &[TrajectoryRecord],
) -> Result<(), FigureError> {
    let panels = component_panels(records, |r| &r.state, "x", false);
    if panels.is_empty() {
        return Err(FigureError::NoData("no state components in the records"));
    }
    render_stacked(path, title, &panels)
}

/// One panel per input component, one line per vessel, dashed horizontal
/// lines at `+u_max` and `-u_max` labelled "bound" (left out if `u_max` is
/// not finite, e.g. for an unconstrained scenario).
///
/// Inputs are drawn as steps because each one is held over `[tick, tick+1)`;
/// a straight line between samples would suggest bound violations (or
/// margins) that never happened.
pub fn plot_inputs(
    path: &Path,
    title: &str,
    records: &[TrajectoryRecord],
    u_max: f64,
) -> Result<(), FigureError> {
    let mut panels = component_panels(records, |r| &r.input, "u", true);
    if panels.is_empty() {
        return Err(FigureError::NoData("no input components in the records"));
    }
    for p in &mut panels {
        p.bound = u_max.is_finite().then_some(u_max.abs());
    }
    render_stacked(path, title, &panels)
}

/// Several named series on one plot with a log-scale y axis (D(t) of several
/// protocols, thesis Figure 4.8). Values below [`LOG_FLOOR`], including
/// `<= 0` and `-inf`, are drawn at the floor so exact consensus still shows;
/// NaN, `+inf` and non-finite x are dropped.
pub fn plot_series_log(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<(), FigureError> {
    let chart = LogChart {
        title,
        x_label,
        y_label,
        lines: series.iter().map(clip_for_log).collect(),
        log_x: false,
    };
    render_log_chart(path, &chart, "every series is empty")
}

/// As [`plot_series_log`], with the x axis on a log scale too (whole decades), e.g. a rate
/// against fleet size from 5 to 1000. Points with `x <= 0` cannot be placed and are dropped.
pub fn plot_series_log_log(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<(), FigureError> {
    let positive_x = |s: &Series| {
        let mut clipped = clip_for_log(s);
        clipped.points.retain(|&(x, _)| x > 0.0);
        clipped
    };
    let chart = LogChart {
        title,
        x_label,
        y_label,
        lines: series.iter().map(positive_x).collect(),
        log_x: true,
    };
    render_log_chart(path, &chart, "no series has a point with x > 0")
}

/// Draws `chart`, or says `nothing_to_draw` when none of its lines has a point.
fn render_log_chart(
    path: &Path,
    chart: &LogChart<'_>,
    nothing_to_draw: &'static str,
) -> Result<(), FigureError> {
    if chart.lines.iter().all(|s| s.points.is_empty()) {
        return Err(FigureError::NoData(nothing_to_draw));
    }
    render(path, (WIDTH, SINGLE_HEIGHT), |root| chart.draw(root))
}

/// Registers the embedded font with plotters exactly once per process.
///
/// plotters keeps fonts in a global table, so registering again would only
/// waste work; the outcome is cached so a failure is reported every time.
pub fn ensure_font() -> Result<(), FigureError> {
    static REGISTERED: OnceLock<Result<(), &'static str>> = OnceLock::new();
    (*REGISTERED.get_or_init(register_embedded_font)).map_err(FigureError::Font)
}

/// Registers DejaVu Sans regular and bold under [`FONT_FAMILY`]; on failure
/// names the style that was rejected.
fn register_embedded_font() -> Result<(), &'static str> {
    register_font(FONT_FAMILY, FontStyle::Normal, dejavu::sans::regular())
        .map_err(|_| "regular")?;
    register_font(FONT_FAMILY, FontStyle::Bold, dejavu::sans::bold()).map_err(|_| "bold")
}

/// Opens a white PNG canvas, runs `draw` on it and writes the file.
pub fn render<F>(path: &Path, size: (u32, u32), draw: F) -> Result<(), FigureError>
where
    F: FnOnce(&DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>) -> DrawResult,
{
    ensure_font()?;
    let root = BitMapBackend::new(path, size).into_drawing_area();
    let drawn = root
        .fill(&WHITE)
        .map_err(Into::into)
        .and_then(|()| draw(&root))
        .and_then(|()| root.present().map_err(Into::into));
    drawn.map_err(|source| FigureError::Drawing {
        path: path.to_path_buf(),
        source,
    })
}

/// Draws `panels` stacked top to bottom under a common title and a legend
/// strip built from the first panel (all panels share lines and colours).
pub fn render_stacked(path: &Path, title: &str, panels: &[LinearPanel]) -> Result<(), FigureError> {
    ensure_font()?;
    let legend =
        LegendStrip::layout(legend_entries(panels), WIDTH).map_err(|e| FigureError::Drawing {
            path: path.to_path_buf(),
            source: Box::new(e),
        })?;
    let height = stacked_height(panels.len(), legend.height());
    render(path, (WIDTH, height), |root| {
        let body = root
            .margin(12, 0, 0, 0)
            .titled(title, panel::title_font())?;
        let (strip, plots) = body.split_vertically(legend.height());
        legend.draw(&strip)?;
        for (panel, area) in panels.iter().zip(plots.split_evenly((panels.len(), 1))) {
            panel.draw(&area)?;
        }
        Ok(())
    })
}

/// One entry per line of the first panel, plus "bound" if it has one.
fn legend_entries(panels: &[LinearPanel]) -> Vec<LegendEntry> {
    let Some(first) = panels.first() else {
        return Vec::new();
    };
    let lines = first
        .lines
        .iter()
        .enumerate()
        .map(|(i, s)| LegendEntry::line(s.label.clone(), panel::line_colour(i)));
    let bound = first.bound.map(|_| LegendEntry {
        label: "bound".to_string(),
        colour: BLACK,
        sample: Sample::Dashed,
    });
    lines.chain(bound).collect()
}

/// Figure height for `n` stacked panels under a title and a legend strip,
/// never shorter than a single plot.
pub(crate) fn stacked_height(n: usize, legend_height: u32) -> u32 {
    let n = u32::try_from(n).unwrap_or(u32::MAX / PANEL_HEIGHT);
    let panels = PANEL_HEIGHT.saturating_mul(n);
    (TITLE_HEIGHT + legend_height)
        .saturating_add(panels)
        .max(SINGLE_HEIGHT)
}

/// Builds one panel per vector component picked by `pick`, one line per
/// vessel. Every panel shares the full time span so the panels line up.
fn component_panels(
    records: &[TrajectoryRecord],
    pick: fn(&TrajectoryRecord) -> &Vec<f64>,
    symbol: &str,
    zero_order_hold: bool,
) -> Vec<LinearPanel> {
    let by_vessel = rows_by_vessel(records);
    let n_components = records.iter().map(|r| pick(r).len()).max().unwrap_or(0);
    let x_span = panel::span(records.iter().map(|r| r.time_s));
    (0..n_components)
        .map(|k| {
            let lines = by_vessel
                .iter()
                .map(|(vessel, rows)| Series {
                    label: format!("vessel {vessel}"),
                    points: component_points(rows, pick, k, zero_order_hold),
                })
                .collect();
            LinearPanel {
                y_label: format!("{symbol}{}", k + 1),
                x_label: (k + 1 == n_components).then(|| "time [s]".to_string()),
                x_span,
                lines,
                bound: None,
            }
        })
        .collect()
}

/// Rows of each vessel in tick order; vessels in id order so colours are
/// stable from figure to figure.
fn rows_by_vessel(records: &[TrajectoryRecord]) -> BTreeMap<u16, Vec<&TrajectoryRecord>> {
    let mut by_vessel: BTreeMap<u16, Vec<&TrajectoryRecord>> = BTreeMap::new();
    for rec in records {
        by_vessel.entry(rec.vessel).or_default().push(rec);
    }
    for rows in by_vessel.values_mut() {
        rows.sort_by_key(|r| r.tick);
    }
    by_vessel
}

/// `(time, value[k])` of one vessel, skipping rows that lack component `k`
/// or hold a non-finite value. With `zero_order_hold` each value is extended
/// to the next row's time so the line is a staircase.
fn component_points(
    rows: &[&TrajectoryRecord],
    pick: fn(&TrajectoryRecord) -> &Vec<f64>,
    k: usize,
    zero_order_hold: bool,
) -> Vec<(f64, f64)> {
    let samples: Vec<(f64, f64)> = rows
        .iter()
        .filter_map(|r| pick(r).get(k).map(|&v| (r.time_s, v)))
        .filter(|(t, v)| t.is_finite() && v.is_finite())
        .collect();
    if zero_order_hold {
        staircase(&samples)
    } else {
        samples
    }
}

/// `samples` with each value held until the next sample's time: an input applied over
/// `[tick, tick+1)` drawn as it acted, not as a ramp between samples.
pub(crate) fn staircase(samples: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut steps = Vec::with_capacity(samples.len() * 2);
    for (i, &(t, v)) in samples.iter().enumerate() {
        steps.push((t, v));
        if let Some(&(t_next, _)) = samples.get(i + 1) {
            steps.push((t_next, v));
        }
    }
    steps
}

/// Copy of `series` fit for a log axis: `y` below [`LOG_FLOOR`] raised to
/// it, points that cannot be placed (NaN, `+inf`, non-finite x) removed.
fn clip_for_log(series: &Series) -> Series {
    let points = series
        .points
        .iter()
        .filter(|(x, y)| x.is_finite() && !y.is_nan() && *y != f64::INFINITY)
        .map(|&(x, y)| (x, y.max(LOG_FLOOR)))
        .collect();
    Series {
        label: series.label.clone(),
        points,
    }
}
