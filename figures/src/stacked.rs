//! Stacked named series on one time axis (`mu(t)` over `psi(t)`), and a raster of each agent's
//! event instants (when a self-triggered agent computed).

use std::collections::BTreeMap;
use std::path::Path;

use plotters::prelude::*;

use crate::panel::{self, LinearPanel, X_LABELS};
use crate::ticks::LinearLabels;
use crate::{render, render_stacked, FigureError, Series, FONT_FAMILY, WIDTH};

/// Height of one agent's row in the raster.
const ROW_HEIGHT: u32 = 60;
/// Room for the title and the axes around the rows.
const RASTER_MARGIN: u32 = 170;

/// Stacked panels on a shared time axis, one per `(y label, series)`; every panel must list its
/// series in the same order (the legend is the first panel's), e.g. one run per series.
pub fn plot_stacked_series(
    path: &Path,
    title: &str,
    panels: &[(&str, Vec<Series>)],
) -> Result<(), FigureError> {
    let x_span = panel::span(
        panels
            .iter()
            .flat_map(|(_, lines)| lines.iter().flat_map(|s| s.points.iter().map(|p| p.0))),
    );
    let stacked: Vec<LinearPanel> = panels
        .iter()
        .enumerate()
        .map(|(k, (label, lines))| LinearPanel {
            y_label: (*label).to_string(),
            x_label: (k + 1 == panels.len()).then(|| "time [s]".to_string()),
            x_span,
            lines: lines.clone(),
            bound: None,
        })
        .collect();
    if stacked
        .iter()
        .all(|p| p.lines.iter().all(|s| s.points.is_empty()))
    {
        return Err(FigureError::NoData("every series is empty"));
    }
    render_stacked(path, title, &stacked)
}

/// One row per agent (ids ascending, bottom to top), a mark at every tick the agent triggered
/// (measured, computed and, if distributed, broadcast), x = time in s over `[0, end_s]`.
pub fn plot_triggers(
    path: &Path,
    title: &str,
    triggers: &BTreeMap<u16, Vec<u64>>,
    period_s: f64,
    end_s: f64,
) -> Result<(), FigureError> {
    if triggers.values().all(Vec::is_empty) {
        return Err(FigureError::NoData("no agent triggered"));
    }
    let rows = u32::try_from(triggers.len()).unwrap_or(u32::MAX / ROW_HEIGHT);
    let height = RASTER_MARGIN.saturating_add(ROW_HEIGHT.saturating_mul(rows));
    let end = if end_s > 0.0 { end_s } else { 1.0 };
    let ids: Vec<u16> = triggers.keys().copied().collect();
    render(path, (WIDTH, height), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, panel::title_font())
            .margin(20)
            .x_label_area_size(55)
            .y_label_area_size(95)
            .build_cartesian_2d(0.0..end, 0.5..(ids.len() as f64 + 0.5))?;
        let label = |y: &f64| {
            let row = y.round();
            let index = row as usize;
            if (y - row).abs() < 1e-6 && row >= 1.0 {
                ids.get(index - 1)
                    .map_or(String::new(), |id| format!("agent {id}"))
            } else {
                String::new()
            }
        };
        let time_labels = LinearLabels::new(&(0.0..end), X_LABELS);
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .axis_desc_style((FONT_FAMILY, 20))
            .label_style((FONT_FAMILY, 16))
            .y_labels(ids.len() * 2 + 1)
            .y_label_formatter(&label)
            .x_labels(X_LABELS)
            .x_label_formatter(&|t| time_labels.format(*t))
            .disable_y_mesh()
            .light_line_style(RGBColor(244, 244, 244))
            .draw()?;
        for (row, ticks) in triggers.values().enumerate() {
            let y = row as f64 + 1.0;
            let style = panel::line_colour(row).stroke_width(3);
            chart.draw_series(ticks.iter().map(|&tick| {
                let t = tick as f64 * period_s;
                PathElement::new([(t, y - 0.3), (t, y + 0.3)], style)
            }))?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_png(path: &Path) {
        let bytes = std::fs::read(path).expect("figure written");
        assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "not a PNG");
        assert!(bytes.len() > 5_000, "{} bytes only", bytes.len());
    }

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir =
            std::env::temp_dir().join(format!("figures-stacked-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        dir
    }

    #[test]
    fn trigger_raster_renders_and_refuses_nothing_to_draw() {
        let dir = scratch("triggers");
        let triggers = BTreeMap::from([
            (1, vec![0, 1, 3, 7, 11]),
            (2, vec![0, 4, 8]),
            (5, vec![0, 2, 4, 6]),
        ]);
        let path = dir.join("triggers.png");
        plot_triggers(&path, "triggers", &triggers, 0.3, 15.0).expect("drawn");
        assert_png(&path);
        let none = BTreeMap::from([(1, vec![])]);
        assert!(matches!(
            plot_triggers(&path, "t", &none, 0.3, 15.0),
            Err(FigureError::NoData(_))
        ));
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn stacked_series_render() {
        let dir = scratch("stacked");
        let line = |label: &str, scale: f64| Series {
            label: label.to_string(),
            points: (0..50)
                .map(|k| (k as f64 * 0.3, scale * (-0.1 * k as f64).exp()))
                .collect(),
        };
        let path = dir.join("mu_psi.png");
        plot_stacked_series(
            &path,
            "mu and psi",
            &[
                ("mu", vec![line("a", 1.0), line("b", 2.0)]),
                ("psi", vec![line("a", 0.5), line("b", 3.0)]),
            ],
        )
        .expect("drawn");
        assert_png(&path);
        let _ = std::fs::remove_dir_all(dir);
    }
}
