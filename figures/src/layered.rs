//! Stacked panels drawn in layers (shaded bands for a fleet's spread, lines of any colour and
//! width, dashed bounds) under a title and a legend strip, on any backend: the figures of
//! [`crate::run_figures`].

use std::ops::Range;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontError;

use crate::legend::{LegendEntry, LegendStrip};
use crate::output::Drawable;
use crate::panel::{self, DrawResult, LinearChart};
use crate::{stacked_height, WIDTH};

/// One thing drawn in a panel, in the order the panel lists them (later ones on top).
#[derive(Debug, Clone)]
pub(crate) enum Layer {
    /// The area between two curves: `(x, lower, upper)` in x order.
    Band {
        colour: RGBColor,
        opacity: f64,
        edges: Vec<(f64, f64, f64)>,
    },
    /// A line through `points` in their order (a lone point is drawn as a dot).
    Line {
        colour: RGBColor,
        width: u32,
        points: Vec<(f64, f64)>,
    },
}

impl Layer {
    /// Every y value the layer reaches, for the panel's value axis.
    fn values(&self) -> Box<dyn Iterator<Item = f64> + '_> {
        match self {
            Layer::Band { edges, .. } => Box::new(edges.iter().flat_map(|e| [e.1, e.2])),
            Layer::Line { points, .. } => Box::new(points.iter().map(|p| p.1)),
        }
    }

    fn draw<DB>(&self, chart: &mut LinearChart<'_, DB>) -> DrawResult
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        match self {
            Layer::Band {
                colour,
                opacity,
                edges,
            } => {
                let outline = band_outline(edges);
                if outline.len() >= 3 {
                    let style = colour.mix(*opacity).filled();
                    chart.draw_series([Polygon::new(outline, style)])?;
                }
            }
            Layer::Line {
                colour,
                width,
                points,
            } => {
                let style = colour.stroke_width(*width);
                if let [point] = points.as_slice() {
                    chart.draw_series([Circle::new(*point, 4, style.filled())])?;
                }
                chart.draw_series(LineSeries::new(points.iter().copied(), style))?;
            }
        }
        Ok(())
    }
}

/// The band's upper edge left to right, then its lower edge back: a closed polygon.
fn band_outline(edges: &[(f64, f64, f64)]) -> Vec<(f64, f64)> {
    let finite: Vec<_> = edges
        .iter()
        .filter(|(x, lo, hi)| x.is_finite() && lo.is_finite() && hi.is_finite())
        .collect();
    let upper = finite.iter().map(|&&(x, _, hi)| (x, hi));
    let lower = finite.iter().rev().map(|&&(x, lo, _)| (x, lo));
    upper.chain(lower).collect()
}

/// A symmetric bound drawn dashed at `+level` and `-level`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Bound {
    pub level: f64,
    pub colour: RGBColor,
}

/// One stacked panel of a [`StackedFigure`].
#[derive(Debug, Clone)]
pub(crate) struct LayeredPanel {
    pub y_label: String,
    /// Only the bottom panel names the time axis, to save vertical space.
    pub x_label: Option<String>,
    /// Time span shared by all panels of a figure so they line up.
    pub x_span: Option<(f64, f64)>,
    pub layers: Vec<Layer>,
    pub bounds: Vec<Bound>,
}

impl LayeredPanel {
    fn values(&self) -> impl Iterator<Item = f64> + '_ {
        self.layers.iter().flat_map(Layer::values)
    }

    /// The bounds that are drawn: none far beyond the data ([`panel::bound_is_shown`]).
    pub(crate) fn shown_bounds(&self) -> impl Iterator<Item = &Bound> + '_ {
        self.bounds
            .iter()
            .filter(|b| panel::bound_is_shown(b.level, self.values()))
    }

    /// Span of every value, the drawn bounds included so that they are inside the panel.
    fn y_range(&self) -> Range<f64> {
        let bounds = self.shown_bounds().flat_map(|b| [b.level, -b.level]);
        panel::value_range(panel::span(self.values().chain(bounds)))
    }

    fn draw<DB>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let x = panel::time_range(self.x_span);
        let y = self.y_range();
        let mut chart = panel::linear_chart(area, self.x_label.is_some(), (&x, &y))?;
        let x_desc = self.x_label.as_deref().unwrap_or("");
        panel::draw_linear_mesh(&mut chart, (x_desc, &self.y_label), (&x, &y))?;
        for layer in &self.layers {
            layer.draw(&mut chart)?;
        }
        for bound in self.shown_bounds() {
            panel::draw_bounds(&mut chart, x.clone(), bound.level, bound.colour, None)?;
        }
        Ok(())
    }
}

/// Panels stacked top to bottom under a title and one legend strip for all of them.
#[derive(Debug)]
pub(crate) struct StackedFigure {
    title: String,
    legend: LegendStrip,
    panels: Vec<LayeredPanel>,
}

impl StackedFigure {
    /// Lays the legend out (which measures its text with the embedded font, so the font must
    /// be registered: [`crate::ensure_font`]).
    pub(crate) fn new(
        title: String,
        legend: Vec<LegendEntry>,
        panels: Vec<LayeredPanel>,
    ) -> Result<Self, FontError> {
        Ok(Self {
            title,
            legend: LegendStrip::layout(legend, WIDTH)?,
            panels,
        })
    }
}

impl Drawable for StackedFigure {
    fn size(&self) -> (u32, u32) {
        (
            WIDTH,
            stacked_height(self.panels.len(), self.legend.height()),
        )
    }

    fn draw_on<DB>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let body = root
            .margin(12, 0, 0, 0)
            .titled(&self.title, panel::title_font())?;
        let (strip, plots) = body.split_vertically(self.legend.height());
        self.legend.draw(&strip)?;
        let areas = plots.split_evenly((self.panels.len().max(1), 1));
        for (panel, area) in self.panels.iter().zip(areas) {
            panel.draw(&area)?;
        }
        Ok(())
    }
}
