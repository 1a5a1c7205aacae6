//! The X-Y figure of Chapter 5 (Figures 5.1, 5.3, 5.5, 5.7): every AUV's path, with its
//! safety circle drawn every second.

use std::collections::BTreeMap;
use std::path::Path;

use plotters::prelude::*;

use figures::FigureError;
use kind::TrajectoryRecord;

pub fn plot_xy(
    path: &Path,
    title: &str,
    rows: &[TrajectoryRecord],
    safety_radius: f64,
) -> Result<(), FigureError> {
    let mut paths: BTreeMap<u16, Vec<(u64, f64, f64)>> = BTreeMap::new();
    for r in rows.iter().filter(|r| r.state.len() >= 2) {
        paths
            .entry(r.vessel)
            .or_default()
            .push((r.tick, r.state[0], r.state[1]));
    }
    if paths.is_empty() {
        return Err(FigureError::NoData("no positions in the records"));
    }
    let points = paths.values().flatten();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(_, x, y) in points {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let pad = 2.0 * safety_radius + 0.2;
    figures::ensure_font()?;
    let root = BitMapBackend::new(path, (1200, 700)).into_drawing_area();
    let draw = || -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (figures::FONT_FAMILY, 22))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d((x0 - pad)..(x1 + pad), (y0 - pad)..(y1 + pad))?;
        chart
            .configure_mesh()
            .x_desc("x [m]")
            .y_desc("y [m]")
            .label_style((figures::FONT_FAMILY, 14))
            .draw()?;
        for (i, (id, points)) in paths.iter().enumerate() {
            let colour = Palette99::pick(i).to_rgba();
            chart
                .draw_series(LineSeries::new(
                    points.iter().map(|p| (p.1, p.2)),
                    colour.stroke_width(2),
                ))?
                .label(format!("vessel {id}"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
            for &(_, x, y) in points.iter().filter(|p| p.0 % 10 == 0) {
                let circle: Vec<(f64, f64)> = (0..=40)
                    .map(|k| {
                        let a = f64::from(k) / 40.0 * std::f64::consts::TAU;
                        (x + safety_radius * a.cos(), y + safety_radius * a.sin())
                    })
                    .collect();
                chart.draw_series(std::iter::once(PathElement::new(circle, colour.mix(0.5))))?;
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font((figures::FONT_FAMILY, 14))
            .draw()?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|source| FigureError::Drawing {
        path: path.to_path_buf(),
        source,
    })
}
