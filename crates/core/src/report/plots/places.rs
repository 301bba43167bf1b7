//! Where the remaining error sits: against each joint, per pose group, and for a tracker
//! at each measured position.

use super::style::{
    BEFORE, PlotResult, colour, draw_legend, grid, labelled, line_swatch, log_range, on_log,
    rms_max, sig,
};
use crate::report::held_out::HeldOut;
use cablecal_model::point::Dataset;
use plotters::prelude::*;

/// `joints.svg`: the error magnitude of every point against each joint's angle, the
/// nominal robot's in grey and the method's in colour, on a log axis.
pub(super) fn joints(svg: &mut String, held: &HeldOut, data: &Dataset) -> PlotResult {
    let joints = data.points.first().map_or(0, |p| p.q.len());
    let (rows, cols) = grid(joints);
    let root = SVGBackend::with_string(svg, (1200, 60 + 280 * rows as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    let title = format!("Error against each joint ({})", held.set);
    let root = root.titled(&title, ("sans-serif", 24))?;
    let (before, first) = (held.before(), held.first());
    let y = log_range(before.errors.iter().chain(&first.errors));
    let c = colour(1);
    for (j, area) in root
        .split_evenly((rows, cols))
        .iter()
        .enumerate()
        .take(joints)
    {
        let q: Vec<f64> = held
            .points
            .iter()
            .map(|&i| data.points[i].q[j].to_degrees())
            .collect();
        let (lo, hi) = q
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
        let pad = ((hi - lo) * 0.05).max(1.0);
        let mut chart = ChartBuilder::on(area)
            .caption(format!("joint {}", j + 1), ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(28)
            .y_label_area_size(56)
            .build_cartesian_2d((lo - pad)..(hi + pad), y.clone().log_scale())?;
        chart
            .configure_mesh()
            .x_desc(format!("q{} (deg)", j + 1))
            .y_desc("mm")
            .y_label_formatter(&|v| sig(*v))
            .draw()?;
        for (s, colour) in [(before, BEFORE), (first, c)] {
            let (name, errors) = (&s.name, &s.errors);
            let dots = q
                .iter()
                .zip(errors)
                .map(|(q, e)| Circle::new((*q, on_log(*e, y.start)), 2, colour.filled()));
            let drawn = chart.draw_series(dots)?;
            if j == 0 {
                drawn
                    .label(labelled(name, errors, "mm"))
                    .legend(line_swatch(colour));
            }
        }
        if j == 0 {
            draw_legend(&mut chart)?;
        }
    }
    root.present()?;
    Ok(())
}

/// The RMSE of the nominal robot and of the method in every pose group that has points:
/// `(label, before, after, points)`, in the groups' order.
fn group_rmse(held: &HeldOut, data: &Dataset) -> Vec<(String, f64, f64, usize)> {
    let mut out = Vec::new();
    for (g, label) in data.groups.iter().enumerate() {
        let (mut before, mut after) = (Vec::new(), Vec::new());
        for (k, &i) in held.points.iter().enumerate() {
            if data.points[i].group == g {
                before.push(held.before().errors[k]);
                after.push(held.first().errors[k]);
            }
        }
        if !before.is_empty() {
            let n = before.len();
            out.push((label.clone(), rms_max(&before).0, rms_max(&after).0, n));
        }
    }
    out
}

/// `groups.svg`: the RMSE per pose group on a log axis, the nominal robot's as a wide grey
/// bar and the method's as a narrow coloured one in front of it.
pub(super) fn groups(svg: &mut String, held: &HeldOut, data: &Dataset) -> PlotResult {
    let rows = group_rmse(held, data);
    let root = SVGBackend::with_string(svg, (1200, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let y = log_range(
        rows.iter()
            .flat_map(|r| [r.1, r.2])
            .collect::<Vec<_>>()
            .iter(),
    );
    let n = rows.len().max(1);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("RMSE per pose group ({})", held.set),
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(60)
        .y_label_area_size(60)
        .build_cartesian_2d((0..n - 1).into_segmented(), y.clone().log_scale())?;
    let names: Vec<String> = rows.iter().map(|r| format!("{} ({})", r.0, r.3)).collect();
    chart
        .configure_mesh()
        .x_labels(n.min(40))
        .x_label_formatter(&|v| match v {
            SegmentValue::CenterOf(k) => names.get(*k).cloned().unwrap_or_default(),
            _ => String::new(),
        })
        .x_desc("pose group (points)")
        .y_desc("RMSE (mm)")
        .y_label_formatter(&|v| sig(*v))
        .draw()?;
    // The segment's width in pixels, for the narrow bar's margins.
    let segment = (1100 / n as u32).max(4);
    let bars = [
        (BEFORE, "before", 2),
        (colour(1), held.first().name.as_str(), segment * 3 / 10),
    ];
    for (k, (c, name, margin)) in bars.into_iter().enumerate() {
        chart
            .draw_series(rows.iter().enumerate().map(|(g, r)| {
                let value = if k == 0 { r.1 } else { r.2 };
                let corners = [
                    (SegmentValue::Exact(g), y.start),
                    (SegmentValue::Exact(g + 1), on_log(value, y.start)),
                ];
                let mut bar = Rectangle::new(corners, c.mix(0.85).filled());
                bar.set_margin(0, 0, margin, margin);
                bar
            }))?
            .label(format!("{name}: RMSE of the group's points"))
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], c.filled()));
    }
    draw_legend(&mut chart)?;
    root.present()?;
    Ok(())
}

/// Blue (small) through red (`max`) for an error `e` (`report::heat`).
fn heat(e: f64, max: f64) -> RGBColor {
    let [r, g, b] = crate::report::heat::heat(e, max);
    RGBColor(r, g, b)
}

/// `positions.svg` (trackers): every measured position in three projections of the
/// tracker frame, coloured by the method's 3-D error there.
pub(super) fn positions(svg: &mut String, held: &HeldOut, data: &Dataset) -> PlotResult {
    let at: Vec<[f64; 3]> = held
        .points
        .iter()
        .map(|&i| data.points[i].target().map_or([0.0; 3], |t| t.position))
        .collect();
    let after = &held.first().errors;
    let (_, max) = rms_max(after);
    let root = SVGBackend::with_string(svg, (1500, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let title = format!(
        "3-D error of {} at each measured position ({}): blue 0, red {} mm",
        held.first().name,
        held.set,
        sig(max)
    );
    let root = root.titled(&title, ("sans-serif", 22))?;
    let views = [(0, 1, "x", "y"), (0, 2, "x", "z"), (1, 2, "y", "z")];
    for (area, (a, b, na, nb)) in root.split_evenly((1, 3)).iter().zip(views) {
        let span = |k: usize| {
            let (lo, hi) = at
                .iter()
                .fold((f64::MAX, f64::MIN), |(l, h), p| (l.min(p[k]), h.max(p[k])));
            let pad = ((hi - lo) * 0.05).max(1.0);
            (lo - pad)..(hi + pad)
        };
        let mut chart = ChartBuilder::on(area)
            .caption(format!("{na}–{nb}"), ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(56)
            .build_cartesian_2d(span(a), span(b))?;
        chart
            .configure_mesh()
            .x_desc(format!("{na} (mm)"))
            .y_desc(format!("{nb} (mm)"))
            .draw()?;
        chart.draw_series(
            at.iter()
                .zip(after)
                .map(|(p, e)| Circle::new((p[a], p[b]), 3, heat(*e, max).filled())),
        )?;
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_colour_runs_from_blue_to_red_and_stays_in_range() {
        assert_eq!(heat(0.0, 2.0), RGBColor(40, 90, 220));
        assert_eq!(heat(2.0, 2.0), RGBColor(220, 40, 40));
        assert_eq!(heat(9.0, 2.0), heat(2.0, 2.0));
        assert_eq!(heat(1.0, 0.0), heat(0.0, 1.0));
    }
}
