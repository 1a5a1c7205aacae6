//! Drawing of single charts (one stacked panel, or the log-scale plot) and
//! the axis-range and styling rules they share.

use std::error::Error;
use std::ops::Range;

use plotters::chart::MeshStyle;
use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

use super::{Series, FONT_FAMILY};

/// What chart drawing returns: plotters' errors are generic over the
/// backend, so they are boxed here and given a path by the caller.
pub type DrawResult = Result<(), Box<dyn Error + Send + Sync>>;

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
type Chart<'a, 'b, Y, X = RangedCoordf64> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<X, Y>>;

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
    pub fn draw(&self, area: &Area<'_>) -> DrawResult {
        let x = time_range(self.x_span);
        let y = value_range(self.y_span());
        let (x_tol, y_tol) = (zero_tolerance(&x), zero_tolerance(&y));
        let x_label_area = if self.x_label.is_some() { 55 } else { 30 };
        let mut chart = ChartBuilder::on(area)
            .margin_top(10)
            .margin_bottom(5)
            .margin_left(10)
            .margin_right(30)
            .x_label_area_size(x_label_area)
            .y_label_area_size(85)
            .build_cartesian_2d(x.clone(), y)?;
        let mut mesh = chart.configure_mesh();
        style_mesh(
            &mut mesh,
            self.x_label.as_deref().unwrap_or(""),
            &self.y_label,
        );
        let x_format = |v: &f64| format_snapping_zero(*v, x_tol);
        let y_format = |v: &f64| format_snapping_zero(*v, y_tol);
        mesh.x_label_formatter(&x_format)
            .y_label_formatter(&y_format)
            .draw()?;
        draw_lines(&mut chart, &self.lines)?;
        match self.shown_bound() {
            Some(bound) => draw_bounds(&mut chart, x, bound),
            None => Ok(()),
        }
    }

    /// The bound, if it is drawn: one far beyond the data (a thousand times its largest
    /// magnitude) would squash the lines flat, and a huge one overflows the axis arithmetic.
    fn shown_bound(&self) -> Option<f64> {
        let values = self.lines.iter().flat_map(|s| s.points.iter().map(|p| p.1));
        let largest = values
            .filter(|v| v.is_finite())
            .fold(0.0f64, |m, v| m.max(v.abs()));
        self.bound
            .filter(|b| b.is_finite() && (largest == 0.0 || *b <= BOUND_SHOWN_UP_TO * largest))
    }

    /// Span of every plotted value, including the drawn bound lines so they are
    /// always inside the panel.
    fn y_span(&self) -> Option<(f64, f64)> {
        let values = self.lines.iter().flat_map(|s| s.points.iter().map(|p| p.1));
        let bounds = self.shown_bound().into_iter().flat_map(|b| [b, -b]);
        span(values.chain(bounds))
    }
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
    pub fn draw(&self, area: &Area<'_>) -> DrawResult {
        let points = || self.lines.iter().flat_map(|s| s.points.iter());
        let y = decade_range(span(points().map(|p| p.1)));
        let mut builder = ChartBuilder::on(area);
        builder
            .caption(self.title, title_font())
            .margin(20)
            .x_label_area_size(60)
            .y_label_area_size(95);
        if self.log_x {
            let x = decade_range(span(points().map(|p| p.0)));
            let chart = builder.build_cartesian_2d(x.log_scale(), y.log_scale())?;
            return self.finish(chart, &|v| format!("{v}"));
        }
        let x = time_range(span(points().map(|p| p.0)));
        let x_tol = zero_tolerance(&x);
        let chart = builder.build_cartesian_2d(x, y.log_scale())?;
        self.finish(chart, &|v| format_snapping_zero(*v, x_tol))
    }

    /// Mesh (y ticks as powers of 10), lines and legend, whatever the x axis.
    fn finish<'a, 'b: 'a, X>(
        &self,
        mut chart: Chart<'a, 'b, LogCoord<f64>, X>,
        x_format: &dyn Fn(&f64) -> String,
    ) -> DrawResult
    where
        X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        let mut mesh = chart.configure_mesh();
        style_mesh(&mut mesh, self.x_label, self.y_label);
        mesh.x_label_formatter(x_format)
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()?;
        draw_lines(&mut chart, &self.lines)?;
        draw_legend(&mut chart)
    }
}

/// Ticks closer to zero than this are printed as zero: far below the
/// resolution of any tick label on an axis spanning `range`.
fn zero_tolerance(range: &Range<f64>) -> f64 {
    1e-9 * (range.end - range.start).abs()
}

/// plotters' default tick text, except that a tick a rounding error away
/// from zero reads "0.0" rather than "-0.0".
fn format_snapping_zero(v: f64, tolerance: f64) -> String {
    let v = if v.abs() <= tolerance { 0.0 } else { v };
    RangedCoordf64::format(&v)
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
fn time_range(span: Option<(f64, f64)>) -> Range<f64> {
    match span {
        Some((lo, hi)) if hi > lo => lo..hi,
        Some((t, _)) => t - 0.5..t + 0.5,
        None => 0.0..1.0,
    }
}

/// Value axis: 5 % headroom so lines do not run along the frame; a constant
/// signal gets a band around it instead of a zero-height axis.
fn value_range(span: Option<(f64, f64)>) -> Range<f64> {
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
fn style_mesh<X, Y>(
    mesh: &mut MeshStyle<'_, '_, X, Y, BitMapBackend<'_>>,
    x_desc: &str,
    y_desc: &str,
) where
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    mesh.x_desc(x_desc)
        .y_desc(y_desc)
        .axis_desc_style((FONT_FAMILY, 20))
        .label_style((FONT_FAMILY, 16))
        .light_line_style(FINE_GRID)
        .bold_line_style(GRID)
        .x_labels(10)
        .y_labels(6);
}

/// One coloured line per series, with legend entries; colour is chosen by
/// position so a series keeps its colour even if an earlier one is empty.
/// A one-point series gets a dot, since a line through one point is
/// invisible.
fn draw_lines<Y, X>(chart: &mut Chart<'_, '_, Y, X>, lines: &[Series]) -> DrawResult
where
    Y: Ranged<ValueType = f64>,
    X: Ranged<ValueType = f64>,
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

/// Dashed black lines at `+bound` and `-bound`; one legend entry "bound".
fn draw_bounds<Y>(chart: &mut Chart<'_, '_, Y>, x: Range<f64>, bound: f64) -> DrawResult
where
    Y: Ranged<ValueType = f64>,
{
    let style = BLACK.stroke_width(LINE_WIDTH);
    for (level, label) in [(bound, Some("bound")), (-bound, None)] {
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
fn draw_legend<'a, 'b: 'a, Y, X>(chart: &mut Chart<'a, 'b, Y, X>) -> DrawResult
where
    Y: Ranged<ValueType = f64>,
    X: Ranged<ValueType = f64>,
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
