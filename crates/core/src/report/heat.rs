//! The one colour scale of an error in the report's plots and scene: blue for none, red
//! for the largest.

/// The colour of error `e` (its magnitude) on a scale up to `max`, as red, green, blue in
/// 0–255.
pub(super) fn heat(e: f64, max: f64) -> [u8; 3] {
    let t = if max > 0.0 {
        (e.abs() / max).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mix = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
    [mix(40.0, 220.0), mix(90.0, 40.0), mix(220.0, 40.0)]
}
