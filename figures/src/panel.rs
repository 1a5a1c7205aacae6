//! Drawing of single charts (one stacked panel, or the log-scale plot) and
//! the axis-range and styling rules they share.

use std::error::Error;
use std::ops::Range;

use plotters::chart::MeshStyle;
use plotters::coord::combinators::BindKeyPoints;
use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

use super::{Series, FONT_FAMILY};
use crate::ticks::{self, LinearLabels};

/// What chart drawing returns: plotters' errors are generic over the
/// backend, so they are boxed here and given a path by the caller.
pub type DrawResult = Result<(), Box<dyn Error + Send + Sync>>;

type Chart<'a, DB, X, Y> = ChartContext<'a, DB, Cartesian2d<X, Y>>;

/// Ticks plotters is asked for on every linear x and y axis (see [`style_mesh`]).
pub(crate) const X_LABELS: usize = 10;
pub(crate) const Y_LABELS: usize = 6;

/// Tableau-10: distinct, colour-blind-tolerant, prints well in greyscale.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];
/// Major grid lines: visible but well behind the data.
const GRID: RGBColor = RGBColor(215, 215, 215);
/// Minor grid lines: barely there, so the plot does not look hatched.
const FINE_GRID: RGBColor = RGBColor(244, 244, 244);
pub const LINE_WIDTH: u32 = 2;
/// Legend sample length in pixels.
const LEGEND_SAMPLE: i32 = 24;

/// A bound is drawn when it is at most this many times the data's largest magnitude.
const BOUND_SHOWN_UP_TO: f64 = 1e3;

/// One stacked panel of a states or inputs figure.
#[derive(Debug)]
pub struct LinearPanel {
    pub y_label: String,
    /// Only the bottom panel names the time axis, to save vertical space.
    pub x_label: Option<String>,
    /// Time span shared by all panels of a figure so they line up.
    pub x_span: Option<(f64, f64)>,
    pub lines: Vec<Series>,
    /// Symmetric bound drawn dashed at `+b` and `-b`.
    pub bound: Option<f64>,
}

impl LinearPanel {
    /// Draws the panel on `area`, a bitmap's or an SVG's.
    pub fn draw<DB>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let x = time_range(self.x_span);
        let y = value_range(self.y_span());
        let mut chart = linear_chart(area, self.x_label.is_some(), (&x, &y))?;
        draw_linear_mesh(
            &mut chart,
            (self.x_label.as_deref().unwrap_or(""), &self.y_label),
            (&x, &y),
        )?;
        draw_lines(&mut chart, &self.lines)?;
        match self.shown_bound() {
            Some(bound) => draw_bounds(&mut chart, x, bound, BLACK, Some("bound")),
            None => Ok(()),
        }
    }

    /// The bound, if it is drawn ([`bound_is_shown`]).
    fn shown_bound(&self) -> Option<f64> {
        let values = self.lines.iter().flat_map(|s| s.points.iter().map(|p| p.1));
        self.bound.filter(|&b| bound_is_shown(b, values))
    }

    /// Span of every plotted value, including the drawn bound lines so they are
    /// always inside the panel.
    fn y_span(&self) -> Option<(f64, f64)> {
        let values = self.lines.iter().flat_map(|s| s.points.iter().map(|p| p.1));
        let bounds = self.shown_bound().into_iter().flat_map(|b| [b, -b]);
        span(values.chain(bounds))
    }
}

/// A bound is drawn unless it is one far beyond the data (a thousand times its largest
/// magnitude, which would squash the lines flat; a huge one overflows the axis arithmetic).
pub(crate) fn bound_is_shown(bound: f64, values: impl Iterator<Item = f64>) -> bool {
    let largest = values
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    bound.is_finite() && (largest == 0.0 || bound <= BOUND_SHOWN_UP_TO * largest)
}

/// A chart of one stacked panel over `x` and `y`; `with_x_label` leaves room for the time
/// axis's description.
pub(crate) fn linear_chart<'a, DB>(
    area: &'a DrawingArea<DB, Shift>,
    with_x_label: bool,
    (x, y): (&Range<f64>, &Range<f64>),
) -> Result<LinearChart<'a, DB>, Box<dyn Error + Send + Sync>>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let x_label_area = if with_x_label { 55 } else { 30 };
    let chart = ChartBuilder::on(area)
        .margin_top(10)
        .margin_bottom(5)
        .margin_left(10)
        .margin_right(30)
        .x_label_area_size(x_label_area)
        .y_label_area_size(85)
        .build_cartesian_2d(x.clone(), y.clone())?;
    Ok(chart)
}

