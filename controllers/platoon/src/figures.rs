//! Figures of a Chapter 6 run in the layout of thesis Figures 6.2-6.4: actual and nominal
//! positions with the tube shaded, nominal errors and tube errors, applied inputs with the bound.

use std::path::Path;

use plotters::element::DashedPathElement;
use plotters::prelude::*;

use ::figures::panel::{line_colour, title_font, DrawResult};
use ::figures::{render, FigureError, WIDTH};
use kind::RunView;

/// One vessel's per-tick series (all the same length, in tick order).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VesselSeries {
    pub label: String,
    pub time_s: Vec<f64>,
    pub position: Vec<f64>,
    pub nominal_position: Vec<f64>,
    /// Half-width of the shaded tube around the nominal position (`e^x_max`, 0: none).
    pub tube_half_width: f64,
    pub nominal_error_x: Vec<f64>,
    pub nominal_error_v: Vec<f64>,
    pub tube_error_x: Vec<f64>,
    pub tube_error_v: Vec<f64>,
    /// Applied input averaged over each tick.
    pub input: Vec<f64>,
}

type Pick = fn(&VesselSeries) -> &Vec<f64>;

/// Figures 6.2-6.4 of the run (positions with the tube, errors, inputs) into `dir/figures`.
/// Figures are a convenience: a failure to draw one is logged, never fatal to the results.
pub fn draw(dir: &Path, run: &RunView<'_>, series: &[VesselSeries]) {
    let figures_dir = dir.join("figures");
    let name = run.name;
    let results = [
        plot_positions(
            &figures_dir.join("fig6_2_positions.png"),
            &format!("{name}: actual (solid) and nominal (dashed) positions, tube shaded"),
            series,
        ),
        plot_errors(
            &figures_dir.join("fig6_3_errors.png"),
            &format!("{name}: nominal errors z_bar and tube errors e"),
            series,
        ),
        plot_inputs(
            &figures_dir.join("fig6_4_inputs.png"),
            &format!("{name}: applied inputs (tick averages), bound dashed"),
            series,
            run.fleet.input_bound_inf,
        ),
    ];
    for error in results.into_iter().filter_map(Result::err) {
        tracing::warn!(%error, "figure not drawn");
    }
}

/// Figure 6.2: positions (solid: actual, dashed: nominal, band: tube).
pub fn plot_positions(
    path: &Path,
    title: &str,
    vessels: &[VesselSeries],
) -> Result<(), FigureError> {
    check(vessels)?;
    render(path, (WIDTH, 700), |root| {
        let area = root.margin(10, 10, 10, 10).titled(title, title_font())?;
        draw_panel(
            &area,
            vessels,
            "position x [m]",
            true,
            &[(|v| &v.position, false), (|v| &v.nominal_position, true)],
            None,
        )
    })
}

/// Figure 6.3: nominal errors `z_bar` and tube errors `e = z - z_bar`.
pub fn plot_errors(path: &Path, title: &str, vessels: &[VesselSeries]) -> Result<(), FigureError> {
    check(vessels)?;
    let panels: [(&str, Pick); 4] = [
        ("nominal error x_bar^e [m]", |v| &v.nominal_error_x),
        ("nominal error mu_bar^e [m/s]", |v| &v.nominal_error_v),
        ("tube error e_x [m]", |v| &v.tube_error_x),
        ("tube error e_mu [m/s]", |v| &v.tube_error_v),
    ];
    render(path, (WIDTH, 1000), |root| {
        let area = root.margin(10, 10, 10, 10).titled(title, title_font())?;
        for ((label, pick), part) in panels.iter().zip(area.split_evenly((4, 1))) {
            draw_panel(&part, vessels, label, false, &[(*pick, false)], None)?;
        }
        Ok(())
    })
}

/// Figure 6.4: applied inputs (tick averages) with the actuator bound dashed.
pub fn plot_inputs(
    path: &Path,
    title: &str,
    vessels: &[VesselSeries],
    bound: f64,
) -> Result<(), FigureError> {
    check(vessels)?;
    render(path, (WIDTH, 700), |root| {
        let area = root.margin(10, 10, 10, 10).titled(title, title_font())?;
        draw_panel(
            &area,
            vessels,
            "input u [N]",
            false,
            &[(|v| &v.input, false)],
            Some(bound),
        )
    })
}

fn check(vessels: &[VesselSeries]) -> Result<(), FigureError> {
    if vessels.iter().all(|v| v.time_s.is_empty()) {
        return Err(FigureError::NoData("no platoon series"));
    }
    Ok(())
}

fn span(
    vessels: &[VesselSeries],
    picks: &[(Pick, bool)],
    tube: bool,
    bound: Option<f64>,
) -> (f64, f64, f64, f64) {
    let (mut t0, mut t1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for v in vessels {
        for &t in &v.time_s {
            t0 = t0.min(t);
            t1 = t1.max(t);
        }
        for (pick, _) in picks {
            for &y in pick(v).iter().filter(|y| y.is_finite()) {
                let pad = if tube { v.tube_half_width } else { 0.0 };
                y0 = y0.min(y - pad);
                y1 = y1.max(y + pad);
            }
        }
    }
    if let Some(b) = bound {
        y0 = y0.min(-b);
        y1 = y1.max(b);
    }
    let pad = ((y1 - y0) * 0.05).max(1e-6);
    (t0, t1.max(t0 + 1e-6), y0 - pad, y1 + pad)
}

fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    vessels: &[VesselSeries],
    y_label: &str,
    tube: bool,
    picks: &[(Pick, bool)],
    bound: Option<f64>,
) -> DrawResult {
    let (t0, t1, y0, y1) = span(vessels, picks, tube, bound);
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(t0..t1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("time [s]")
        .y_desc(y_label)
        .label_style(("sans-serif", 14))
        .draw()?;
    for (i, v) in vessels.iter().enumerate() {
        let colour = line_colour(i);
        if tube && v.tube_half_width > 0.0 {
            let upper = v
                .time_s
                .iter()
                .zip(&v.nominal_position)
                .map(|(&t, &x)| (t, x + v.tube_half_width));
            let lower = v
                .time_s
                .iter()
                .zip(&v.nominal_position)
                .rev()
                .map(|(&t, &x)| (t, x - v.tube_half_width));
            let band: Vec<(f64, f64)> = upper.chain(lower).collect();
            chart.draw_series(std::iter::once(Polygon::new(
                band,
                colour.mix(0.25).filled(),
            )))?;
        }
        for (k, (pick, dashed)) in picks.iter().enumerate() {
            let points: Vec<(f64, f64)> = v
                .time_s
                .iter()
                .copied()
                .zip(pick(v).iter().copied())
                .collect();
            let style = colour.stroke_width(2);
            if *dashed {
                chart.draw_series(std::iter::once(DashedPathElement::new(points, 6, 4, style)))?;
            } else {
                let series = chart.draw_series(LineSeries::new(points, style))?;
                if k == 0 {
                    series.label(v.label.clone()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                    });
                }
            }
        }
    }
    if let Some(b) = bound {
        for level in [b, -b] {
            chart.draw_series(std::iter::once(DashedPathElement::new(
                vec![(t0, level), (t1, level)],
                8,
                5,
                BLACK.stroke_width(1),
            )))?;
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    Ok(())
}
