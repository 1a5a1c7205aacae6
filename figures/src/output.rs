//! Where a figure goes: a PNG (plotters' bitmap backend) or an SVG (its SVG backend), from one
//! drawing routine.
//!
//! Both lay text out with the embedded DejaVu Sans (legend widths are measured with it). A PNG
//! has the glyphs rasterised in it, so it looks the same everywhere; an SVG keeps its text as
//! `<text font-family="sans-serif">` elements, searchable and editable, drawn by the viewer in
//! its own sans-serif font.

use std::fmt;
use std::path::Path;
use std::str::FromStr;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::panel::DrawResult;
use crate::{ensure_font, FigureError};

/// The file format of a figure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Format {
    Png,
    Svg,
}

impl Format {
    /// Every format, in the order they are listed to a user.
    pub const ALL: [Format; 2] = [Format::Png, Format::Svg];

    /// The file name extension, which is also the name `FromStr` reads.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Png => "png",
            Format::Svg => "svg",
        }
    }
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.extension())
    }
}

/// A name that is not a format; says which ones there are.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown figure format `{0}` (known: png, svg)")]
pub struct UnknownFormat(pub String);

impl FromStr for Format {
    type Err = UnknownFormat;

    fn from_str(name: &str) -> Result<Self, Self::Err> {
        Format::ALL
            .into_iter()
            .find(|f| f.extension().eq_ignore_ascii_case(name))
            .ok_or_else(|| UnknownFormat(name.to_string()))
    }
}

/// A figure that can be drawn on any plotters backend.
pub(crate) trait Drawable {
    /// Width and height in pixels (SVG user units).
    fn size(&self) -> (u32, u32);

    /// Draws the whole figure on `root`, already filled white.
    fn draw_on<DB>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static;
}

/// Writes `figure` to `path` in `format`.
pub(crate) fn render_as(
    path: &Path,
    format: Format,
    figure: &impl Drawable,
) -> Result<(), FigureError> {
    ensure_font()?;
    let drawn = match format {
        Format::Png => draw_and_present(BitMapBackend::new(path, figure.size()), figure),
        Format::Svg => draw_and_present(SVGBackend::new(path, figure.size()), figure),
    };
    drawn.map_err(|source| FigureError::Drawing {
        path: path.to_path_buf(),
        source,
    })
}

fn draw_and_present<DB>(backend: DB, figure: &impl Drawable) -> DrawResult
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let root = backend.into_drawing_area();
    root.fill(&WHITE)?;
    figure.draw_on(&root)?;
    root.present()?;
    Ok(())
}
