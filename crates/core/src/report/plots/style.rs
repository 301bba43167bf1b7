//! What every plot shares: colours, panel grids, log axes that keep a small "after" off
//! the floor, and legends that carry RMSE and MAX.

use plotters::prelude::*;
use std::ops::Range;

const COLOURS: [RGBColor; 13] = [
    RGBColor(90, 90, 90),
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
    RGBColor(0, 0, 128),
    RGBColor(128, 0, 0),
    RGBColor(0, 128, 96),
];

/// The grey of the nominal robot ("before") in every plot.
pub(super) const BEFORE: RGBColor = RGBColor(160, 160, 160);

pub(super) type PlotResult = Result<(), Box<dyn std::error::Error>>;

/// The colour of series `i` (0 is the nominal robot's grey).
pub(super) fn colour(i: usize) -> RGBColor {
    COLOURS[i % COLOURS.len()]
}

/// Rows and columns for `panels` panels, at most three abreast.
pub(super) fn grid(panels: usize) -> (usize, usize) {
    let cols = panels.clamp(1, 3);
    (panels.max(1).div_ceil(cols), cols)
}

/// `v` to three significant digits, without an exponent for the sizes a robot has.
pub(super) fn sig(v: f64) -> String {
    let a = v.abs();
    if a < 1e-12 {
        return "0".into();
    }
    let decimals = if a >= 100.0 {
        0
    } else {
        (2.0 - a.log10().floor()).clamp(0.0, 9.0) as usize
    };
    format!("{v:.decimals$}")
}

/// RMSE and largest magnitude of `errors` (0 for none).
pub(super) fn rms_max(errors: &[f64]) -> (f64, f64) {
    if errors.is_empty() {
        return (0.0, 0.0);
    }
    let ms = errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64;
    (ms.sqrt(), errors.iter().fold(0.0, |m, e| m.max(e.abs())))
}

/// A legend entry: `name: RMSE r unit, MAX m unit` over `errors`.
pub(super) fn labelled(name: &str, errors: &[f64], unit: &str) -> String {
    let (rmse, max) = rms_max(errors);
    format!("{name}: RMSE {} {unit}, MAX {} {unit}", sig(rmse), sig(max))
}

/// A log axis over the magnitudes of `values`: from just above the largest down to the
/// smallest non-zero one, but never more than six decades, so that an "after" a thousand
/// times smaller than "before" is drawn in the middle of the panel, not on its floor.
pub(super) fn log_range<'a>(values: impl IntoIterator<Item = &'a f64>) -> Range<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for v in values {
        let a = v.abs();
        if a.is_finite() && a > 0.0 {
            lo = lo.min(a);
            hi = hi.max(a);
        }
    }
    if hi == 0.0 {
        return 1e-3..1.0;
    }
    let lo = lo.max(hi * 1e-6);
    (lo / 1.6)..(hi * 1.6)
}

/// `v`'s magnitude kept on a log axis that starts at `floor`.
pub(super) fn on_log(v: f64, floor: f64) -> f64 {
    v.abs().max(floor)
}

/// A line legend swatch of `c`.
pub(super) fn line_swatch(c: RGBColor) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(3))
}

/// The legend box every chart draws, in its upper right corner.
pub(super) fn draw_legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> PlotResult
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_small_after_is_drawn_well_above_the_floor_of_a_shared_log_axis() {
        // The simulated cell: before about 3 mm, after about 1 µm.
        let (before, after) = ([3.1, 2.7, 0.9], [0.0011, 0.0009, 0.0004]);
        let r = log_range(before.iter().chain(&after));
        let height = |v: f64| (v.ln() - r.start.ln()) / (r.end.ln() - r.start.ln());
        let rms = rms_max(&after).0;
        assert!(
            height(rms) > 0.1,
            "after at {:.3} of the panel",
            height(rms)
        );
        assert!(height(rms_max(&before).0) < 0.98);
        // A perfect fit (zeros) stays on the axis and does not stretch it.
        let r = log_range([1.0, 0.0].iter());
        assert!(r.start > 1e-7 && on_log(0.0, r.start) == r.start);
    }

    #[test]
    fn legends_carry_rmse_and_max_to_three_digits() {
        assert_eq!(
            labelled("lm", &[0.003, -0.004], "mm"),
            "lm: RMSE 0.00354 mm, MAX 0.00400 mm"
        );
        assert_eq!(sig(123.4), "123");
        assert_eq!(sig(1.2345), "1.23");
        assert_eq!(grid(4), (2, 3));
        assert_eq!(grid(1), (1, 1));
    }
}
