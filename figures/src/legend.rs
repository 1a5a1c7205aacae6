//! A legend strip drawn above stacked panels.
//!
//! plotters' built-in legend sits inside a plot and, for trajectories that
//! start spread out and converge, it covers exactly the interesting part
//! (or the bound lines). A strip of its own never hides data, and one legend
//! serves all panels because a vessel has the same colour in every panel.

use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::FontError;

use super::panel::{DrawResult, LINE_WIDTH};
use super::FONT_FAMILY;

const FONT_SIZE: u32 = 18;
const ROW_HEIGHT: u32 = 28;
/// Length of the line sample in front of each label.
const SAMPLE: i32 = 30;
/// Space between the sample and its label.
const SAMPLE_GAP: i32 = 8;
/// Space between two entries on a row.
const ENTRY_GAP: i32 = 30;
/// Space kept free at each side of the strip.
const SIDE_MARGIN: i32 = 20;
/// Half the height of a band's sample box.
const BAND_HALF_HEIGHT: i32 = 7;

/// One legend item: a sample (a line, dashed or not, or a band) and its text.
#[derive(Debug, Clone)]
pub(crate) struct LegendEntry {
    pub label: String,
    pub colour: RGBColor,
    pub sample: Sample,
}

/// What a legend entry shows in front of its text.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Sample {
    /// A solid line this many pixels wide.
    Line(u32),
    Dashed,
    /// A filled box at this opacity, for a shaded band.
    Band(f64),
    /// No sample: the entry is a caption for the entries after it.
    Caption,
}

impl LegendEntry {
    /// A solid line sample of the usual width.
    pub(crate) fn line(label: impl Into<String>, colour: RGBColor) -> Self {
        Self {
            label: label.into(),
            colour,
            sample: Sample::Line(LINE_WIDTH + 1),
        }
    }
}

/// Entries laid out in centred rows that fit the figure width.
#[derive(Debug)]
pub(crate) struct LegendStrip {
    rows: Vec<Row>,
}

/// One line of the legend.
#[derive(Debug, Default)]
struct Row {
    /// Total width in pixels, for centring.
    width: i32,
    /// `(x offset from the row start, entry)`.
    items: Vec<(i32, LegendEntry)>,
}

impl Row {
    /// Appends `entry` if it fits in `usable` pixels (or the row is empty).
    fn try_push(
        &mut self,
        entry: LegendEntry,
        entry_width: i32,
        usable: i32,
    ) -> Option<LegendEntry> {
        let x = if self.items.is_empty() {
            0
        } else {
            self.width + ENTRY_GAP
        };
        if !self.items.is_empty() && x + entry_width > usable {
            return Some(entry);
        }
        self.items.push((x, entry));
        self.width = x + entry_width;
        None
    }
}

impl LegendStrip {
    /// Lays `entries` out in as many rows as needed for `width` pixels.
    /// Needs the font registered, since label widths are measured with it.
    pub(crate) fn layout(entries: Vec<LegendEntry>, width: u32) -> Result<Self, FontError> {
        let usable = i32::try_from(width).unwrap_or(i32::MAX) - 2 * SIDE_MARGIN;
        let mut rows = vec![Row::default()];
        for entry in entries {
            let entry_width = sample_width(entry.sample) + text_width(&entry.label)?;
            let current = rows.len() - 1;
            if let Some(entry) = rows[current].try_push(entry, entry_width, usable) {
                rows.push(Row {
                    width: entry_width,
                    items: vec![(0, entry)],
                });
            }
        }
        rows.retain(|r| !r.items.is_empty());
        Ok(Self { rows })
    }

    /// Pixel height the strip needs (0 when there is nothing to show).
    pub(crate) fn height(&self) -> u32 {
        let rows = u32::try_from(self.rows.len()).unwrap_or(u32::MAX / ROW_HEIGHT);
        if rows == 0 {
            0
        } else {
            ROW_HEIGHT.saturating_mul(rows) + ROW_HEIGHT / 2
        }
    }

    pub(crate) fn draw<DB>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let (width, _) = area.dim_in_pixel();
        let width = i32::try_from(width).unwrap_or(i32::MAX);
        let mut y = ROW_HEIGHT as i32 / 2;
        for row in &self.rows {
            let left = (width - row.width).max(0) / 2;
            for (x, entry) in &row.items {
                draw_entry(area, entry, left + x, y)?;
            }
            y += ROW_HEIGHT as i32;
        }
        Ok(())
    }
}

fn draw_entry<DB>(area: &DrawingArea<DB, Shift>, entry: &LegendEntry, x: i32, y: i32) -> DrawResult
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let sample = [(x, y), (x + SAMPLE, y)];
    match entry.sample {
        Sample::Line(width) => {
            area.draw(&PathElement::new(sample, entry.colour.stroke_width(width)))?;
        }
        Sample::Dashed => {
            let style = entry.colour.stroke_width(LINE_WIDTH + 1);
            area.draw(&DashedPathElement::new(sample, 7, 5, style))?;
        }
        Sample::Band(opacity) => {
            let corners = [
                (x, y - BAND_HALF_HEIGHT),
                (x + SAMPLE, y + BAND_HALF_HEIGHT),
            ];
            area.draw(&Rectangle::new(corners, entry.colour.mix(opacity).filled()))?;
        }
        Sample::Caption => {}
    }
    let font = label_font().pos(Pos::new(HPos::Left, VPos::Center));
    area.draw(&Text::new(
        entry.label.as_str(),
        (x + sample_width(entry.sample), y),
        font,
    ))?;
    Ok(())
}

/// Room the sample and the gap after it take in front of the text.
fn sample_width(sample: Sample) -> i32 {
    match sample {
        Sample::Caption => 0,
        _ => SAMPLE + SAMPLE_GAP,
    }
}

fn label_font() -> TextStyle<'static> {
    (FONT_FAMILY, FONT_SIZE).into_font().color(&BLACK)
}

fn text_width(label: &str) -> Result<i32, FontError> {
    let (w, _) = (FONT_FAMILY, FONT_SIZE).into_font().box_size(label)?;
    Ok(i32::try_from(w).unwrap_or(i32::MAX / 4))
}
