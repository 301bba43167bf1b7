//! `--export-points`: every point of every fold with its role and residuals, as CSV for
//! pandas and spreadsheets.
//!
//! One row per point and fold: `fold` (0-based), `point` (0-based index over the inputs,
//! in reading order), `session` and `group` (their labels), `role` (`train` or `test`),
//! the joints `q1..qN` (degrees), `length_mm` (the measured cable length), then the
//! residual of the nominal robot (`before_mm`) and of every method (`<method>_mm`), model
//! minus measurement, in millimetres. A held-out point of a session the fold never trained
//! on is charged after that session's own zero is removed, as the test metrics are.
//!
//! For a tracker, `x_mm, y_mm, z_mm` (the measured target, tracker frame) replace
//! `length_mm`, and each of `before` and the methods has its 3-D position error `<m>_mm`,
//! its signed components `<m>_dx_mm, <m>_dy_mm, <m>_dz_mm` (tracker frame) and, for a
//! `pose`, its orientation error `<m>_deg`.

use crate::calib::metrics::orientation_error_deg;
use crate::calib::params::{Measurement, ReadingKind};
use crate::calib::pipeline::{Calibration, FoldResult};
use cablecal_model::point::Dataset;

/// An angle in degrees to a nanodegree (far below any encoder), without the float noise of
/// the radian round trip (`-30.799999999999997`).
fn degrees(rad: f64) -> String {
    let s = format!("{:.9}", rad.to_degrees());
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.to_string() }
}

/// The header row.
fn header(cal: &Calibration, joints: usize) -> Vec<String> {
    let m = cal.layout.measurement();
    let mut h: Vec<String> = ["fold", "point", "session", "group", "role"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    h.extend((1..=joints).map(|j| format!("q{j}")));
    h.extend(measured_names(m).iter().map(|s| s.to_string()));
    let mut names = vec!["before"];
    if let Some(f) = cal.folds.first() {
        names.extend(f.runs.iter().map(|r| r.method.name()));
    }
    for name in names {
        h.extend(residual_names(m).iter().map(|s| format!("{name}{s}")));
    }
    h
}

/// The columns of what was measured.
fn measured_names(m: Measurement) -> &'static [&'static str] {
    match m.reading() {
        ReadingKind::Length => &["length_mm"],
        ReadingKind::Position | ReadingKind::PositionAndTurn => &["x_mm", "y_mm", "z_mm"],
    }
}

/// The suffixes of a series' residual columns.
fn residual_names(m: Measurement) -> &'static [&'static str] {
    match m.reading() {
        ReadingKind::Length => &["_mm"],
        ReadingKind::Position => &["_mm", "_dx_mm", "_dy_mm", "_dz_mm"],
        ReadingKind::PositionAndTurn => &["_mm", "_dx_mm", "_dy_mm", "_dz_mm", "_deg"],
    }
}

/// The residual cells of point `n` (its position in the fold's list) from a series'
/// unweighted rows: empty when the series has none for it.
fn residual_cells(m: Measurement, rows: &[f64], n: usize) -> Vec<String> {
    let per = m.rows();
    let Some(r) = rows.get(n * per..(n + 1) * per) else {
        return vec![String::new(); residual_names(m).len()];
    };
    let mut out = vec![m.point_error(r).to_string()];
    if m.reading() == ReadingKind::Length {
        return out;
    }
    out.extend(r[..3].iter().map(f64::to_string));
    if m.reading() == ReadingKind::PositionAndTurn {
        out.push(orientation_error_deg(r).to_string());
    }
    out
}

/// What was measured at point `p`: the cable length, or the target's position.
fn measured_cells(m: Measurement, p: &cablecal_model::point::Point) -> Vec<String> {
    match m.reading() {
        ReadingKind::Length => vec![p.length().map_or_else(String::new, |l| l.to_string())],
        ReadingKind::Position | ReadingKind::PositionAndTurn => match p.target() {
            Some(t) => t.position.iter().map(f64::to_string).collect(),
            None => vec![String::new(); 3],
        },
    }
}