/// The chart of a stacked panel: linear time and value axes.
pub(crate) type LinearChart<'a, DB> = Chart<'a, DB, RangedCoordf64, RangedCoordf64>;

/// Grid, axis descriptions `(x, y)` and tick labels of a linear chart over `(x, y)`.
pub(crate) fn draw_linear_mesh<DB>(
    chart: &mut LinearChart<'_, DB>,
    (x_desc, y_desc): (&str, &str),
    (x, y): (&Range<f64>, &Range<f64>),
) -> DrawResult
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let (x_labels, y_labels) = (
        LinearLabels::new(x, X_LABELS),
        LinearLabels::new(y, Y_LABELS),
    );
    let mut mesh = chart.configure_mesh();
    style_mesh(&mut mesh, x_desc, y_desc);
    mesh.x_label_formatter(&|v| x_labels.format(*v))
        .y_label_formatter(&|v| y_labels.format(*v))
        .draw()?;
    Ok(())
}

/// The single log-scale plot of [`super::plot_series_log`] and
/// [`super::plot_series_log_log`].
#[derive(Debug)]
pub struct LogChart<'t> {
    pub title: &'t str,
    pub x_label: &'t str,
    pub y_label: &'t str,
    /// Already clipped to positive values (and to positive x for a log x axis).
    pub lines: Vec<Series>,
    /// The x axis on a log scale too, whole decades.
    pub log_x: bool,
}

impl LogChart<'_> {
    /// Draws the chart on `area`, a bitmap's or an SVG's. A log axis has a tick at every
    /// decade, labelled as a power of ten ("10⁻³"); a linear one as [`LinearLabels`] says.
    pub fn draw<DB>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let points = || self.lines.iter().flat_map(|s| s.points.iter());
        let y = decade_range(span(points().map(|p| p.1)));
        let y_axis = y
            .clone()
            .log_scale()
            .with_key_points(ticks::decades(&y))
            .with_light_points(ticks::minor_points(&y));
        let mut builder = ChartBuilder::on(area);
        builder
            .caption(self.title, title_font())
            .margin(20)
            .x_label_area_size(60)
            .y_label_area_size(95);
        if self.log_x {
            let x = decade_range(span(points().map(|p| p.0)));
            let x_axis = x
                .clone()
                .log_scale()
                .with_key_points(ticks::decades(&x))
                .with_light_points(ticks::minor_points(&x));
            let chart = builder.build_cartesian_2d(x_axis, y_axis)?;
            return self.finish(chart, &|v| ticks::power_of_ten(*v));
        }
        let x = time_range(span(points().map(|p| p.0)));
        let x_labels = LinearLabels::new(&x, X_LABELS);
        let chart = builder.build_cartesian_2d(x, y_axis)?;
        self.finish(chart, &|v| x_labels.format(*v))
    }

    /// Mesh (y ticks as powers of 10), lines and legend, whatever the x axis.
    fn finish<'a, DB, X, Y>(
        &self,
        mut chart: Chart<'a, DB, X, Y>,
        x_format: &dyn Fn(&f64) -> String,
    ) -> DrawResult
    where
        DB: DrawingBackend + 'a,
        DB::ErrorType: 'static,
        X: Ranged<ValueType = f64> + ValueFormatter<f64>,
        Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        let mut mesh = chart.configure_mesh();
        style_mesh(&mut mesh, self.x_label, self.y_label);
        mesh.x_label_formatter(x_format)
            .y_label_formatter(&|v| ticks::power_of_ten(*v))
            .draw()?;
        draw_lines(&mut chart, &self.lines)?;
        draw_legend(&mut chart)
    }
}

