//! Which parameters moved: every free parameter's deviation from nominal with its ±σ bar,
//! lengths and angles in their own panels.

use super::style::{PlotResult, colour, sig};
use crate::report::deviation::Deviation;
use plotters::prelude::*;

/// The panels: the arm's lengths and angles, then the cell's, each where there are any.
const PANELS: [(bool, &str, &str); 4] = [
    (false, "mm", "the arm, lengths (mm)"),
    (false, "deg", "the arm, angles (deg)"),
    (
        true,
        "mm",
        "the cell: anchor, zero offsets, tracker setups (mm)",
    ),
    (true, "deg", "the cell: tracker setups (deg)"),
];

/// `parameters.svg`: one panel per kind and unit (the arm's, the cell's; mm, deg), a bar
/// per free parameter from zero to its deviation and, where the fit has a covariance, a
/// ±σ error bar.
pub(super) fn parameters(svg: &mut String, method: &str, moved: &[Deviation]) -> PlotResult {
    let panels: Vec<(bool, &str, &str)> = PANELS
        .into_iter()
        .filter(|(cell, unit, _)| moved.iter().any(|d| d.cell == *cell && d.unit == *unit))
        .collect();
    let root = SVGBackend::with_string(svg, (1200, 60 + 380 * panels.len().max(1) as u32))
        .into_drawing_area();
    root.fill(&WHITE)?;
    let title = format!("Deviation from nominal of the free parameters ({method}), ±σ");
    let root = root.titled(&title, ("sans-serif", 22))?;
    for (area, (cell, unit, caption)) in root
        .split_evenly((panels.len().max(1), 1))
        .iter()
        .zip(panels)
    {
        let these: Vec<&Deviation> = moved
            .iter()
            .filter(|d| d.cell == cell && d.unit == unit)
            .collect();
        panel(area, caption, unit, &these)?;
    }
    root.present()?;
    Ok(())
}

/// One panel: a bar per parameter of `these` from zero to its deviation (in `unit`), and
/// its ±σ where known.
fn panel(
    area: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    caption: &str,
    unit: &str,
    these: &[&Deviation],
) -> PlotResult {
    let reach = these
        .iter()
        .map(|d| d.value.abs() + d.sigma.unwrap_or(0.0))
        .fold(0.0f64, f64::max)
        .max(1e-9)
        * 1.15;
    let n = these.len();
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(70)
        .y_label_area_size(64)
        .build_cartesian_2d((0..n.max(1) - 1).into_segmented(), -reach..reach)?;
    let names: Vec<String> = these.iter().map(|d| d.name.clone()).collect();
    chart
        .configure_mesh()
        .x_labels(n.min(60))
        .x_label_style(
            ("sans-serif", 12)
                .into_font()
                .transform(FontTransform::Rotate90),
        )
        .x_label_formatter(&|v| match v {
            SegmentValue::CenterOf(k) => names.get(*k).cloned().unwrap_or_default(),
            _ => String::new(),
        })
        .y_desc(format!("calibrated − nominal ({unit})"))
        .y_label_formatter(&|v| sig(*v))
        .draw()?;
    let c = colour(1);
    chart.draw_series(these.iter().enumerate().map(|(k, d)| {
        let corners = [
            (SegmentValue::Exact(k), 0.0),
            (SegmentValue::Exact(k + 1), d.value),
        ];
        let mut bar = Rectangle::new(corners, c.mix(0.6).filled());
        bar.set_margin(0, 0, 3, 3);
        bar
    }))?;
    chart.draw_series(these.iter().enumerate().filter_map(|(k, d)| {
        let s = d.sigma?;
        let x = SegmentValue::CenterOf(k);
        Some(ErrorBar::new_vertical(
            x,
            d.value - s,
            d.value,
            d.value + s,
            BLACK.stroke_width(2),
            8,
        ))
    }))?;
    Ok(())
}