/// The rows of one fold: its training points, then its test points.
fn fold_rows(k: usize, fold: &FoldResult, data: &Dataset, m: Measurement) -> Vec<Vec<String>> {
    let roles = [
        ("train", &fold.train, &fold.before_train_residuals),
        ("test", &fold.test, &fold.before_test_residuals),
    ];
    let mut rows = Vec::with_capacity(fold.train.len() + fold.test.len());
    for (role, indices, before) in roles {
        for (n, &i) in indices.iter().enumerate() {
            let p = &data.points[i];
            let label = |labels: &[String], at: usize| labels.get(at).cloned().unwrap_or_default();
            let mut row = vec![
                k.to_string(),
                i.to_string(),
                label(&data.sessions, p.session),
                label(&data.groups, p.group),
                role.to_string(),
            ];
            row.extend(p.q.iter().map(|q| degrees(*q)));
            row.extend(measured_cells(m, p));
            row.extend(residual_cells(m, before, n));
            for run in &fold.runs {
                let r = if role == "train" {
                    &run.train_residuals
                } else {
                    &run.test_residuals
                };
                row.extend(residual_cells(m, r, n));
            }
            rows.push(row);
        }
    }
    rows
}

/// The CSV text of `cal` over the points of `data` (the calibration's inputs).
pub fn points_csv(cal: &Calibration, data: &Dataset) -> Result<String, csv::Error> {
    let joints = data.points.first().map_or(0, |p| p.q.len());
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(header(cal, joints))?;
    for (k, fold) in cal.folds.iter().enumerate() {
        for row in fold_rows(k, fold, data, cal.layout.measurement()) {
            w.write_record(row)?;
        }
    }
    let bytes = w.into_inner().map_err(|e| e.into_error())?;
    Ok(String::from_utf8_lossy(&bytes).into_owned())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::method::Method;
    use crate::calib::pipeline::{Settings, calibrate};
    use crate::calib::split::Split;
    use crate::calib::synth::{SynthSpec, synthesize};
    use cablecal_model::robot::{IRB120_NOMINAL, IRB120_TABLE4, RobotFile};

    #[test]
    fn every_point_of_every_fold_once_with_the_residuals_the_metrics_use() {
        let nominal = RobotFile::parse(IRB120_NOMINAL, "n").unwrap();
        let truth = RobotFile::parse(IRB120_TABLE4, "t").unwrap();
        let spec = SynthSpec {
            points: 60,
            length_noise_mm: 0.05,
            ..SynthSpec::default()
        };
        let data = synthesize(&truth, &nominal, &spec);
        let settings = Settings {
            methods: vec![Method::Lm, Method::Ekf],
            split: Split::KFold(3),
            prior: crate::calib::pipeline::PriorChoice::Given(Default::default()),
            ..Settings::default()
        };
        let cal = calibrate(&nominal, &data, &settings).unwrap();
        let text = points_csv(&cal, &data).unwrap();
        let mut r = csv::Reader::from_reader(text.as_bytes());
        let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
        assert_eq!(&h[0..5], ["fold", "point", "session", "group", "role"]);
        assert_eq!(&h[h.len() - 3..], ["before_mm", "lm_mm", "ekf_mm"]);
        let rows: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
        assert_eq!(rows.len(), 3 * 60);
        // Every point is a test point in exactly one fold, and its residual squares add up
        // to the fold's test RMSE.
        let mut tested = vec![0; 60];
        for (k, fold) in cal.folds.iter().enumerate() {
            let lm: Vec<f64> = rows
                .iter()
                .filter(|row| row[0] == *k.to_string() && &row[4] == "test")
                .map(|row| row[h.len() - 2].parse().unwrap())
                .collect();
            let rmse = (lm.iter().map(|v| v * v).sum::<f64>() / lm.len() as f64).sqrt();
            assert!((rmse - fold.runs[0].after.test.unwrap().rmse).abs() < 1e-12);
            for i in &fold.test {
                tested[*i] += 1;
            }
        }
        assert!(tested.iter().all(|&n| n == 1));
        let length: f64 = rows[0][5 + 6].parse().unwrap();
        assert_eq!(
            length,
            data.points[rows[0][1].parse::<usize>().unwrap()]
                .length()
                .unwrap()
        );
    }
}