/// Colour of the `i`-th line, the same in every panel and in the legend.
pub fn line_colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Smallest and largest finite value, or `None` if there is none.
pub fn span(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// Time axis: tight to the data, widened only when it would be empty.
pub(crate) fn time_range(span: Option<(f64, f64)>) -> Range<f64> {
    match span {
        Some((lo, hi)) if hi > lo => lo..hi,
        Some((t, _)) => t - 0.5..t + 0.5,
        None => 0.0..1.0,
    }
}

/// Value axis: 5 % headroom so lines do not run along the frame; a constant
/// signal gets a band around it instead of a zero-height axis.
pub(crate) fn value_range(span: Option<(f64, f64)>) -> Range<f64> {
    match span {
        Some((lo, hi)) if hi > lo => {
            let pad = 0.05 * (hi - lo);
            lo - pad..hi + pad
        }
        Some((v, _)) => {
            let pad = if v == 0.0 { 1.0 } else { 0.1 * v.abs() };
            v - pad..v + pad
        }
        None => -1.0..1.0,
    }
}

/// Log axis snapped out to whole decades so the tick labels are powers of 10.
fn decade_range(span: Option<(f64, f64)>) -> Range<f64> {
    let Some((lo, hi)) = span else {
        return 0.1..1.0;
    };
    let lo_exp = lo.log10().floor();
    let hi_exp = hi.log10().ceil().max(lo_exp + 1.0);
    10f64.powf(lo_exp)..10f64.powf(hi_exp)
}

/// Axis descriptions, tick labels and a light grid, common to all charts.
fn style_mesh<DB, X, Y>(mesh: &mut MeshStyle<'_, '_, X, Y, DB>, x_desc: &str, y_desc: &str)
where
    DB: DrawingBackend,
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    mesh.x_desc(x_desc)
        .y_desc(y_desc)
        .axis_desc_style((FONT_FAMILY, 20))
        .label_style((FONT_FAMILY, 16))
        .light_line_style(FINE_GRID)
        .bold_line_style(GRID)
        .x_labels(X_LABELS)
        .y_labels(Y_LABELS);
}

/// One coloured line per series, with legend entries; colour is chosen by
/// position so a series keeps its colour even if an earlier one is empty.
/// A one-point series gets a dot, since a line through one point is
/// invisible.
fn draw_lines<DB, X, Y>(chart: &mut Chart<'_, DB, X, Y>, lines: &[Series]) -> DrawResult
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    for (i, line) in lines.iter().enumerate() {
        if line.points.is_empty() {
            continue;
        }
        let style = line_colour(i).stroke_width(LINE_WIDTH);
        if let [point] = line.points.as_slice() {
            chart.draw_series([Circle::new(*point, 4, style.filled())])?;
        }
        chart
            .draw_series(LineSeries::new(line.points.iter().copied(), style))?
            .label(line.label.as_str())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + LEGEND_SAMPLE, y)], style));
    }
    Ok(())
}

/// Dashed lines in `colour` at `+bound` and `-bound`; with a `label`, one legend entry (for
/// plotters' own legend; the stacked figures have a strip of their own).
pub(crate) fn draw_bounds<DB>(
    chart: &mut LinearChart<'_, DB>,
    x: Range<f64>,
    bound: f64,
    colour: RGBColor,
    label: Option<&str>,
) -> DrawResult
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let style = colour.stroke_width(LINE_WIDTH);
    for (level, label) in [(bound, label), (-bound, None)] {
        let line = [(x.start, level), (x.end, level)];
        let drawn = chart.draw_series(DashedLineSeries::new(line, 10, 6, style))?;
        if let Some(label) = label {
            drawn.label(label).legend(move |(x, y)| {
                DashedPathElement::new([(x, y), (x + LEGEND_SAMPLE, y)], 6, 4, style)
            });
        }
    }
    Ok(())
}

/// Legend box in the upper-right corner, translucent so lines stay visible.
fn draw_legend<'a, DB, X, Y>(chart: &mut Chart<'a, DB, X, Y>) -> DrawResult
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.5))
        .label_font((FONT_FAMILY, 16))
        .legend_area_size(LEGEND_SAMPLE + 6)
        .draw()?;
    Ok(())
}

/// Bold title text.
pub fn title_font() -> TextStyle<'static> {
    (FONT_FAMILY, 30).into_font().style(FontStyle::Bold).into()
}
